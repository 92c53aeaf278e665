"""Grip: glue a garment feature to a hand or gripper link (paper section 5.3)."""

from __future__ import annotations

from planners.action import Action


class Grip(Action):
    """``Grip(effector, feature)``: the feature's vertices move with the effector's link.

    The anchors freeze each vertex's offset in the link frame when the grip is made
    (p_w = R p + t), so grip where the hand already is: a grip whose effector is further
    than ``max_distance_m`` from the feature's nearest vertex fails instead of gluing
    cloth from afar (use Reach first).
    """

    def update(self, ctx) -> bool:
        actor = ctx.actor(self.param("actor"))
        name = self.param("effector")
        eff = actor.effector(name)
        feature = ctx.garment.feature(self.param("feature"))
        key = (actor.name, name)
        if key in ctx.grips:
            return self.finish(ctx, "failed", f"{actor.name}.{name} already holds something")
        positions = ctx.cloth.positions()[feature.vertices]
        hand = actor.effector_position(name)
        gap = float(min(((positions - hand) ** 2).sum(axis=1) ** 0.5))
        limit = float(self.param("max_distance_m", 0.12))
        if gap > limit:
            return self.finish(
                ctx,
                "failed",
                f"{actor.name}.{name} is {gap:.2f} m from {feature.name} (at most {limit:g} m)",
            )
        ctx.grips[key] = ctx.cloth.grip(feature.vertices, actor.body, eff.link)
        self.record.details = {
            "vertices": int(len(feature.vertices)),
            "distance_to_feature_m": round(gap, 4),
        }
        return self.finish(ctx)
