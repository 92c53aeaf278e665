"""Scenario files: a TOML description of one dressing, parsed once into frozen dataclasses.

Every error names the file, the key and what was expected, e.g.::

    robe.toml: [garment].triangles: expected an integer within 50..200000, got 'many'

The format is documented in ``docs/scenarios.md``; shipped scenarios live in
``assistdress/scenarios/``.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from sim.garments import GARMENT_KINDS, TORSO_KINDS

SHIPPED = resources.files("assistdress") / "scenarios"

ACTION_KEYS: dict[str, dict[str, tuple]] = {
    # type -> key -> (python types, required, default)
    "grip": {
        # lists of effectors and features (as many): all gripped in the same control step
        "actor": (str, False, "human"),
        "effector": ((str, list), True, None),
        "feature": ((str, list), True, None),
        "max_distance_m": ((int, float), False, 0.12),
    },
    "release": {
        "actor": (str, False, "human"),
        "effector": ((str, list), True, None),
        # a helper's hand then lifts off and draws back this far (planners.follow)
        "retreat_m": ((int, float), False, 0.0),
    },
    "track": {
        "duration_s": ((int, float), True, None),
        "actors": (list, False, None),
        # effectors kept on their tube's axis (hands in sleeves, feet in leg tubes)
        "guide": (list, False, None),
        "guide_gain": ((int, float), False, 0.5),
        # ... and each one's parent joint (wrist, ankle) too: it points along the tube
        "guide_wrist": (bool, False, False),
    },
    "idle": {"duration_s": ((int, float), True, None)},
    "align": {
        # a list of effectors (and as many features, and 'inside' regions): all at once
        "actor": (str, False, "human"),
        "effector": ((str, list), True, None),
        "feature": ((str, list), True, None),
        "side": (str, False, None),
        "inside": ((str, list), False, None),
        # with 'inside': which way through counts ("in": the effector's centre must be in
        # the tube; "out": its parent joint; "auto": from its path, as the tube lies)
        "through": (str, False, "auto"),
        "outward": (bool, False, False),
        # near the opening (this many of its radii), aim through its middle (needs side or inside)
        "centre_within": ((int, float), False, 0.0),
        "time_limit_s": ((int, float), False, 6.0),
        "step_size_m": ((int, float), False, 0.01),
        "feedback": (bool, False, True),
    },
    "drag": {
        "actor": (str, False, "human"),
        "effector": (str, True, None),
        "along": (list, True, None),
        "offset_m": ((int, float), False, 0.06),
        "duration_s": ((int, float), False, 2.0),
        "from_nearest": (bool, False, False),
        "end_ahead_s": ((int, float), False, 0.0),
        # a helper's hand then keeps to the last node as the person moves, until released
        "follow": (bool, False, False),
    },
    "reach": {
        "actor": (str, False, "human"),
        "effector": (str, True, None),
        "feature": (str, True, None),
        "offset_m": ((int, float), False, 0.05),
        "duration_s": ((int, float), False, 1.5),
    },
    "stretch": {
        "actor": (str, False, "human"),
        "effector": (str, True, None),
        "anchor": (str, True, None),
        "toward": (str, False, None),
        "reach_m": ((int, float), False, 0.2),
        "duration_s": ((int, float), False, 1.5),
        "spine": (bool, False, True),
        # as Track's: effectors kept on their tube's axis while the limb straightens
        "guide": (list, False, None),
        "guide_gain": ((int, float), False, 0.5),
        "guide_wrist": (bool, False, False),
    },
}
ACTION_TYPES = tuple(ACTION_KEYS)


class ScenarioError(ValueError):
    """A scenario file that cannot be used, with file, key and expectation."""


class _Table:
    """Reads one TOML table, remembering which keys were used to catch unknown ones."""

    def __init__(self, data: Any, where: str, file: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{file}: {where}: expected a table, got {type(data).__name__}")
        self.data, self.where, self.file = data, where, file
        self.used: set[str] = set()

    def err(self, key: str, expected: str, got: Any = ...) -> ScenarioError:
        tail = "" if got is ... else f", got {got!r}"
        return ScenarioError(f"{self.file}: {self.where}.{key}: expected {expected}{tail}")

    def get(self, key: str, types, default=None, required: bool = False, expected: str = ""):
        self.used.add(key)
        if key not in self.data:
            if required:
                raise ScenarioError(f"{self.file}: {self.where}: missing key {key!r} ({expected})")
            return default
        value = self.data[key]
        if isinstance(value, bool) and bool not in (
            types if isinstance(types, tuple) else (types,)
        ):
            raise self.err(key, expected or _type_name(types), value)
        if not isinstance(value, types):
            raise self.err(key, expected or _type_name(types), value)
        return value

    def number(
        self, key: str, default: float | None, lo: float, hi: float, required=False
    ) -> float:
        expected = f"a number within {lo:g}..{hi:g}"
        v = self.get(key, (int, float), default, required, expected)
        if v is None:
            return None
        if not lo <= v <= hi:
            raise self.err(key, expected, v)
        return float(v)

    def vector(self, key: str, n: int, default) -> tuple[float, ...]:
        v = self.get(key, list, default, expected=f"a list of {n} numbers")
        if len(v) != n or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in v
        ):
            raise self.err(key, f"a list of {n} numbers", v)
        return tuple(float(x) for x in v)

    def choice(self, key: str, options: tuple[str, ...], default: str | None) -> str:
        expected = "one of " + ", ".join(repr(o) for o in options)
        v = self.get(key, str, default, default is None, expected)
        if v not in options:
            raise self.err(key, expected, v)
        return v

    def table(self, key: str) -> _Table:
        self.used.add(key)
        return _Table(
            self.data.get(key, {}), f"{self.where}.{key}" if self.where != "" else key, self.file
        )

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise ScenarioError(
                f"{self.file}: {self.where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                f"expected: {', '.join(sorted(self.used))}"
            )


def _type_name(types) -> str:
    types = types if isinstance(types, tuple) else (types,)
    names = {
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "a list",
        bool: "true or false",
        dict: "a table",
    }
    return " or ".join(names.get(t, t.__name__) for t in types)


@dataclass(frozen=True)
class HumanSpec:
    height_m: float = 1.75
    mass_kg: float = 70.0
    pose: str = "standing"
    position: tuple[float, float] = (0.0, 0.0)
    yaw_deg: float = 0.0
    seat_height_m: float = 0.45
    start_reach: tuple[tuple[str, str], ...] = ()  # (effector, feature): start holding there
    # (segment, coefficient): the body's surface friction there (PyBullet's 0.5 elsewhere);
    # cloth touching it slides with the garment material's friction times this
    friction: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class GarmentSpec:
    kind: str | None = "robe"
    file: Path | None = None
    triangles: int = 2000
    material: str | None = None
    friction: float | None = None  # cloth-body friction in place of the material's
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    pinned: tuple[str, ...] = ()  # features held fixed in the world from the start
    symmetric: bool = False  # generated robe/jacket/vest: mirror-symmetric triangulation
    even_sleeves: bool = False  # generated robe/jacket/vest: sleeve rings by arc length
    fixed_armholes: bool = False  # generated robe/jacket/vest: armholes on grid lines


@dataclass(frozen=True)
class AssistantSpec:
    kind: str = "none"  # none | human | robot
    robot: str | None = None
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_deg: float = 0.0
    height_m: float = 1.75
    mass_kg: float = 70.0
    home_deg: tuple[float, ...] | None = None
    start_reach: tuple[tuple[str, str], ...] = ()  # (effector, feature): start holding there
    tool: str | None = None  # a robot's tool (its default when None): "gripper", "hanger"
    lookahead_s: float = 0.0  # a robot's plans keep clear of the person's reference this far ahead


@dataclass(frozen=True)
class KeyframeSpec:
    time_s: float
    joints_deg: tuple[tuple[str, float], ...] = ()
    joints_m: tuple[tuple[str, float], ...] = ()
    # A robot's grip points (effector -> world point, m): solved to joint angles with the
    # robot's collision-free IK when the scenario is built (a scripted Cartesian path).
    points_m: tuple[tuple[str, tuple[float, float, float]], ...] = ()
    # The person's joint that ``points_m`` are offsets from (world axes, m), where that
    # joint is in the person's reference pose at the keyframe's time; None: world points.
    points_from: str | None = None
    rest: bool = False  # every joint stops here; the motion before it ignores what follows


@dataclass(frozen=True)
class MotionSpec:
    keyframes: tuple[KeyframeSpec, ...] = ()
    bvh: Path | None = None  # a mocap file instead of keyframes
    bvh_fps: float = 30.0
    bvh_map: tuple[tuple[str, str], ...] = ()  # our segment -> BVH joint name
    # "spline": one cubic through all keyframes; "local": each stretch depends on its own
    # keyframes and one either side (humans.motion.ReferenceMotion).
    interpolation: str = "spline"


@dataclass(frozen=True)
class ActionSpec:
    """One action of the queue (paper Table 1); ``params`` holds its type's keys."""

    type: str
    params: tuple[tuple[str, Any], ...]
    index: int

    def get(self, key: str, default=None):
        return dict(self.params).get(key, default)

    def __str__(self) -> str:
        shown = ", ".join(f"{k}={v}" for k, v in self.params if v is not None)
        return f"{self.type}({shown})"


@dataclass(frozen=True)
class SimSpec:
    time_step_s: float | None = None  # None: follow the cloth's stable step
    control_rate_hz: float = 60.0
    frame_rate_hz: float = 30.0
    video: bool = True
    camera_yaw_deg: float = 50.0
    camera_pitch_deg: float = -12.0
    camera_distance_m: float = 2.8
    camera_target: tuple[float, float, float] = (0.0, 0.0, 1.05)
    grip_slip_weights: float = 0.0  # a grip slips past this pull (garment weights); 0: never
    grip_contact: bool = True  # a link that grips the cloth still touches the rest of it
    # The cloth meets bodies moving at their joint velocities (friction carries it along).
    body_velocity: bool = False
    # Bending springs scaled by triangles / this (None: as the material gives them).
    bending_reference_triangles: int | None = None
    # Cloth-cloth contact within the garment (PyBullet's experimental self-collision).
    self_collision: bool = False


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    description: str = ""
    seed: int = 0
    human: HumanSpec = field(default_factory=HumanSpec)
    garment: GarmentSpec = field(default_factory=GarmentSpec)
    assistant: AssistantSpec = field(default_factory=AssistantSpec)
    human_motion: MotionSpec = field(default_factory=MotionSpec)
    assistant_motion: MotionSpec = field(default_factory=MotionSpec)
    actions: tuple[ActionSpec, ...] = ()
    sim: SimSpec = field(default_factory=SimSpec)


def _motion(t: _Table, base_dir: Path) -> MotionSpec:
    bvh = t.get("bvh", str, None, expected="a BVH file path, relative to the scenario file")
    bvh_fps = t.number("bvh_fps", 30.0, 1.0, 240.0)
    bvh_map = t.get("bvh_map", dict, {}, expected="a table of segment = BVH joint name")
    frames = t.get("keyframes", list, [], expected="a list of keyframe tables")
    interpolation = t.get("interpolation", str, "spline", expected='"spline" or "local"')
    if interpolation not in ("spline", "local"):
        raise t.err("interpolation", '"spline" or "local"', interpolation)
    kf_file = t.get(
        "file", str, None, expected="a TOML file of keyframes, relative to the scenario"
    )
    if sum(x is not None and x != [] for x in (bvh, frames or None, kf_file)) > 1:
        raise ScenarioError(f"{t.file}: {t.where}: give one of keyframes, file or bvh")
    if kf_file is not None:
        # A motion of its own: a TOML file whose top level holds `keyframes = [...]`.
        path = (base_dir / kf_file).resolve()
        try:
            data = tomllib.loads(path.read_text())
        except OSError as exc:
            raise t.err("file", "a readable keyframe file", f"{path} ({exc.strerror})") from None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{path.name}: not valid TOML: {exc}") from None
        sub = _Table(data, "(top level)", path.name)
        frames = sub.get("keyframes", list, [], True, "a list of keyframe tables")
        sub.done()
        t = _Table({"keyframes": frames}, "(top level)", path.name)
        t.used.add("keyframes")
    out = []
    last = -1.0
    for i, kf in enumerate(frames):
        k = _Table(kf, f"{t.where}.keyframes[{i}]", t.file)
        time_s = k.number("time_s", None, 0.0, 3600.0, required=True)
        if time_s <= last:
            raise k.err("time_s", f"a time after the previous keyframe's {last:g} s", time_s)
        last = time_s
        deg = k.get("joints_deg", dict, {})
        m = k.get("joints_m", dict, {})
        for name, v in {**deg, **m}.items():
            if not isinstance(v, int | float) or isinstance(v, bool):
                raise k.err(f"joints.{name}", "a number", v)
        pts = k.table("points_m")
        points = tuple((str(name), pts.vector(name, 3, None)) for name in list(pts.data))
        points_from = k.get("points_from", str, None)
        if points_from is not None and not points:
            raise k.err(
                "points_from", "points_m beside it (the offsets from that joint)", points_from
            )
        rest = k.get("rest", bool, False, expected="true or false")
        k.done()
        out.append(
            KeyframeSpec(
                time_s,
                tuple((n, float(v)) for n, v in deg.items()),
                tuple((n, float(v)) for n, v in m.items()),
                points,
                points_from,
                rest,
            )
        )
    t.done()
    return MotionSpec(
        tuple(out),
        (base_dir / bvh).resolve() if bvh else None,
        bvh_fps,
        tuple((str(k), str(v)) for k, v in bvh_map.items()),
        interpolation,
    )


def _reach(t: _Table) -> tuple[tuple[str, str], ...]:
    reach = t.get("start_reach", dict, {}, expected="a table of effector = feature names")
    for k, v in reach.items():
        if not isinstance(v, str):
            raise t.err(f"start_reach.{k}", "a garment feature name", v)
    return tuple(reach.items())


def _friction(t: _Table) -> tuple[tuple[str, float], ...]:
    table = t.get("friction", dict, {}, expected="a table of body segment = friction coefficient")
    for k, v in table.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 10:
            raise t.err(f"friction.{k}", "a friction coefficient within 0..10", v)
    return tuple((k, float(v)) for k, v in table.items())


def _action(data: Any, i: int, file: str) -> ActionSpec:
    t = _Table(data, f"actions[{i}]", file)
    kind = t.choice("type", ACTION_TYPES, None)
    params = []
    for key, (types, required, default) in ACTION_KEYS[kind].items():
        v = t.get(key, types, default, required, _type_name(types))
        if key == "duration_s" and v is not None and not 0 < v <= 600:
            raise t.err(key, "a duration within 0..600 s", v)
        if isinstance(v, list):
            if not v or not all(isinstance(x, str) for x in v):
                raise t.err(key, "a list of names", v)
            v = tuple(v)
        params.append((key, v))
    t.done()
    if kind in ("align", "grip", "release"):
        _check_effector_lists(t, dict(params))
    return ActionSpec(kind, tuple(params), i)


def _check_helper_only(actions, assistant_kind: str, file: str) -> None:
    """A Drag's ``follow`` and a Release's ``retreat_m`` are a helper's hand behaviours
    (``planners.follow``): the person's hands track their reference motion, and a robot
    moves on planned paths under its tool-speed cap and the person's keep-out."""
    for a in actions:
        for key, off in (("follow", False), ("retreat_m", 0.0)):
            v = a.get(key)
            if v is None or v == off:
                continue
            if key == "retreat_m" and not 0.0 < v <= 1.0:
                raise ScenarioError(
                    f"{file}: actions[{a.index}].retreat_m: expected a distance within "
                    f"0..1 m, got {v!r}"
                )
            if a.get("actor") != "assistant" or assistant_kind != "human":
                raise ScenarioError(
                    f"{file}: actions[{a.index}].{key}: expected only on a helper's action "
                    f"(actor = 'assistant' with [assistant] kind = 'human'), got actor "
                    f"{a.get('actor')!r} with an assistant of kind {assistant_kind!r}"
                )


def _check_effector_lists(t: _Table, params: dict) -> None:
    """An action of several effectors (Align, Grip, Release) names them once each, and one
    feature (and 'inside' region) per effector."""
    effectors = params["effector"]
    if isinstance(effectors, str):
        for key in ("feature", "inside"):
            if isinstance(params.get(key), tuple):
                raise t.err(key, "one name, as 'effector' names one effector", list(params[key]))
        return
    if len(set(effectors)) != len(effectors):
        raise t.err("effector", "distinct effectors", list(effectors))
    for key in ("feature", "inside"):
        v = params.get(key)
        if v is not None and (isinstance(v, str) or len(v) != len(effectors)):
            raise t.err(
                key,
                f"a list of {len(effectors)} names, one per effector in 'effector'",
                v if isinstance(v, str) else list(v),
            )


def parse_scenario(text: str, path: Path | str = "<scenario>") -> Scenario:
    """Parse scenario TOML ``text``; ``path`` names the file in errors and resolves paths.

    Raises:
        ScenarioError: for malformed TOML, unknown keys, wrong types or values.
    """
    path = Path(path)
    file = path.name
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{file}: not valid TOML: {exc}") from None
    top = _Table(data, "", file)
    top.where = "(top level)"
    sc = top.table("scenario")
    sc.where = "[scenario]"
    name = sc.get("name", str, path.stem)
    description = sc.get("description", str, "")
    seed = sc.get("seed", int, 0)
    sc.done()

    h = top.table("human")
    h.where = "[human]"
    human = HumanSpec(
        height_m=h.number("height_m", 1.75, 0.5, 2.5),
        mass_kg=h.number("mass_kg", 70.0, 10, 300),
        pose=h.choice("pose", ("standing", "sitting"), "standing"),
        position=h.vector("position", 2, [0.0, 0.0]),
        yaw_deg=h.number("yaw_deg", 0.0, -360, 360),
        seat_height_m=h.number("seat_height_m", 0.45, 0.2, 1.0),
        start_reach=_reach(h),
        friction=_friction(h),
    )
    h.done()

    g = top.table("garment")
    g.where = "[garment]"
    kind = g.get("kind", str, None)
    gfile = g.get("file", str, None)
    if (kind is None) == (gfile is None):
        raise ScenarioError(
            f"{file}: [garment]: give exactly one of 'kind' (robe, jacket, vest, shorts) or 'file' (an OBJ)"
        )
    if kind is not None and kind not in GARMENT_KINDS:
        raise g.err("kind", "one of " + ", ".join(repr(k) for k in GARMENT_KINDS), kind)
    pinned = g.get("pinned", list, [], expected="a list of feature names")
    if not all(isinstance(x, str) for x in pinned):
        raise g.err("pinned", "a list of feature names", pinned)
    tri = g.get("triangles", int, 2000, expected="an integer within 50..200000")
    if not 50 <= tri <= 200_000:
        raise g.err("triangles", "an integer within 50..200000", tri)
    mesh = {}  # the generated torso garments' mesh options
    for key in ("symmetric", "even_sleeves", "fixed_armholes"):
        mesh[key] = g.get(key, bool, False)
        if mesh[key] and kind not in TORSO_KINDS:
            raise g.err(
                key,
                "false unless kind is 'robe', 'jacket' or 'vest' (a generated torso garment)",
                mesh[key],
            )
    garment = GarmentSpec(
        kind=kind,
        file=(path.parent / gfile).resolve() if gfile else None,
        triangles=tri,
        material=g.get("material", str, None),
        friction=g.number("friction", None, 0.0, 2.0),
        offset=g.vector("offset", 3, [0.0, 0.0, 0.0]),
        yaw_deg=g.number("yaw_deg", 0.0, -360, 360),
        pitch_deg=g.number("pitch_deg", 0.0, -90, 90),
        roll_deg=g.number("roll_deg", 0.0, -180, 180),
        pinned=tuple(pinned),
        **mesh,
    )
    g.done()

    a = top.table("assistant")
    a.where = "[assistant]"
    akind = a.choice("kind", ("none", "human", "robot"), "none")
    robot = a.get("robot", str, None)
    if akind == "robot" and robot is None:
        raise ScenarioError(
            f"{file}: [assistant]: kind = 'robot' needs robot = 'ur5e' or 'open-manipulator-x'"
        )
    tool = a.get("tool", str, None)
    if tool is not None and akind != "robot":
        raise a.err("tool", "no tool: only a robot assistant carries one", tool)
    lookahead = a.number("lookahead_s", 0.0, 0.0, 60.0)
    if lookahead and akind != "robot":
        raise a.err(
            "lookahead_s", "no lookahead: only a robot assistant plans around the person", lookahead
        )
    home = a.get("home_deg", list, None)
    if home is not None and not all(isinstance(x, int | float) for x in home):
        raise a.err("home_deg", "a list of joint angles in degrees", home)
    assistant = AssistantSpec(
        kind=akind,
        robot=robot,
        position=a.vector("position", 3, [0.0, 0.0, 0.0]),
        yaw_deg=a.number("yaw_deg", 0.0, -360, 360),
        height_m=a.number("height_m", 1.75, 0.5, 2.5),
        mass_kg=a.number("mass_kg", 70.0, 10, 300),
        home_deg=tuple(float(x) for x in home) if home is not None else None,
        start_reach=_reach(a),
        tool=tool,
        lookahead_s=lookahead,
    )
    am = a.table("motion")
    am.where = "[assistant.motion]"
    assistant_motion = _motion(am, path.parent)
    a.done()

    m = top.table("motion")
    m.where = "[motion]"
    human_motion = _motion(m, path.parent)

    s = top.table("simulation")
    s.where = "[simulation]"
    ts = s.get("time_step_s", (int, float), None, expected="a step in seconds within 1e-5..0.02")
    if ts is not None and not 1e-5 <= ts <= 0.02:
        raise s.err("time_step_s", "a step in seconds within 1e-5..0.02", ts)
    bend_ref = s.get(
        "bending_reference_triangles", int, None, expected="an integer within 50..200000"
    )
    if bend_ref is not None and not 50 <= bend_ref <= 200000:
        raise s.err("bending_reference_triangles", "an integer within 50..200000", bend_ref)
    sim = SimSpec(
        time_step_s=ts,
        control_rate_hz=s.number("control_rate_hz", 60.0, 5, 1000),
        frame_rate_hz=s.number("frame_rate_hz", 30.0, 1, 120),
        video=s.get("video", bool, True),
        camera_yaw_deg=s.number("camera_yaw_deg", 50.0, -360, 360),
        camera_pitch_deg=s.number("camera_pitch_deg", -12.0, -89, 89),
        camera_distance_m=s.number("camera_distance_m", 2.8, 0.3, 20),
        camera_target=s.vector("camera_target", 3, [0.0, 0.0, 1.05]),
        grip_slip_weights=s.number("grip_slip_weights", 0.0, 0, 1000),
        grip_contact=s.get("grip_contact", bool, True),
        body_velocity=s.get("body_velocity", bool, False),
        bending_reference_triangles=bend_ref,
        self_collision=s.get("self_collision", bool, False),
    )
    s.done()

    actions_raw = top.get("actions", list, [], expected="an array of [[actions]] tables")
    actions = tuple(_action(d, i, file) for i, d in enumerate(actions_raw))
    if not actions:
        raise ScenarioError(f"{file}: no [[actions]]: a scenario needs an action queue")
    _check_helper_only(actions, akind, file)
    top.done()
    return Scenario(
        name=name,
        path=path,
        description=description,
        seed=seed,
        human=human,
        garment=garment,
        assistant=assistant,
        human_motion=human_motion,
        assistant_motion=assistant_motion,
        actions=actions,
        sim=sim,
    )


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Load a scenario file, or a shipped scenario by name (``robe-assisted``).

    Raises:
        ScenarioError: unknown name or unreadable file, or any parse error.
    """
    p = Path(path_or_name)
    if not p.suffix and not p.exists():
        shipped = SHIPPED / f"{p.name}.toml"
        if not shipped.is_file():
            raise ScenarioError(
                f"no scenario file {str(p)!r} and no shipped scenario of that name; "
                f"shipped: {', '.join(shipped_scenarios())}"
            )
        p = Path(str(shipped))
    try:
        text = p.read_text()
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read scenario: {exc.strerror}") from None
    return parse_scenario(text, p)


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    return sorted(f.name[:-5] for f in SHIPPED.iterdir() if f.name.endswith(".toml"))


def without_feedback(sc: Scenario) -> Scenario:
    """The paper's ablation: every Align moves straight at its feature (``feedback =
    false``); the name gets ``-nofeedback`` so that its run folder says so."""
    actions = tuple(
        dataclasses.replace(
            a, params=tuple((k, False if k == "feedback" else v) for k, v in a.params)
        )
        for a in sc.actions
    )
    return dataclasses.replace(sc, actions=actions, name=f"{sc.name}-nofeedback")
