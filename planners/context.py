"""What the primitive actions see: actors, the cloth, the garment, the clock and records.

An :class:`Actor` is one kinematic character or robot in the world: its kinematic tree,
its body in the simulator, its current pose, its reference motion and that motion's
clock (which advances only while the actor tracks it, so that an assistant waits while
the person aligns). Actions command poses through :meth:`Actor.command`; the runner
moves the simulated bodies there over the next control step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Effector:
    """An end effector: a point and a tip on one link (link frame), and the joint above it."""

    name: str
    link: int
    center: np.ndarray
    tip: np.ndarray
    parent_joint_link: int


@dataclass
class Actor:
    """One kinematic body that actions move.

    Attributes:
        name: ``human`` or ``assistant``.
        tree: its kinematic tree.
        body: its simulator body (``sim.world.KinematicBody``).
        base: 4x4 pose of the tree's base in the world.
        q: current joint positions.
        motion: its reference motion (``humans.motion.ReferenceMotion``) or None.
        clock: reference-motion time reached so far.
        effectors: named end effectors.
        pairs: sphere pairs for the non-penetration constraints (Eq. 1).
        model: the human or robot model object.
    """

    name: str
    tree: Any
    body: Any
    base: np.ndarray
    q: np.ndarray
    motion: Any = None
    clock: float = 0.0
    effectors: dict[str, Effector] = field(default_factory=dict)
    pairs: np.ndarray | None = None
    model: Any = None
    target: np.ndarray | None = None

    @property
    def is_robot(self) -> bool:
        """A robot arm (its model has a payload), not a person."""
        return getattr(self.model, "payload_kg", None) is not None

    def command(self, q: np.ndarray) -> None:
        """Ask for pose ``q`` at the end of this control step (clamped to the limits)."""
        self.target = self.tree.clamp(np.asarray(q, dtype=float))

    def effector(self, name: str) -> Effector:
        try:
            return self.effectors[name]
        except KeyError:
            raise KeyError(
                f"{self.name} has no end effector {name!r}; "
                f"expected one of: {', '.join(self.effectors)}"
            ) from None

    def fk(self, q: np.ndarray | None = None) -> np.ndarray:
        return self.tree.fk(self.q if q is None else q, self.base)

    def effector_position(self, name: str, q: np.ndarray | None = None) -> np.ndarray:
        e = self.effector(name)
        T = self.fk(q)[e.link]
        return T[:3, :3] @ e.center + T[:3, 3]


@dataclass
class ActionRecord:
    """What one action did, for the run's outputs."""

    index: int
    type: str
    description: str
    start_time: float
    end_time: float | None = None
    status: str = "running"  # running | done | failed
    reason: str = ""
    details: dict = field(default_factory=dict)
    steps: list[dict] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            "index": self.index,
            "type": self.type,
            "description": self.description,
            "start_time_s": round(self.start_time, 4),
            "end_time_s": None if self.end_time is None else round(self.end_time, 4),
            "status": self.status,
            "reason": self.reason,
            "details": self.details,
            "steps": self.steps,
        }


# How far a robot's collision spheres keep from the person's in planning (m).
ROBOT_CLEARANCE_M = 0.02
# Spacing of the reference poses a robot's lookahead keeps clear of (s).
LOOKAHEAD_STEP_S = 0.25


@dataclass
class DressingContext:
    """Everything an action may read or change.

    Attributes:
        world: the ``sim.world.World``.
        garment: the garment as placed in the world at the start (rest shape).
        actors: by name.
        control_dt: seconds per control step.
        time: simulated time (s).
        rng: the run's seeded random generator (RRT, shortcutting).
        grips: live grips by ``(actor, effector)``.
        fields: cached per-feature data (geodesic fields) that actions share.
        followers: what a helper's hands do between its own actions, by
            ``(actor, effector)`` (``planners.follow``: keep hold on the person, withdraw).
    """

    world: Any
    garment: Any
    actors: dict[str, Actor]
    control_dt: float
    rng: np.random.Generator
    time: float = 0.0
    grips: dict[tuple[str, str], Any] = field(default_factory=dict)
    fields: dict[str, Any] = field(default_factory=dict)
    followers: dict[tuple[str, str], Any] = field(default_factory=dict)
    # A robot's plans keep clear of the other actors' reference poses this far ahead (s).
    robot_lookahead_s: float = 0.0

    @property
    def cloth(self):
        return self.world.cloth

    def actor(self, name: str) -> Actor:
        try:
            return self.actors[name]
        except KeyError:
            raise KeyError(
                f"no actor {name!r} in this scenario; expected one of: {', '.join(self.actors)}"
            ) from None

    def keepout_for(self, actor: Actor, bodies: tuple[str, ...] = ("head", "neck")):
        """A robot assistant's collision spheres as obstacles for the person's ``bodies``.

        The person's feedback motions (Align, Stretch) are not known ahead, so a robot
        parked beside them cannot plan clear of them (measured: the shipped UR5e scenario's
        right Align brought the head 2.4 cm into the parked arm). The person keeps their
        head and neck ``ROBOT_CLEARANCE_M`` clear of the robot as a person would; their
        hands and arms still reach into the cloth it holds. ``None`` for an actor that is
        not the person, or without a robot.
        """
        robots = [o for o in self.actors.values() if o is not actor and o.is_robot]
        if actor.is_robot or actor.name != "human" or not robots:
            return None
        from planners.ik import SphereObstacles

        c = np.concatenate([r.tree.sphere_centers(r.fk()) for r in robots])
        r = np.concatenate([r.tree.sphere_radius + ROBOT_CLEARANCE_M for r in robots])
        owner = np.array(actor.tree.bodies)[actor.tree.sphere_link]
        return SphereObstacles(c, r, movers=np.flatnonzero(np.isin(owner, bodies)))

    def obstacles_for(
        self,
        actor: Actor,
        margin: float = ROBOT_CLEARANCE_M,
        free_near: np.ndarray | None = None,
        free_radius: float = 0.15,
        free_bodies: tuple[str, ...] = (),
        lookahead_s: float | None = None,
    ):
        """The other actors' collision spheres where they are now, as obstacles for a robot.

        With ``lookahead_s`` above 0 (default: the scenario's ``robot_lookahead_s``), also
        where their reference motions take them over that many seconds from their clocks
        (every ``LOOKAHEAD_STEP_S``): a robot parked where the person is about to move
        would otherwise be walked into (a hanger clamp parked by the neck came within 2.6
        cm of the head once the person's Track turned it).

        A robot's planned motions (IK keyframes and RRT legs) must keep every one of its
        spheres ``margin`` metres clear of the person's. Spheres within ``free_radius`` of
        ``free_near`` (where the robot's gripper is when the motion is planned) are left
        out: a gripper holding a sleeve open around the person's arm is where the arm goes
        by design, and it moves off along the arm from there. The spheres of the person's
        ``free_bodies`` are left out too: a gripper that pulls a sleeve along an arm
        follows that arm closely by design (the person's other parts, the head first,
        stay obstacles). People (the dressing
        character, a helper) are planned without: they touch cloth and each other as
        people do (but the person's head keeps clear of a robot: :meth:`keepout_for`).
        Returns ``None`` for an actor that is not a robot arm.
        """
        if not actor.is_robot:
            return None
        from planners.ik import SphereObstacles

        ahead = self.robot_lookahead_s if lookahead_s is None else lookahead_s
        centers, radii = [], []
        for other in self.actors.values():
            if other is actor:
                continue
            poses = [other.q]
            if ahead > 0.0 and other.motion is not None:
                steps = np.arange(LOOKAHEAD_STEP_S, ahead + 1e-9, LOOKAHEAD_STEP_S)
                poses += [other.motion.at(other.clock + s) for s in steps]
            c = np.concatenate([other.tree.sphere_centers(other.fk(q)) for q in poses])
            r = np.tile(other.tree.sphere_radius + margin, len(poses))
            if free_bodies and other.name == "human":
                owner = np.tile(np.array(other.tree.bodies)[other.tree.sphere_link], len(poses))
                keep = ~np.isin(owner, list(free_bodies))
                c, r = c[keep], r[keep]
            if free_near is not None:
                keep = np.linalg.norm(c - free_near, axis=1) - r > free_radius
                c, r = c[keep], r[keep]
            centers.append(c)
            radii.append(r)
        if not centers:
            return None
        return SphereObstacles(np.concatenate(centers), np.concatenate(radii))
