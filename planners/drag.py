"""Drag: one end effector drags the cloth along a list of body parts (paper 5.2).

Path nodes are the parent joints of the named segments of the person being dressed,
offset just off the limb's surface (by the limb's radius plus ``offset_m``, away from
the torso), so that the begin and end states of each RRT leg are collision-free. Each
node gives one IK keyframe of the dragging arm (with ``from_nearest``, only the nodes
still ahead of where the dragging hand already is: see :func:`remaining_nodes`); RRT with
shortcutting and smoothing joins them. The dragging actor may be the person (the paper's jacket: the right hand
drags the collar up the left arm) or the assistant (a helper or robot pulling the
sleeve up the person's arm, the robotics form of assisted dressing).
"""

from __future__ import annotations

import numpy as np

from planners.limbs import densify, holding_still, plan_through, reaching_joints, torso_position
from planners.traversal import FollowPath, solve_keyframe


def path_nodes(actor, bodies, offset: float, q: np.ndarray | None = None) -> list[np.ndarray]:
    """World points just off the surface at each segment's parent joint (at pose ``q``,
    the actor's current pose by default)."""
    tree = actor.tree
    T = actor.fk(q)
    torso = torso_position(tree, T)
    nodes = []
    for body in bodies:
        first = min(i for i, b in enumerate(tree.bodies) if b == body)
        link = tree.body_link(body)
        joint = T[first, :3, 3]
        caps = tree.links[link].capsules
        radius = caps[0].radius if caps else 0.04
        axis = (
            T[link, :3, :3] @ (np.array(caps[0].b) - np.array(caps[0].a)) if caps else np.zeros(3)
        )
        axis = axis / max(np.linalg.norm(axis), 1e-9)
        away = joint - torso
        away = away - (away @ axis) * axis
        away[2] = max(away[2], 0.0) + 0.3 * np.linalg.norm(away)  # a little over the top
        away /= max(np.linalg.norm(away), 1e-9)
        nodes.append(joint + (radius + offset) * away)
    return nodes


def remaining_nodes(nodes: list[np.ndarray], start: np.ndarray, reached_m: float = 0.03):
    """The part of the node path still ahead of ``start``.

    ``start`` (where the dragging hand is) is projected onto the polyline of ``nodes``;
    the nodes before that projection are dropped, so that a drag that begins part-way up
    the limb (a helper holding the sleeve above the elbow) carries on toward the last
    node instead of first pulling the cloth back down to the first one. A node within
    ``reached_m`` of ``start`` counts as reached. The last node is always kept.
    """
    pts = np.asarray(nodes, dtype=float)
    if len(pts) < 2:
        return list(pts)
    best, best_seg = np.inf, 0
    for i in range(len(pts) - 1):
        a, b = pts[i], pts[i + 1]
        ab = b - a
        t = np.clip((start - a) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0)
        d = np.linalg.norm(a + t * ab - start)
        if d < best:
            best, best_seg = d, i
    ahead = list(pts[best_seg + 1 :])
    if len(ahead) > 1 and np.linalg.norm(ahead[0] - start) < reached_m:
        ahead = ahead[1:]
    return ahead


# A robot's last drag keyframe (where it waits while the person moves on) keeps clear of
# the person's reference motion this far ahead (s): a hanger clamp parked beside the neck
# ended up 10 cm inside the head once the person's next Track and Align moved it there.
PARK_LOOKAHEAD_S = 3.0
# ... and stops at most this far short of that node (m), or the drag fails.
PARK_SHORT_LIMIT_M = 0.15

# With another hand holding cloth, IK keyframes at most this far apart along the path:
# the held hand is pinned at keyframes and drifts little between them.
HOLD_STEP_M = 0.08


def held_drift(actor, path, holds) -> float:
    """Largest distance a held hand strays from its pin along ``path`` (m)."""
    worst = 0.0
    for q in path.poses:
        T = actor.fk(q)
        for h in holds:
            p = T[h.link, :3, :3] @ h.point + T[h.link, :3, 3]
            worst = max(worst, float(np.linalg.norm(p - h.target)))
    return round(worst, 4)


def _robot_keyframe(a, active, eff, node, holds, obstacles, may_stop_short=False):
    """The keyframe that puts ``eff`` at ``node``, and whether ``holds`` were kept.

    A person's keyframe must meet its targets. A robot's holds are soft pulls on the
    other clamps of its tool: where they make the node unreachable (a hanger's far end
    near the head), the node comes first. Where even that fails and ``may_stop_short``
    (the last node, checked against the person's upcoming poses), the robot stops as near
    the node as it can while keeping clear, at most :data:`PARK_SHORT_LIMIT_M` short.
    """
    from planners.ik import PositionTarget

    goal = PositionTarget(eff.link, eff.center, node)
    try:
        return solve_keyframe(a, active, [goal, *holds], obstacles=obstacles), True
    except RuntimeError:
        if not a.is_robot or not (holds or may_stop_short):
            raise
    if holds:
        try:
            return solve_keyframe(a, active, [goal], obstacles=obstacles), False
        except RuntimeError:
            if not may_stop_short:
                raise
    q = solve_keyframe(a, active, [goal], exact=False, obstacles=obstacles)
    short = float(np.linalg.norm(a.effector_position(eff.name, q) - node))
    if short > PARK_SHORT_LIMIT_M:
        raise RuntimeError(
            f"no keyframe at the drag node {np.round(node, 3).tolist()} that keeps clear of "
            f"the person: the nearest stops {100 * short:.0f} cm short "
            f"(limit {100 * PARK_SHORT_LIMIT_M:.0f} cm)"
        )
    return q, not holds


class Drag(FollowPath):
    """``Drag(effector, {B_i})``; a helper's with ``follow`` then keeps hold on the person
    (:class:`planners.follow.HoldOn` at the last node) until it releases."""

    def start(self, ctx) -> None:
        ctx.followers.pop((self.param("actor"), self.param("effector")), None)  # moves anew
        super().start(ctx)

    def update(self, ctx) -> bool:
        done = super().update(ctx)
        if done and self.param("follow") and self.record.status == "done":
            from planners.follow import HoldOn

            key = (self.param("actor"), self.param("effector"))
            ctx.followers[key] = HoldOn(
                *key,
                log=self.record.details,
                body=self.param("along")[-1],
                offset_m=float(self.param("offset_m")),
            )
        return done

    def plan(self, ctx):
        a = ctx.actor(self.param("actor"))
        eff = a.effector(self.param("effector"))
        hand = a.effector_position(eff.name)
        person = ctx.actor("human")
        offset = float(self.param("offset_m"))
        nodes = path_nodes(person, self.param("along"), offset)
        ahead = float(self.param("end_ahead_s") or 0.0)
        if ahead > 0.0 and person.motion is not None:
            # The drag ends where the last segment's joint will be once the person's
            # reference has moved on that long: the dragger waits there while the person
            # straightens up (a node beside the shoulder of a leaning person is beside the
            # neck of the same person standing).
            later = person.motion.at(person.clock + ahead)
            nodes[-1] = path_nodes(person, self.param("along")[-1:], offset, q=later)[-1]
        if self.param("from_nearest"):
            nodes = remaining_nodes(nodes, hand)
        active = reaching_joints(a, eff.name)
        still, holds = holding_still(ctx, a, eff.name, active)
        active = active + still
        waypoints = densify(nodes, hand, HOLD_STEP_M) if holds else nodes
        # A robot keeps clear of the person, but for the limb it follows.
        along = tuple(self.param("along"))
        obstacles = ctx.obstacles_for(a, free_near=hand, free_bodies=along)
        # Where it stops it stays while the person moves on: that pose also keeps clear of
        # where the person's reference motion goes next.
        parked = ctx.obstacles_for(
            a,
            free_near=hand,
            free_bodies=along,
            lookahead_s=max(PARK_LOOKAHEAD_S, ctx.robot_lookahead_s),
        )
        keys = []
        saved = a.q.copy()
        dropped, short = 0, 0.0
        try:
            for k, node in enumerate(waypoints):
                last = k == len(waypoints) - 1
                obs = parked if last else obstacles
                q, held = _robot_keyframe(a, active, eff, node, holds, obs, may_stop_short=last)
                if last and a.is_robot:
                    short = float(np.linalg.norm(a.effector_position(eff.name, q) - node))
                dropped += not held
                keys.append(q)
                a.q = q  # warm-start the next keyframe from this one
        finally:
            a.q = saved  # planning never moves the actor, even when it fails
        path, methods = plan_through(
            a, keys, active, ctx.rng, float(self.param("duration_s")), obstacles=obstacles
        )
        self.record.details = {
            "nodes_ahead": len(nodes),
            "holding_still": [np.round(h.target, 3).tolist() for h in holds],
            "held_drift_m": held_drift(a, path, holds),
            "holds_dropped_at_nodes": dropped,
            "stopped_short_of_last_node_m": round(short, 4),
            "nodes": [np.round(n, 3).tolist() for n in nodes],
            "legs": methods,
        }
        return a, path


ACTION = Drag
