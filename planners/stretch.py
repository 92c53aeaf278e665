"""Stretch: a limb straightens into a cloth tube without help (paper section 5.2).

The end pose comes from the collision-free IK (Eq. 1) with an anchor node held in place
(Eq. 5: e.g. the other shoulder) and the stretch objective (Eq. 6) pulling the limb's
segments along the direction from the anchor to the end effector, plus a soft target
that moves the effector further along that direction. The spine joints are free, so the
anchor is what keeps the torso from leaning with the arm. RRT joins the current pose to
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
        d = p - anchor_pos
        d /= max(np.linalg.norm(d), 1e-9)
        segments = [human.segment_axis(b) for b in LIMB_SEGMENTS[eff.name]]
        active = limb_joints(a.tree, eff.name) + spine_joints(a.tree)
        key = solve_keyframe(
            a,
            active,
            [PositionTarget(eff.link, eff.center, p + 0.2 * d, weight=50.0)],
            directions=stretch_goals(segments, d, weight=1.0),
            anchors=[Anchor(anchor_link, anchor_local)],
            exact=False,
        )
        path, methods = plan_through(a, [key], active, ctx.rng, float(self.param("duration_s")))
        self.record.details = {"stretch_direction": np.round(d, 3).tolist(), "legs": methods}
        return a, path


ACTION = Stretch
