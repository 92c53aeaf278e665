"""Collision-free joint paths between keyframes: RRT-Connect, shortcutting, smoothing
(paper section 5.2, traversal; section 5.3, tracking).

"Because RRT takes random steps to explore the configuration space, the path it returns is
typically jagged and indirect. As such, we shorten and smooth the resulting trajectory to
remove any unsightly jittering." :func:`plan_path` does, in the joint space of the active
joints only:

1. the straight line, when it is free (the common case: one dense batch check);
2. otherwise bidirectional RRT (RRT-Connect, LaValle and Kuffner 2001);
3. random shortcutting: replace the stretch between two random points of the path by a
   straight line wherever that is free;
4. smoothing by iterative neighbour averaging of the densified path, a point's move kept
   only when it and its edges stay free;
5. time parameterisation at the joint speed limits (optionally acceleration-limited ramps).

Every edge is checked at ``max_step``: no joint moves more than that between checked
configurations. All randomness comes from ``numpy.random.default_rng(seed)``: the same seed
gives the identical path.

API:
    is_free = sphere_collision_free(tree, pairs, q_full, active_idx, base=None,
                                    obstacles=None, clearance=0.0)
    is_free(QA (k, a)) -> (k,) bool;  is_free(qa (a,)) -> bool
    path = plan_path(is_free, start (a,), goal (a,), lower (a,), upper (a,), seed=0,
                     max_speed=(a,), max_step=0.02, ...) -> PlannedPath
    path.times (K,), path.positions (K, a), path.sample(t), path.resample(dt)
    path_length(positions) -> float
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from planners.chain import ActiveChain
from robots.kinematics import KinematicTree

Predicate = Callable[[np.ndarray], np.ndarray]


def sphere_collision_free(
    tree: KinematicTree,
    pairs: np.ndarray,
    q_full: np.ndarray,
    active_idx: Sequence[int] | Sequence[str] | np.ndarray,
    base: np.ndarray | None = None,
    obstacles: tuple[np.ndarray, np.ndarray] | None = None,
    clearance: float = 0.0,
    chunk: int = 256,
    obstacle_movers: np.ndarray | None = None,
) -> Callable[[np.ndarray], np.ndarray | bool]:
    """A batch collision predicate over the active joints (the non-penetration of Eq. 1).

    Args:
        tree: the kinematic tree.
        pairs: sphere pairs (p, 2) to keep apart (e.g. ``Human.collision_pairs``).
        q_full: full pose (n,); the non-active joints stay at these values.
        active_idx: indices or names of the joints the path moves.
        base: 4x4 world pose of the tree's base.
        obstacles: optional world-fixed spheres ``(centers (k, 3), radii (k,))``.
        clearance: required gap between spheres (m).
        chunk: configurations per batched FK call.
        obstacle_movers: the tree's spheres that keep clear of ``obstacles`` (all if None).

    Returns:
        ``is_free(QA)``: for QA (k, a) a (k,) bool array, for qa (a,) a bool.
    """
    chain = ActiveChain(tree, q_full, active_idx, base)
    pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
    mv = chain.sphere_moves
    pairs = pairs[mv[pairs[:, 0]] | mv[pairs[:, 1]]] if len(pairs) else pairs
    # Static sphere centres: the tree's frozen ones, then the obstacles.
    static_c = chain.static_centers
    radius = chain.sphere_radius
    m = len(radius)
    if obstacles is not None and len(obstacles[1]):
        obst_c = np.asarray(obstacles[0], float).reshape(-1, 3)
        static_c = np.concatenate([static_c, obst_c])
        radius = np.concatenate([radius, np.asarray(obstacles[1], float)])
        moving = np.flatnonzero(mv)
        if obstacle_movers is not None:
            moving = np.intersect1d(moving, obstacle_movers)
        oi = np.arange(m, m + len(obst_c))
        pairs = np.concatenate(
            [pairs, np.stack(np.meshgrid(moving, oi, indexing="ij"), -1).reshape(-1, 2)]
        )
    is_moving = np.concatenate([mv, np.zeros(len(radius) - m, dtype=bool)])
    # Moving-static pairs as a dense threshold matrix (squared distances, one matmul per
    # batch); moving-moving pairs as a short list.
    both = is_moving[pairs[:, 0]] & is_moving[pairs[:, 1]]
    mm = pairs[both]
    ms = pairs[~both]
    ms = np.where(is_moving[ms[:, 0]][:, None], ms, ms[:, ::-1])  # (moving, static)
    moving_ids = np.unique(ms[:, 0]) if len(ms) else np.zeros(0, int)
    static_ids = np.unique(ms[:, 1]) if len(ms) else np.zeros(0, int)
    thr2 = np.zeros((len(moving_ids), len(static_ids)))
    rows = np.searchsorted(moving_ids, ms[:, 0])
    cols = np.searchsorted(static_ids, ms[:, 1])
    thr2[rows, cols] = (radius[ms[:, 0]] + radius[ms[:, 1]] + clearance) ** 2
    cs = static_c[static_ids] if len(static_ids) else np.zeros((0, 3))
    cs2 = np.sum(cs * cs, axis=1)
    mm_thr2 = (radius[mm[:, 0]] + radius[mm[:, 1]] + clearance) ** 2

    def is_free(QA: np.ndarray):
        QA = np.asarray(QA, dtype=float)
        single = QA.ndim == 1
        QA = np.atleast_2d(QA)
        out = np.ones(len(QA), dtype=bool)
        for s in range(0, len(QA), chunk):
            T = chain.transforms(QA[s : s + chunk])
            c = chain.sphere_centers(T)
            ok = np.ones(len(c), dtype=bool)
            if len(moving_ids):
                cm = c[:, moving_ids]
                d2 = np.sum(cm * cm, axis=2)[:, :, None] + cs2 - 2.0 * (cm @ cs.T)
                ok &= (d2 >= thr2).all(axis=(1, 2))
            if len(mm):
                diff = c[:, mm[:, 0]] - c[:, mm[:, 1]]
                ok &= (np.sum(diff * diff, axis=2) >= mm_thr2).all(axis=1)
            out[s : s + chunk] = ok
        return bool(out[0]) if single else out

    return is_free


@dataclass(frozen=True)
class PlannedPath:
    """A time-parameterised joint path of the active joints.

    Attributes:
        times: (K,) seconds from the start, strictly increasing, times[0] = 0.
        positions: (K, a) joint positions; consecutive rows at most ``max_step`` apart
            per joint, every row and every edge collision-free.
        waypoints: (w, a) corners of the path after shortcutting, before smoothing.
        method: ``"straight"`` or ``"rrt"``.
        iterations: RRT iterations (0 for a straight line).
    """

    times: np.ndarray
    positions: np.ndarray
    waypoints: np.ndarray
    method: str
    iterations: int

    @property
    def duration_s(self) -> float:
        return float(self.times[-1])

    def sample(self, t: float | np.ndarray) -> np.ndarray:
        """Positions at time(s) ``t`` (linear between rows, clamped to the ends)."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration_s)
        cols = [
            np.interp(t, self.times, self.positions[:, j]) for j in range(self.positions.shape[1])
        ]
        return np.stack(cols, axis=-1)

    def resample(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(times, positions)`` every ``dt`` seconds, the final time included."""
        n = max(1, int(np.ceil(self.duration_s / dt)))
        t = np.minimum(np.arange(n + 1) * dt, self.duration_s)
        t = np.unique(t)
        return t, self.sample(t)


class PlanningError(RuntimeError):
    """No collision-free path found (or the start or goal is in collision)."""


def path_length(positions: np.ndarray) -> float:
    """Euclidean length of a joint-space polyline (rad)."""
    P = np.asarray(positions, dtype=float)
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0


def densify(positions: np.ndarray, max_step: float) -> np.ndarray:
    """Insert points so that no joint moves more than ``max_step`` between rows."""
    P = np.asarray(positions, dtype=float)
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step)))
        s = np.arange(1, n + 1)[:, None] / n
        out.append(a + s * (b - a))
    return np.concatenate(out)


def plan_path(
    is_free: Predicate,
    start: np.ndarray,
    goal: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    seed: int = 0,
    max_speed: np.ndarray | float = 1.0,
    max_accel: np.ndarray | float | None = None,
    max_step: float = 0.02,
    extend_step: float = 0.25,
    max_iterations: int = 5000,
    shortcut_iterations: int = 100,
    smoothing_passes: int = 60,
) -> PlannedPath:
    """A smooth collision-free path from ``start`` to ``goal`` (active joints).

    Args:
        is_free: batch predicate (see :func:`sphere_collision_free`).
        start, goal: (a,) configurations, both collision-free.
        lower, upper: (a,) sampling box (joint limits).
        seed: seeds ``numpy.random.default_rng``; same seed, same path.
        max_speed: joint speed limits (a,) or one value (rad/s).
        max_accel: optional acceleration limits for speed ramps at the ends (rad/s^2);
            None starts and stops at full speed.
        max_step: edge-checking resolution: the largest joint move between checks (rad).
        extend_step: RRT step length (rad, Euclidean).
        max_iterations: RRT iteration cap.
        shortcut_iterations: random shortcut attempts.
        smoothing_passes: neighbour-averaging passes.

    Raises:
        PlanningError: start or goal in collision, or no path within ``max_iterations``.
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    rng = np.random.default_rng(seed)
    checker = _EdgeChecker(is_free, max_step)
    if not checker.points(np.stack([start, goal])).all():
        which = "start" if not checker.points(start[None])[0] else "goal"
        raise PlanningError(f"the {which} configuration is in collision")

    if checker.edge(start, goal):
        waypoints = np.stack([start, goal])
        method, iterations = "straight", 0
    else:
        waypoints, iterations = _rrt_connect(
            checker, start, goal, lower, upper, rng, extend_step, max_iterations
        )
        waypoints = _shortcut(checker, waypoints, rng, shortcut_iterations)
        method = "rrt"
    dense = densify(waypoints, max_step)
    if method == "rrt":
        dense = _smooth(checker, dense, smoothing_passes)
        dense = densify(dense, max_step)
    times = _time_parameterise(dense, max_speed, max_accel)
    return PlannedPath(times, dense, waypoints, method, iterations)


class _EdgeChecker:
    def __init__(self, is_free: Predicate, max_step: float) -> None:
        self.is_free = is_free
        self.max_step = max_step

    def points(self, Q: np.ndarray) -> np.ndarray:
        return np.asarray(self.is_free(np.atleast_2d(Q)), dtype=bool)

    def edge(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the segment a-b is free (a itself assumed free)."""
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / self.max_step)))
        s = np.arange(1, n + 1)[:, None] / n
        return bool(self.points(a + s * (b - a)).all())


class _Tree:
    def __init__(self, root: np.ndarray, capacity: int) -> None:
        self.q = np.empty((capacity, len(root)))
        self.parent = np.empty(capacity, dtype=int)
        self.q[0] = root
        self.parent[0] = -1
        self.n = 1

    def add(self, q: np.ndarray, parent: int) -> int:
        self.q[self.n] = q
        self.parent[self.n] = parent
        self.n += 1
        return self.n - 1

    def nearest(self, q: np.ndarray) -> int:
        d = np.sum((self.q[: self.n] - q) ** 2, axis=1)
        return int(np.argmin(d))

    def branch(self, i: int) -> np.ndarray:
        idx = []
        while i >= 0:
            idx.append(i)
            i = self.parent[i]
        return self.q[idx]


_TRAPPED, _ADVANCED, _REACHED = 0, 1, 2


def _extend(checker, tree: _Tree, target, step) -> tuple[int, int]:
    i = tree.nearest(target)
    q = tree.q[i]
    d = target - q
    dist = float(np.linalg.norm(d))
    if dist <= step:
        new, status = target, _REACHED
    else:
        new, status = q + d * (step / dist), _ADVANCED
    if tree.n >= len(tree.q) or not checker.edge(q, new):
        return _TRAPPED, -1
    return status, tree.add(new, i)


def _rrt_connect(checker, start, goal, lower, upper, rng, step, max_iterations):
    capacity = 2 * max_iterations + 2
    ta, tb = _Tree(start, capacity), _Tree(goal, capacity)
    a_is_start = True
    for it in range(1, max_iterations + 1):
        sample = rng.uniform(lower, upper)
        status, new = _extend(checker, ta, sample, step)
        if status != _TRAPPED:
            target = ta.q[new]
            while True:
                s2, new_b = _extend(checker, tb, target, step)
                if s2 != _ADVANCED:
                    break
            if s2 == _REACHED:
                pa = ta.branch(new)[::-1]  # root of ta ... meeting point
                pb = tb.branch(new_b)  # meeting point ... root of tb
                path = np.concatenate([pa, pb[1:]])
                return (path if a_is_start else path[::-1]), it
        ta, tb = tb, ta
        a_is_start = not a_is_start
    raise PlanningError(f"RRT-Connect found no path in {max_iterations} iterations")


def _shortcut(checker, path: np.ndarray, rng, iterations: int) -> np.ndarray:
    """Random shortcuts between points anywhere along the path (arc-length parameter)."""
    P = path.copy()
    for _ in range(iterations):
        if len(P) < 3:
            break
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        s1, s2 = np.sort(rng.uniform(0.0, cum[-1], size=2))
        i, j = np.searchsorted(cum, [s1, s2], side="right") - 1
        i, j = min(i, len(P) - 2), min(j, len(P) - 2)
        if j <= i:
            continue
        a = P[i] + (s1 - cum[i]) / max(seg[i], 1e-12) * (P[i + 1] - P[i])
        b = P[j] + (s2 - cum[j]) / max(seg[j], 1e-12) * (P[j + 1] - P[j])
        if checker.edge(a, b):
            P = np.concatenate([P[: i + 1], a[None], b[None], P[j + 1 :]])
            P = _drop_duplicates(P)
    return P


def _drop_duplicates(P: np.ndarray) -> np.ndarray:
    keep = np.ones(len(P), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9
    return P[keep]


def _smooth(checker, P: np.ndarray, passes: int, rate: float = 0.5) -> np.ndarray:
    """Neighbour averaging of the interior points; moves that collide are undone."""
    P = P.copy()
    if len(P) < 3:
        return P
    for _ in range(passes):
        target = P.copy()
        target[1:-1] += rate * (0.5 * (P[:-2] + P[2:]) - P[1:-1])
        moved = np.zeros(len(P), dtype=bool)
        moved[1:-1] = checker.points(target[1:-1])
        if not moved.any():
            break
        cand = np.where(moved[:, None], target, P)
        # Edges next to a moved point must stay free; undo the moves that break one.
        for _attempt in range(3):
            bad = _bad_edges(checker, cand)
            if not bad.any():
                break
            undo = np.zeros(len(P), dtype=bool)
            undo[:-1] |= bad
            undo[1:] |= bad
            undo &= moved
            cand[undo] = P[undo]
            moved &= ~undo
        else:
            if _bad_edges(checker, cand).any():
                continue  # keep the previous, free, path
        P = cand
    return P


def _bad_edges(checker, P: np.ndarray) -> np.ndarray:
    """(len(P) - 1,) True where an edge collides between its (free) end points."""
    bad = np.zeros(len(P) - 1, dtype=bool)
    steps = np.max(np.abs(np.diff(P, axis=0)), axis=1)
    long_edges = np.flatnonzero(steps > checker.max_step)
    for e in long_edges:
        bad[e] = not checker.edge(P[e], P[e + 1])
    return bad


def _time_parameterise(P: np.ndarray, max_speed, max_accel) -> np.ndarray:
    """Times for the rows of ``P`` at the speed limits, optionally with acceleration ramps.

    Each segment's full-speed duration is its largest joint move over that joint's speed
    limit. With ``max_accel`` the path speed (a fraction of full speed) ramps up from rest
    and down to rest with s'' <= min_j(a_j / v_j), a bound that is exact on straight
    segments and close on the smoothed, gently curved paths.
    """
    a = P.shape[1]
    vmax = np.broadcast_to(np.asarray(max_speed, dtype=float), (a,))
    if np.any(vmax <= 0):
        raise ValueError("max_speed must be positive")
    if len(P) < 2:
        return np.zeros(len(P))
    tau = np.max(np.abs(np.diff(P, axis=0)) / vmax, axis=1)  # full-speed durations
    tau = np.maximum(tau, 1e-9)
    if max_accel is None:
        return np.concatenate([[0.0], np.cumsum(tau)])
    amax = np.broadcast_to(np.asarray(max_accel, dtype=float), (a,))
    a_s = float(np.min(amax / vmax))  # path acceleration, in (full speeds) per second
    n = len(P)
    sigma = np.ones(n)
    sigma[0] = sigma[-1] = 0.0
    for i in range(1, n):  # speed up from rest
        sigma[i] = min(sigma[i], np.sqrt(sigma[i - 1] ** 2 + 2 * a_s * tau[i - 1]))
    for i in range(n - 2, -1, -1):  # slow down to rest
        sigma[i] = min(sigma[i], np.sqrt(sigma[i + 1] ** 2 + 2 * a_s * tau[i]))
    mean = 0.5 * (sigma[:-1] + sigma[1:])
    dt = tau / np.maximum(mean, 1e-9)
    return np.concatenate([[0.0], np.cumsum(dt)])
