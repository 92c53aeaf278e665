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

With ``feedback = false`` (the paper's ablation) ``d`` points straight at the feature's
centroid. A time limit ends a failed alignment with a recorded failure.
"""

from __future__ import annotations

import time

import numpy as np

from planners.action import Action
from planners.geometry import outward_normal, segment_crosses_loop, surrounded, tube_faces
from planners.limbs import limb_joints, spine_joints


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


class Align(Action):
    """``Align(effector, feature)``."""

    def start(self, ctx) -> None:
        from planners.cubemap import CubeMapFeedback
        from planners.ik import CollisionFreeIK

        self.actor = ctx.actor(self.param("actor"))
        self.eff = self.actor.effector(self.param("effector"))
        self.feature = ctx.garment.feature(self.param("feature"))
        self.feedback_on = bool(self.param("feedback", True))
        self.alpha = float(self.param("step_size_m"))
        self.tie_m = 0.02
        self.deadline = ctx.time + float(self.param("time_limit_s"))
        t = time.perf_counter()
        self.field = geodesic_field(ctx, self.param("feature"), self.param("side"))
        self.field_ms = 1000 * (time.perf_counter() - t)
        self.cube = ctx.fields.setdefault("cubemap", CubeMapFeedback(resolution=32))
        tree = self.actor.tree
        self.active = limb_joints(tree, self.eff.name)
        weights = np.ones(tree.n)
        if self.eff.name.endswith("hand"):
            # The torso may twist and bend to help the hand, but prefers not to (paper 5.1:
            # the reference pose stabilises the joints the task does not need).
            spine = spine_joints(tree)
            self.active += spine
            weights[tree.indices(spine)] = 20.0
        self.outward = bool(self.param("outward", False))
        side = self.param("side")
        self.side_ids = np.flatnonzero(ctx.garment.region(side)) if side else None
        inside = self.param("inside")
        self.inside_faces = (
            tube_faces(ctx.garment.faces, ctx.garment.region(inside)) if inside else None
        )
        self.false_crossings = 0
        self.prev_p: np.ndarray | None = None
        self.q_ref = self.actor.q.copy()
        self.ik = CollisionFreeIK(tree, self.actor.pairs, base=self.actor.base, weights=weights)
        self.keepout = ctx.keepout_for(self.actor)  # the head keeps clear of a robot
        self.timing = {"feedback_ms": 0.0, "ik_ms": 0.0, "steps": 0}
        self.record.details = {
            "feedback": self.feedback_on,
            "geodesic_setup_ms": round(self.field_ms, 2),
        }

    def _inside(
        self, parent: np.ndarray, p: np.ndarray, cloth: np.ndarray, prev: np.ndarray | None = None
    ) -> bool:
        """Whether the ``inside`` region surrounds the effector (always true without one).

        Which point must be surrounded depends on the way through: an effector going
        *into* the tube (a hand through an armhole: the tube lies ahead of it, along its
        path ``prev`` to ``p`` or, without one, its parent-to-centre axis) must have its
        centre inside, not just its wrist (the seam strip around an armhole surrounds a
        wrist whose hand has gone out beside the sleeve: measured, docs/resolution.md); an
        effector coming *out* of the tube's far end (a foot through a leg opening) has
        left it, so its parent joint must be inside.
        """
        if self.inside_faces is None:
            return True
        axis = p - parent
        way = p - prev if prev is not None and np.linalg.norm(p - prev) > 1e-6 else axis
        tube = cloth[np.unique(self.inside_faces)].mean(axis=0)
        opening = cloth[self.feature.vertices].mean(axis=0)
        point = p if (tube - opening) @ way > 0 else parent
        return bool(surrounded(point[None], axis[None], cloth, self.inside_faces)[0])

    def _going_out(
        self, parent: np.ndarray, p: np.ndarray, cloth: np.ndarray, prev: np.ndarray | None
    ) -> bool:
        """Whether the effector moves out of the ``side`` region through the opening
        (always true without ``outward``): its path (or, before it has one, its
        parent-to-centre axis) along the loop's normal turned away from the region."""
        if not self.outward:
            return True
        normal = outward_normal(cloth[self.feature.vertices], cloth[self.side_ids])
        way = p - prev if prev is not None and np.linalg.norm(p - prev) > 1e-6 else p - parent
        return bool(way @ normal > 0)

    def _direction(self, ctx, p: np.ndarray, cloth: np.ndarray):
        centroid = cloth[self.feature.vertices].mean(axis=0)
        straight = centroid - p
        straight /= max(np.linalg.norm(straight), 1e-9)
        if not self.feedback_on:
            return straight, float("nan")
        images = self.cube.render(p, cloth, ctx.garment.faces, self.field.inner, self.field.outer)
        d, dist = goal_direction(images, self.tie_m)
        if d is None:
            return straight, float("nan")
        return d, dist

    def update(self, ctx) -> bool:
        from planners.ik import PositionTarget, orientation_goal

        a = self.actor
        cloth = ctx.cloth.positions()
        T = a.fk()
        p = T[self.eff.link, :3, :3] @ self.eff.center + T[self.eff.link, :3, 3]
        parent = T[self.eff.parent_joint_link, :3, 3]
        loop = cloth[self.feature.vertices]
        prev, self.prev_p = self.prev_p, p
        if passes_through(parent, p, prev, loop):
            if self._inside(parent, p, cloth, prev) and self._going_out(parent, p, cloth, prev):
                self.record.details.update(self._summary())
                return self.finish(ctx)
            self.false_crossings += 1
        if ctx.time >= self.deadline:
            self.record.details.update(self._summary())
            return self.finish(ctx, "failed", f"time limit {self.param('time_limit_s')} s reached")
        t0 = time.perf_counter()
        d, dist = self._direction(ctx, p, cloth)
        t1 = time.perf_counter()
        target = p + self.alpha * d  # Eq. 2
        res = self.ik.solve(
            a.q,
            self.active,
            [PositionTarget(self.eff.link, self.eff.center, target, weight=1e4)],
            q_ref=self.q_ref,
            directions=[orientation_goal(self.eff.link, self.eff.center, self.eff.tip, d, 0.05)],
            dt=ctx.control_dt,
            obstacles=self.keepout,
        )
        t2 = time.perf_counter()
        a.command(res.q)
        self.timing["feedback_ms"] += 1000 * (t1 - t0)
        self.timing["ik_ms"] += 1000 * (t2 - t1)
        self.timing["steps"] += 1
        self.record.steps.append(
            {
                "t": round(ctx.time, 4),
                "target": np.round(target, 4).tolist(),
                "direction": np.round(d, 4).tolist(),
                "geodesic_distance_m": None if np.isnan(dist) else round(dist, 4),
                "distance_to_feature_m": round(float(np.linalg.norm(loop.mean(axis=0) - p)), 4),
            }
        )
        return False

    def _summary(self) -> dict:
        n = max(self.timing["steps"], 1)
        return {
            "control_steps": self.timing["steps"],
            "crossings_outside": self.false_crossings,
            "feedback_ms_per_step": round(self.timing["feedback_ms"] / n, 3),
            "ik_ms_per_step": round(self.timing["ik_ms"] / n, 3),
        }


ACTION = Align
