"""Track: follow the reference motion for T seconds (paper section 5.3).

Each tracking actor advances its own reference clock by T. When an actor's pose has
drifted from its reference (after an alignment or a traversal), the drift is blended
away smoothly over a transition whose length respects the joint-speed limits; the
blended path is checked with the sphere model (Eq. 1) and, where it would pass a limb
through the body, replaced by a collision-free RRT path to the reference.

With ``guide`` (effectors inside tubes: hands in sleeves, feet in leg tubes) the person's
tracked pose is corrected every control step so that each guided effector stays on its
tube's axis (the line from the opening's centroid to the far end's, from the cloth as it
is now): a collision-free IK solve of that limb's joints, the tracked pose as its
reference, puts the effector ``guide_gain`` of the way from where the tracked pose has it
to the axis (1: on the axis), within the joint-speed limits of a step. With
``guide_wrist`` the effector's parent joint (the wrist, the ankle) is moved toward the axis
the same way, so that the hand points along the tube rather than across it (a hand on the
axis with its wrist 4-7 cm off pokes the sleeve's wall).
"""

from __future__ import annotations

import numpy as np

from planners.action import Action, ActionFailed, param_names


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
        from planners.ik import CollisionFreeIK
        from planners.limbs import TUBE_ENDS, limb_joints

        self.guides = []
        effectors = param_names(self.param("guide"))
        if not effectors:
            return
        person = ctx.actor("human")
        if person not in self.actors:
            raise ActionFailed("track: 'guide' needs the person to be tracking")
        self.guide_gain = float(self.param("guide_gain", 0.5))
        self.guide_wrist = bool(self.param("guide_wrist", False))
        for name in effectors:
            if name not in TUBE_ENDS:
                raise ActionFailed(
                    f"track: cannot guide {name!r}; expected one of: {', '.join(TUBE_ENDS)}"
                )
            opening, end = (ctx.garment.feature(f) for f in TUBE_ENDS[name])
            self.guides.append((person.effector(name), opening, end))
        self.guide_joints = [j for e, _, _ in self.guides for j in limb_joints(person.tree, e.name)]
        self.guide_ik = CollisionFreeIK(person.tree, person.pairs, base=person.base)
        self.guide_offsets = {e.name: [] for e, _, _ in self.guides}

    def _axes(self, ctx):
        """Each guided effector's tube axis now: (effector, start, unit direction, length)."""
        cloth = ctx.cloth.positions()
        for e, opening, end in self.guides:
            a = cloth[opening.vertices].mean(axis=0)
            axis = cloth[end.vertices].mean(axis=0) - a
            length = float(np.linalg.norm(axis))
            if length > 1e-6:
                yield e, a, axis / length, length

    @staticmethod
    def _radial(T, e, a, u, length) -> np.ndarray:
        """The effector's offset from the axis segment, perpendicular to it."""
        return Track._radial_of(T[e.link, :3, :3] @ e.center + T[e.link, :3, 3], a, u, length)

    @staticmethod
    def _radial_of(p, a, u, length) -> np.ndarray:
        """Point ``p``'s offset from the axis segment from ``a`` along ``u``."""
        return (p - a) - float(np.clip((p - a) @ u, 0.0, length)) * u

    def _guided(self, ctx, person, q_track: np.ndarray) -> np.ndarray:
        """``q_track`` with each guided effector moved toward its tube's axis."""
        from planners.ik import PositionTarget

        axes = list(self._axes(ctx))
        if not axes:
            return q_track
        T = person.fk(q_track)
        targets = []
        for e, a, u, length in axes:
            p = T[e.link, :3, :3] @ e.center + T[e.link, :3, 3]
            radial = self._radial(T, e, a, u, length)
            targets.append(PositionTarget(e.link, e.center, p - self.guide_gain * radial, 1e4))
            if self.guide_wrist:  # its parent joint too: the hand (foot) points along the tube
                j = T[e.parent_joint_link, :3, 3]
                radial_j = self._radial_of(j, a, u, length)
                targets.append(
                    PositionTarget(
                        e.parent_joint_link, np.zeros(3), j - self.guide_gain * radial_j, 1e4
                    )
                )
        q = self.guide_ik.solve(
            person.q, self.guide_joints, targets, q_ref=q_track, dt=ctx.control_dt
        ).q
        T = person.fk(q)
        for e, a, u, length in axes:  # how far off its axis each one is commanded
            self.guide_offsets[e.name].append(
                float(np.linalg.norm(self._radial(T, e, a, u, length)))
            )
        return q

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
            if self.guides and a.name == "human":
                q = self._guided(ctx, a, q)
            a.command(q)
            a.clock = clock0 + min(tau, self.duration)
        if tau >= self.duration - 1e-9 and self.guides:
            self.record.details["guide_off_axis_m"] = {
                n: {"first": round(v[0], 4), "last": round(v[-1], 4), "max": round(max(v), 4)}
                for n, v in self.guide_offsets.items()
                if v
            }
        if tau >= self.duration - 1e-9:
            return self.finish(ctx)
        return False
