"""Stretch: a limb straightens into a cloth tube without help (paper section 5.2).

The end pose comes from the collision-free IK (Eq. 1) with an anchor node held in place
(Eq. 5: e.g. the other shoulder) and the stretch objective (Eq. 6) pulling the limb's
segments along the stretch direction, plus a soft target that moves the effector
``reach_m`` further along it. The direction is the paper's, from the anchor to the end
effector; with ``toward = FEATURE`` it is from the effector to that feature instead (the
tube's far opening, e.g. a cuff), for tubes that hang away from the anchor-effector line,
as a robe held from behind does. The spine joints are free, so the
anchor is what keeps the torso from leaning with the arm; with ``spine = false`` only the
limb's joints move (the trunk stays as it is: a second arm's stretch that turned the trunk
back would pull the first arm, already in its sleeve, along). RRT joins the current pose to
that keyframe.
"""

from __future__ import annotations

import numpy as np

from planners.limbs import limb_joints, plan_through, spine_joints
from planners.traversal import FollowPath, solve_keyframe

LIMB_SEGMENTS = {
    "l_hand": ("l_upperarm", "l_forearm", "l_hand"),
    "r_hand": ("r_upperarm", "r_forearm", "r_hand"),
    "l_foot": ("l_thigh", "l_shank"),
    "r_foot": ("r_thigh", "r_shank"),
}


class Stretch(FollowPath):
    """``Stretch(effector, anchor)``."""

    def plan(self, ctx):
        from planners.ik import Anchor, PositionTarget, stretch_goals

        a = ctx.actor(self.param("actor"))
        eff = a.effector(self.param("effector"))
        human = a.model
        anchor_body = self.param("anchor")
        anchor_link = a.tree.body_link(anchor_body)
        T = a.fk()
        anchor_local = np.zeros(3)
        anchor_pos = T[anchor_link, :3, 3]
        p = T[eff.link, :3, :3] @ eff.center + T[eff.link, :3, 3]
        toward = self.param("toward")
        if toward:
            d = ctx.cloth.positions()[ctx.garment.feature(toward).vertices].mean(axis=0) - p
        else:
            d = p - anchor_pos
        d /= max(np.linalg.norm(d), 1e-9)
        segments = [human.segment_axis(b) for b in LIMB_SEGMENTS[eff.name]]
        active = limb_joints(a.tree, eff.name)
        if self.param("spine", True):
            active += spine_joints(a.tree)
        # Intermediate keyframes keep the hand close to a straight line along d, so that it
        # slides into the tube instead of sweeping an arc into its wall.
        reach = float(self.param("reach_m"))
        keepout = ctx.keepout_for(a)  # the head keeps clear of a robot
        keys = []
        saved = a.q.copy()
        try:
            for frac in (0.25, 0.5, 0.75, 1.0):
                key = solve_keyframe(
                    a,
                    active,
                    [PositionTarget(eff.link, eff.center, p + frac * reach * d, weight=200.0)],
                    directions=stretch_goals(segments, d, weight=frac),
                    anchors=[Anchor(anchor_link, anchor_local)],
                    exact=False,
                    obstacles=keepout,
                )
                keys.append(key)
                a.q = key  # warm start, and the anchor holds relative to the previous keyframe
        finally:
            a.q = saved  # planning never moves the actor, even when it fails
        path, methods = plan_through(
            a, keys, active, ctx.rng, float(self.param("duration_s")), obstacles=keepout
        )
        self.record.details = {"stretch_direction": np.round(d, 3).tolist(), "legs": methods}
        return a, path


ACTION = Stretch
