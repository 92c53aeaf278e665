"""A parametric kinematic human: named joints, limits, segment sizes, capsules and spheres.

Frame: z up, the person faces +x, their left is +y. At q = 0 the person stands upright,
arms hanging at the sides with palms facing the thighs. Positive joint angles follow the
anatomical names: flexion, abduction, internal rotation, pronation, ulnar deviation,
dorsiflexion, inversion, bending or turning to the left for the spine and neck.

Sources:
    Segment lengths as fractions of body height: Drillis and Contini (1966), as tabulated
    in D. A. Winter, "Biomechanics and Motor Control of Human Movement", 4th ed., Fig. 4.1.
    Joint ranges: AAOS "Joint Motion: Method of Measuring and Recording" (1965) and
    Soucie et al., "Range of motion measurements: reference values" (Haemophilia 2011);
    clavicle ranges from Ludewig et al. (J Bone Joint Surg 2009).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from robots.kinematics import Capsule, KinematicTree, Link, to_urdf, transform

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])

# Winter / Drillis-Contini fractions of height H.
RATIO = {
    "hip_height": 0.530,
    "shoulder_height": 0.818,
    "chin_height": 0.870,
    "shoulder_width": 0.259,
    "hip_width": 0.191,
    "upper_arm": 0.186,
    "forearm": 0.146,
    "hand": 0.108,
    "thigh": 0.245,
    "shank": 0.246,
    "ankle_height": 0.039,
    "foot_length": 0.152,
    "head_height": 0.130,
}

# Segment radii for a 1.75 m, 70 kg person (m); scaled with height and sqrt(mass ratio).
RADIUS = {
    "pelvis": 0.105,
    "torso": 0.115,
    "neck": 0.05,
    "head": 0.095,
    "clavicle": 0.035,
    "upperarm": 0.045,
    "forearm": 0.036,
    "hand": 0.03,
    "thigh": 0.07,
    "shank": 0.048,
    "foot": 0.035,
}


def _deg(lo: float, hi: float) -> tuple[float, float]:
    return float(np.radians(lo)), float(np.radians(hi))


# (joint, axis for the left side, limits in degrees). Right side: axes mirrored.
ROM_DEG = {
    "spine_flexion": (-25, 80),
    "spine_lateral": (-35, 35),
    "spine_twist": (-45, 45),
    "neck_flexion": (-50, 50),
    "neck_lateral": (-45, 45),
    "neck_twist": (-70, 70),
    "head_flexion": (-20, 20),
    "clavicle_elevation": (-10, 40),
    "clavicle_protraction": (-25, 30),
    "shoulder_flexion": (-60, 180),
    "shoulder_abduction": (-30, 180),
    "shoulder_rotation": (-90, 70),
    "elbow": (0, 150),
    "forearm_twist": (-80, 80),
    "wrist_flexion": (-70, 80),
    "wrist_deviation": (-20, 30),
    "hip_flexion": (-30, 120),
    "hip_abduction": (-30, 45),
    "hip_rotation": (-45, 45),
    "knee": (0, 135),
    "ankle_flexion": (-50, 20),
    "ankle_inversion": (-15, 35),
}

# Joint speed limits (rad/s) for Eq. 4; brisk but human.
SPEED = {"root": 1.5, "spine": 2.0, "neck": 2.5, "arm": 4.0, "leg": 3.0}


def _mirror(axis: np.ndarray, side: str) -> np.ndarray:
    """A rotation axis reflected through the sagittal plane (y -> -y) for the right side."""
    if side == "l":
        return axis
    return np.array([-axis[0], axis[1], -axis[2]])


def _side_y(v, side: str):
    x, y, z = v
    return (x, y if side == "l" else -y, z)


@dataclass(frozen=True)
class BodyShape:
    """Body measurements (m, kg); every segment scales from these."""

    height_m: float = 1.75
    mass_kg: float = 70.0

    def __post_init__(self) -> None:
        if not 0.5 <= self.height_m <= 2.5:
            raise ValueError(f"height_m must be within 0.5..2.5 m, got {self.height_m}")
        if not 10 <= self.mass_kg <= 300:
            raise ValueError(f"mass_kg must be within 10..300 kg, got {self.mass_kg}")

    def length(self, key: str) -> float:
        return RATIO[key] * self.height_m

    def radius(self, key: str) -> float:
        nominal_mass = 70.0 * (self.height_m / 1.75) ** 2  # same BMI as the nominal person
        return RADIUS[key] * (self.height_m / 1.75) * np.sqrt(self.mass_kg / nominal_mass)


def _spheres(a, b, r: float, spacing: float = 0.8):
    """Spheres of radius ``r`` along segment a-b, about ``spacing * r`` apart."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(1, int(np.ceil(np.linalg.norm(b - a) / (spacing * r)))) + 1
    return tuple((tuple(float(v) for v in a + (b - a) * t), float(r)) for t in np.linspace(0, 1, n))


class HumanBuilder:
    """Builds the link list of a :class:`Human`; one method per limb keeps it readable."""

    def __init__(self, shape: BodyShape) -> None:
        self.s = shape
        self.links: list[Link] = []

    def add(
        self, name, parent, origin, axis, body, group, capsules=(), sphere_r=None, kind="revolute"
    ):
        if kind == "prismatic":
            lo, hi = -5.0, 5.0
        elif name.startswith("pelvis_r"):
            lo, hi = -np.pi, np.pi
        else:
            key = name[2:] if name[:2] in ("l_", "r_") else name
            lo, hi = _deg(*ROM_DEG[key])
        spheres = ()
        for c in capsules:
            spheres += _spheres(c.a, c.b, c.radius if sphere_r is None else sphere_r)
        self.links.append(
            Link(
                name=name,
                parent=parent,
                origin=transform(None, np.asarray(origin, float)),
                axis=axis,
                kind=kind,
                lower=lo,
                upper=hi,
                max_velocity=SPEED[group],
                body=body,
                capsules=tuple(capsules),
                spheres=spheres,
            )
        )
        return len(self.links) - 1

    def chain(self, names, parent, origin, axes, body, group, capsules=()):
        """A multi-DOF joint: coincident 1-DOF links; geometry on the last."""
        idx = parent
        for i, (name, axis) in enumerate(zip(names, axes, strict=True)):
            last = i == len(names) - 1
            idx = self.add(
                name,
                idx,
                np.asarray(origin, float) if i == 0 else np.zeros(3),
                axis,
                body,
                group,
                capsules if last else (),
            )
        return idx

    def build(self) -> list[Link]:
        s = self.s
        zeros = np.zeros(3)
        # Root: 3 translations and 3 rotations of the pelvis (yaw, pitch, roll).
        root = -1
        for name, axis in (("pelvis_tx", X), ("pelvis_ty", Y), ("pelvis_tz", Z)):
            root = self.add(name, root, zeros, axis, "pelvis", "root", kind="prismatic")
        hip_half = 0.5 * 0.55 * s.length("hip_width")
        r_pelvis = s.radius("pelvis")
        pelvis_caps = (
            Capsule(
                (0.0, -hip_half, 0.04 * s.height_m), (0.0, hip_half, 0.04 * s.height_m), r_pelvis
            ),
        )
        for name, axis in (("pelvis_rz", Z), ("pelvis_ry", Y), ("pelvis_rx", X)):
            root = self.add(
                name,
                root,
                zeros,
                axis,
                "pelvis",
                "root",
                pelvis_caps if name == "pelvis_rx" else (),
            )
        pelvis = root

        # Spine: one 3-DOF joint at the lumbar spine, torso up to the base of the neck.
        spine_z = 0.07 * s.height_m
        neck_z = s.length("shoulder_height") + 0.015 * s.height_m - s.length("hip_height") - spine_z
        r_t = s.radius("torso")
        torso_caps = (
            Capsule((0.0, 0.0, 0.03 * s.height_m), (0.0, 0.0, neck_z - 0.12 * s.height_m), r_t),
            Capsule(
                (-0.01, -0.045 * s.height_m, neck_z - 0.09 * s.height_m),
                (-0.01, 0.045 * s.height_m, neck_z - 0.09 * s.height_m),
                0.8 * r_t,
            ),
        )
        torso = self.chain(
            ("spine_flexion", "spine_lateral", "spine_twist"),
            pelvis,
            (0.0, 0.0, spine_z),
            (Y, -X, Z),
            "torso",
            "spine",
            torso_caps,
        )
        # Neck and head.
        head_joint = (
            s.length("chin_height")
            + 0.02 * s.height_m
            - s.length("shoulder_height")
            - 0.015 * s.height_m
        )
        neck = self.chain(
            ("neck_flexion", "neck_lateral", "neck_twist"),
            torso,
            (0.0, 0.0, neck_z),
            (Y, -X, Z),
            "neck",
            "neck",
            (Capsule((0.0, 0.0, 0.0), (0.0, 0.0, head_joint), s.radius("neck")),),
        )
        r_h = s.radius("head")
        self.add(
            "head_flexion",
            neck,
            (0.0, 0.0, head_joint),
            Y,
            "head",
            "neck",
            (Capsule((0.01, 0.0, 0.035 * s.height_m), (0.02, 0.0, 0.06 * s.height_m), r_h),),
        )
        for side in ("l", "r"):
            self.arm(side, torso, neck_z)
            self.leg(side, pelvis, hip_half)
        return self.links

    def arm(self, side: str, torso: int, neck_z: float) -> None:
        s = self.s
        sc_offset = (0.03 * s.height_m, 0.012 * s.height_m, neck_z - 0.015 * s.height_m)
        shoulder = (
            -0.035 * s.height_m,
            0.5 * s.length("shoulder_width") - 0.012 * s.height_m - 0.02 * s.height_m,
            -0.012 * s.height_m,
        )
        clav = self.chain(
            (f"{side}_clavicle_elevation", f"{side}_clavicle_protraction"),
            torso,
            _side_y(sc_offset, side),
            (_mirror(X, side), _mirror(-Z, side)),
            f"{side}_clavicle",
            "spine",
            (Capsule((0.0, 0.0, 0.0), _side_y(shoulder, side), s.radius("clavicle")),),
        )
        L_u, L_f, L_h = s.length("upper_arm"), s.length("forearm"), s.length("hand")
        upper = self.chain(
            (f"{side}_shoulder_flexion", f"{side}_shoulder_abduction", f"{side}_shoulder_rotation"),
            clav,
            _side_y(shoulder, side),
            (-Y, _mirror(X, side), _mirror(-Z, side)),
            f"{side}_upperarm",
            "arm",
            (Capsule((0.0, 0.0, -0.22 * L_u), (0.0, 0.0, -L_u), s.radius("upperarm")),),
        )
        fore = self.chain(
            (f"{side}_elbow", f"{side}_forearm_twist"),
            upper,
            (0.0, 0.0, -L_u),
            (-Y, _mirror(-Z, side)),
            f"{side}_forearm",
            "arm",
            (Capsule((0.0, 0.0, 0.0), (0.0, 0.0, -L_f), s.radius("forearm")),),
        )
        self.chain(
            (f"{side}_wrist_flexion", f"{side}_wrist_deviation"),
            fore,
            (0.0, 0.0, -L_f),
            (_mirror(-X, side), Y),
            f"{side}_hand",
            "arm",
            (Capsule((0.0, 0.0, -0.25 * L_h), (0.0, 0.0, -0.75 * L_h), s.radius("hand")),),
        )

    def leg(self, side: str, pelvis: int, hip_half: float) -> None:
        s = self.s
        L_t, L_s = s.length("thigh"), s.length("shank")
        thigh = self.chain(
            (f"{side}_hip_flexion", f"{side}_hip_abduction", f"{side}_hip_rotation"),
            pelvis,
            _side_y((0.0, hip_half, 0.0), side),
            (-Y, _mirror(X, side), _mirror(-Z, side)),
            f"{side}_thigh",
            "leg",
            (Capsule((0.0, 0.0, -0.2 * L_t), (0.0, 0.0, -L_t), s.radius("thigh")),),
        )
        shank = self.add(
            f"{side}_knee",
            thigh,
            np.array([0.0, 0.0, -L_t]),
            Y,
            f"{side}_shank",
            "leg",
            (Capsule((0.0, 0.0, 0.0), (0.0, 0.0, -L_s), s.radius("shank")),),
        )
        L_foot = s.length("foot_length")
        r_f = s.radius("foot")
        foot_z = -(s.length("ankle_height") - r_f)
        self.chain(
            (f"{side}_ankle_flexion", f"{side}_ankle_inversion"),
            shank,
            (0.0, 0.0, -L_s),
            (-Y, _mirror(-X, side)),
            f"{side}_foot",
            "leg",
            (Capsule((-0.2 * L_foot + r_f, 0.0, foot_z), (0.8 * L_foot - r_f, 0.0, foot_z), r_f),),
        )


# Arms a little away from the sides: the neutral standing and sitting arm pose.
RELAXED_ARMS = {
    "l_shoulder_abduction": 0.3,
    "r_shoulder_abduction": 0.3,
    "l_elbow": 0.2,
    "r_elbow": 0.2,
}


# End effectors and their "tips" (paper Eq. 3: r(q), centre to tip) in the segment frame.
def end_effector_names() -> tuple[str, ...]:
    return ("l_hand", "r_hand", "l_foot", "r_foot", "head")


@dataclass(frozen=True)
class EndEffector:
    """A point on a segment used as an IK target and for alignment."""

    body: str
    link: int
    center: np.ndarray  # link frame
    tip: np.ndarray  # link frame
    parent_joint_link: int  # link whose origin is the parent joint (for the success test)


class Human:
    """A kinematic human built from a :class:`BodyShape`.

    Example:
        >>> h = Human(BodyShape(height_m=1.75))
        >>> q = h.pose({"l_elbow": 1.2})
        >>> round(float(h.tree.fk(q)[h.tree.index("l_elbow"), 2, 3]), 3) > 0
        True
    """

    def __init__(self, shape: BodyShape | None = None) -> None:
        self.shape = shape or BodyShape()
        self.tree = KinematicTree(HumanBuilder(self.shape).build(), base_name="world_anchor")

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.tree.joint_names

    def standing_root_height(self) -> float:
        """Pelvis height that puts the soles on z = 0 at the zero pose."""
        s = self.shape
        return s.length("thigh") + s.length("shank") + s.length("ankle_height")

    def pose(
        self, angles: dict[str, float] | None = None, base: np.ndarray | None = None
    ) -> np.ndarray:
        """A full joint vector from named angles (rad, m), on top of ``base`` (default zero).

        Raises:
            KeyError: for an unknown joint name.
        """
        q = self.tree.zero() if base is None else np.array(base, dtype=float)
        for name, value in (angles or {}).items():
            q[self.tree.index(name)] = value
        return q

    def standing(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """Standing upright with the feet on the floor at (x, y), facing ``yaw``.

        The arms hang slightly away from the body (an A-pose) so that the pose is free of
        sphere overlaps (Eq. 1).
        """
        return self.pose(
            {
                "pelvis_tx": x,
                "pelvis_ty": y,
                "pelvis_tz": self.standing_root_height(),
                "pelvis_rz": yaw,
                **self.relaxed_arms,
            }
        )

    def sitting(
        self, seat_height: float, x: float = 0.0, y: float = 0.0, yaw: float = 0.0
    ) -> np.ndarray:
        """Seated on a seat of ``seat_height`` (m): hips and knees at 90 degrees."""
        s = self.shape
        return self.pose(
            {
                "pelvis_tx": x,
                "pelvis_ty": y,
                "pelvis_tz": seat_height + s.radius("thigh"),
                "pelvis_rz": yaw,
                "l_hip_flexion": np.pi / 2,
                "r_hip_flexion": np.pi / 2,
                "l_knee": np.pi / 2,
                "r_knee": np.pi / 2,
                **self.relaxed_arms,
            }
        )

    @cached_property
    def relaxed_arms(self) -> dict[str, float]:
        """Arms a little away from the sides, opened just enough for this body's build that
        the spheres of arm and torso do not overlap (Eq. 1)."""
        arms = dict(RELAXED_ARMS)
        base = self.pose({"pelvis_tz": self.standing_root_height()})
        for abduction in np.arange(0.3, 0.9, 0.05):
            arms["l_shoulder_abduction"] = arms["r_shoulder_abduction"] = float(abduction)
            if self.tree.penetration(self.pose(arms, base), self.collision_pairs) <= 0:
                break
        return arms

    @cached_property
    def collision_rest(self) -> np.ndarray:
        """The pose whose sphere overlaps are structural: arms and legs slightly apart."""
        return self.pose(
            {
                "l_shoulder_abduction": 0.5,
                "r_shoulder_abduction": 0.5,
                "l_hip_abduction": 0.15,
                "r_hip_abduction": 0.15,
            }
        )

    @cached_property
    def collision_pairs(self) -> np.ndarray:
        return self.tree.collision_pairs(self.collision_rest)

    def end_effector(self, name: str) -> EndEffector:
        """The hand, foot or head end effector ``name`` (``l_hand``, ``r_foot``, ...)."""
        s = self.shape
        if name.endswith("hand"):
            link = self.tree.body_link(name)
            L = s.length("hand")
            center, tip = np.array([0, 0, -0.4 * L]), np.array([0, 0, -0.9 * L])
        elif name.endswith("foot"):
            link = self.tree.body_link(name)
            L = s.length("foot_length")
            z = -(s.length("ankle_height") - s.radius("foot"))
            center, tip = np.array([0.3 * L, 0, z]), np.array([0.8 * L, 0, z])
        elif name == "head":
            link = self.tree.body_link("head")
            center, tip = (
                np.array([0.01, 0, 0.04 * s.height_m]),
                np.array([0.02, 0, 0.13 * s.height_m]),
            )
        else:
            raise KeyError(
                f"unknown end effector {name!r}; expected one of: {', '.join(end_effector_names())}"
            )
        # The parent joint (wrist, ankle, head) is the origin of the segment's first link.
        first = min(i for i, b in enumerate(self.tree.bodies) if b == self.tree.bodies[link])
        return EndEffector(name, link, center, tip, first)

    def segment_axis(self, body: str) -> tuple[int, np.ndarray, np.ndarray]:
        """(link, start, end) of a segment's main capsule in its link frame (Eq. 6 axes)."""
        link = self.tree.body_link(body)
        caps = self.tree.links[link].capsules
        if not caps:
            raise KeyError(f"segment {body!r} has no geometry")
        c = caps[0]
        return link, np.array(c.a), np.array(c.b)

    def urdf(self, name: str = "human", rgba=(0.85, 0.68, 0.55, 1.0)) -> str:
        """URDF text of this human for the simulator."""
        return to_urdf(self.tree, name, rgba)
