"""Keeping effectors on their cloth tubes' axes while an action moves the person.

A hand in a sleeve (a foot in a leg tube) that drifts off the tube's axis pushes into its
wall and, on a fine cloth, comes out of the tube. :class:`AxisGuide` corrects a commanded
pose every control step so that each guided effector is moved ``gain`` of the way from
where the pose has it to its tube's axis (the line from the opening's centroid to the far
end's, from the cloth as it is now; 1: onto the axis): a collision-free IK solve of that
limb's joints with the commanded pose as its reference, within the joint-speed limits of
a step. With ``wrist`` the effector's parent joint (the wrist, the ankle) is moved toward
the axis the same way, so that the hand points along the tube rather than across it (a
hand on the axis with its wrist 4-7 cm off pokes the sleeve's wall).

Track (``guide``) and the actions that follow a planned path (Stretch) use it.
"""

from __future__ import annotations

import numpy as np

from planners.action import ActionFailed, param_names


def radial_of(p: np.ndarray, a: np.ndarray, u: np.ndarray, length: float) -> np.ndarray:
    """Point ``p``'s offset from the axis segment from ``a`` along ``u`` (``length`` long)."""
    return (p - a) - float(np.clip((p - a) @ u, 0.0, length)) * u


class AxisGuide:
    """Guides ``effectors`` of ``person`` onto their tubes' axes (``ctx.garment`` features).

    Raises:
        ActionFailed: ``action`` (its name, for the message) asks to guide an effector
            that has no tube.
    """

    def __init__(self, ctx, person, effectors, gain: float, wrist: bool, action: str) -> None:
        from planners.ik import CollisionFreeIK
        from planners.limbs import TUBE_ENDS, limb_joints

        self.person, self.gain, self.wrist = person, float(gain), bool(wrist)
        self.guides = []
        for name in param_names(effectors):
            if name not in TUBE_ENDS:
                raise ActionFailed(
                    f"{action}: cannot guide {name!r}; expected one of: {', '.join(TUBE_ENDS)}"
                )
            opening, end = (ctx.garment.feature(f) for f in TUBE_ENDS[name])
            self.guides.append((person.effector(name), opening, end))
        self.joints = [j for e, _, _ in self.guides for j in limb_joints(person.tree, e.name)]
        self._limb = np.array([person.tree.joint_names.index(j) for j in self.joints], dtype=int)
        self.ik = CollisionFreeIK(person.tree, person.pairs, base=person.base)
        self.offsets = {e.name: [] for e, _, _ in self.guides}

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
        return radial_of(T[e.link, :3, :3] @ e.center + T[e.link, :3, 3], a, u, length)

    def correct(self, ctx, q: np.ndarray) -> np.ndarray:
        """``q`` (the person's commanded pose) with each guided effector moved toward its
        tube's axis."""
        from planners.ik import PositionTarget

        axes = list(self._axes(ctx))
        if not axes:
            return q
        person = self.person
        T = person.fk(q)
        targets = []
        for e, a, u, length in axes:
            p = T[e.link, :3, :3] @ e.center + T[e.link, :3, 3]
            radial = self._radial(T, e, a, u, length)
            targets.append(PositionTarget(e.link, e.center, p - self.gain * radial, 1e4))
            if self.wrist:  # its parent joint too: the hand (foot) points along the tube
                j = T[e.parent_joint_link, :3, 3]
                radial_j = radial_of(j, a, u, length)
                targets.append(
                    PositionTarget(e.parent_joint_link, np.zeros(3), j - self.gain * radial_j, 1e4)
                )
        # The solve moves the guided limbs only, from where they are (their speed limits);
        # every other joint takes the commanded pose: started from the current pose
        # instead, the rest of the body would stand still while the limbs are guided.
        start = np.array(q, dtype=float)
        start[self._limb] = person.q[self._limb]
        guided = self.ik.solve(start, self.joints, targets, q_ref=q, dt=ctx.control_dt).q
        T = person.fk(guided)
        for e, a, u, length in axes:  # how far off its axis each one is commanded
            self.offsets[e.name].append(float(np.linalg.norm(self._radial(T, e, a, u, length))))
        return guided

    def summary(self) -> dict:
        """Per effector: how far off its axis it was commanded, first, last and most (m)."""
        return {
            n: {"first": round(v[0], 4), "last": round(v[-1], 4), "max": round(max(v), 4)}
            for n, v in self.offsets.items()
            if v
        }


def guide_for(action, ctx, actor) -> AxisGuide | None:
    """The :class:`AxisGuide` an action's ``guide``, ``guide_gain`` and ``guide_wrist``
    parameters ask for, or None without ``guide``.

    Raises:
        ActionFailed: ``guide`` for an actor that is not the person being dressed.
    """
    effectors = param_names(action.param("guide"))
    if not effectors:
        return None
    if actor is None or actor.name != "human":
        raise ActionFailed(f"{action.spec.type}: 'guide' needs the person to be moving")
    return AxisGuide(
        ctx,
        actor,
        effectors,
        action.param("guide_gain", 0.5),
        action.param("guide_wrist", False),
        action.spec.type,
    )
