"""Grip: glue a garment feature to a hand or gripper link (paper section 5.3)."""

from __future__ import annotations

from planners.action import Action, param_names


class Grip(Action):
    """``Grip(effector, feature)``: the feature's vertices move with the effector's link.

    The anchors freeze each vertex's offset in the link frame when the grip is made
    (p_w = R p + t), so grip where the hand already is: a grip whose effector is further
    than ``max_distance_m`` from the feature's nearest vertex fails instead of gluing
    cloth from afar (use Reach first). With lists of effectors and features every grip is
    made in the same control step (a hanger's two clamps: one after the other, the side
    gripped second falls free for a step), and none is made if any of them fails.
    """

    def update(self, ctx) -> bool:
        actor = ctx.actor(self.param("actor"))
        pairs = list(
            zip(
                param_names(self.param("effector")), param_names(self.param("feature")), strict=True
            )
        )
        limit = float(self.param("max_distance_m", 0.12))
        planned = []
        for name, feature_name in pairs:
            eff = actor.effector(name)
            feature = ctx.garment.feature(feature_name)
            if (actor.name, name) in ctx.grips:
                return self.finish(ctx, "failed", f"{actor.name}.{name} already holds something")
            positions = ctx.cloth.positions()[feature.vertices]
            hand = actor.effector_position(name)
            gap = float(min(((positions - hand) ** 2).sum(axis=1) ** 0.5))
            if gap > limit:
                return self.finish(
                    ctx,
                    "failed",
                    f"{actor.name}.{name} is {gap:.2f} m from {feature.name} (at most {limit:g} m)",
                )
            planned.append((name, eff, feature, gap))
        for name, eff, feature, _ in planned:
            ctx.grips[(actor.name, name)] = ctx.cloth.grip(feature.vertices, actor.body, eff.link)
        self.record.details = {
            "vertices": int(sum(len(f.vertices) for _, _, f, _ in planned)),
            "distance_to_feature_m": round(max(g for *_, g in planned), 4),
        }
        if len(planned) > 1:
            self.record.details["distance_to_feature_m_each"] = {
                name: round(g, 4) for name, _, _, g in planned
            }
        return self.finish(ctx)
