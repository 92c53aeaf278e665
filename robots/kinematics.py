"""A kinematic tree of 1-DOF joints: forward kinematics, Jacobians and collision spheres.

Both the human model (``humans/``) and the robot arms (``robots/``) are described as a
:class:`KinematicTree`: an ordered list of links, each the child of one revolute or
prismatic joint. Geometry (capsules for cloth contact, spheres for the self-collision
constraints of the paper's Eq. 1) hangs off links. Everything here is numpy; PyBullet
only ever sees the URDF that :func:`to_urdf` writes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np


def rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """3x3 rotation about a unit ``axis`` by ``angle`` (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def transform(rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A 4x4 homogeneous transform."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return (
        rot_axis(np.array([0.0, 0.0, 1.0]), yaw)
        @ rot_axis(np.array([0.0, 1.0, 0.0]), pitch)
        @ rot_axis(np.array([1.0, 0.0, 0.0]), roll)
    )


def matrix_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_matrix`."""
    pitch = float(np.arcsin(-np.clip(R[2, 0], -1.0, 1.0)))
    if abs(R[2, 0]) < 1.0 - 1e-9:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    return roll, pitch, yaw


@dataclass(frozen=True)
class Capsule:
    """A capsule between points ``a`` and ``b`` (link frame) of radius ``radius`` (m)."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Link:
    """One link, the child of one joint.

    Attributes:
        name: link (and joint) name; joint names are what scenarios and trajectories use.
        parent: index of the parent link, -1 for the base.
        origin: 4x4 transform from the parent link frame to this joint's frame at q = 0.
        axis: unit joint axis in the joint frame.
        kind: ``"revolute"`` or ``"prismatic"``.
        lower, upper: joint limits (rad or m).
        max_velocity: joint speed limit (rad/s or m/s).
        body: the rigid segment this link belongs to. Links of one multi-DOF joint (a 3-DOF
            shoulder) share the segment's name; geometry sits on the last of them.
        capsules: collision geometry for the cloth (link frame).
        spheres: ``(center_xyz, radius)`` pairs for the self-collision constraints (Eq. 1).
    """

    name: str
    parent: int
    origin: np.ndarray
    axis: np.ndarray
    kind: str = "revolute"
    lower: float = -np.pi
    upper: float = np.pi
    max_velocity: float = 3.0
    body: str = ""
    capsules: tuple[Capsule, ...] = ()
    spheres: tuple[tuple[tuple[float, float, float], float], ...] = ()


@dataclass
class KinematicTree:
    """Links in topological order (a parent always comes before its children).

    Args:
        links: the links.
        base_name: name of the fixed base link in the URDF.
        base_capsules: geometry attached to the base (not moved by any joint).
    """

    links: list[Link]
    base_name: str = "base"
    base_capsules: tuple[Capsule, ...] = ()
    _index: dict[str, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for i, link in enumerate(self.links):
            if not -1 <= link.parent < i:
                raise ValueError(f"link {link.name!r}: parent {link.parent} must come before it")
            if link.kind not in ("revolute", "prismatic"):
                raise ValueError(f"link {link.name!r}: unknown joint kind {link.kind!r}")
            if not link.lower <= link.upper:
                raise ValueError(f"link {link.name!r}: lower limit above upper limit")
        self._index = {link.name: i for i, link in enumerate(self.links)}
        if len(self._index) != len(self.links):
            raise ValueError("link names must be unique")

    # -- names and limits -------------------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.links)

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(link.name for link in self.links)

    def index(self, name: str) -> int:
        """Index of joint ``name``; a clear KeyError listing valid names otherwise."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(
                f"unknown joint {name!r}; expected one of: {', '.join(self.joint_names)}"
            ) from None

    def indices(self, names) -> np.ndarray:
        return np.array([self.index(n) for n in names], dtype=int)

    @cached_property
    def lower(self) -> np.ndarray:
        return np.array([link.lower for link in self.links])

    @cached_property
    def upper(self) -> np.ndarray:
        return np.array([link.upper for link in self.links])

    @cached_property
    def max_velocity(self) -> np.ndarray:
        return np.array([link.max_velocity for link in self.links])

    def clamp(self, q: np.ndarray) -> np.ndarray:
        """Joint positions clipped to the limits."""
        return np.clip(q, self.lower, self.upper)

    def zero(self) -> np.ndarray:
        return np.clip(np.zeros(self.n), self.lower, self.upper)

    # -- structure ----------------------------------------------------------------------
    @cached_property
    def ancestors(self) -> np.ndarray:
        """``ancestors[k, j]`` is True when joint j moves link k (j on the path to k)."""
        A = np.zeros((self.n, self.n), dtype=bool)
        for k, link in enumerate(self.links):
            if link.parent >= 0:
                A[k] = A[link.parent]
            A[k, k] = True
        return A

    @cached_property
    def bodies(self) -> tuple[str, ...]:
        """Segment names in link order; a link without a body name is its own segment."""
        return tuple(link.body or link.name for link in self.links)

    def body_parent(self, k: int) -> int:
        """Index of the nearest ancestor link belonging to another segment (-1: base)."""
        body = self.bodies[k]
        p = self.links[k].parent
        while p >= 0 and self.bodies[p] == body:
            p = self.links[p].parent
        return p

    def body_link(self, body: str) -> int:
        """The last (deepest) link of segment ``body``: where its geometry is attached."""
        found = [i for i, b in enumerate(self.bodies) if b == body]
        if not found:
            raise KeyError(f"unknown segment {body!r}; expected one of: {sorted(set(self.bodies))}")
        return found[-1]

    # -- forward kinematics -------------------------------------------------------------
    def joint_motion(self, k: int, qk: float) -> np.ndarray:
        link = self.links[k]
        if link.kind == "revolute":
            return transform(rot_axis(link.axis, qk))
        return transform(None, link.axis * qk)

    def fk(self, q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """World transforms of every link frame, shape (n, 4, 4).

        Args:
            q: joint positions, shape (n,).
            base: 4x4 pose of the base in the world (identity when omitted).
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ValueError(f"expected {self.n} joint positions, got shape {q.shape}")
        B = np.eye(4) if base is None else base
        T = np.empty((self.n, 4, 4))
        for k, link in enumerate(self.links):
            parent = B if link.parent < 0 else T[link.parent]
            T[k] = parent @ link.origin @ self.joint_motion(k, q[k])
        return T

    def joint_axes_world(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint origins and world axes from link transforms ``T`` (fk output)."""
        origins = T[:, :3, 3]
        axes = np.einsum("kij,kj->ki", T[:, :3, :3], np.array([lk.axis for lk in self.links]))
        return origins, axes

    def point_jacobian(self, T: np.ndarray, link: int, point: np.ndarray) -> np.ndarray:
        """d(point)/dq for a world point rigidly attached to ``link``, shape (3, n)."""
        origins, axes = self.joint_axes_world(T)
        J = np.zeros((3, self.n))
        mask = self.ancestors[link]
        revolute = np.array([lk.kind == "revolute" for lk in self.links])
        rj = mask & revolute
        J[:, rj] = np.cross(axes[rj], point - origins[rj]).T
        pj = mask & ~revolute
        J[:, pj] = axes[pj].T
        return J

    def axis_jacobian(self, T: np.ndarray, link: int, local_dir: np.ndarray) -> np.ndarray:
        """d(direction)/dq for a unit direction fixed in ``link``, shape (3, n)."""
        _, axes = self.joint_axes_world(T)
        d = T[link, :3, :3] @ local_dir
        J = np.zeros((3, self.n))
        mask = self.ancestors[link] & np.array([lk.kind == "revolute" for lk in self.links])
        J[:, mask] = np.cross(axes[mask], d).T
        return J

    # -- collision spheres (Eq. 1) ------------------------------------------------------
    @cached_property
    def sphere_link(self) -> np.ndarray:
        return np.array([k for k, lk in enumerate(self.links) for _ in lk.spheres], dtype=int)

    @cached_property
    def sphere_local(self) -> np.ndarray:
        pts = [c for lk in self.links for c, _ in lk.spheres]
        return np.array(pts, dtype=float).reshape(-1, 3)

    @cached_property
    def sphere_radius(self) -> np.ndarray:
        return np.array([r for lk in self.links for _, r in lk.spheres], dtype=float)

    def sphere_centers(self, T: np.ndarray) -> np.ndarray:
        """World centres of all collision spheres, shape (m, 3)."""
        R = T[self.sphere_link, :3, :3]
        t = T[self.sphere_link, :3, 3]
        return np.einsum("mij,mj->mi", R, self.sphere_local) + t

    def sphere_jacobians(self, T: np.ndarray, centers: np.ndarray) -> np.ndarray:
        """d(centre)/dq for every sphere, shape (m, 3, n)."""
        origins, axes = self.joint_axes_world(T)
        revolute = np.array([lk.kind == "revolute" for lk in self.links])
        lever = centers[:, None, :] - origins[None, :, :]
        J = np.where(revolute[None, :, None], np.cross(axes[None], lever), axes[None])
        J *= self.ancestors[self.sphere_link][:, :, None]
        return np.transpose(J, (0, 2, 1))

    def collision_pairs(self, rest: np.ndarray | None = None) -> np.ndarray:
        """Sphere pairs whose non-penetration Eq. 1 enforces, shape (p, 2).

        Pairs on one segment, on a segment and its parent segment, and pairs already
        overlapping at the rest pose (spheres around a joint) are left out: those are
        the body's own structure, not collisions.
        """
        return self._collision_pairs(None if rest is None else tuple(np.round(rest, 6)))

    def _collision_pairs(self, rest_key) -> np.ndarray:
        cache = self.__dict__.setdefault("_pairs_cache", {})
        if rest_key in cache:
            return cache[rest_key]
        rest = self.zero() if rest_key is None else np.array(rest_key)
        T = self.fk(rest)
        c = self.sphere_centers(T)
        r = self.sphere_radius
        seg = np.array([self.bodies[k] for k in self.sphere_link])
        seg_parent = np.array(
            [self.bodies[p] if (p := self.body_parent(k)) >= 0 else "" for k in self.sphere_link]
        )
        i, j = np.triu_indices(len(r), k=1)
        keep = seg[i] != seg[j]
        keep &= seg_parent[i] != seg[j]
        keep &= seg_parent[j] != seg[i]
        d = np.linalg.norm(c[i] - c[j], axis=1)
        keep &= d > r[i] + r[j]
        pairs = np.stack([i[keep], j[keep]], axis=1)
        cache[rest_key] = pairs
        return pairs

    def penetration(self, q: np.ndarray, pairs: np.ndarray | None = None) -> float:
        """Deepest sphere-pair overlap (m) at pose ``q``; <= 0 means collision-free."""
        pairs = self.collision_pairs() if pairs is None else pairs
        if len(pairs) == 0:
            return -np.inf
        c = self.sphere_centers(self.fk(q))
        d = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
        return float(np.max(self.sphere_radius[pairs].sum(axis=1) - d))


def to_urdf(tree: KinematicTree, name: str, rgba=(0.8, 0.7, 0.6, 1.0)) -> str:
    """URDF text for ``tree``: one URDF joint per link, capsules as collision and visual.

    Links carry a small mass and inertia so that PyBullet builds a proper multibody; the
    simulator drives them kinematically, so these values never affect the motion.
    """

    def origin_xml(T: np.ndarray) -> str:
        r, p, y = matrix_rpy(T[:3, :3])
        x, yy, z = T[:3, 3]
        return f'<origin xyz="{x:.6f} {yy:.6f} {z:.6f}" rpy="{r:.6f} {p:.6f} {y:.6f}"/>'

    def capsule_xml(c: Capsule) -> str:
        a, b = np.array(c.a), np.array(c.b)
        axis = b - a
        length = float(np.linalg.norm(axis))
        mid = (a + b) / 2
        if length < 1e-9:
            geom = f'<sphere radius="{c.radius:.5f}"/>'
            R = np.eye(3)
        else:
            geom = f'<capsule radius="{c.radius:.5f}" length="{length:.5f}"/>'
            R = _rotation_z_to(axis / length)
        T = transform(R, mid)
        color = " ".join(f"{v:.3f}" for v in rgba)
        return (
            f"<visual>{origin_xml(T)}<geometry>{geom}</geometry>"
            f'<material name="m"><color rgba="{color}"/></material></visual>'
            f"<collision>{origin_xml(T)}<geometry>{geom}</geometry></collision>"
        )

    inertial = (
        '<inertial><mass value="0.1"/>'
        '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>'
    )
    parts = [f'<?xml version="1.0"?>\n<robot name="{name}">']
    parts.append(
        f'<link name="{tree.base_name}">{inertial}'
        + "".join(capsule_xml(c) for c in tree.base_capsules)
        + "</link>"
    )
    for link in tree.links:
        parent = tree.base_name if link.parent < 0 else urdf_link_name(tree.links[link.parent])
        parts.append(
            f'<link name="{urdf_link_name(link)}">{inertial}'
            + "".join(capsule_xml(c) for c in link.capsules)
            + "</link>"
        )
        ax = " ".join(f"{v:.6f}" for v in link.axis)
        parts.append(
            f'<joint name="{link.name}" type="{link.kind}">'
            f'<parent link="{parent}"/><child link="{urdf_link_name(link)}"/>'
            f"{origin_xml(link.origin)}"
            f'<axis xyz="{ax}"/>'
            f'<limit lower="{link.lower:.6f}" upper="{link.upper:.6f}" effort="1000" '
            f'velocity="{link.max_velocity:.4f}"/></joint>'
        )
    parts.append("</robot>\n")
    return "\n".join(parts)


def urdf_link_name(link: Link) -> str:
    """The URDF name of ``link``'s child link; the joint keeps the plain name."""
    return f"{link.name}_link"


def _rotation_z_to(v: np.ndarray) -> np.ndarray:
    """A rotation taking +z to unit vector ``v`` (URDF capsules lie along z)."""
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, v))
    if c > 1 - 1e-12:
        return np.eye(3)
    if c < -1 + 1e-12:
        return rot_axis(np.array([1.0, 0.0, 0.0]), np.pi)
    axis = np.cross(z, v)
    axis /= np.linalg.norm(axis)
    return rot_axis(axis, float(np.arccos(c)))
