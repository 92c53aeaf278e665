"""Fast forward kinematics for a subset of active joints, the other joints frozen.

The IK (:mod:`planners.ik`) and the RRT collision checks (:mod:`planners.rrt`) move a few
joints (an arm, a leg) of a :class:`robots.kinematics.KinematicTree` while everything else
stays put. :class:`ActiveChain` recomputes only the links those joints move, for a batch of
configurations at once, and gives the Jacobian columns of the active joints only.

API (all arrays; ``k`` configurations, ``a`` active joints, ``m`` spheres):
    chain = ActiveChain(tree, q_frozen, active, base=None)
    chain.full(qa)                         -> (n,) full joint vector
    chain.transforms(QA)                   -> (k, n, 4, 4) link frames
    chain.transforms1(qa)                  -> (n, 4, 4) link frames of one configuration
    chain.points(T, links, local)          -> (k, p, 3) world points on links
    chain.point_jacobian(T1, link, world)  -> (3, a) for one configuration
    chain.direction_jacobian(T1, link, world_dir) -> (3, a)
    chain.sphere_centers(T)                -> (k, m, 3)
    chain.sphere_jacobians(T1, idx, c)     -> (len(idx), 3, a)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from robots.kinematics import KinematicTree


def as_indices(
    tree: KinematicTree, active: Sequence[int] | Sequence[str] | np.ndarray
) -> np.ndarray:
    """Joint indices from indices or joint names."""
    active = list(active)
    if active and isinstance(active[0], str):
        return tree.indices(active)
    idx = np.asarray(active, dtype=int)
    if idx.size and (idx.min() < 0 or idx.max() >= tree.n):
        raise IndexError(f"active joint indices must lie in 0..{tree.n - 1}, got {idx.tolist()}")
    if len(set(idx.tolist())) != len(idx):
        raise ValueError(f"active joint indices must be unique, got {idx.tolist()}")
    return idx


class ActiveChain:
    """FK of ``tree`` where only the ``active`` joints vary.

    Args:
        tree: the kinematic tree.
        q_frozen: full joint vector (n,); the non-active joints keep these values.
        active: indices (or names) of the active joints.
        base: 4x4 world pose of the tree's base (identity when omitted).
    """

    def __init__(
        self,
        tree: KinematicTree,
        q_frozen: np.ndarray,
        active: Sequence[int] | Sequence[str] | np.ndarray,
        base: np.ndarray | None = None,
    ) -> None:
        self.tree = tree
        self.active = as_indices(tree, active)
        self.q_frozen = np.array(q_frozen, dtype=float)
        if self.q_frozen.shape != (tree.n,):
            raise ValueError(f"expected {tree.n} joint positions, got shape {self.q_frozen.shape}")
        self.base = np.eye(4) if base is None else np.asarray(base, dtype=float)
        links = tree.links
        self.parent = np.array([lk.parent for lk in links], dtype=int)
        self.origin = np.array([lk.origin for lk in links])
        self.axis = np.array([lk.axis for lk in links], dtype=float)
        self.revolute = np.array([lk.kind == "revolute" for lk in links])
        self._axis_list = [tuple(float(v) for v in a) for a in self.axis]
        self._rev_list = self.revolute.tolist()
        # Which links move: those with an active ancestor joint (themselves included).
        self.moves = tree.ancestors[:, self.active].any(axis=1)
        self.moving_links = np.flatnonzero(self.moves)
        # ancestors restricted to active columns: does active joint j move link k?
        self.anc = tree.ancestors[:, self.active]
        self.static_T = _full_fk(self, self.q_frozen)
        self.sphere_link = tree.sphere_link
        self.sphere_local = tree.sphere_local
        self.sphere_radius = tree.sphere_radius
        self.sphere_moves = (
            self.moves[self.sphere_link] if len(self.sphere_link) else np.zeros(0, bool)
        )
        c = np.einsum("mij,mj->mi", self.static_T[self.sphere_link, :3, :3], self.sphere_local)
        self.static_centers = c + self.static_T[self.sphere_link, :3, 3]

    @property
    def n_active(self) -> int:
        return len(self.active)

    def full(self, qa: np.ndarray) -> np.ndarray:
        """Full joint vector with the active joints set to ``qa``."""
        q = self.q_frozen.copy()
        q[self.active] = qa
        return q

    def _local(self, links: np.ndarray, qk: np.ndarray) -> np.ndarray:
        """origin @ joint motion for ``links`` at joint values ``qk`` (k, l), -> (k, l, 4, 4)."""
        k, nl = qk.shape
        M = np.zeros((k, nl, 4, 4))
        M[..., 3, 3] = 1.0
        ax = self.axis[links]  # (l, 3)
        rev = self.revolute[links]
        c, s = np.cos(qk), np.sin(qk)
        C = 1.0 - c
        x, y, z = ax[:, 0], ax[:, 1], ax[:, 2]
        R = np.empty((k, nl, 3, 3))
        R[..., 0, 0] = c + x * x * C
        R[..., 0, 1] = x * y * C - z * s
        R[..., 0, 2] = x * z * C + y * s
        R[..., 1, 0] = y * x * C + z * s
        R[..., 1, 1] = c + y * y * C
        R[..., 1, 2] = y * z * C - x * s
        R[..., 2, 0] = z * x * C - y * s
        R[..., 2, 1] = z * y * C + x * s
        R[..., 2, 2] = c + z * z * C
        eye = np.broadcast_to(np.eye(3), R.shape)
        M[..., :3, :3] = np.where(rev[None, :, None, None], R, eye)
        M[..., :3, 3] = np.where(rev[None, :, None], 0.0, ax[None] * qk[..., None])
        return self.origin[links][None] @ M

    def transforms(self, QA: np.ndarray) -> np.ndarray:
        """World frames of every link for active values ``QA`` (k, a) or (a,) -> (k, n, 4, 4)."""
        QA = np.atleast_2d(np.asarray(QA, dtype=float))
        k = len(QA)
        T = np.broadcast_to(self.static_T, (k,) + self.static_T.shape).copy()
        links = self.moving_links
        if len(links) == 0:
            return T
        q = np.broadcast_to(self.q_frozen, (k, self.tree.n)).copy()
        q[:, self.active] = QA
        L = self._local(links, q[:, links])
        for i, lk in enumerate(links):
            p = self.parent[lk]
            T[:, lk] = (self.base if p < 0 else T[:, p]) @ L[:, i]
        return T

    def transforms1(self, qa: np.ndarray) -> np.ndarray:
        """Link frames for one configuration, (n, 4, 4); faster than ``transforms`` for k = 1."""
        T = self.static_T.copy()
        q = self.q_frozen.copy()
        q[self.active] = qa
        for lk in self.moving_links:
            x, y, z = self._axis_list[lk]
            qk = q[lk]
            if self._rev_list[lk]:
                c, s = math.cos(qk), math.sin(qk)
                C = 1.0 - c
                M = np.array(
                    [
                        [c + x * x * C, x * y * C - z * s, x * z * C + y * s, 0.0],
                        [y * x * C + z * s, c + y * y * C, y * z * C - x * s, 0.0],
                        [z * x * C - y * s, z * y * C + x * s, c + z * z * C, 0.0],
                        [0.0, 0.0, 0.0, 1.0],
                    ]
                )
            else:
                M = np.array(
                    [[1.0, 0, 0, x * qk], [0, 1.0, 0, y * qk], [0, 0, 1.0, z * qk], [0, 0, 0, 1.0]]
                )
            p = self.parent[lk]
            T[lk] = ((self.base if p < 0 else T[p]) @ self.origin[lk]) @ M
        return T

    def points(self, T: np.ndarray, links: np.ndarray, local: np.ndarray) -> np.ndarray:
        """World positions of link-frame points ``local`` (p, 3) on ``links`` (p,) -> (k, p, 3)."""
        Tl = T[:, links]
        return np.einsum("kpij,pj->kpi", Tl[..., :3, :3], local) + Tl[..., :3, 3]

    def _axes(self, T1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World origins and axes of the active joints for one configuration's frames."""
        Ta = T1[self.active]
        origins = Ta[:, :3, 3]
        axes = np.einsum("aij,aj->ai", Ta[:, :3, :3], self.axis[self.active])
        return origins, axes

    def point_jacobian(self, T1: np.ndarray, link: int, world: np.ndarray) -> np.ndarray:
        """d(world point on ``link``)/d(active q), shape (3, a), for one config's frames."""
        origins, axes = self._axes(T1)
        rev = self.revolute[self.active]
        J = np.where(rev[:, None], _cross(axes, world - origins), axes)
        return (J * self.anc[link][:, None]).T

    def direction_jacobian(self, T1: np.ndarray, link: int, world_dir: np.ndarray) -> np.ndarray:
        """d(direction fixed in ``link``)/d(active q), shape (3, a)."""
        _, axes = self._axes(T1)
        rev = self.revolute[self.active]
        J = _cross(axes, world_dir) * (rev & self.anc[link])[:, None]
        return J.T

    def sphere_centers(self, T: np.ndarray) -> np.ndarray:
        """World centres of all spheres, (k, m, 3); static spheres are not recomputed."""
        k = len(T)
        c = np.broadcast_to(self.static_centers, (k,) + self.static_centers.shape).copy()
        mv = np.flatnonzero(self.sphere_moves)
        if len(mv):
            c[:, mv] = self.points(T, self.sphere_link[mv], self.sphere_local[mv])
        return c

    def sphere_jacobians(self, T1: np.ndarray, idx: np.ndarray, centers: np.ndarray) -> np.ndarray:
        """d(centre)/d(active q) for spheres ``idx`` at world ``centers`` (s, 3) -> (s, 3, a)."""
        origins, axes = self._axes(T1)
        rev = self.revolute[self.active]
        lever = centers[:, None, :] - origins[None]
        J = np.where(rev[None, :, None], _cross(axes[None], lever), axes[None])
        J = J * self.anc[self.sphere_link[idx]][:, :, None]
        return np.transpose(J, (0, 2, 1))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (numpy's np.cross is slow for small arrays)."""
    a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _full_fk(chain: ActiveChain, q: np.ndarray) -> np.ndarray:
    """All link frames at full joint vector ``q`` (vectorised local transforms)."""
    n = chain.tree.n
    L = chain._local(np.arange(n), q[None])[0]
    T = np.empty((n, 4, 4))
    for k in range(n):
        p = chain.parent[k]
        T[k] = (chain.base if p < 0 else T[p]) @ L[k]
    return T
