"""Release: free what an effector holds (paper section 5.3)."""

from __future__ import annotations

from planners.action import Action


class Release(Action):
    """``Release(effector)``: remove the grip's anchors; the cloth falls free."""

    def update(self, ctx) -> bool:
        key = (self.param("actor"), self.param("effector"))
        grip = ctx.grips.pop(key, None)
        if grip is None:
            return self.finish(ctx, "failed", f"{key[0]}.{key[1]} holds nothing to release")
        ctx.cloth.release(grip)
        self.record.details = {"vertices": int(len(grip.vertices))}
        if grip.yields:  # how far the cloth slid through the hand, and the hardest pull
            self.record.details.update(
                slip_m=round(float((grip.slip**2).sum() ** 0.5), 4),
                max_pull_n=round(float(grip.max_pull), 3),
                pull_limit_n=round(float(grip.max_force), 3),
            )
        return self.finish(ctx)
