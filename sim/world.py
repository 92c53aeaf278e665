"""The PyBullet world: one client, a deformable world, kinematic bodies and cloth.

This module (with :mod:`sim.render`) is the only place that talks to PyBullet. Planners
and the runner receive a :class:`World` and use its named read-outs; they never see a
client id.
"""

from __future__ import annotations

import contextlib
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from sim.contact import capsule_penetration
from sim.garment import Garment, obj_text, validate_mesh
from sim.materials import GripYield, Material


class SimulationBlowUp(RuntimeError):
    """The cloth simulation became unphysical (NaN, flying vertices, deep penetration)."""


@dataclass(frozen=True)
class CapsuleSpec:
    """A capsule on a body link (link -1: the base), link-frame end points (m)."""

    link: int
    a: tuple[float, float, float]
    b: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class BlowUpLimits:
    """When a simulation counts as blown up."""

    max_speed: float = 25.0  # m/s, any vertex
    max_distance: float = 6.0  # m from the world origin
    deep_penetration: float = 0.03  # m inside a body capsule
    max_deep_fraction: float = 0.05  # of vertices deeper than ``deep_penetration``


# Joint motor force (N or N m) that holds a kinematic body's joints at their commanded
# velocities inside a step (``World.body_velocity``): far above what cloth pushes with.
KINEMATIC_FORCE = 1e5


class KinematicBody:
    """A multibody driven kinematically: joint positions *and* velocities every step.

    Joint vectors and link indices are in the caller's order (``joint_order``, the URDF's
    joint names): PyBullet numbers the joints of a tree depth-first, which differs from
    the order of a URDF whose limbs are interleaved, so every access goes through a map.
    """

    def __init__(
        self,
        world: World,
        uid: int,
        name: str,
        capsules: list[CapsuleSpec],
        joint_order: tuple[str, ...] | None = None,
    ) -> None:
        self._world = world
        self.uid = uid
        self.name = name
        self.capsules = capsules
        c = world.client
        self.n_joints = pb.getNumJoints(uid, physicsClientId=c)
        pb_names = [
            pb.getJointInfo(uid, j, physicsClientId=c)[1].decode() for j in range(self.n_joints)
        ]
        self.joint_names = tuple(joint_order) if joint_order is not None else tuple(pb_names)
        missing = set(self.joint_names) ^ set(pb_names)
        if missing:
            raise ValueError(f"{name}: URDF joints and joint_order differ: {sorted(missing)}")
        self._pb = np.array([pb_names.index(n) for n in self.joint_names], dtype=int)
        self._pb_list = self._pb.tolist()  # for the velocity motors (World.body_velocity)
        self._motor_forces = [KINEMATIC_FORCE] * self.n_joints
        self.q = np.zeros(self.n_joints)

    def set_state(self, q: np.ndarray, qdot: np.ndarray | None = None) -> None:
        """Teleport to ``q`` with velocity ``qdot`` (keeps cloth contact stable)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n_joints,):
            raise ValueError(
                f"{self.name}: expected {self.n_joints} joint positions, got {q.shape}"
            )
        qdot = np.zeros_like(q) if qdot is None else np.asarray(qdot, dtype=float)
        c = self._world.client
        for j, pj in enumerate(self._pb):
            pb.resetJointState(self.uid, int(pj), q[j], qdot[j], physicsClientId=c)
        if self._world.body_velocity and self.n_joints:
            # PyBullet drives every joint with a velocity motor toward 0 by default, which
            # stops the links inside the step: the cloth then meets bodies that stand still.
            # Hold each joint at its commanded velocity instead.
            pb.setJointMotorControlArray(
                self.uid,
                self._pb_list,
                pb.VELOCITY_CONTROL,
                targetVelocities=qdot.tolist(),
                forces=self._motor_forces,
                physicsClientId=c,
            )
        self.q = q.copy()

    def pb_link(self, link: int) -> int:
        """PyBullet's index of ``link`` (ours, in ``joint_order``; -1: the base)."""
        return int(self._pb[link]) if link >= 0 else -1

    def set_friction(self, link: int, coefficient: float) -> None:
        """The surface friction of ``link`` (ours; -1: the base). PyBullet gives every link
        0.5, and a cloth node touching it slides with the cloth's ``frictionCoeff`` times
        this (Bullet's deformable contact multiplies the two)."""
        pb.changeDynamics(
            self.uid,
            self.pb_link(link),
            lateralFriction=float(coefficient),
            physicsClientId=self._world.client,
        )

    def friction(self, link: int) -> float:
        """The surface friction of ``link`` (see :meth:`set_friction`)."""
        info = pb.getDynamicsInfo(self.uid, self.pb_link(link), physicsClientId=self._world.client)
        return float(info[1])

    def link_state(self, link: int):
        """Position, quaternion, linear and angular velocity of ``link`` (-1: the base)."""
        c = self._world.client
        if link < 0:
            pos, orn = pb.getBasePositionAndOrientation(self.uid, physicsClientId=c)
            lin, ang = pb.getBaseVelocity(self.uid, physicsClientId=c)
            return pos, orn, lin, ang
        s = pb.getLinkState(
            self.uid,
            self.pb_link(link),
            computeLinkVelocity=1,
            computeForwardKinematics=1,
            physicsClientId=c,
        )
        return s[4], s[5], s[6], s[7]

    def link_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (L+1, 3) and rotation matrices (L+1, 3, 3); row 0 is the base,
        row k + 1 the link of joint k (caller's order)."""
        c = self._world.client
        pos, orn = pb.getBasePositionAndOrientation(self.uid, physicsClientId=c)
        positions = [pos]
        rotations = [orn]
        if self.n_joints:
            states = pb.getLinkStates(
                self.uid, self._pb.tolist(), computeForwardKinematics=1, physicsClientId=c
            )
            positions += [s[4] for s in states]
            rotations += [s[5] for s in states]
        R = np.array([pb.getMatrixFromQuaternion(o) for o in rotations]).reshape(-1, 3, 3)
        return np.array(positions), R

    def world_capsules(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Capsule end points (K, 3), (K, 3) and radii (K,) in the world."""
        P, R = self.link_poses()
        idx = np.array([cs.link + 1 for cs in self.capsules])
        a = np.einsum("kij,kj->ki", R[idx], np.array([cs.a for cs in self.capsules])) + P[idx]
        b = np.einsum("kij,kj->ki", R[idx], np.array([cs.b for cs in self.capsules])) + P[idx]
        return a, b, np.array([cs.radius for cs in self.capsules])


class Grip:
    """Cloth vertices anchored to a body link; :meth:`Cloth.release` frees them.

    The anchors hold on to a *proxy*: a massless body without collision shape that the
    world moves onto the link's pose (with its velocity) before every step. Anchoring to
    the link itself lets the cloth's contact with that link fight the anchors (the
    gripped vertices sit inside the hand), and the simulation blows up.

    With a yield limit (:class:`GripYield`) the proxy sits at the link's pose plus
    ``slip``, a world translation that grows while the cloth pulls harder than
    ``max_force`` (N); ``max_pull`` is the largest pull seen.
    """

    def __init__(
        self,
        vertices: np.ndarray,
        body: KinematicBody | None,
        link: int,
        uids: list[int],
        proxy: int | None,
        springs: np.ndarray,
        rest: np.ndarray,
        max_force: float,
        untouched: bool = False,
    ):
        self.vertices = vertices
        self.body = body
        self.link = link
        self.uids = uids
        self.proxy = proxy
        self.springs = springs  # (held, free) vertex pairs of the springs leaving the patch
        self.rest = rest
        self.max_force = max_force
        self.slip = np.zeros(3)
        self.max_pull = 0.0
        self.untouched = untouched  # the cloth's contact with the gripping link is off

    @property
    def yields(self) -> bool:
        return self.proxy is not None and self.max_force > 0 and len(self.springs) > 0

    def pull(self, positions: np.ndarray, stiffness: float) -> np.ndarray:
        """Elastic force (N, world) the free cloth exerts on the held patch."""
        d = positions[self.springs[:, 1]] - positions[self.springs[:, 0]]
        length = np.maximum(np.linalg.norm(d, axis=1), 1e-12)
        stretch = np.maximum(0.0, length - self.rest)
        return stiffness * (stretch / length) @ d


class Cloth:
    """A garment loaded as a mass-spring soft body."""

    def __init__(
        self,
        world: World,
        uid: int,
        garment: Garment,
        material: Material,
        mass: float,
        grip_yield: GripYield | None = None,
        grip_contact: bool = True,
    ):
        self._world = world
        self.grip_yield = grip_yield or GripYield()
        self.grip_contact = grip_contact
        self._edges = garment.edges()
        self._rest = np.linalg.norm(
            garment.vertices[self._edges[:, 1]] - garment.vertices[self._edges[:, 0]], axis=1
        )
        self.uid = uid
        self.garment = garment
        self.material = material
        self.mass = mass
        self.n_vertices = len(garment.vertices)
        self.grips: list[Grip] = []

    def positions(self) -> np.ndarray:
        """Current simulation-node positions (V, 3), in the garment's vertex order."""
        _, pos = pb.getMeshData(
            self.uid, -1, flags=pb.MESH_DATA_SIMULATION_MESH, physicsClientId=self._world.client
        )
        return np.asarray(pos, dtype=float)

    def grip(self, vertices: np.ndarray, body: KinematicBody | None, link: int = -1) -> Grip:
        """Glue ``vertices`` to ``body``'s ``link`` (None: to the world); offsets frozen now.

        Implements the paper's grip p_w = R p + t: each vertex keeps its offset in the
        link frame from this moment on. Without ``grip_contact`` the cloth stops touching
        the gripping link until :meth:`release`: a hand holding cloth between its fingers
        does not also push the rest of the garment ahead of it.
        """
        c = self._world.client
        proxy = None
        target = -1
        if body is not None:
            pos, orn, lin, ang = body.link_state(link)
            proxy = pb.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=-1,
                baseVisualShapeIndex=-1,
                basePosition=pos,
                baseOrientation=orn,
                physicsClientId=c,
            )
            target = proxy
            if not self.grip_contact:
                self._touch(body, link, False)
        uids = [
            pb.createSoftBodyAnchor(self.uid, int(v), target, -1, physicsClientId=c)
            for v in np.asarray(vertices, dtype=int)
        ]
        held = np.zeros(self.n_vertices, dtype=bool)
        held[np.asarray(vertices, dtype=int)] = True
        cross = held[self._edges[:, 0]] != held[self._edges[:, 1]]
        springs = self._edges[cross].copy()
        flip = ~held[springs[:, 0]]
        springs[flip] = springs[flip][:, ::-1]  # (held, free)
        max_force = self.grip_yield.force_factor * self.mass * self._world.gravity
        g = Grip(
            np.asarray(vertices, dtype=int),
            body,
            link,
            uids,
            proxy,
            springs=springs,
            rest=self._rest[cross],
            max_force=max_force,
            untouched=body is not None and not self.grip_contact,
        )
        self.grips.append(g)
        return g

    def _touch(self, body: KinematicBody, link: int, enable: bool) -> None:
        """Turn the cloth's contact with one link of ``body`` on or off."""
        pb.setCollisionFilterPair(
            self.uid,
            body.uid,
            -1,
            body.pb_link(link),
            int(enable),
            physicsClientId=self._world.client,
        )

    def release(self, grip: Grip) -> None:
        """Remove a grip's anchors; the cloth falls free."""
        c = self._world.client
        for uid in grip.uids:
            pb.removeConstraint(uid, physicsClientId=c)
        if grip.proxy is not None:
            pb.removeBody(grip.proxy, physicsClientId=c)
        self.grips.remove(grip)
        if grip.untouched and not any(
            g.untouched and g.body is grip.body and g.link == grip.link for g in self.grips
        ):
            self._touch(grip.body, grip.link, True)

    def move_grips(self) -> None:
        """Put every grip proxy on its link's current pose and velocity (plus its slip)."""
        c = self._world.client
        dt = self._world.time_step
        positions = None
        for g in self.grips:
            if g.proxy is None:
                continue
            pos, orn, lin, ang = g.body.link_state(g.link)
            slip_velocity = np.zeros(3)
            if g.yields:
                if positions is None:
                    positions = self.positions()
                slip_velocity = self._slip(g, positions, dt) / dt
            # The anchors follow the proxy's velocity as well as its pose: a slip moves both.
            pb.resetBasePositionAndOrientation(
                g.proxy, np.asarray(pos) + g.slip, orn, physicsClientId=c
            )
            pb.resetBaseVelocity(g.proxy, np.asarray(lin) + slip_velocity, ang, physicsClientId=c)

    def _slip(self, g: Grip, positions: np.ndarray, dt: float) -> np.ndarray:
        """Slide the held patch toward cloth that pulls harder than the limit; the slide."""
        k = self.material.stretch_stiffness
        f = g.pull(positions, k)
        pull = float(np.linalg.norm(f))
        g.max_pull = max(g.max_pull, pull)
        if pull <= g.max_force:
            size = float(np.linalg.norm(g.slip))
            if pull > 0.5 * g.max_force or size == 0.0:
                return np.zeros(3)
            # Slack: the hand takes the slipped cloth back in, slowly.
            move = -g.slip * min(1.0, self.grip_yield.reel_speed * dt / size)
            g.slip = g.slip + move
            return move
        # Moving the patch by s along the pull shortens the springs by about s each.
        step = self.grip_yield.gain * (pull - g.max_force) / (k * len(g.springs))
        step = min(step, self.grip_yield.max_speed * dt)
        move = step * f / pull
        g.slip = g.slip + move
        return move


class World:
    """One PyBullet client with a deformable world.

    Args:
        gui: open PyBullet's GUI instead of running headless (DIRECT).
        time_step: physics step (s); see :meth:`sim.materials.Material.stable_time_step`.
        gravity: gravity vector (m/s^2).
        blow_up: limits for :meth:`check_health`.
        body_velocity: the cloth meets each kinematic body moving at the joint velocities
            it was given (friction carries cloth along a moving limb, and contact sees the
            limb coming). Off, PyBullet's default joint motors stop every body inside the
            step: contact only pushes cloth out of where a body has moved to, and friction
            holds cloth still in the world, whatever the body does.

    Example:
        >>> with World() as w:
        ...     w.step()
        ...     w.time > 0
        True
    """

    def __init__(
        self,
        gui: bool = False,
        time_step: float = 1.0 / 480.0,
        gravity=(0.0, 0.0, -9.81),
        blow_up: BlowUpLimits | None = None,
        body_velocity: bool = False,
    ) -> None:
        self.body_velocity = body_velocity
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not start a PyBullet client")
        pb.resetSimulation(pb.RESET_USE_DEFORMABLE_WORLD, physicsClientId=self.client)
        pb.setGravity(*gravity, physicsClientId=self.client)
        self.gravity = float(np.linalg.norm(gravity))  # m/s^2
        pb.setTimeStep(time_step, physicsClientId=self.client)
        self.time_step = time_step
        self.time = 0.0
        self.steps = 0
        self.bodies: dict[str, KinematicBody] = {}
        self.cloth: Cloth | None = None
        self.blow_up = blow_up or BlowUpLimits()
        self._tmp = tempfile.TemporaryDirectory(prefix="assistdress-world-")
        self._last_positions: np.ndarray | None = None

    # -- lifetime ---------------------------------------------------------------------
    def close(self) -> None:
        if self.client >= 0:
            pb.disconnect(physicsClientId=self.client)
            self.client = -1
        self._tmp.cleanup()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- building -----------------------------------------------------------------------
    def _write(self, name: str, text: str) -> str:
        path = Path(self._tmp.name) / name
        path.write_text(text)
        return str(path)

    def add_kinematic(
        self,
        name: str,
        urdf: str,
        capsules: list[CapsuleSpec],
        base_position=(0.0, 0.0, 0.0),
        base_yaw: float = 0.0,
        joint_order: tuple[str, ...] | None = None,
    ) -> KinematicBody:
        """Load a URDF as a fixed-base kinematic multibody.

        Args:
            joint_order: joint names in the order of the caller's joint vectors and link
                indices (PyBullet's own order when omitted).
        """
        if name in self.bodies:
            raise ValueError(f"a body called {name!r} is already in the world")
        path = self._write(f"{name}.urdf", urdf)
        orn = pb.getQuaternionFromEuler((0.0, 0.0, base_yaw))
        uid = pb.loadURDF(
            path,
            basePosition=base_position,
            baseOrientation=orn,
            useFixedBase=True,
            physicsClientId=self.client,
        )
        body = KinematicBody(self, uid, name, capsules, joint_order)
        self.bodies[name] = body
        return body

    def add_box(self, name: str, half_extents, position, rgba=(0.5, 0.4, 0.3, 1.0)) -> int:
        """A static box (a stool, a table)."""
        c = self.client
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half_extents, physicsClientId=c)
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=half_extents, rgbaColor=rgba, physicsClientId=c
        )
        return pb.createMultiBody(0, col, vis, basePosition=position, physicsClientId=c)

    def add_floor(self) -> int:
        return self.add_box("floor", (3.0, 3.0, 0.01), (0.0, 0.0, -0.01), (0.85, 0.85, 0.85, 1.0))

    def add_cloth(
        self,
        garment: Garment,
        material: Material,
        grip_yield: GripYield | None = None,
        grip_contact: bool = True,
        self_collision: bool = False,
    ) -> Cloth:
        """Load ``garment`` (already placed in the world) as a mass-spring soft body.

        ``grip_yield``: how its grips let cloth slip (default :class:`GripYield`);
        ``grip_contact``: whether a link that grips the cloth still touches it;
        ``self_collision``: whether the cloth collides with itself (PyBullet's experimental
        cloth-cloth contact, upstream issue #3005: layers can still pass through).
        """
        if self.cloth is not None:
            raise ValueError("this world already holds a garment")
        validate_mesh(garment.vertices, garment.faces, source=f"garment {garment.name!r}")
        path = self._write(f"{garment.name}.obj", obj_text(garment.vertices, garment.faces))
        mass = material.mass_per_area * garment.area()
        uid = pb.loadSoftBody(
            path,
            basePosition=(0.0, 0.0, 0.0),
            scale=1.0,
            mass=mass,
            useMassSpring=1,
            useBendingSprings=1,
            springElasticStiffness=material.stretch_stiffness,
            springDampingStiffness=material.damping,
            springDampingAllDirections=1,
            springBendingStiffness=material.bending_stiffness,
            frictionCoeff=material.friction,
            collisionMargin=material.collision_margin,
            useSelfCollision=int(self_collision),
            useFaceContact=1,
            physicsClientId=self.client,
        )
        if uid < 0:
            raise RuntimeError(f"PyBullet refused garment {garment.name!r}")
        # Untinted, TinyRenderer draws the cloth white and it washes out in the light.
        pb.changeVisualShape(
            uid,
            -1,
            rgbaColor=material.rgba,
            flags=pb.VISUAL_SHAPE_DOUBLE_SIDED,
            physicsClientId=self.client,
        )
        # A resting cloth falls asleep and then ignores moving bodies: never let it.
        pb.changeDynamics(
            uid,
            -1,
            activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
            physicsClientId=self.client,
        )
        self.cloth = Cloth(self, uid, garment, material, mass, grip_yield, grip_contact)
        got = self.cloth.positions()
        if got.shape != garment.vertices.shape or np.abs(got - garment.vertices).max() > 1e-4:
            raise RuntimeError("PyBullet reordered the garment's vertices; features would be wrong")
        self._last_positions = got
        return self.cloth

    # -- stepping -----------------------------------------------------------------------
    def step(self) -> None:
        """Advance the physics one time step (grips follow their links first)."""
        if self.cloth is not None and self.cloth.grips:
            self.cloth.move_grips()
        pb.stepSimulation(physicsClientId=self.client)
        self.time += self.time_step
        self.steps += 1

    def check_health(self, positions: np.ndarray, elapsed: float) -> dict:
        """Raise :class:`SimulationBlowUp` if the cloth went unphysical since the last check.

        Args:
            positions: current cloth positions.
            elapsed: simulated seconds since the previous check.

        Returns:
            Read-outs (max vertex speed, deep-penetration fraction, deepest penetration).
        """
        lim = self.blow_up
        if not np.all(np.isfinite(positions)):
            raise SimulationBlowUp(f"t={self.time:.3f}s: cloth positions became NaN/inf")
        far = float(np.linalg.norm(positions, axis=1).max())
        if far > lim.max_distance:
            raise SimulationBlowUp(f"t={self.time:.3f}s: a cloth vertex flew {far:.1f} m away")
        speed = 0.0
        if self._last_positions is not None and elapsed > 0:
            speed = float(np.linalg.norm(positions - self._last_positions, axis=1).max() / elapsed)
        self._last_positions = positions
        if speed > lim.max_speed:
            raise SimulationBlowUp(f"t={self.time:.3f}s: a cloth vertex moved at {speed:.1f} m/s")
        depth = self.penetration_depths(positions)
        deep = float(np.mean(depth > lim.deep_penetration)) if len(depth) else 0.0
        if deep > lim.max_deep_fraction:
            raise SimulationBlowUp(
                f"t={self.time:.3f}s: {100 * deep:.1f}% of cloth vertices are more than "
                f"{100 * lim.deep_penetration:.0f} cm inside a body"
            )
        return {
            "max_speed": speed,
            "deep_fraction": deep,
            "max_penetration": float(depth.max()) if len(depth) else 0.0,
        }

    def penetration_depths(
        self, positions: np.ndarray, bodies: list[str] | None = None
    ) -> np.ndarray:
        """How deep each cloth vertex is inside the bodies' capsules (m, 0 if outside)."""
        caps = [self.bodies[n].world_capsules() for n in (bodies or self.bodies)]
        caps = [c for c in caps if len(c[2])]
        if not caps:
            return np.zeros(len(positions))
        a = np.concatenate([c[0] for c in caps])
        b = np.concatenate([c[1] for c in caps])
        r = np.concatenate([c[2] for c in caps])
        return capsule_penetration(positions, a, b, r)

    # -- probing ------------------------------------------------------------------------
    @contextlib.contextmanager
    def saved(self):
        """Probe the world and put the kinematic bodies back as they were.

        PyBullet's saveState does not cover soft bodies, so probes must not step the
        simulation; they may move kinematic bodies (for ray or contact queries).
        """
        states = {n: b.q.copy() for n, b in self.bodies.items()}
        try:
            yield self
        finally:
            for n, q in states.items():
                self.bodies[n].set_state(q)
