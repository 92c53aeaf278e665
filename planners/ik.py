"""Collision-free inverse kinematics (the paper's Eq. 1-6) for any kinematic tree.

Solves, over a subset of *active* joints (the others frozen at their current values),

    min_q  ||q - q_ref||^2_w  + sum_soft W ||p(q) - p_hat||^2  + sum_dir w (1 - d^T r(q))
    s.t.   p(q) = p_hat                       hard end-effector targets      (Eq. 1)
           p_anchor(q) = p_anchor(q^n)        anchor nodes                   (Eq. 5)
           (both to within +-equality_band per coordinate: see below)
           max(q_min, q^n - dt qdot_max) <= q <= min(q_max, q^n + dt qdot_max)  (Eq. 1, 4)
           ||c_i(q) - c_j(q)|| - (r_i + r_j) >= clearance   sphere pairs    (Eq. 1)

where the direction terms are the end-effector orientation (Eq. 3, r = centre -> tip) and
the limb stretch (Eq. 6, r_i = a segment's long axis). The sphere constraint is Eq. 1 in
distance rather than squared-distance form: the same feasible set, better conditioned.

Only sphere pairs that the active joints can move and that lie within ``pair_margin`` of
touching enter the solve; after it, every movable pair is re-checked and the violated or
nearly touching ones are added for another round (an active-set outer loop), so pruning
never lets a penetration through. Equalities are posed as a narrow band of two
inequalities (0.1 mm by default): SLSQP's equality step needs a full-rank constraint
Jacobian, which an anchor about a pivot (Eq. 5 with the spine active) or a straight limb
does not give. Solver: SciPy SLSQP with analytic gradients and
constraint Jacobians from :class:`planners.chain.ActiveChain`; it handles the equality,
inequality and bound constraints of Eq. 1 directly and is fast at this size (10 variables,
tens of constraints). When the hard targets are unreachable, the solve is repeated with
the targets as heavy soft terms, giving the best feasible pose, and ``success`` is False.

API:
    PositionTarget(link, point, target, weight=None)   # weight None: hard (Eq. 1)
    DirectionGoal(link, local_dir, direction, weight=1.0)
    orientation_goal(link, center, tip, direction, weight=1.0) -> DirectionGoal  # Eq. 3
    stretch_goals(segments, direction, weight=1.0) -> list[DirectionGoal]        # Eq. 6
    Anchor(link, point)                                                           # Eq. 5
    SphereObstacles(centers, radii)       # world-fixed spheres (e.g. the person, for a robot)
    CollisionFreeIK(tree, pairs=None, base=None, weights=None, ...).solve(
        q_current, active, targets, *, q_ref=None, directions=(), anchors=(),
        dt=None, max_speed=None, obstacles=None) -> IKResult
    solve_ik(tree, q_current, active, targets, **kwargs) -> IKResult

Example:
    >>> from humans.body import Human
    >>> h = Human()
    >>> q = h.standing()
    >>> ee = h.end_effector("l_hand")
    >>> arm = ["l_shoulder_flexion", "l_shoulder_abduction", "l_shoulder_rotation", "l_elbow"]
    >>> T = h.tree.fk(q)
    >>> goal = T[ee.link, :3, :3] @ ee.center + T[ee.link, :3, 3] + [0.05, 0.0, 0.05]
    >>> ik = CollisionFreeIK(h.tree, h.collision_pairs)
    >>> res = ik.solve(q, arm, [PositionTarget(ee.link, ee.center, goal)])
    >>> bool(res.success), res.position_error < 1e-3
    (True, True)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from planners.chain import ActiveChain
from robots.kinematics import KinematicTree


@dataclass(frozen=True)
class PositionTarget:
    """Point ``point`` (link frame) of ``link`` should reach ``target`` (world).

    ``weight`` None makes it a hard equality (Eq. 1); a number makes it a soft term
    ``weight * ||p - target||^2`` (per m^2).
    """

    link: int
    point: np.ndarray
    target: np.ndarray
    weight: float | None = None


@dataclass(frozen=True)
class DirectionGoal:
    """Energy ``weight * (1 - direction . r(q))`` with r the unit ``local_dir`` of ``link``.

    Covers the orientation term (Eq. 3) and each term of the stretch objective (Eq. 6).
    """

    link: int
    local_dir: np.ndarray
    direction: np.ndarray
    weight: float = 1.0


@dataclass(frozen=True)
class Anchor:
    """Point ``point`` (link frame) of ``link`` stays where it is at ``q_current`` (Eq. 5)."""

    link: int
    point: np.ndarray


@dataclass(frozen=True)
class SphereObstacles:
    """World-fixed spheres the moving spheres must not penetrate (centres (k, 3), radii (k,)).

    ``movers``: the indices of the moving tree's spheres that keep clear of them (a
    person's head and neck keep clear of a robot; their hands reach into what it holds);
    all of them when None.
    """

    centers: np.ndarray
    radii: np.ndarray
    movers: np.ndarray | None = None


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    Attributes:
        q: full joint vector (n,): the solution, or the best feasible pose on failure.
        success: every hard target and anchor within ``position_tol``, no penetration
            beyond ``penetration_tol``, limits respected (the constraints are met; SLSQP's
            own status is in ``message``).
        position_error: largest distance (m) between a target point and its target (hard
            and soft targets); 0 when there are none.
        max_penetration: deepest sphere overlap (m) among the checked pairs; <= 0 is free.
        iterations: SLSQP iterations, all rounds together.
        message: what happened, for logs.
    """

    q: np.ndarray
    success: bool
    position_error: float
    max_penetration: float
    iterations: int
    message: str


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v)
    if n < 1e-12:
        raise ValueError("direction must be non-zero")
    return v / n


def orientation_goal(
    link: int, center: np.ndarray, tip: np.ndarray, direction: np.ndarray, weight: float = 1.0
) -> DirectionGoal:
    """Eq. 3: align the end effector's centre -> tip axis (link frame) with ``direction``."""
    return DirectionGoal(link, _unit(np.subtract(tip, center)), _unit(direction), weight)


def stretch_goals(
    segments: Iterable[tuple[int, np.ndarray, np.ndarray]],
    direction: np.ndarray,
    weight: float = 1.0,
) -> list[DirectionGoal]:
    """Eq. 6: one term per limb segment ``(link, a, b)`` (e.g. ``Human.segment_axis``)."""
    d = _unit(direction)
    return [DirectionGoal(link, _unit(np.subtract(b, a)), d, weight) for link, a, b in segments]


def nearest_turn(tree, q: np.ndarray, q_from: np.ndarray) -> np.ndarray:
    """``q`` with each revolute joint moved by whole turns as close to ``q_from`` as its
    limits allow: the same pose, reached without spinning a joint round.

    A UR's joints span +-360 deg, so IK may return an angle a full turn away from the
    current one (measured: a reach that turned the base 350 deg past the person).
    """
    q = np.array(q, dtype=float)
    for k, link in enumerate(tree.links):
        if link.kind != "revolute" or link.upper - link.lower <= 2 * np.pi:
            continue
        turns = np.round((q_from[k] - q[k]) / (2 * np.pi))
        for n in (turns, turns - np.sign(turns)):  # the nearest, else one less
            c = q[k] + 2 * np.pi * n
            if link.lower <= c <= link.upper:
                q[k] = c
                break
    return q


def _as_target(t) -> PositionTarget:
    if isinstance(t, PositionTarget):
        return t
    link, point, target, *rest = t
    return PositionTarget(int(link), np.asarray(point, float), np.asarray(target, float), *rest)


class CollisionFreeIK:
    """Collision-free IK for one kinematic tree (Eq. 1-6); reusable across solves.

    Args:
        tree: the kinematic tree (human or robot).
        pairs: sphere pairs (p, 2) to keep apart; ``tree.collision_pairs()`` when omitted
            (pass ``Human.collision_pairs`` for the human).
        base: 4x4 world pose of the tree's base (a robot's mounting).
        weights: per-joint weights w (n,) of ``||q - q_ref||^2_w``; ones when omitted.
        pair_margin: pairs closer than this to touching (m) enter the first round.
        clearance: required gap between spheres (m); a hair above 0 so that the returned
            pose is strictly free despite solver tolerances.
        soft_weight: weight (per m^2) of the targets in the best-feasible fallback.
        position_tol: hard-target accuracy counted as success (m).
        penetration_tol: overlap (m) still counted as collision-free.
        max_iter: SLSQP iteration cap per round.
        equality_band: hard targets and anchors are met to within this per coordinate (m).
    """

    def __init__(
        self,
        tree: KinematicTree,
        pairs: np.ndarray | None = None,
        base: np.ndarray | None = None,
        weights: np.ndarray | None = None,
        pair_margin: float = 0.05,
        clearance: float = 2e-4,
        soft_weight: float = 1e4,
        position_tol: float = 1e-3,
        penetration_tol: float = 1e-4,
        max_iter: int = 100,
        equality_band: float = 1e-4,
    ) -> None:
        self.tree = tree
        self.pairs = np.asarray(tree.collision_pairs() if pairs is None else pairs, dtype=int)
        self.pairs = self.pairs.reshape(-1, 2)
        self.base = base
        self.weights = np.ones(tree.n) if weights is None else np.asarray(weights, float)
        if self.weights.shape != (tree.n,):
            raise ValueError(f"weights must have shape ({tree.n},), got {self.weights.shape}")
        self.pair_margin = pair_margin
        self.clearance = clearance
        self.soft_weight = soft_weight
        self.position_tol = position_tol
        self.penetration_tol = penetration_tol
        self.max_iter = max_iter
        self.equality_band = equality_band

    def solve(
        self,
        q_current: np.ndarray,
        active: Sequence[int] | Sequence[str] | np.ndarray,
        targets: Iterable[PositionTarget | tuple] = (),
        *,
        q_ref: np.ndarray | None = None,
        directions: Iterable[DirectionGoal] = (),
        anchors: Iterable[Anchor] = (),
        dt: float | None = None,
        max_speed: np.ndarray | None = None,
        obstacles: SphereObstacles | None = None,
    ) -> IKResult:
        """Solve Eq. 1 (with Eq. 3-6 as given) from ``q_current``.

        Args:
            q_current: current full pose q^n (n,); the warm start, and the frozen values of
                the inactive joints.
            active: indices or names of the joints the solve may move.
            targets: position targets, ``PositionTarget`` or ``(link, point, target)``.
            q_ref: reference pose q_hat (n,) of Eq. 1; ``q_current`` when omitted.
            directions: Eq. 3 / Eq. 6 terms.
            anchors: Eq. 5 points held in place.
            dt: time step of Eq. 4; with it the joints move at most ``dt * max_speed``.
            max_speed: joint speed limits (n,); the tree's ``max_velocity`` when omitted.
            obstacles: world-fixed spheres to avoid as well.

        Returns:
            The :class:`IKResult`.
        """
        tree = self.tree
        q_current = np.asarray(q_current, dtype=float)
        chain = ActiveChain(tree, q_current, active, self.base)
        a = chain.active
        targets = [_as_target(t) for t in targets]
        directions = list(directions)
        anchors = list(anchors)
        q_ref = q_current if q_ref is None else np.asarray(q_ref, dtype=float)

        lb, ub = tree.lower[a].copy(), tree.upper[a].copy()
        if dt is not None:
            vmax = tree.max_velocity if max_speed is None else np.asarray(max_speed, float)
            lb = np.maximum(lb, q_current[a] - dt * vmax[a])
            ub = np.minimum(ub, q_current[a] + dt * vmax[a])
        x0 = np.clip(q_current[a], lb, ub)

        T0 = chain.transforms1(x0)
        anchor_goals = [
            PositionTarget(an.link, np.asarray(an.point, float), _world(T0, an.link, an.point))
            for an in anchors
        ]
        problem = _Problem(self, chain, q_ref[a], self.weights[a], directions, obstacles)
        hard = [t for t in targets if t.weight is None]
        soft = [t for t in targets if t.weight is not None]

        def feasible(x, info) -> bool:
            return (
                info["penetration"] <= self.penetration_tol
                and problem.position_error(x, anchor_goals) <= self.position_tol
            )

        # A start on a joint limit at a straight limb (a standing knee) can be a local
        # minimum; when the first solve misses, retry from a start nudged to mid-range.
        starts = [x0]
        if hard:
            starts.append(x0 + 0.2 * (0.5 * (lb + ub) - x0))
        candidates = []
        iterations = 0
        ok = False
        for start in starts:
            x, info = problem.run(start, lb, ub, hard + anchor_goals, soft)
            iterations += info["iterations"]
            ok = feasible(x, info) and problem.position_error(x, hard) <= self.position_tol
            candidates.append((x, info))
            if ok:
                break
        x, info = candidates[-1]
        message = info["message"]
        if hard and not ok:
            # Unreachable (or the solver gave up): best feasible pose, targets as soft terms.
            x_best = min(candidates, key=lambda c: problem.position_error(c[0], hard))[0]
            relaxed = [PositionTarget(t.link, t.point, t.target, self.soft_weight) for t in hard]
            xs, info_s = problem.run(x_best, lb, ub, anchor_goals, soft + relaxed)
            iterations += info_s["iterations"]
            candidates.append((xs, info_s))
            good = [c for c in candidates if feasible(*c)] or [(xs, info_s)]
            x, info = min(good, key=lambda c: problem.position_error(c[0], targets))
            message = (
                f"hard targets not met ({message}); best feasible pose, "
                f"position error {problem.position_error(x, targets):.4f} m"
            )
        elif not hard:
            ok = feasible(x, info)
        pos_err = problem.position_error(x, targets)
        q = chain.full(np.clip(x, lb, ub))
        return IKResult(
            q, bool(ok), float(pos_err), float(info["penetration"]), iterations, message
        )


def solve_ik(
    tree: KinematicTree,
    q_current: np.ndarray,
    active: Sequence[int] | Sequence[str] | np.ndarray,
    targets: Iterable[PositionTarget | tuple] = (),
    *,
    pairs: np.ndarray | None = None,
    base: np.ndarray | None = None,
    weights: np.ndarray | None = None,
    **kwargs,
) -> IKResult:
    """One-off :meth:`CollisionFreeIK.solve`; build a :class:`CollisionFreeIK` to reuse."""
    return CollisionFreeIK(tree, pairs, base, weights).solve(q_current, active, targets, **kwargs)


def _world(T: np.ndarray, link: int, point: np.ndarray) -> np.ndarray:
    return T[link, :3, :3] @ np.asarray(point, float) + T[link, :3, 3]


class _Problem:
    """The SLSQP callbacks for one solve: objective, constraints, their Jacobians, cached."""

    def __init__(self, ik, chain, qref_a, w_a, directions, obstacles) -> None:
        self.ik = ik
        self.chain = chain
        self.qref = qref_a
        self.w = w_a
        self.directions = directions
        # Candidate pairs: at least one sphere moves. Obstacles get indices m, m+1, ...
        pairs = ik.pairs
        mv = chain.sphere_moves
        cand = pairs[mv[pairs[:, 0]] | mv[pairs[:, 1]]] if len(pairs) else pairs
        m = len(chain.sphere_radius)
        self.radius = chain.sphere_radius
        self.obst_c = np.zeros((0, 3))
        if obstacles is not None and len(obstacles.radii):
            self.obst_c = np.asarray(obstacles.centers, float).reshape(-1, 3)
            self.radius = np.concatenate([self.radius, np.asarray(obstacles.radii, float)])
            moving = np.flatnonzero(mv)
            if obstacles.movers is not None:
                moving = np.intersect1d(moving, obstacles.movers)
            oi = np.arange(m, m + len(self.obst_c))
            extra = np.stack(np.meshgrid(moving, oi, indexing="ij"), -1).reshape(-1, 2)
            cand = np.concatenate([cand, extra])
        self.cand = cand.reshape(-1, 2)
        self.cand_sum_r = self.radius[self.cand].sum(axis=1) if len(self.cand) else np.zeros(0)
        self.m = m
        self._key = None

    # -- geometry -------------------------------------------------------------------
    def centers(self, T: np.ndarray) -> np.ndarray:
        c = self.chain.sphere_centers(T[None])[0]
        return np.concatenate([c, self.obst_c]) if len(self.obst_c) else c

    def gaps(self, x: np.ndarray) -> np.ndarray:
        """Gap (m) of every candidate pair at active values ``x``."""
        if len(self.cand) == 0:
            return np.zeros(0)
        c = self.centers(self.chain.transforms1(x))
        d = np.linalg.norm(c[self.cand[:, 0]] - c[self.cand[:, 1]], axis=1)
        return d - self.cand_sum_r

    def position_error(self, x: np.ndarray, targets: Sequence[PositionTarget]) -> float:
        if not targets:
            return 0.0
        T = self.chain.transforms1(x)
        return max(float(np.linalg.norm(_world(T, t.link, t.point) - t.target)) for t in targets)

    # -- one round of SLSQP ---------------------------------------------------------
    def run(self, x0, lb, ub, hard, soft) -> tuple[np.ndarray, dict]:
        ik = self.ik
        x = x0.copy()
        iterations = 0
        active_pairs = np.zeros(len(self.cand), dtype=bool)
        g0 = self.gaps(x0)
        active_pairs |= g0 < ik.pair_margin
        message = ""
        converged = False
        for _round in range(4):
            self._set_round(hard, soft, self.cand[active_pairs], self.cand_sum_r[active_pairs])
            cons = []
            if hard:
                # As a band -tol <= p - p_hat <= tol: SLSQP's equality handling needs
                # full-rank Jacobians, which anchors about a pivot and straight limbs lack.
                cons.append({"type": "ineq", "fun": self._band, "jac": self._band_jac})
            if active_pairs.any():
                cons.append({"type": "ineq", "fun": self._ineq, "jac": self._ineq_jac})
            res = minimize(
                self._objective,
                x,
                jac=True,
                method="SLSQP",
                bounds=list(zip(lb, ub, strict=True)),
                constraints=cons,
                options={"maxiter": ik.max_iter, "ftol": 1e-9},
            )
            iterations += int(res.nit)
            x = np.clip(res.x, lb, ub)
            message = str(res.message)
            converged = bool(res.success)
            gaps = self.gaps(x)
            newly = (gaps < ik.pair_margin) & ~active_pairs
            if not (gaps[newly] < ik.clearance).any():
                break
            active_pairs |= newly
        gaps = self.gaps(x)
        penetration = float(-gaps.min()) if len(gaps) else -np.inf
        return x, {
            "converged": converged,
            "message": message,
            "iterations": iterations,
            "penetration": penetration,
        }

    def _set_round(self, hard, soft, pairs, sum_r) -> None:
        self.hard = hard
        self.soft = soft
        self.round_pairs = pairs
        self.round_sum_r = sum_r
        # Spheres whose centres and Jacobians the round needs.
        ids = np.unique(pairs) if len(pairs) else np.zeros(0, int)
        self.round_moving = ids[(ids < self.m)]
        self.round_moving = self.round_moving[self.chain.sphere_moves[self.round_moving]]
        self._key = None

    def _evaluate(self, x: np.ndarray) -> None:
        key = x.tobytes()
        if key == self._key:
            return
        self._key = key
        chain = self.chain
        T = chain.transforms1(x)
        na = chain.n_active
        # Objective (Eq. 1, soft targets, Eq. 3 / Eq. 6).
        dq = x - self.qref
        f = float(np.sum(self.w * dq * dq))
        g = 2.0 * self.w * dq
        for t in self.soft:
            p = _world(T, t.link, t.point)
            e = p - t.target
            f += t.weight * float(e @ e)
            g += 2.0 * t.weight * (chain.point_jacobian(T, t.link, p).T @ e)
        for dg in self.directions:
            r = T[dg.link, :3, :3] @ dg.local_dir
            f += dg.weight * (1.0 - float(dg.direction @ r))
            g -= dg.weight * (chain.direction_jacobian(T, dg.link, r).T @ dg.direction)
        self.f, self.g = f, g
        # Hard targets and anchors.
        if self.hard:
            eq = np.empty(3 * len(self.hard))
            eq_jac = np.empty((3 * len(self.hard), na))
            for i, t in enumerate(self.hard):
                p = _world(T, t.link, t.point)
                eq[3 * i : 3 * i + 3] = p - t.target
                eq_jac[3 * i : 3 * i + 3] = chain.point_jacobian(T, t.link, p)
            self.eq, self.eq_jac = eq, eq_jac
        # Sphere pairs (Eq. 1).
        pairs = self.round_pairs
        if len(pairs):
            c = self.centers(T)
            J = np.zeros((len(self.radius), 3, na))
            mv = self.round_moving
            if len(mv):
                J[mv] = chain.sphere_jacobians(T, mv, c[mv])
            diff = c[pairs[:, 0]] - c[pairs[:, 1]]
            d = np.linalg.norm(diff, axis=1)
            n = diff / np.maximum(d, 1e-12)[:, None]
            self.ineq = d - self.round_sum_r - self.ik.clearance
            self.ineq_jac = np.einsum("pi,pia->pa", n, J[pairs[:, 0]] - J[pairs[:, 1]])

    def _objective(self, x):
        self._evaluate(x)
        return self.f, self.g

    def _band(self, x):
        self._evaluate(x)
        b = self.ik.equality_band
        return np.concatenate([b + self.eq, b - self.eq])

    def _band_jac(self, x):
        self._evaluate(x)
        return np.concatenate([self.eq_jac, -self.eq_jac])

    def _ineq(self, x):
        self._evaluate(x)
        return self.ineq

    def _ineq_jac(self, x):
        self._evaluate(x)
        return self.ineq_jac
