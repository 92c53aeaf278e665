"""Release: free what an effector holds (paper section 5.3)."""

from __future__ import annotations

from planners.action import Action, param_names


class Release(Action):
    """``Release(effector)``: remove the grip's anchors; the cloth falls free. With a list
    of effectors all let go in the same control step (none if one of them holds nothing).

    A helper's hand that kept hold on the person (Drag ``follow``) stops following; with
    ``retreat_m`` it then lifts off and draws back that far while the queue goes on
    (:class:`planners.follow.Withdraw`).
    """

    def update(self, ctx) -> bool:
        keys = [(self.param("actor"), e) for e in param_names(self.param("effector"))]
        for key in keys:
            if key not in ctx.grips:
                return self.finish(ctx, "failed", f"{key[0]}.{key[1]} holds nothing to release")
        grips = [ctx.grips.pop(key) for key in keys]
        for grip in grips:
            ctx.cloth.release(grip)
        self.record.details = {"vertices": int(sum(len(g.vertices) for g in grips))}
        retreat = float(self.param("retreat_m") or 0.0)
        for key in keys:
            ctx.followers.pop(key, None)
            if retreat > 0.0:
                from planners.follow import Withdraw, withdraw_path

                helper = ctx.actor(key[0])
                hand = helper.effector_position(key[1])
                path = withdraw_path(helper, ctx.actor("human"), hand, retreat)
                ctx.followers[key] = Withdraw(*key, log=self.record.details, waypoints=path)
        yielding = [g for g in grips if g.yields]
        if yielding:  # how far the cloth slid through the hand, and the hardest pull
            self.record.details.update(
                slip_m=round(max(float((g.slip**2).sum() ** 0.5) for g in yielding), 4),
                max_pull_n=round(max(float(g.max_pull) for g in yielding), 3),
                pull_limit_n=round(max(float(g.max_force) for g in yielding), 3),
            )
        return self.finish(ctx)
