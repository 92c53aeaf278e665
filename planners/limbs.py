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


def spine_joints(tree) -> list[str]:
    return [n for n in SPINE if n in tree.joint_names]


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
) -> tuple[JointPath, list[str]]:
    """A collision-free path from the actor's pose through full-pose ``keyframes``.

    Each leg between keyframes is planned by RRT-Connect with shortcutting and smoothing
    in the ``active`` joints (sphere model, Eq. 1); the whole path is stretched in time to
    last at least ``min_duration`` seconds. Returns the path and how each leg was found.
    """
    from planners.rrt import plan_path, sphere_collision_free

    tree = actor.tree
    idx = tree.indices(active)
    speed = speed_fraction * tree.max_velocity[idx]
    times, poses, methods = [0.0], [actor.q.copy()], []
    current = actor.q.copy()
    for key in keyframes:
        is_free = sphere_collision_free(tree, actor.pairs, current, idx, base=actor.base)
        path = plan_path(
            is_free,
            current[idx],
            key[idx],
            tree.lower[idx],
            tree.upper[idx],
            seed=int(rng.integers(2**31)),
            max_speed=speed,
        )
        methods.append(path.method)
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


def limit_point_speed(
    path: JointPath, point_at, max_speed: float, substeps: int = 8
) -> tuple[JointPath, float]:
    """``path`` slowed, leg by leg, so that a point on the body never exceeds ``max_speed``.

    ``point_at(q)`` gives the point's world position (a robot's tool centre point). Each
    leg between samples is checked at ``substeps`` poses along its joint-space line (the
    path is linear in joint space there, but the point's path is not) and stretched in
    time by the ratio of its peak speed to ``max_speed`` where that is above one; legs that
    are slow enough keep their timing. Returns the new path and the peak speed it reaches.
    """
    times = path.times
    if len(times) < 2:
        return path, 0.0
    new_times = [0.0]
    peak = 0.0
    for k in range(len(times) - 1):
        span = times[k + 1] - times[k]
        s = np.linspace(0.0, 1.0, substeps + 1)
        pts = np.array(
            [point_at(path.poses[k] + si * (path.poses[k + 1] - path.poses[k])) for si in s]
        )
        length = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if span <= 0:
            new_times.append(new_times[-1])
            continue
        v = float(length.max()) * substeps / span
        factor = max(1.0, v / max_speed)
        peak = max(peak, v / factor)
        new_times.append(new_times[-1] + span * factor)
    return JointPath(np.array(new_times), path.poses), peak
