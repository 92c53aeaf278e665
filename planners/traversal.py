"""Traversal actions share this: plan a feed-forward joint path at the start, then follow it.

Paper section 5.2: "unlike alignment, the feedback from the state of cloth does not play
an important role during traversal. We therefore use a feed-forward controller that plans
the joint trajectory for the entire action at the beginning of the traversal." A
traversal with ``guide`` (Stretch) adds one piece of feedback to it: each control step the
planned pose is corrected so that the guided hands (feet) stay near their tubes' axes
(:class:`planners.guide.AxisGuide`).
"""

from __future__ import annotations

import numpy as np

from planners.action import Action
from planners.guide import guide_for
from planners.limbs import JointPath, smooth_rest_to_rest

# A robot's tool near a person moves at most this fast in planned motion (m/s): under the
# 0.25 m/s reduced-speed cap of the hardware layer's safety envelope, with margin for the
# controller's tracking.
ROBOT_TOOL_SPEED_MPS = 0.2


class FollowPath(Action):
    """Base for actions that follow a :class:`JointPath` planned in :meth:`plan`."""

    def plan(self, ctx) -> tuple[object, JointPath]:
        raise NotImplementedError

    def start(self, ctx) -> None:
        self.actor, self.path = self.plan(ctx)
        if self.actor.is_robot:  # smooth rest-to-rest moves, a slow tool
            a = self.actor  # every grip point of its tool (a hanger's clamps) stays slow
            self.path, peaks = smooth_rest_to_rest(
                self.path,
                a.tree.max_velocity,
                a.model.max_acceleration,
                a.model.max_jerk,
                point_at=lambda q: np.array([a.effector_position(e, q) for e in a.effectors]),
                max_point_speed=ROBOT_TOOL_SPEED_MPS,
            )
            self.record.details["planned_peaks"] = {k: round(v, 3) for k, v in peaks.items()}
        self.t0 = ctx.time
        self.record.details.setdefault("planned_duration_s", round(self.path.duration, 3))
        self.guide = guide_for(self, ctx, self.actor)  # ``guide``: effectors kept on axis

    def update(self, ctx) -> bool:
        tau = ctx.time + ctx.control_dt - self.t0
        q = self.path.at(tau)
        if self.guide is not None:
            q = self.guide.correct(ctx, q)
        self.actor.command(q)
        if tau >= self.path.duration - 1e-9:
            if self.guide is not None:
                self.record.details["guide_off_axis_m"] = self.guide.summary()
            return self.finish(ctx)
        return False


# Clearances (m) a keyframe asks for, tried in turn while the solve ends in collision: a
# start pose that already touches (a hand that Align left 0.2 mm from the back) can leave
# SLSQP stuck at its iteration cap under the larger one (measured: 6.7 mm of overlap at
# 5 mm clearance, a clean keyframe at 2 mm).
KEYFRAME_CLEARANCES_M = (0.005, 0.002, 2e-4)


# A keyframe solve that misses its targets (or ends in collision) is tried again at each
# clearance from the actor's pose and from this many starts near it (at most this far from
# it per joint, radians; drawn from a fixed seed, so runs stay reproducible). SLSQP can end
# far off from one start and meet the targets from one nearby: a person's Drag keyframe
# missed by 89 cm from an arm 0.14 deg away from one that met it (the jacket draft,
# session 17).
KEYFRAME_RESTARTS = 6
KEYFRAME_RESTART_SPREAD_RAD = 0.15


def _solved(res, exact: bool) -> bool:
    return res.max_penetration <= 1e-3 and (not exact or res.success or res.position_error <= 0.03)


def _starts(actor, active):
    """The actor's pose, then :data:`KEYFRAME_RESTARTS` nudged copies of it (active joints)."""
    tree = actor.tree
    idx = np.array([tree.index(j) if isinstance(j, str) else int(j) for j in active])
    rng = np.random.default_rng(0)
    yield np.asarray(actor.q, dtype=float)
    for _ in range(KEYFRAME_RESTARTS):
        q0 = np.array(actor.q, dtype=float)
        nudge = rng.uniform(-KEYFRAME_RESTART_SPREAD_RAD, KEYFRAME_RESTART_SPREAD_RAD, len(idx))
        q0[idx] = np.clip(q0[idx] + nudge, tree.lower[idx], tree.upper[idx])
        yield q0


def solve_keyframe(actor, active, targets, exact: bool = True, **kwargs) -> np.ndarray:
    """A collision-free IK keyframe (Eq. 1) with a few mm of clearance so RRT can start there.

    The first solve is from the actor's pose, at the largest clearance that ends collision
    free; where it misses (off target, or no clearance ends clear), the solve is tried again
    at every clearance and from nearby starts (:data:`KEYFRAME_RESTARTS`), and the first
    that meets the targets collision-free is taken.

    Args:
        exact: the targets must be met (within 3 cm); otherwise they only pull (soft
            targets, as in Stretch) and any collision-free pose is accepted.

    Raises:
        RuntimeError: when the targets are missed (``exact``) or no collision-free pose exists;
            the message is the first solve's.
    """
    from planners.ik import CollisionFreeIK

    iks = [
        CollisionFreeIK(actor.tree, actor.pairs, base=actor.base, clearance=c)
        for c in KEYFRAME_CLEARANCES_M
    ]
    for ik in iks:
        res = ik.solve(actor.q, active, targets, **kwargs)
        if res.max_penetration <= 1e-3:
            break
    first = res
    if not _solved(res, exact):
        for k, q0 in enumerate(_starts(actor, active)):
            for ik in iks[1:] if k == 0 else iks:  # the first solve was iks[0] from here
                res = ik.solve(q0, active, targets, **kwargs)
                if _solved(res, exact):
                    return _nearest(actor, res.q)
        res = first
    if res.max_penetration > 1e-3:
        raise RuntimeError(f"no collision-free keyframe: {res.message}")
    if exact and not res.success and res.position_error > 0.03:
        raise RuntimeError(
            f"no keyframe pose: {res.message} ({100 * res.position_error:.1f} cm off)"
        )
    return _nearest(actor, res.q)


def _nearest(actor, q):
    """The same pose without spinning a joint a full turn (a UR's joints span +-360 deg)."""
    from planners.ik import nearest_turn

    return nearest_turn(actor.tree, q, actor.q)
