"""Idle: hold every actor still for T seconds while the cloth settles (paper 5.3)."""

from __future__ import annotations

from planners.action import Action


class Idle(Action):
    """``Idle(T)``."""

    def start(self, ctx) -> None:
        self.end = ctx.time + float(self.param("duration_s"))

    def update(self, ctx) -> bool:
        if ctx.time + 0.5 * ctx.control_dt >= self.end:
            return self.finish(ctx)
        return False
