"""From a parsed :class:`~assistdress.scenario.Scenario` to models, a world and a context.

Name checks that need the models (joint names in keyframes, effectors, features) happen
here, before anything is simulated, and raise :class:`ScenarioError` naming the file and
key.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from assistdress.scenario import Scenario, ScenarioError
from humans import BodyShape, Human, ReferenceMotion, keyframes_from_tables
from planners.action import param_names
from planners.context import Actor, DressingContext, Effector
from planners.limbs import TUBE_ENDS
from robots import get_robot, robot_names
from robots.kinematics import rot_axis, transform
from robots.models import RobotModel
from sim.garment import Garment, load_garment
from sim.garments import GarmentSizing, make_garment
from sim.materials import GripYield, Material, get_material

Z = np.array([0.0, 0.0, 1.0])


@dataclass
class Models:
    """The scenario's models before any simulator exists."""

    human: Human
    human_q0: np.ndarray
    human_motion: ReferenceMotion | None
    assistant: object | None  # Human or RobotModel
    assistant_q0: np.ndarray | None
    assistant_base: np.ndarray | None
    assistant_motion: ReferenceMotion | None
    garment: Garment  # placed in the world
    material: Material
    # what each leg tube covers worn as cut (assistdress.metrics.limbs_as_cut)
    limbs_as_cut: dict = field(default_factory=dict)
    # things a user should fix that do not stop the run (printed by check, logged by run)
    warnings: tuple[str, ...] = ()


def _err(sc: Scenario, key: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{sc.path.name}: {key}: {msg}")


def _motion(sc: Scenario, where: str, tree, base, spec, model=None) -> ReferenceMotion | None:
    if spec.bvh is not None:
        from humans.bvh import BvhError, bvh_motion, load_bvh

        if not isinstance(model, Human):
            raise _err(sc, f"[{where}].bvh", "mocap drives a human, not a robot")
        try:
            return bvh_motion(
                model, load_bvh(spec.bvh), base, dict(spec.bvh_map), spec.bvh_fps, str(spec.bvh)
            )
        except BvhError as exc:
            raise _err(sc, f"[{where}].bvh", str(exc)) from None
    if not spec.keyframes:
        return None
    for i, k in enumerate(spec.keyframes):
        if k.points_m and not isinstance(model, RobotModel):
            raise _err(
                sc,
                f"[{where}].keyframes[{i}].points_m",
                "grip points are solved for a robot assistant's motion; give a person's or "
                "helper's keyframes as joints_deg",
            )
    tables = [
        {
            "time_s": k.time_s,
            "joints_deg": dict(k.joints_deg),
            "joints_m": dict(k.joints_m),
            "rest": k.rest,
        }
        for k in spec.keyframes
    ]
    try:
        frames = keyframes_from_tables(tables, tree, source=f"{sc.path.name}: [{where}]")
    except KeyError as exc:
        raise ScenarioError(exc.args[0]) from None
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    # A robot's keyframes are rest-to-rest moves, as its planned motions are: with one
    # spline through all of them, a UR5e's lift of a robe changed with where it retreated
    # to afterward (measured, docs/robot-assistants.md).
    if isinstance(model, RobotModel) and spec.interpolation != "spline":
        raise _err(
            sc,
            f"[{where}].interpolation",
            "nothing for a robot: its keyframes are always rest-to-rest moves (each "
            "depends on its two keyframes alone)",
        )
    return ReferenceMotion(
        tree,
        base,
        frames,
        rest_to_rest=isinstance(model, RobotModel),
        local=spec.interpolation == "local",
    )


def human_start_pose(human: Human, spec) -> np.ndarray:
    x, y = spec.position
    yaw = np.radians(spec.yaw_deg)
    if spec.pose == "sitting":
        return human.sitting(spec.seat_height_m, x, y, yaw)
    return human.standing(x, y, yaw)


def build_models(sc: Scenario) -> Models:
    """Human, assistant, motions and the placed garment for ``sc``.

    Raises:
        ScenarioError: for names the models do not know.
    """
    human = Human(BodyShape(sc.human.height_m, sc.human.mass_kg))
    _check_friction(sc, human)
    q0 = human_start_pose(human, sc.human)
    human_motion = _motion(sc, "motion", human.tree, q0, sc.human_motion, human)
    kf = sc.human_motion.keyframes
    if kf and kf[0].time_s == 0.0 and (kf[0].joints_deg or kf[0].joints_m):
        q0 = human_motion.at(0.0)  # a keyframe at time 0 that names joints is the start pose

    assistant = assistant_q0 = assistant_base = assistant_motion = None
    a = sc.assistant
    if a.kind == "human":
        assistant = Human(BodyShape(a.height_m, a.mass_kg))
        assistant_q0 = assistant.standing(a.position[0], a.position[1], np.radians(a.yaw_deg))
        assistant_base = np.eye(4)
        assistant_motion = _motion(
            sc, "assistant.motion", assistant.tree, assistant_q0, sc.assistant_motion, assistant
        )
    elif a.kind == "robot":
        try:
            assistant = get_robot(a.robot, a.tool)
        except KeyError as exc:
            key = "[assistant].robot" if a.robot not in robot_names() else "[assistant].tool"
            raise _err(sc, key, exc.args[0]) from None
        assistant_q0 = assistant.home.copy()
        if a.home_deg is not None:
            if len(a.home_deg) != assistant.n:
                raise _err(
                    sc,
                    "[assistant].home_deg",
                    f"expected {assistant.n} angles for {a.robot}, got {len(a.home_deg)}",
                )
            assistant_q0 = np.radians(np.array(a.home_deg))
        assistant_base = transform(rot_axis(Z, np.radians(a.yaw_deg)), a.position)
        assistant_motion = _motion(
            sc, "assistant.motion", assistant.tree, assistant_q0, sc.assistant_motion, assistant
        )
    elif sc.assistant_motion.keyframes:
        raise _err(sc, "[assistant.motion]", "there is no assistant (kind = 'none')")

    garment, as_cut = _garment(sc, human)
    lowest = float(garment.vertices[:, 2].min())
    if lowest < 0.0:
        # Cloth that starts under the floor stays there (contact only pushes it out of a
        # body it starts outside of): a pair of shorts placed 15 cm low kept its leg
        # openings under the floor for the whole run.
        raise _err(
            sc,
            "[garment].offset",
            f"the placed garment reaches {100 * -lowest:.1f} cm below the floor (z = {lowest:.3f} m); "
            f"raise offset[2] by at least {-lowest:.3f} m",
        )
    if sc.human.start_reach:
        q0 = _reach_start(sc, "human", sc.human.start_reach, human, q0, np.eye(4), garment)
        human_motion = _motion(sc, "motion", human.tree, q0, sc.human_motion, human)
    for name in sc.garment.pinned:
        if name not in garment.features:
            raise _err(
                sc,
                "[garment].pinned",
                f"garment {garment.name!r} has no feature {name!r}; expected one of: {', '.join(sorted(garment.features))}",
            )
    if a.start_reach:
        avoid = None
        if a.kind == "robot":  # a robot's start pose keeps clear of the person, as its plans do
            from planners.context import ROBOT_CLEARANCE_M
            from planners.ik import SphereObstacles

            avoid = SphereObstacles(
                human.tree.sphere_centers(human.tree.fk(q0)),
                human.tree.sphere_radius + ROBOT_CLEARANCE_M,
            )
        assistant_q0 = _reach_start(
            sc, "assistant", a.start_reach, assistant, assistant_q0, assistant_base, garment, avoid
        )
        if assistant_motion is not None:
            assistant_motion = _motion(
                sc, "assistant.motion", assistant.tree, assistant_q0, sc.assistant_motion, assistant
            )
    if isinstance(assistant, RobotModel) and any(k.points_m for k in sc.assistant_motion.keyframes):
        spec = _solve_points(sc, assistant, assistant_base, assistant_q0, human, q0, human_motion)
        assistant_motion = _motion(
            sc, "assistant.motion", assistant.tree, assistant_q0, spec, assistant
        )
        _check_robot_speed(sc, assistant, assistant_base, assistant_motion)
    try:
        material = get_material(sc.garment.material or garment.material)
    except KeyError as exc:
        raise _err(sc, "[garment].material", exc.args[0]) from None
    if sc.garment.friction is not None:
        material = replace(material, friction=sc.garment.friction)
    if sc.sim.bending_reference_triangles:
        material = material.bending_for(garment.n_triangles, sc.sim.bending_reference_triangles)
    robot_holds = a.kind == "robot" and (
        a.start_reach
        or any(act.type == "grip" and act.get("actor") == "assistant" for act in sc.actions)
    )
    if robot_holds:
        mass = garment.area() * material.mass_per_area
        tool = (
            f" and its {assistant.tool} {assistant.tool_mass_kg:.2f} kg"
            if assistant.tool_mass_kg
            else ""
        )
        if mass + assistant.tool_mass_kg > assistant.payload_kg:
            raise _err(
                sc,
                "[garment].material",
                f"the {garment.name} weighs {mass:.2f} kg in {material.name}{tool}; the "
                f"{a.robot} that holds it carries at most {assistant.payload_kg:g} kg "
                "(choose a lighter material or garment)",
            )
    models = Models(
        human,
        q0,
        human_motion,
        assistant,
        assistant_q0,
        assistant_base,
        assistant_motion,
        garment,
        material,
        as_cut,
    )
    _check_actions(sc, models)
    models.warnings = tuple(
        motion_overlaps(sc, "motion", human, human_motion)
        + (
            motion_overlaps(sc, "assistant.motion", assistant, assistant_motion)
            if isinstance(assistant, Human)
            else []
        )
    )
    return models


def motion_overlaps(sc: Scenario, where: str, model: Human, motion) -> list[str]:
    """One warning per keyframe of ``motion`` at which two of the body's collision
    spheres overlap (the deepest pair, by segment).

    A Track plays such a pose (it follows the reference), but a Track that starts away
    from it (after an Align, Stretch or Drag) plans its way back to the reference with
    RRT, and RRT refuses a goal in collision: the action fails with "the goal
    configuration is in collision" (measured: a jacket draft whose reference had both
    hands behind the back, 4 cm into each other, lost three Tracks that way).
    """
    if motion is None:
        return []
    tree = model.tree
    pairs = model.collision_pairs
    owner = np.array(tree.bodies)[tree.sphere_link]
    out = []
    for t in motion.times:
        c = tree.sphere_centers(tree.fk(motion.at(float(t))))
        depth = tree.sphere_radius[pairs].sum(axis=1) - np.linalg.norm(
            c[pairs[:, 0]] - c[pairs[:, 1]], axis=1
        )
        k = int(np.argmax(depth))
        if depth[k] > 0.0:
            a, b = owner[pairs[k]]
            out.append(
                f"{sc.path.name}: [{where}] keyframe at {t:g} s: {a} and {b} overlap by "
                f"{1000 * depth[k]:.1f} mm (a Track that has to plan its way back to this "
                "pose will fail: 'the goal configuration is in collision')"
            )
    if len(out) > 3:  # a motion capture clip: the first few, then how many more
        out = out[:3] + [f"{sc.path.name}: [{where}] {len(out) - 3} more keyframes overlap"]
    return out


def _solve_points(sc: Scenario, robot, base, q_start, human: Human, human_q0, human_motion):
    """The assistant's motion with each keyframe's grip points (``points_m``) solved to
    joint angles: collision-free robot IK from the previous keyframe's solution (the first
    from the start pose), clear of the person's reference pose at the same time by the
    robot's planning clearance (the scenario tracks the two together)."""
    import dataclasses

    from planners.context import ROBOT_CLEARANCE_M
    from planners.ik import CollisionFreeIK, PositionTarget, SphereObstacles, nearest_turn

    effs = effectors_for(robot)
    ik = CollisionFreeIK(robot.tree, robot.tree.collision_pairs(robot.home), base=base)
    q = q_start.copy()
    frames = []
    for i, k in enumerate(sc.assistant_motion.keyframes):
        if not k.points_m:
            frames.append(k)
            continue
        key = f"[assistant.motion].keyframes[{i}].points_m"
        pose = human_motion.at(k.time_s) if human_motion is not None else human_q0
        person_T = human.tree.fk(pose)
        origin = np.zeros(3)
        if k.points_from is not None:
            if k.points_from not in human.tree.joint_names:
                raise _err(
                    sc,
                    f"[assistant.motion].keyframes[{i}].points_from",
                    f"a joint of the person (e.g. neck_flexion, l_shoulder_flexion), not "
                    f"{k.points_from!r}",
                )
            origin = person_T[human.tree.index(k.points_from), :3, 3]
        points = [(name, origin + np.array(point)) for name, point in k.points_m]
        targets = []
        for name, point in points:
            if name not in effs:
                raise _err(sc, f"{key}.{name}", f"expected one of: {', '.join(effs)}")
            targets.append(PositionTarget(effs[name].link, effs[name].center, point))
        person = SphereObstacles(
            human.tree.sphere_centers(person_T),
            human.tree.sphere_radius + ROBOT_CLEARANCE_M,
        )
        res = ik.solve(q, list(robot.tree.joint_names), targets, obstacles=person)
        got = dict(zip(effs, robot.grip_point_positions(res.q, base), strict=True))
        worst, where = max(
            (float(np.linalg.norm(got[name] - point)), name) for name, point in points
        )
        if res.max_penetration > 1e-3 or worst > POINT_TOLERANCE_M:
            raise _err(
                sc,
                key,
                f"the {sc.assistant.robot} cannot put its grip points there clear of the person "
                f"at {k.time_s:g} s ({where} {100 * worst:.1f} cm off, "
                f"{1000 * max(res.max_penetration, 0.0):.0f} mm into the person or itself)",
            )
        q = nearest_turn(robot.tree, res.q, q)
        deg = dict(k.joints_deg)
        deg.update(
            {n: float(np.degrees(v)) for n, v in zip(robot.tree.joint_names, q, strict=True)}
        )
        frames.append(
            dataclasses.replace(k, joints_deg=tuple(deg.items()), points_m=(), points_from=None)
        )
    return dataclasses.replace(sc.assistant_motion, keyframes=tuple(frames))


# A keyframe's grip points are met to this (m), or the scenario is refused.
POINT_TOLERANCE_M = 0.01


def _check_robot_speed(sc: Scenario, robot, base, motion) -> None:
    """Refuse a robot reference motion whose grip points move faster than planned robot
    motions may (``planners.traversal.ROBOT_TOOL_SPEED_MPS``): Track plays it as given."""
    from planners.traversal import ROBOT_TOOL_SPEED_MPS

    t = np.arange(motion.times[0], motion.times[-1] + 1e-9, 0.01)
    if len(t) < 2:
        return
    pts = np.array([robot.grip_point_positions(motion.at(float(tt)), base) for tt in t])
    speed = np.linalg.norm(np.diff(pts, axis=0), axis=2).max(axis=1) / np.diff(t)
    k = int(np.argmax(speed))
    if speed[k] > ROBOT_TOOL_SPEED_MPS:
        raise _err(
            sc,
            "[assistant.motion]",
            f"the {sc.assistant.robot}'s grip points reach {speed[k]:.2f} m/s at {t[k]:.2f} s "
            f"(a robot moves at most {ROBOT_TOOL_SPEED_MPS:g} m/s near a person): space "
            "those keyframes further apart",
        )


def _reach_start(
    sc: Scenario, who: str, reach, model, q0, base, garment: Garment, obstacles=None
) -> np.ndarray:
    """A start pose with each named effector just outside its feature (IK), clear of
    ``obstacles`` (the person, for a robot)."""
    from planners.ik import CollisionFreeIK, PositionTarget

    effs = effectors_for(model)
    spots: list[np.ndarray] = []
    links: list[tuple[int, tuple]] = []
    active: list[str] = []
    for eff_name, feature in reach:
        key = f"[{who}].start_reach.{eff_name}"
        if eff_name not in effs:
            raise _err(sc, key, f"expected one of: {', '.join(effs)}")
        if feature not in garment.features:
            raise _err(
                sc,
                key,
                f"garment {garment.name!r} has no feature {feature!r}; expected one of: {', '.join(sorted(garment.features))}",
            )
        e = effs[eff_name]
        spots.append(garment.vertices[garment.features[feature].vertices].mean(axis=0))
        links.append((e.link, e.center))
        if isinstance(model, Human):
            side = eff_name[0]
            active += [
                n
                for n in model.tree.joint_names
                if n.startswith(f"{side}_")
                and any(k in n for k in ("clavicle", "shoulder", "elbow", "forearm", "wrist"))
            ]
        else:
            active = list(model.tree.joint_names)
    origin = q0[:3] if isinstance(model, Human) else base[:3, 3]

    def standing_off(toward_from) -> list:
        """Each spot moved 3 cm toward ``origin`` (horizontally) from ``toward_from(spot)``."""
        out = []
        for (link, center), spot in zip(links, spots, strict=True):
            toward = origin - toward_from(spot)
            toward[2] = 0.0
            out.append(
                PositionTarget(
                    link, center, spot + 0.03 * toward / max(np.linalg.norm(toward), 1e-9)
                )
            )
        return out

    targets = standing_off(lambda spot: spot)
    if isinstance(model, Human):
        pairs = model.collision_pairs
    else:
        pairs = model.tree.collision_pairs(model.home)
    ik = CollisionFreeIK(model.tree, pairs, base=base)

    def solve(joints, goals):
        return ik.solve(q0, sorted(set(joints), key=model.tree.index), goals, obstacles=obstacles)

    # The person's arms first, then the spine too: with the spine free from the start, a
    # person reaching across to their own shoulder bowed 80 degrees where the arm alone
    # reaches (a jacket draft). A helper leans in from the start, as in its other reaches
    # (planners.limbs.reaching_joints).
    spine = ["spine_flexion", "spine_twist"] if isinstance(model, Human) else []
    arm_first = bool(spine) and who == "human"
    res = solve(active if arm_first else [*active, *spine], targets)
    if arm_first and (res.max_penetration > 1e-3 or not res.success):
        res = solve([*active, *spine], targets)

    def short(r) -> bool:
        return r.max_penetration > 1e-3 or (not r.success and r.position_error > 0.02)

    if not isinstance(model, Human) and len(spots) > 1 and short(res):
        # A robot's grip points are on one rigid tool: moved toward the base each on its
        # own, the points of a hanger come nearer together than its bar allows (3 cm short
        # on the OpenMANIPULATOR-X, whose base is close); stand them all off the same way,
        # toward the base from their middle.
        middle = np.mean(spots, axis=0)
        rigid = solve(active, standing_off(lambda spot: middle))
        if not short(rigid) or rigid.position_error < res.position_error:
            res = rigid
    if short(res):
        raise _err(
            sc,
            f"[{who}].start_reach",
            f"the {who} cannot reach the garment from its position ({res.message}; {100 * res.position_error:.0f} cm short)",
        )
    return res.q


def _garment(sc: Scenario, human: Human) -> tuple[Garment, dict]:
    """The garment placed in the world, and what its leg tubes cover worn as cut (measured
    in the frame it is cut in, before it is placed)."""
    from assistdress.metrics import limbs_as_cut

    g = sc.garment
    if g.file is not None:
        try:
            garment = load_garment(g.file)
        except (ValueError, OSError) as exc:
            raise _err(sc, "[garment].file", str(exc)) from None
    else:
        garment = make_garment(
            g.kind,
            GarmentSizing.for_human(human),
            g.triangles,
            symmetric=g.symmetric,
            even_sleeves=g.even_sleeves,
            fixed_armholes=g.fixed_armholes,
        )
    yaw = np.radians(sc.human.yaw_deg + g.yaw_deg)
    R = (
        rot_axis(Z, yaw)
        @ rot_axis(np.array([0.0, 1.0, 0.0]), np.radians(g.pitch_deg))
        @ rot_axis(np.array([1.0, 0.0, 0.0]), np.radians(g.roll_deg))
    )
    x, y = sc.human.position
    offset = rot_axis(Z, np.radians(sc.human.yaw_deg)) @ np.array(g.offset)
    return garment.transformed(R, np.array([x, y, 0.0]) + offset), limbs_as_cut(human, garment)


def effectors_for(model) -> dict[str, Effector]:
    if isinstance(model, Human):
        out = {}
        for name in ("l_hand", "r_hand", "l_foot", "r_foot", "head"):
            e = model.end_effector(name)
            out[name] = Effector(name, e.link, e.center, e.tip, e.parent_joint_link)
        return out
    out = {}
    for name, local in model.grip_points:  # a gripper's centre; a hanger's clamps too
        center = (model.tool_offset @ np.array([*local, 1.0]))[:3]
        tip = center + model.tool_offset[:3, 2] * 0.02
        out[name] = Effector(name, model.tool_link, center, tip, model.tool_link)
    return out


def _check_friction(sc: Scenario, human: Human) -> None:
    segments = set(human.tree.bodies)
    for segment, _ in sc.human.friction:
        if segment not in segments:
            raise _err(
                sc,
                f"[human].friction.{segment}",
                f"unknown body segment {segment!r}; expected one of: {', '.join(sorted(segments))}",
            )


def _check_actions(sc: Scenario, m: Models) -> None:
    actors = {"human": m.human}
    if m.assistant is not None:
        actors["assistant"] = m.assistant
    for act in sc.actions:
        where = f"actions[{act.index}] ({act.type})"
        names = act.get("actors") or ([act.get("actor")] if act.get("actor") else [])
        for n in names:
            if n not in actors:
                raise _err(
                    sc, f"{where}.actor", f"no actor {n!r}; expected one of: {', '.join(actors)}"
                )
        known = effectors_for(actors[act.get("actor", "human")])
        for eff in param_names(act.get("effector")):  # an Align may name several
            if eff not in known:
                raise _err(
                    sc, f"{where}.effector", f"expected one of: {', '.join(known)}, got {eff!r}"
                )
        for key, kind, known in (
            ("feature", "feature", m.garment.features),
            ("toward", "feature", m.garment.features),
            ("side", "region", m.garment.regions),
            ("inside", "region", m.garment.regions),
        ):
            for name in param_names(act.get(key)):
                if name not in known:
                    raise _err(
                        sc,
                        f"{where}.{key}",
                        f"garment {m.garment.name!r} has no {kind} {name!r}; "
                        f"expected one of: {', '.join(sorted(known))}",
                    )
        for body in act.get("along") or ():
            if body not in set(m.human.tree.bodies):
                raise _err(
                    sc,
                    f"{where}.along",
                    f"unknown body segment {body!r}; expected one of: {', '.join(sorted(set(m.human.tree.bodies)))}",
                )
        if act.type == "align" and act.get("through", "auto") != "auto":
            if act.get("through") not in ("in", "out"):
                raise _err(
                    sc,
                    f"{where}.through",
                    f"expected 'in', 'out' or 'auto', got {act.get('through')!r}",
                )
            if act.get("inside") is None:
                raise _err(
                    sc,
                    f"{where}.through",
                    "needs 'inside': the tube the effector goes into or out of",
                )
        centre = act.get("centre_within", 0.0)
        if centre < 0:
            raise _err(sc, f"{where}.centre_within", f"expected a number >= 0, got {centre!r}")
        if centre > 0 and act.get("side") is None and act.get("inside") is None:
            raise _err(
                sc,
                f"{where}.centre_within",
                "needs 'side' or 'inside': which way through the opening is its middle",
            )
        if act.get("outward") and act.get("side") is None:
            raise _err(
                sc,
                f"{where}.outward",
                "needs 'side': the region the effector goes out of (e.g. side = \"torso\")",
            )
        for name in act.get("guide") or ():
            ends = TUBE_ENDS.get(name)
            if ends is None:
                raise _err(
                    sc, f"{where}.guide", f"expected one of: {', '.join(TUBE_ENDS)}, got {name!r}"
                )
            missing = [f for f in ends if f not in m.garment.features]
            if missing:
                raise _err(
                    sc,
                    f"{where}.guide",
                    f"garment {m.garment.name!r} has no {' or '.join(missing)} to guide "
                    f"{name!r} along",
                )
        if act.get("guide") and act.get("actor", "human") != "human":
            raise _err(sc, f"{where}.guide", 'guides the person\'s limbs: needs actor = "human"')
        if act.get("guide_wrist") and not act.get("guide"):
            raise _err(sc, f"{where}.guide_wrist", "needs 'guide': the effectors to guide")
        anchor = act.get("anchor")
        if anchor is not None and anchor not in set(m.human.tree.bodies):
            raise _err(sc, f"{where}.anchor", f"unknown body segment {anchor!r}")
        if act.type == "track" and not act.get("actors"):
            if m.human_motion is None and m.assistant_motion is None:
                raise _err(sc, where, "track needs a reference motion ([motion] keyframes)")


def capsule_specs(tree):
    """Simulator capsule specs (link index, ends, radius) for every link and the base."""
    from sim.world import CapsuleSpec

    specs = [CapsuleSpec(-1, c.a, c.b, c.radius) for c in tree.base_capsules]
    for k, link in enumerate(tree.links):
        specs += [CapsuleSpec(k, c.a, c.b, c.radius) for c in link.capsules]
    return specs


def build_context(sc: Scenario, models: Models, world, control_dt: float) -> DressingContext:
    """Load the bodies and the cloth into ``world`` and return the actions' context."""
    h = models.human
    body = world.add_kinematic(
        "human", h.urdf("human"), capsule_specs(h.tree), joint_order=h.tree.joint_names
    )
    body.set_state(models.human_q0)
    for segment, coefficient in sc.human.friction:
        body.set_friction(h.tree.body_link(segment), coefficient)
    actors = {
        "human": Actor(
            "human",
            h.tree,
            body,
            np.eye(4),
            models.human_q0.copy(),
            models.human_motion,
            0.0,
            effectors_for(h),
            h.collision_pairs,
            h,
        )
    }
    if models.assistant is not None:
        a = models.assistant
        if isinstance(a, Human):
            abody = world.add_kinematic(
                "assistant",
                a.urdf("assistant", (0.55, 0.62, 0.8, 1.0)),
                capsule_specs(a.tree),
                joint_order=a.tree.joint_names,
            )
            pairs = a.collision_pairs
        else:
            pos = models.assistant_base[:3, 3]
            abody = world.add_kinematic(
                "assistant",
                a.urdf,
                capsule_specs(a.tree),
                tuple(pos),
                np.radians(sc.assistant.yaw_deg),
                joint_order=a.tree.joint_names,
            )
            pairs = a.tree.collision_pairs(a.home)
        abody.set_state(models.assistant_q0)
        actors["assistant"] = Actor(
            "assistant",
            a.tree,
            abody,
            models.assistant_base,
            models.assistant_q0.copy(),
            models.assistant_motion,
            0.0,
            effectors_for(a),
            pairs,
            a,
        )
    if sc.human.pose == "sitting":
        # A stool under the thighs, its top 1 cm below them so that cloth can slip between.
        x, y = sc.human.position
        yaw = np.radians(sc.human.yaw_deg)
        top = sc.human.seat_height_m - 0.01
        cx, cy = x + 0.12 * np.cos(yaw), y + 0.12 * np.sin(yaw)
        world.add_box("stool", (0.16, 0.16, top / 2), (cx, cy, top / 2))
    world.add_floor()
    cloth = world.add_cloth(
        models.garment,
        models.material,
        GripYield(force_factor=sc.sim.grip_slip_weights),
        grip_contact=sc.sim.grip_contact,
        self_collision=sc.sim.self_collision,
    )
    for name in sc.garment.pinned:
        cloth.grip(models.garment.feature(name).vertices, None)
    return DressingContext(
        world,
        models.garment,
        actors,
        control_dt,
        np.random.default_rng(sc.seed),
        robot_lookahead_s=sc.assistant.lookahead_s,
    )
