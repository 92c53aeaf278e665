"""Track: follow the reference motion for T seconds (paper section 5.3).

Each tracking actor advances its own reference clock by T. When an actor's pose has
drifted from its reference (after an alignment or a traversal), the drift is blended
away smoothly over a transition whose length respects the joint-speed limits; the
blended path is checked with the sphere model (Eq. 1) and, where it would pass a limb
through the body, replaced by a collision-free RRT path to the reference.

With ``guide`` (effectors inside tubes: hands in sleeves, feet in leg tubes) the person's
tracked pose is corrected every control step so that each guided effector stays near its
tube's axis, ``guide_gain`` of the way onto it (``guide_wrist``: its wrist or ankle too):
:class:`planners.guide.AxisGuide`.
"""

from __future__ import annotations

import numpy as np

from planners.action import Action, ActionFailed, param_names
from planners.guide import guide_for


def smoothstep(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def transition_time(
    tree, q_from: np.ndarray, q_to: np.ndarray, speed_fraction: float = 0.5
) -> float:
    """Seconds to cover q_from -> q_to with a smoothstep at ``speed_fraction`` of the limits.

    A smoothstep peaks at 1.5x its mean speed, hence the factor.
    """
    dist = np.abs(q_to - q_from) / (speed_fraction * tree.max_velocity)
    return float(1.5 * dist.max()) if len(dist) else 0.0


class Track(Action):
    """``Track(q_hat(t), T)`` for the named actors (default: every actor with a motion)."""

    def start(self, ctx) -> None:
        names = self.param("actors") or [n for n, a in ctx.actors.items() if a.motion is not None]
        self.actors = [ctx.actor(n) for n in names]
        for a in self.actors:
            if a.motion is None:
                raise KeyError(f"actor {a.name!r} has no reference motion to track")
        self.duration = float(self.param("duration_s"))
        self.t0 = ctx.time
        self.plans = {}
        for a in self.actors:
            ref = a.motion.at(a.clock)
            offset = a.q - ref
            blend = min(self.duration, max(0.2, transition_time(a.tree, a.q, ref)))
            path = None
            if np.abs(offset).max() > 1e-3 and a.pairs is not None:
                path = self._collision_free_transition(ctx, a, ref, blend)
            self.plans[a.name] = (a.clock, offset, blend, path)
        self._start_guides(ctx)
        self.record.details = {
            "actors": [a.name for a in self.actors],
            "transitions": {
                n: {
                    "blend_s": round(p[2], 3),
                    "max_offset_rad": round(float(np.abs(p[1]).max()), 4),
                    "rrt": p[3] is not None,
                }
                for n, p in self.plans.items()
            },
        }

    def _collision_free_transition(self, ctx, actor, ref, blend):
        """None when the blend is collision-free; otherwise an RRT path (poses, times)."""
        samples = np.linspace(0.0, 1.0, 25)
        ok = all(
            actor.tree.penetration(actor.q + (ref - actor.q) * smoothstep(s), actor.pairs) <= 1e-3
            for s in samples
        )
        if ok:
            return None
        from planners.limbs import plan_through

        moving = [
            n for n, d in zip(actor.tree.joint_names, ref - actor.q, strict=True) if abs(d) > 1e-3
        ]
        path, _ = plan_through(actor, [ref], moving, ctx.rng, blend)
        return path

    def _start_guides(self, ctx) -> None:
        self.guide = None
        if not param_names(self.param("guide")):
            return
        person = ctx.actor("human")
        if person not in self.actors:
            raise ActionFailed("track: 'guide' needs the person to be tracking")
        self.guide = guide_for(self, ctx, person)

    def update(self, ctx) -> bool:
        tau = ctx.time + ctx.control_dt - self.t0
        for a in self.actors:
            clock0, offset, blend, path = self.plans[a.name]
            ref = a.motion.at(clock0 + tau)
            if path is not None and tau < path.duration:
                # the RRT transition, riding on the reference's own change since the start
                q = path.at(tau) + (ref - a.motion.at(clock0))
            elif path is not None:
                q = ref
            else:
                q = ref + offset * (1.0 - smoothstep(tau / blend))
            if self.guide is not None and a is self.guide.person:
                q = self.guide.correct(ctx, q)
            a.command(q)
            a.clock = clock0 + min(tau, self.duration)
        if tau >= self.duration - 1e-9 and self.guide is not None:
            self.record.details["guide_off_axis_m"] = self.guide.summary()
        if tau >= self.duration - 1e-9:
            return self.finish(ctx)
        return False
