"""Which joints an action moves, and feed-forward joint paths that actions follow.

Actions restrict their IK and RRT problems to the joints they need (paper section 5.2:
"the configuration is the set of joint angles for the relevant limbs").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ARM_PARTS = ("clavicle", "shoulder", "elbow", "forearm", "wrist")
LEG_PARTS = ("hip", "knee", "ankle")
SPINE = ("spine_flexion", "spine_lateral", "spine_twist")
# The tube an effector goes into, as the garment features at its two ends (opening, far
# end): the line between their centroids is the tube's axis.
TUBE_ENDS = {
    "l_hand": ("left_armhole", "left_cuff"),
    "r_hand": ("right_armhole", "right_cuff"),
    "l_foot": ("waistband", "left_leg_opening"),
    "r_foot": ("waistband", "right_leg_opening"),
}


def limb_joints(tree, effector: str, with_clavicle: bool = True) -> list[str]:
    """Joint names of the limb that carries ``effector`` (``l_hand``, ``r_foot``, ``tool``)."""
    names = tree.joint_names
    if effector in ("l_hand", "r_hand"):
        parts = ARM_PARTS if with_clavicle else ARM_PARTS[1:]
    elif effector in ("l_foot", "r_foot"):
        parts = LEG_PARTS
    else:  # a robot: every joint
        return list(names)
    side = effector[0] + "_"
    return [n for n in names if n.startswith(side) and any(p in n for p in parts)]


def torso_position(tree, T: np.ndarray) -> np.ndarray:
    """The torso link's origin in the forward kinematics ``T`` (the root link's for a tree
    without a torso: a robot)."""
    return T[tree.body_link("torso") if "torso" in tree.bodies else 0, :3, 3].copy()


def spine_joints(tree) -> list[str]:
    return [n for n in SPINE if n in tree.joint_names]


def reaching_joints(actor, effector: str) -> list[str]:
    """The joints that move ``effector`` of ``actor`` to a point: the limb, plus the spine
    for a helper's hand (a helper leans in; the dressing person keeps the torso still)."""
    active = limb_joints(actor.tree, effector)
    if actor.name != "human" and effector.endswith("hand"):
        active += spine_joints(actor.tree)
    return active


# Weight (per m^2) of the soft pull that keeps a robot's other held clamps in place.
ROBOT_HOLD_WEIGHT = 200.0


def holding_still(ctx, actor, effector: str, active: list[str]):
    """Keep ``actor``'s other holding hands where they are while ``effector`` moves.

    A helper's reach uses the spine (:func:`reaching_joints`); leaning moves the other
    hand too, and a hand that holds cloth would pull the garment with it (measured: a
    helper's left drag swung the right armhole it held 37 cm down and out, and the
    person's right hand could not find it). Returns the extra joints (those hands' arms)
    and one position target per held hand, pinned at its current place. Nothing when the
    spine is not moving or no other hand holds cloth.
    """
    from planners.ik import PositionTarget

    if actor.is_robot:
        # The other clamps of one rigid tool (a hanger) cannot stay put while this one
        # moves: each is pulled softly toward where it is, so the tool turns about it as
        # far as the move allows instead of swinging the cloth it holds.
        return [], [
            PositionTarget(
                actor.effector(name).link,
                actor.effector(name).center,
                actor.effector_position(name),
                weight=ROBOT_HOLD_WEIGHT,
            )
            for who, name in ctx.grips
            if who == actor.name and name != effector
        ]
    if not any(j in active for j in spine_joints(actor.tree)):
        return [], []
    joints, targets = [], []
    for who, name in ctx.grips:
        if who != actor.name or name == effector:
            continue
        other = actor.effector(name)
        joints += [j for j in limb_joints(actor.tree, name) if j not in active]
        targets.append(PositionTarget(other.link, other.center, actor.effector_position(name)))
    return joints, targets


def densify(points: list[np.ndarray], start: np.ndarray, step_m: float) -> list[np.ndarray]:
    """``points`` with extra points on the polyline from ``start`` so no gap exceeds
    ``step_m`` (more IK keyframes, so that what keyframes hold also holds between them)."""
    out, prev = [], np.asarray(start, dtype=float)
    for p in points:
        p = np.asarray(p, dtype=float)
        n = max(1, int(np.ceil(np.linalg.norm(p - prev) / step_m)))
        out += [prev + (p - prev) * (k / n) for k in range(1, n + 1)]
        prev = p
    return out


@dataclass
class JointPath:
    """Full-pose samples of a feed-forward plan, followed in time by :meth:`at`."""

    times: np.ndarray
    poses: np.ndarray  # (K, n)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def at(self, t: float) -> np.ndarray:
        t = float(np.clip(t, 0.0, self.times[-1]))
        k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))
        span = self.times[k + 1] - self.times[k]
        s = 0.0 if span <= 0 else (t - self.times[k]) / span
        return self.poses[k] + s * (self.poses[k + 1] - self.poses[k])


def plan_through(
    actor,
    keyframes: list[np.ndarray],
    active: list[str],
    rng,
    min_duration: float,
    speed_fraction: float = 0.5,
    obstacles=None,
) -> tuple[JointPath, list[str]]:
    """A collision-free path from the actor's pose through full-pose ``keyframes``.

    Each leg between keyframes is planned by RRT-Connect with shortcutting and smoothing
    in the ``active`` joints (sphere model, Eq. 1); the whole path is stretched in time to
    last at least ``min_duration`` seconds. ``obstacles`` (world-fixed spheres, e.g. the
    person around a robot) are avoided too. Returns the path and how each leg was found.
    """
    from planners.rrt import plan_path, sphere_collision_free

    tree = actor.tree
    idx = tree.indices(active)
    speed = speed_fraction * tree.max_velocity[idx]
    times, poses, methods = [0.0], [actor.q.copy()], []
    current = actor.q.copy()
    escape = _escape_pose(actor, idx, obstacles)
    if escape is not None:
        keyframes = [escape, *keyframes]
    for k, key in enumerate(keyframes):
        escaping = escape is not None and k == 0
        if escaping:
            is_free = _anywhere  # straight out of the overlap it starts in
        else:
            is_free = sphere_collision_free(
                tree,
                actor.pairs,
                current,
                idx,
                base=actor.base,
                obstacles=None if obstacles is None else (obstacles.centers, obstacles.radii),
                obstacle_movers=None if obstacles is None else obstacles.movers,
            )
        path = plan_path(
            is_free,
            current[idx],
            key[idx],
            tree.lower[idx],
            tree.upper[idx],
            seed=int(rng.integers(2**31)),
            max_speed=speed,
        )
        methods.append("escape" if escaping else path.method)
        offset = times[-1]
        for t, qa in zip(path.times[1:], path.positions[1:], strict=True):
            q = current.copy()
            q[idx] = qa
            times.append(offset + float(t))
            poses.append(q)
        current = poses[-1].copy()
    times = np.array(times)
    if times[-1] < min_duration and times[-1] > 0:  # slow down to last min_duration
        times *= min_duration / times[-1]
    elif times[-1] == 0:
        times = np.linspace(0.0, max(min_duration, 1e-3), len(times))
    return JointPath(times, np.array(poses)), methods


def _anywhere(Q: np.ndarray) -> np.ndarray:
    return np.ones(len(np.atleast_2d(Q)), dtype=bool)


# How far clear of the obstacles an escape pose ends (m), so that RRT can start there.
ESCAPE_CLEARANCE_M = 0.005


def _escape_pose(actor, idx, obstacles) -> np.ndarray | None:
    """The nearest pose clear of ``obstacles``, where the actor's pose overlaps them now.

    A robot parked beside the person can find the person moved into it (the person's
    feedback motions are not known ahead; see PARK_LOOKAHEAD_S in planners.drag), and a
    person's head can start a motion inside a robot's keep-out: the next motion then
    starts with a straight move out of the overlap to the nearest clear pose
    (collision-free IK from where it is, no targets) instead of being refused because
    its start is in collision. The same holds for a person's own body: a feedback action
    (Align pressing the hand along the back) can leave a limb touching the person, and the
    Track after it then starts by moving clear (it was refused, and the person stood still
    for the rest of the queue: the jacket draft, session 17). ``None`` where there is
    nothing to escape.
    """
    if obstacles is None and actor.pairs is None:
        return None
    from planners.ik import CollisionFreeIK
    from planners.rrt import PlanningError, sphere_collision_free

    q = actor.q
    is_free = sphere_collision_free(
        actor.tree, actor.pairs, q, idx, base=actor.base,
        obstacles=None if obstacles is None else (obstacles.centers, obstacles.radii),
        obstacle_movers=None if obstacles is None else obstacles.movers,
    )  # fmt: skip
    if is_free(q[idx][None])[0]:
        return None
    ik = CollisionFreeIK(actor.tree, actor.pairs, base=actor.base, clearance=ESCAPE_CLEARANCE_M)
    res = ik.solve(q, idx, obstacles=obstacles)
    if res.max_penetration > 1e-3 or not is_free(res.q[idx][None])[0]:
        raise PlanningError(
            f"the start configuration is in collision and no clear pose was found near it "
            f"({res.message})"
        )
    return res.q


def smooth_rest_to_rest(
    path: JointPath,
    max_velocity: np.ndarray,
    max_acceleration: np.ndarray,
    max_jerk: np.ndarray,
    point_at=None,
    max_point_speed: float | None = None,
    fraction: float = 0.8,
    rate_hz: float = 100.0,
) -> tuple[JointPath, dict]:
    """``path`` as one smooth rest-to-rest motion that a robot controller can follow.

    The waypoints become the control points of a clamped cubic B-spline (it starts and
    ends on the first and last waypoint and stays in their convex hull, so it cuts the
    corners of the planned polyline by little), and the spline parameter follows a
    minimum-jerk time law. The duration is the path's own or longer: long enough that
    joint velocity, acceleration and jerk stay within ``fraction`` of the limits, and,
    with ``point_at``, that the point (the tool; or each of the points it returns, shape
    (p, 3): a hanger's clamps) stays under ``max_point_speed``.

    Returns:
        The new path sampled at ``rate_hz`` and the peaks it reaches (velocity,
        acceleration and jerk as fractions of the limits, point speed in m/s).
    """
    from scipy.interpolate import BSpline

    P = np.asarray(path.poses, dtype=float)
    keep = np.concatenate([[True], np.any(np.abs(np.diff(P, axis=0)) > 1e-9, axis=1)])
    P = P[keep]
    if len(P) < 2:
        return path, {"velocity": 0.0, "acceleration": 0.0, "jerk": 0.0, "point_speed_mps": 0.0}
    k = min(3, len(P) - 1)
    inner = np.linspace(0.0, 1.0, len(P) - k + 1)
    knots = np.concatenate([np.zeros(k), inner, np.ones(k)])
    spline = BSpline(knots, P, k)

    def sample(duration: float):
        n = max(int(np.ceil(duration * rate_hz)), 8) + 1
        t = np.linspace(0.0, duration, n)
        tau = t / duration
        u = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        return t, spline(u)

    def peaks(t, q):
        dt = t[1] - t[0]
        v = np.diff(q, axis=0) / dt
        a = np.diff(v, axis=0) / dt
        j = np.diff(a, axis=0) / dt
        out = {
            "velocity": float((np.abs(v) / max_velocity).max()),
            "acceleration": float((np.abs(a) / max_acceleration).max()),
            "jerk": float((np.abs(j) / max_jerk).max()),
            "point_speed_mps": 0.0,
        }
        if point_at is not None:
            pts = np.array([np.atleast_2d(point_at(qi)) for qi in q])  # (k, points, 3)
            out["point_speed_mps"] = float(np.linalg.norm(np.diff(pts, axis=0), axis=2).max() / dt)
        return out

    duration = max(path.duration, 0.2)
    for _ in range(6):  # velocity ~ 1/T, acceleration ~ 1/T^2, jerk ~ 1/T^3
        t, q = sample(duration)
        pk = peaks(t, q)
        scale = max(
            pk["velocity"] / fraction,
            np.sqrt(pk["acceleration"] / fraction),
            np.cbrt(pk["jerk"] / fraction),
            pk["point_speed_mps"] / max_point_speed if max_point_speed else 0.0,
        )
        if scale <= 1.0:
            break
        duration *= scale * 1.02
    return JointPath(t, q), pk
