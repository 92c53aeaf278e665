"""Align: bring an end effector through a garment opening with cloth feedback (paper 5.1).

Every control step:

1. render the cloth from the end effector into a cube map coloured by the two-layer
   geodesic distance to the feature (:mod:`planners.cubemap`, :mod:`planners.geodesic`);
   the direction of the smallest visible distance is ``d``;
2. set the target ``p_hat = p + alpha d`` (Eq. 2);
3. solve the collision-free IK (Eq. 1) with the orientation term (Eq. 3) and joint-speed
   limits (Eq. 4), the reference pose being the pose at the start of the alignment;
4. succeed when the segment from the effector's parent joint to its centre, or the path
   its centre swept since the last control step, crosses the feature's best-fit plane
   inside its projected polygon (a foot lies almost flat: its ankle-to-centre segment is
   nearly parallel to a waistband it is pushed down through, so only its path crosses
   the loop's plane); with ``inside`` (a garment region, such as the sleeve behind an
   armhole) the crossing counts only once the region's triangles also surround the
   effector's centre (going into the tube) or its parent joint (coming out of its far
   end) (:func:`planners.geometry.surrounded`). A folded or crumpled opening can put its
   best-fit polygon where there is no way into the tube: the hand then crosses the plane
   outside the sleeve, and without this test the alignment would end there. With
   ``outward`` (an opening with no tube behind it, such as a vest's armhole) the crossing
   counts only while the effector moves out of the ``side`` region: along the loop's
   normal that points away from that region's centroid.

With ``centre_within = k`` (k > 0), once the effector is within k times the opening's mean
radius of its centroid and heading for the rim (off the loop's axis by more than
``RIM_SHARE`` of that radius), ``d`` points at the opening's middle instead: at a point one
radius past the centroid along the loop's normal, the way through (away from ``side``, or
toward the ``inside`` tube). The cube map leads the effector to the rim, where every rim
pixel is equally near; on a coarse mesh the averaged rim direction can still carry it
through the loop's polygon at its edge, beside the tube (measured, docs/resolution.md). An
effector already near the axis is left to the feedback.

With ``feedback = false`` (the paper's ablation) ``d`` points straight at the feature's
centroid. A time limit ends a failed alignment with a recorded failure.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planners.action import Action, ActionFailed, param_names
from planners.geometry import outward_normal, segment_crosses_loop, surrounded, tube_faces
from planners.limbs import limb_joints, spine_joints

# ``centre_within`` steers to the middle only an effector this far off the opening's axis
# (a share of its mean radius). At 2124 triangles the robe's left hand, within one radius of
# its armhole, was at most 0.62 radii off the axis and went into the sleeve; at 1088 it
# drifted out to 0.78 and crossed at the rim (docs/resolution.md).
RIM_SHARE = 0.7


def geodesic_field(ctx, feature: str, side: str | None, layer: str = "inner"):
    """The (cached) two-layer geodesic field of ``feature`` on the rest garment."""
    from planners.geodesic import TwoLayerMesh

    key = ("geodesic", feature, side, layer)
    if key not in ctx.fields:
        g = ctx.garment
        mesh = ctx.fields.get("two_layer_mesh")
        if mesh is None:
            mesh = ctx.fields["two_layer_mesh"] = TwoLayerMesh(g.vertices, g.faces)
        mask = g.region(side) if side else None
        ctx.fields[key] = mesh.field(
            g.feature(feature).vertices, layer=layer, allowed_first_step=mask
        )
    return ctx.fields[key]


def goal_direction(images, tie_m: float) -> tuple[np.ndarray | None, float]:
    """Direction of the intermediate goal from a rendered cube map.

    The paper takes the brightest pixel (smallest geodesic distance). Close to an opening
    every pixel on its rim is (nearly) at distance zero, and picking one of them sends the
    hand into the rim; averaging the directions of all pixels within ``tie_m`` of the
    smallest distance points through the middle of the opening instead, and reduces to
    the paper's choice when one spot is clearly best.
    """
    vals = images.values.reshape(-1)
    finite = np.isfinite(vals)
    if not finite.any():
        return None, float("nan")
    best = float(vals[finite].min())
    near = finite & (vals <= best + tie_m)
    dirs = images.directions.reshape(-1, 3)[near]
    mean = dirs.mean(axis=0)
    norm = float(np.linalg.norm(mean))
    if norm < 0.2:  # the rim surrounds the eye: go the nearest-pixel way
        return images.feedback().direction, best
    return mean / norm, best


def passes_through(
    parent: np.ndarray, p: np.ndarray, prev: np.ndarray | None, loop: np.ndarray
) -> bool:
    """The crossing half of the success test: the segment from the effector's parent joint
    to its centre ``p``, or the centre's path from ``prev`` (its place one control step
    earlier), crosses the loop's best-fit polygon."""
    if segment_crosses_loop(parent, p, loop):
        return True
    return prev is not None and segment_crosses_loop(prev, p, loop)


@dataclass
class _Hand:
    """One effector of an :class:`Align` and the opening it goes through."""

    eff: object
    feature: object
    field: object
    inside_faces: np.ndarray | None
    prev_p: np.ndarray | None = None
    false_crossings: int = 0
    centred_steps: int = 0  # control steps steered through the middle (centre_within)
    crossed_at: float | None = None


class Align(Action):
    """``Align(effector, feature)``; with lists of effectors and features, several at once.

    Several effectors (both hands, each into its armhole) are guided together: every
    control step renders each one's feedback and one IK solve moves all of them (a target
    and an orientation term each, the limbs of both and the spine active). An effector
    that has passed through its opening stops there (its limb no longer moves) while the
    others go on; the action is done when all have passed, and fails at the time limit
    naming the ones that had not.
    """

    def start(self, ctx) -> None:
        from planners.cubemap import CubeMapFeedback
        from planners.ik import CollisionFreeIK

        self.actor = ctx.actor(self.param("actor"))
        effectors = param_names(self.param("effector"))
        features = param_names(self.param("feature"))
        insides = param_names(self.param("inside")) or (None,) * len(effectors)
        if not effectors or len(features) != len(effectors) or len(insides) != len(effectors):
            raise ActionFailed(
                f"align: {len(effectors)} effector(s), {len(features)} feature(s) and "
                f"{len(insides)} 'inside' region(s): expected one of each per effector"
            )
        self.feedback_on = bool(self.param("feedback", True))
        self.alpha = float(self.param("step_size_m"))
        self.tie_m = 0.02
        self.deadline = ctx.time + float(self.param("time_limit_s"))
        side = self.param("side")
        t = time.perf_counter()
        self.hands = []
        for name, feature, inside in zip(effectors, features, insides, strict=True):
            self.hands.append(
                _Hand(
                    eff=self.actor.effector(name),
                    feature=ctx.garment.feature(feature),
                    field=geodesic_field(ctx, feature, side),
                    inside_faces=(
                        tube_faces(ctx.garment.faces, ctx.garment.region(inside))
                        if inside
                        else None
                    ),
                )
            )
        self.field_ms = 1000 * (time.perf_counter() - t)
        self.cube = ctx.fields.setdefault("cubemap", CubeMapFeedback(resolution=32))
        tree = self.actor.tree
        self.limbs = {h.eff.name: limb_joints(tree, h.eff.name) for h in self.hands}
        weights = np.ones(tree.n)
        self.spine: list[str] = []
        if any(h.eff.name.endswith("hand") for h in self.hands):
            # The torso may twist and bend to help the hand, but prefers not to (paper 5.1:
            # the reference pose stabilises the joints the task does not need).
            self.spine = spine_joints(tree)
            weights[tree.indices(self.spine)] = 20.0
        self.outward = bool(self.param("outward", False))
        self.centre_within = float(self.param("centre_within", 0.0))
        self.side_ids = np.flatnonzero(ctx.garment.region(side)) if side else None
        self.q_ref = self.actor.q.copy()
        self.ik = CollisionFreeIK(tree, self.actor.pairs, base=self.actor.base, weights=weights)
        self.keepout = ctx.keepout_for(self.actor)  # the head keeps clear of a robot
        self.timing = {"feedback_ms": 0.0, "ik_ms": 0.0, "steps": 0}
        self.record.details = {
            "feedback": self.feedback_on,
            "geodesic_setup_ms": round(self.field_ms, 2),
        }

    def _inside(
        self,
        hand: _Hand,
        parent: np.ndarray,
        p: np.ndarray,
        cloth: np.ndarray,
        prev: np.ndarray | None = None,
    ) -> bool:
        """Whether the ``inside`` region surrounds the effector (always true without one).

        Which point must be surrounded depends on the way through: an effector going
        *into* the tube (a hand through an armhole: the tube lies ahead of it, along its
        path ``prev`` to ``p`` or, without one, its parent-to-centre axis) must have its
        centre inside, not just its wrist (the seam strip around an armhole surrounds a
        wrist whose hand has gone out beside the sleeve: measured, docs/resolution.md); an
        effector coming *out* of the tube's far end (a foot through a leg opening) has
        left it, so its parent joint must be inside. Which way it goes is read from where
        the tube lies from the opening, unless ``through`` says ("in" or "out"): a sleeve
        hanging below its armhole, with the hand rising through the armhole from beside
        it, reads as a way out, and the seam strip surrounds the wrist (measured, the 2k
        robe with ``body_velocity``: docs/resolution.md).
        """
        if hand.inside_faces is None:
            return True
        axis = p - parent
        through = self.param("through", "auto")
        if through == "in":
            point = p
        elif through == "out":
            point = parent
        else:
            way = p - prev if prev is not None and np.linalg.norm(p - prev) > 1e-6 else axis
            tube = cloth[np.unique(hand.inside_faces)].mean(axis=0)
            opening = cloth[hand.feature.vertices].mean(axis=0)
            point = p if (tube - opening) @ way > 0 else parent
        return bool(surrounded(point[None], axis[None], cloth, hand.inside_faces)[0])

    def _going_out(
        self,
        hand: _Hand,
        parent: np.ndarray,
        p: np.ndarray,
        cloth: np.ndarray,
        prev: np.ndarray | None,
    ) -> bool:
        """Whether the effector moves out of the ``side`` region through the opening
        (always true without ``outward``): its path (or, before it has one, its
        parent-to-centre axis) along the loop's normal turned away from the region."""
        if not self.outward:
            return True
        normal = outward_normal(cloth[hand.feature.vertices], cloth[self.side_ids])
        way = p - prev if prev is not None and np.linalg.norm(p - prev) > 1e-6 else p - parent
        return bool(way @ normal > 0)

    def _direction(self, ctx, hand: _Hand, p: np.ndarray, cloth: np.ndarray):
        centroid = cloth[hand.feature.vertices].mean(axis=0)
        straight = centroid - p
        straight /= max(np.linalg.norm(straight), 1e-9)
        if not self.feedback_on:
            return straight, float("nan")
        images = self.cube.render(p, cloth, ctx.garment.faces, hand.field.inner, hand.field.outer)
        d, dist = goal_direction(images, self.tie_m)
        middle = self._middle(hand, p, cloth)
        if middle is not None:
            hand.centred_steps += 1
            return middle, dist
        if d is None:
            return straight, float("nan")
        return d, dist

    def _middle(self, hand: _Hand, p: np.ndarray, cloth: np.ndarray) -> np.ndarray | None:
        """With ``centre_within``: the direction through the opening's middle once the
        effector is that near its centroid (in mean radii), else None."""
        if self.centre_within <= 0:
            return None
        loop = cloth[hand.feature.vertices]
        centroid = loop.mean(axis=0)
        radius = float(np.linalg.norm(loop - centroid, axis=1).mean())
        off = p - centroid
        if np.linalg.norm(off) > self.centre_within * radius:
            return None
        if self.side_ids is not None:
            normal = outward_normal(loop, cloth[self.side_ids])
        else:  # toward the tube behind the opening (checked: one of the two is given)
            normal = -outward_normal(loop, cloth[np.unique(hand.inside_faces)])
        if np.linalg.norm(off - (off @ normal) * normal) <= RIM_SHARE * radius:
            return None
        way = centroid + radius * normal - p
        return way / max(float(np.linalg.norm(way)), 1e-9)

    def update(self, ctx) -> bool:
        from planners.ik import PositionTarget, orientation_goal

        a = self.actor
        cloth = ctx.cloth.positions()
        T = a.fk()
        moving = []  # (hand, p, loop) of the effectors still on their way
        for h in self.hands:
            if h.crossed_at is not None:
                continue
            p = T[h.eff.link, :3, :3] @ h.eff.center + T[h.eff.link, :3, 3]
            parent = T[h.eff.parent_joint_link, :3, 3]
            loop = cloth[h.feature.vertices]
            prev, h.prev_p = h.prev_p, p
            if passes_through(parent, p, prev, loop):
                if self._inside(h, parent, p, cloth, prev) and self._going_out(
                    h, parent, p, cloth, prev
                ):
                    h.crossed_at = ctx.time
                    continue
                h.false_crossings += 1
            moving.append((h, p, loop))
        if not moving:
            self.record.details.update(self._summary())
            return self.finish(ctx)
        if ctx.time >= self.deadline:
            self.record.details.update(self._summary())
            reason = f"time limit {self.param('time_limit_s')} s reached"
            if len(self.hands) > 1:
                reason += " (not through: " + ", ".join(h.eff.name for h, _, _ in moving) + ")"
            return self.finish(ctx, "failed", reason)
        t0 = time.perf_counter()
        steered = []
        for h, p, loop in moving:
            d, dist = self._direction(ctx, h, p, cloth)
            steered.append((h, p, loop, d, dist, p + self.alpha * d))  # Eq. 2
        t1 = time.perf_counter()
        active = [j for h, *_ in steered for j in self.limbs[h.eff.name]] + self.spine
        res = self.ik.solve(
            a.q,
            active,
            [PositionTarget(h.eff.link, h.eff.center, tg, weight=1e4) for h, *_, tg in steered],
            q_ref=self.q_ref,
            directions=[
                orientation_goal(h.eff.link, h.eff.center, h.eff.tip, d, 0.05)
                for h, _, _, d, _, _ in steered
            ],
            dt=ctx.control_dt,
            obstacles=self.keepout,
        )
        t2 = time.perf_counter()
        a.command(res.q)
        self.timing["feedback_ms"] += 1000 * (t1 - t0)
        self.timing["ik_ms"] += 1000 * (t2 - t1)
        self.timing["steps"] += 1
        for h, p, loop, d, dist, target in steered:
            step = {
                "t": round(ctx.time, 4),
                "target": np.round(target, 4).tolist(),
                "direction": np.round(d, 4).tolist(),
                "geodesic_distance_m": None if np.isnan(dist) else round(dist, 4),
                "distance_to_feature_m": round(float(np.linalg.norm(loop.mean(axis=0) - p)), 4),
            }
            if len(self.hands) > 1:
                step["effector"] = h.eff.name
            self.record.steps.append(step)
        return False

    def _summary(self) -> dict:
        n = max(self.timing["steps"], 1)
        out = {
            "control_steps": self.timing["steps"],
            "crossings_outside": sum(h.false_crossings for h in self.hands),
            "centred_steps": sum(h.centred_steps for h in self.hands),
            "feedback_ms_per_step": round(self.timing["feedback_ms"] / n, 3),
            "ik_ms_per_step": round(self.timing["ik_ms"] / n, 3),
        }
        if len(self.hands) > 1:
            out["through_at_s"] = {
                h.eff.name: None if h.crossed_at is None else round(h.crossed_at, 4)
                for h in self.hands
            }
        return out


ACTION = Align
