"""Motion capture import: BVH files mapped onto the :class:`~humans.body.Human` skeleton.

BVH skeletons differ from ours in rest pose (often a T-pose), axes (usually y up, facing
+z), units and joint count. The mapping works on segment orientations: each of our
segments takes the world orientation of the BVH joint mapped to it, corrected by the
constant rotation between the two rest poses (the rotation taking our segment's rest
direction onto the BVH bone's rest direction). Our local joint angles are then read off
each segment's rotation relative to its parent by an Euler decomposition along our joint
axes, and clamped to the joint limits. The pelvis translation is scaled by leg length.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from humans.motion import Keyframe, ReferenceMotion

# BVH (y up, facing +z, left +x) -> ours (z up, facing +x, left +y).
BVH_TO_OURS = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

# Our segment -> BVH joint names to try, in order (CMU, Mixamo, Poser/Daz spellings).
DEFAULT_MAP = {
    "pelvis": ("Hips", "hip", "pelvis", "Hip"),
    "torso": ("Chest", "Spine2", "Spine1", "chest", "Spine", "abdomen"),
    "neck": ("Neck", "neck", "Neck1"),
    "head": ("Head", "head"),
    "l_clavicle": ("LeftShoulder", "LeftCollar", "lCollar"),
    "l_upperarm": ("LeftArm", "LeftUpArm", "lShldr"),
    "l_forearm": ("LeftForeArm", "LeftLowArm", "lForeArm"),
    "l_hand": ("LeftHand", "lHand"),
    "r_clavicle": ("RightShoulder", "RightCollar", "rCollar"),
    "r_upperarm": ("RightArm", "RightUpArm", "rShldr"),
    "r_forearm": ("RightForeArm", "RightLowArm", "rForeArm"),
    "r_hand": ("RightHand", "rHand"),
    "l_thigh": ("LeftUpLeg", "LeftHip", "lThigh"),
    "l_shank": ("LeftLeg", "LeftLowLeg", "lShin"),
    "l_foot": ("LeftFoot", "lFoot"),
    "r_thigh": ("RightUpLeg", "RightHip", "rThigh"),
    "r_shank": ("RightLeg", "RightLowLeg", "rShin"),
    "r_foot": ("RightFoot", "rFoot"),
}

# Our segments' rest directions (from the segment's joint toward its child), z up.
REST_DIRECTION = {
    "torso": (0, 0, 1),
    "neck": (0, 0, 1),
    "head": (0, 0, 1),
    "l_clavicle": (0, 1, 0),
    "r_clavicle": (0, -1, 0),
    "l_upperarm": (0, 0, -1),
    "l_forearm": (0, 0, -1),
    "l_hand": (0, 0, -1),
    "r_upperarm": (0, 0, -1),
    "r_forearm": (0, 0, -1),
    "r_hand": (0, 0, -1),
    "l_thigh": (0, 0, -1),
    "l_shank": (0, 0, -1),
    "l_foot": (1, 0, 0),
    "r_thigh": (0, 0, -1),
    "r_shank": (0, 0, -1),
    "r_foot": (1, 0, 0),
}


class BvhError(ValueError):
    """A BVH file that cannot be read or mapped, with file and line."""


@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str]
    children: list[int]
    end_offset: np.ndarray | None = None


@dataclass
class BvhClip:
    """A parsed BVH file: joints, per-frame channel values, frame time."""

    joints: list[BvhJoint]
    frames: np.ndarray
    frame_time: float

    def index(self, name: str) -> int:
        for i, j in enumerate(self.joints):
            if j.name == name:
                return i
        raise KeyError(name)

    def world_rotations(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (J, 3, 3) in BVH axes, and the root position, for one frame."""
        values = self.frames[frame]
        col = 0
        R = np.zeros((len(self.joints), 3, 3))
        root = np.zeros(3)
        for i, j in enumerate(self.joints):
            local = np.eye(3)
            for ch in j.channels:
                v = values[col]
                col += 1
                kind = ch[1:].lower()
                if kind == "position":
                    if j.parent < 0:
                        root["XYZ".index(ch[0].upper())] = v
                else:
                    local = local @ Rotation.from_euler(ch[0].lower(), v, degrees=True).as_matrix()
            R[i] = local if j.parent < 0 else R[j.parent] @ local
        return R, root


def parse_bvh(text: str, source: str = "bvh") -> BvhClip:
    """Parse BVH ``text`` (HIERARCHY and MOTION sections)."""
    tokens = []
    for lineno, line in enumerate(text.splitlines(), 1):
        tokens += [(t, lineno) for t in line.replace("{", " { ").replace("}", " } ").split()]
    pos = 0

    def next_tok(expect: str | None = None):
        nonlocal pos
        if pos >= len(tokens):
            raise BvhError(f"{source}: unexpected end of file")
        tok, line = tokens[pos]
        pos += 1
        if expect is not None and tok.upper() != expect:
            raise BvhError(f"{source}:{line}: expected {expect}, got {tok!r}")
        return tok, line

    def number() -> float:
        tok, line = next_tok()
        try:
            return float(tok)
        except ValueError:
            raise BvhError(f"{source}:{line}: expected a number, got {tok!r}") from None

    joints: list[BvhJoint] = []

    def joint(parent: int) -> None:
        name, _ = next_tok()
        next_tok("{")
        next_tok("OFFSET")
        offset = np.array([number(), number(), number()])
        next_tok("CHANNELS")
        n = int(number())
        channels = [next_tok()[0] for _ in range(n)]
        idx = len(joints)
        joints.append(BvhJoint(name, parent, offset, channels, []))
        if parent >= 0:
            joints[parent].children.append(idx)
        while True:
            tok, line = next_tok()
            up = tok.upper()
            if up == "JOINT":
                joint(idx)
            elif up == "END":
                next_tok("SITE")
                next_tok("{")
                next_tok("OFFSET")
                joints[idx].end_offset = np.array([number(), number(), number()])
                next_tok("}")
            elif up == "}":
                return
            else:
                raise BvhError(f"{source}:{line}: unexpected {tok!r} in joint {name!r}")

    next_tok("HIERARCHY")
    next_tok("ROOT")
    joint(-1)
    next_tok("MOTION")
    next_tok("FRAMES:")
    n_frames = int(number())
    next_tok("FRAME")
    next_tok("TIME:")
    frame_time = number()
    n_ch = sum(len(j.channels) for j in joints)
    values = [number() for _ in range(n_frames * n_ch)]
    if frame_time <= 0:
        raise BvhError(f"{source}: frame time must be positive, got {frame_time}")
    return BvhClip(joints, np.array(values).reshape(n_frames, n_ch), frame_time)


def load_bvh(path: str | Path) -> BvhClip:
    path = Path(path)
    try:
        return parse_bvh(path.read_text(), str(path))
    except OSError as exc:
        raise BvhError(f"{path}: cannot read: {exc.strerror}") from None


def _min_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit ``a`` onto unit ``b``."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-9:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 1.0, 0])
        return Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp)).as_matrix()
    angle = np.arctan2(np.linalg.norm(v), c)
    return Rotation.from_rotvec(v / np.linalg.norm(v) * angle).as_matrix()


def _group_angles(R: np.ndarray, axes: list[np.ndarray]) -> np.ndarray:
    """Angles q with R ~ R(a1, q1) R(a2, q2) ... for signed coordinate axes."""
    letters = "XYZ"
    names, signs = [], []
    for a in axes:
        k = int(np.argmax(np.abs(a)))
        names.append(letters[k])
        signs.append(np.sign(a[k]))
    missing = [c for c in letters if c not in names]
    seq = "".join(names + missing)[:3]
    with warnings.catch_warnings():  # gimbal lock is harmless here: any valid split will do
        warnings.simplefilter("ignore", UserWarning)
        eul = Rotation.from_matrix(R).as_euler(seq, degrees=False)
    return np.array([s * e for s, e in zip(signs, eul[: len(axes)], strict=True)])


def bvh_motion(
    human,
    clip: BvhClip,
    base: np.ndarray,
    mapping: dict[str, str] | None = None,
    fps: float = 30.0,
    source: str = "bvh",
) -> ReferenceMotion:
    """A :class:`ReferenceMotion` for ``human`` from a BVH clip.

    Args:
        human: the ``humans.Human``.
        clip: the parsed BVH.
        base: pose for joints the clip does not drive (e.g. ``human.standing()``).
        mapping: our segment -> BVH joint name, overriding :data:`DEFAULT_MAP`.
        fps: keyframe rate sampled from the clip.

    Raises:
        BvhError: when the pelvis cannot be found or a mapped name is missing.
    """
    names = {j.name for j in clip.joints}
    seg_to_bvh: dict[str, int] = {}
    for seg, candidates in DEFAULT_MAP.items():
        chosen = (mapping or {}).get(seg)
        if chosen is not None:
            if chosen not in names:
                raise BvhError(f"{source}: mapping {seg} = {chosen!r}: no such joint in the file")
            seg_to_bvh[seg] = clip.index(chosen)
            continue
        for c in candidates:
            if c in names:
                seg_to_bvh[seg] = clip.index(c)
                break
    if "pelvis" not in seg_to_bvh:
        raise BvhError(
            f"{source}: no pelvis joint found (tried {DEFAULT_MAP['pelvis']}); pass a mapping"
        )
    C = BVH_TO_OURS
    tree = human.tree
    # Rest alignment per segment: our rest direction -> the BVH bone's rest direction.
    align = {"pelvis": np.eye(3)}
    for seg, j in seg_to_bvh.items():
        if seg == "pelvis":
            continue
        joint = clip.joints[j]
        child = next((clip.joints[c].offset for c in joint.children), joint.end_offset)
        if child is None or np.linalg.norm(child) < 1e-9:
            align[seg] = np.eye(3)
            continue
        align[seg] = _min_rotation(np.array(REST_DIRECTION[seg], float), C @ child)
    # Leg length ratio for the root translation.
    scale = 1.0
    if "l_thigh" in seg_to_bvh and "l_foot" in seg_to_bvh:
        thigh = clip.joints[seg_to_bvh["l_shank"]].offset if "l_shank" in seg_to_bvh else None
        shank = clip.joints[seg_to_bvh["l_foot"]].offset
        if thigh is not None:
            bvh_leg = np.linalg.norm(thigh) + np.linalg.norm(shank)
            ours = human.shape.length("thigh") + human.shape.length("shank")
            scale = ours / max(bvh_leg, 1e-9)
    _, root0 = clip.world_rotations(0)
    step = max(1, int(round(1.0 / (fps * clip.frame_time))))
    frames = []
    groups = _groups(tree)
    for f in range(0, len(clip.frames), step):
        Rb, root = clip.world_rotations(f)
        world = {seg: C @ Rb[j] @ C.T @ align[seg] for seg, j in seg_to_bvh.items()}
        joints: dict[str, float] = {}
        pelvis = world["pelvis"]
        rz, ry, rx = Rotation.from_matrix(pelvis).as_euler("ZYX")
        joints.update(
            {"pelvis_rz": base[tree.index("pelvis_rz")] + rz, "pelvis_ry": ry, "pelvis_rx": rx}
        )
        d = C @ (root - root0) * scale
        joints.update(
            {"pelvis_tx": base[0] + d[0], "pelvis_ty": base[1] + d[1], "pelvis_tz": base[2] + d[2]}
        )
        for seg, (links, parent_seg) in groups.items():
            if seg not in world or parent_seg not in world:
                continue
            local = world[parent_seg].T @ world[seg]
            q = _group_angles(local, [tree.links[k].axis for k in links])
            for k, v in zip(links, q, strict=True):
                joints[tree.links[k].name] = float(v)
        frames.append(Keyframe(f * clip.frame_time, joints))
    if len(frames) < 2:
        frames.append(Keyframe(frames[0].time_s + 1.0, frames[0].joints))
    return ReferenceMotion(tree, base, frames)


def _groups(tree) -> dict[str, tuple[list[int], str]]:
    """Our segment -> (its joint links, parent segment) for segments BVH can drive."""
    out = {}
    for seg in REST_DIRECTION:
        links = [i for i, b in enumerate(tree.bodies) if b == seg]
        if not links:
            continue
        parent = tree.body_parent(links[0])
        out[seg] = (links, tree.bodies[parent] if parent >= 0 else "pelvis")
    return out
