"""Reach: move an end effector to just outside a garment feature, where it is now.

The approach before a grip or a re-grip (a helper or robot that has let go of one side of
a garment takes hold of the other), which the paper leaves to the animator. The goal is
the feature's current centroid (read from the simulated cloth when the action starts),
moved ``offset_m`` toward where the effector is, so that the hand stops at the cloth
instead of in it; collision-free IK gives the keyframe and RRT with shortcutting and
smoothing the path (feed-forward, as the traversal actions).
"""

from __future__ import annotations

import numpy as np

from planners.limbs import holding_still, plan_through, reaching_joints
from planners.traversal import FollowPath, solve_keyframe


def reach_goal(feature_points: np.ndarray, effector: np.ndarray, offset: float) -> np.ndarray:
    """The feature's centroid, ``offset`` metres back toward ``effector``."""
    c = feature_points.mean(axis=0)
    d = effector - c
    n = np.linalg.norm(d)
    return c if n < 1e-9 else c + min(offset, n) * d / n


class Reach(FollowPath):
    """``Reach(effector, feature)``."""

    def plan(self, ctx):
        from planners.ik import PositionTarget

        a = ctx.actor(self.param("actor"))
        eff = a.effector(self.param("effector"))
        hand = a.effector_position(eff.name)
        points = ctx.cloth.positions()[ctx.garment.feature(self.param("feature")).vertices]
        goal = reach_goal(points, hand, float(self.param("offset_m")))
        active = reaching_joints(a, eff.name)
        still, holds = holding_still(ctx, a, eff.name, active)  # the other hand keeps its hold
        active = active + still
        obstacles = ctx.obstacles_for(a, free_near=hand)  # a robot keeps clear of the person
        saved = a.q.copy()
        try:
            key = solve_keyframe(
                a, active, [PositionTarget(eff.link, eff.center, goal), *holds], obstacles=obstacles
            )
        finally:
            a.q = saved
        path, methods = plan_through(
            a, [key], active, ctx.rng, float(self.param("duration_s")), obstacles=obstacles
        )
        self.record.details = {"goal": np.round(goal, 3).tolist(), "legs": methods}
        return a, path


ACTION = Reach
