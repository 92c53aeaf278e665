"""What a helper's hands do between its own actions: keep hold on the person, or withdraw.

A helper is a kinematic character with no reference motion of its own, so between its
actions it would stand still: a hand that has pulled a sleeve up to the person's shoulder
(Drag) stays where the shoulder was while the person moves on, and the person's head and
neck then move into it (measured on the robe-assisted run at 2124 triangles before this
module: 5 cm inside while holding, 9 cm after letting go, and 11.4 cm once the helper
leaned into its other Drag with the free hand still by the head).
Two behaviours fill those gaps, each a :class:`Follower` in ``ctx.followers``:

- :class:`HoldOn` (a helper's Drag with ``follow``): the hand keeps to the Drag's last
  node (:func:`planners.drag.path_nodes` recomputed at the person's pose each step, just
  off the limb's surface), so the hold moves with the shoulder, until it is released.
- :class:`Withdraw` (a helper's Release with ``retreat_m``): once the hand has let go it
  lifts off the cloth and draws back toward the helper, at a hand speed of
  :data:`WITHDRAW_SPEED_MPS`, while the person goes on with the queue.

Each control step in which the running action does not command the helper,
:func:`step_followers` solves one collision-free IK step (Eq. 1, the helper's own sphere
pairs, its joint-speed limits over the step: Eq. 4) toward the followers' targets, in
those hands' arms only (the helper's other hands stay put). Robots do not follow this way:
their motions are planned paths under the tool-speed cap and the person's keep-out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# A withdrawing hand moves at most this fast (m/s): unhurried, as a helper's hand would.
WITHDRAW_SPEED_MPS = 0.3
# It first lifts this far straight up off the cloth it lay on (m), rather than sliding
# across it (and pulling the garment with it), then draws back toward the helper and
# this far down (m): a hand withdrawn level with the shoulder stays by the person's
# head, where the helper's next lean (the other side's Drag) swings it in (measured: 0.8
# cm from the head, the coarse robe).
WITHDRAW_LIFT_M = 0.05
WITHDRAW_DROP_M = 0.1
# A withdrawal ends within this distance of its goal (m), or when the hand stops moving
# (out of the arm's reach).
WITHDRAW_DONE_M = 0.01
# Weight (per m^2) of a follower's target in the IK step: a soft pull, so that a target
# out of reach in one step (speed limits) still moves the hand toward it.
FOLLOW_WEIGHT = 1e4


@dataclass
class Follower:
    """One helper hand's between-actions behaviour; ``log`` (an action record's details)
    receives its summary."""

    actor: str
    effector: str
    log: dict = field(default_factory=dict)

    def target(self, ctx, hand: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def observe(self, ctx, hand: np.ndarray, target: np.ndarray) -> bool:
        """Record this step's outcome; True when the follower is done."""
        return False


@dataclass
class HoldOn(Follower):
    """Keep the hand at the node just off ``body``'s parent joint on the person."""

    body: str = ""
    offset_m: float = 0.02
    steps: int = 0
    worst_lag: float = 0.0

    def target(self, ctx, hand):
        from planners.drag import path_nodes

        person = ctx.actor("human")
        q = person.q if person.target is None else person.target  # where it will be
        return path_nodes(person, [self.body], self.offset_m, q=q)[-1]

    def observe(self, ctx, hand, target):
        self.steps += 1
        self.worst_lag = max(self.worst_lag, float(np.linalg.norm(hand - target)))
        self.log["held_on_s"] = round(self.steps * ctx.control_dt, 3)
        self.log["held_on_max_lag_m"] = round(self.worst_lag, 4)
        return False


@dataclass
class Withdraw(Follower):
    """Move the hand through ``waypoints`` at :data:`WITHDRAW_SPEED_MPS`, then stop."""

    waypoints: list = field(default_factory=list)
    steps: int = 0
    stalled: int = 0
    last: np.ndarray | None = None

    def target(self, ctx, hand):
        step = WITHDRAW_SPEED_MPS * ctx.control_dt
        while len(self.waypoints) > 1 and np.linalg.norm(self.waypoints[0] - hand) <= step:
            self.waypoints.pop(0)
        d = self.waypoints[0] - hand
        n = float(np.linalg.norm(d))
        return self.waypoints[0] if n <= step else hand + d * (step / n)

    def observe(self, ctx, hand, target):
        self.steps += 1
        left = float(np.linalg.norm(self.waypoints[-1] - hand))
        moved = np.inf if self.last is None else float(np.linalg.norm(hand - self.last))
        self.stalled = self.stalled + 1 if moved < 1e-4 else 0
        self.last = hand
        done = left <= WITHDRAW_DONE_M or self.stalled >= 5
        if done:
            self.log.setdefault("withdrawal", {})[self.effector] = {
                "seconds": round(self.steps * ctx.control_dt, 3),
                "short_of_goal_m": round(left, 4),
            }
        return done


def withdraw_path(helper, person, hand: np.ndarray, distance: float) -> list[np.ndarray]:
    """From ``hand``: :data:`WITHDRAW_LIFT_M` up, then ``distance`` back (horizontally from
    the person's torso toward the helper's) and :data:`WITHDRAW_DROP_M` down."""
    from planners.limbs import torso_position

    back = torso_position(helper.tree, helper.fk()) - torso_position(person.tree, person.fk())
    back[2] = 0.0
    n = float(np.linalg.norm(back))
    back = back / n if n > 1e-9 else np.array([-1.0, 0.0, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    lifted = hand + WITHDRAW_LIFT_M * up
    return [lifted, lifted + distance * back - (WITHDRAW_LIFT_M + WITHDRAW_DROP_M) * up]


def step_followers(ctx) -> None:
    """Command this control step for every helper with followers that the running action
    does not move (see the module's docstring); drop the followers that are done."""
    from planners.ik import CollisionFreeIK, PositionTarget
    from planners.limbs import limb_joints

    by_actor: dict[str, list] = {}
    for f in ctx.followers.values():
        by_actor.setdefault(f.actor, []).append(f)
    for name, followers in by_actor.items():
        a = ctx.actor(name)
        if a.target is not None:  # the running action moves it
            continue
        # Each hand's own arm: the spine stays, so the helper's other hands (holding cloth
        # or not) stay where they are.
        active = [j for f in followers for j in limb_joints(a.tree, f.effector)]
        targets = []
        for f in followers:
            eff = a.effector(f.effector)
            goal = f.target(ctx, a.effector_position(f.effector))
            targets.append(PositionTarget(eff.link, eff.center, goal, weight=FOLLOW_WEIGHT))
        res = CollisionFreeIK(a.tree, a.pairs, base=a.base).solve(
            a.q, active, targets, dt=ctx.control_dt
        )
        if res.max_penetration <= 1e-3:
            a.command(res.q)
        q_end = a.q if a.target is None else a.target
        for f, t in zip(followers, targets, strict=True):
            if f.observe(ctx, a.effector_position(f.effector, q_end), t.target):
                del ctx.followers[(f.actor, f.effector)]
