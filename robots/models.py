"""Robot arm models: small classes of facts (joints, limits, geometry) plus kinematics.

Sources:
    UR5e: Universal Robots, "DH parameters for calculations of kinematics and dynamics"
        (d1=0.1625, a2=-0.425, a3=-0.3922, d4=0.1333, d5=0.0997, d6=0.0996) and the UR5e
        technical specifications (range +-360 deg, 180 deg/s on every joint, reach 850 mm,
        payload 5 kg). Acceleration and jerk are not on the data sheet: 40 rad/s^2 is
        ur_rtde's own cap; the jerk figure is ours, chosen for smooth motion near a person.
    OpenMANIPULATOR-X (ROBOTIS RM-X52-TNM): ROBOTIS e-Manual, "Specification" and
        "Kinematics" pages (joint offsets 0.012/0.017, 0.0595, 0.024/0.128, 0.124, 0.126 m;
        reach 380 mm; payload 500 g; XM430-W350-T servos, 46 rev/min no-load at 12 V) and
        the joint limits in ROBOTIS's open_manipulator_x description package.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from robots.kinematics import Capsule, KinematicTree, Link, rot_axis, transform

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class RobotModel:
    """Facts about one robot arm.

    Attributes:
        name: model name used in scenario and trajectory files (``"ur5e"``).
        tree: the kinematic tree (joint names, limits, capsules, collision spheres).
        tool_link: index of the link that carries the tool (gripper).
        tool_offset: 4x4 tool frame in the ``tool_link`` frame.
        home: the home pose (rad).
        max_acceleration, max_jerk: per-joint limits (rad/s^2, rad/s^3).
        controller_rate_hz: the controller's command rate.
        reach_m, payload_kg: from the data sheet.
        servo_ids: Dynamixel bus ids, one per joint (empty for other robots).
        tool: which tool the arm carries (``"gripper"``, or ``"hanger"`` for the UR5e).
        tool_mass_kg: mass of a tool beyond the arm's own gripper (counts against the
            payload).
        grip_points: named points in the tool frame that hold cloth: ``tool`` (the tool
            centre) for a gripper; a hanger's two clamps as well.
    """

    name: str
    tree: KinematicTree
    tool_link: int
    tool_offset: np.ndarray
    home: np.ndarray
    max_acceleration: np.ndarray
    max_jerk: np.ndarray
    controller_rate_hz: float
    reach_m: float
    payload_kg: float
    servo_ids: tuple[int, ...] = ()
    description: str = ""
    tool: str = "gripper"
    tool_mass_kg: float = 0.0
    grip_points: tuple[tuple[str, tuple[float, float, float]], ...] = (("tool", (0.0, 0.0, 0.0)),)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.tree.joint_names

    @property
    def lower(self) -> np.ndarray:
        return self.tree.lower

    @property
    def upper(self) -> np.ndarray:
        return self.tree.upper

    @property
    def max_velocity(self) -> np.ndarray:
        return self.tree.max_velocity

    @property
    def n(self) -> int:
        return self.tree.n

    def tool_pose(self, q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """4x4 tool frame (base frame unless ``base`` is given)."""
        return self.tree.fk(q, base)[self.tool_link] @ self.tool_offset

    def grip_point_positions(self, q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """Every grip point (see ``grip_points``) for pose ``q``, shape (g, 3)."""
        T = self.tool_pose(q, base)
        local = np.array([p for _, p in self.grip_points], dtype=float)
        return local @ T[:3, :3].T + T[:3, 3]

    def link_points(self, q: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """Points along the arm (capsule ends and the tool), shape (k, 3), for keep-out checks."""
        T = self.tree.fk(q, base)
        pts = []
        for k, link in enumerate(self.tree.links):
            for c in link.capsules:
                for p in (c.a, c.b):
                    pts.append(T[k, :3, :3] @ np.array(p) + T[k, :3, 3])
        tool = T[self.tool_link] @ self.tool_offset
        pts += [tool[:3, :3] @ np.array(p) + tool[:3, 3] for _, p in self.grip_points]
        return np.array(pts)

    @cached_property
    def urdf(self) -> str:
        from robots.kinematics import to_urdf

        return to_urdf(self.tree, self.name, rgba=(0.55, 0.6, 0.7, 1.0))


def _dh_fixed(d: float, a: float, alpha: float) -> np.ndarray:
    """The fixed part Tz(d) Tx(a) Rx(alpha) of one standard DH row."""
    return transform(None, (0, 0, d)) @ transform(None, (a, 0, 0)) @ transform(rot_axis(X, alpha))


def _spheres_along(a, b, radius: float, count: int):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return tuple(
        (tuple(float(v) for v in a + (b - a) * t), radius) for t in np.linspace(0, 1, count)
    )


# The hanger tool: a bar across the tool with a clip hanging from each end, like a skirt
# hanger that holds a robe open by both shoulders (what a helper does with two hands).
# Its width is the distance between the robe's armhole tops (0.50-0.52 m at every
# resolution); the bar sits HANGER_DROP_M back from the clips (toward the flange) so
# that the robe's yoke between them hangs free, as between two hands. A 16 mm carbon
# tube with two clips weighs about 80 g, counted against the payload.
HANGER_WIDTH_M = 0.5
HANGER_DROP_M = 0.12
HANGER_RADIUS_M = 0.015
HANGER_CLIP_RADIUS_M = 0.008
HANGER_MASS_KG = 0.08
# A soft pad at each clip's grip point, a foam roll along the bar (3 cm radius, 12 cm
# long): the armhole's rim lies over it as it lies over a helper's hand, instead of
# folding shut around a thin clip (measured at 2124 triangles, the hanger draft: with
# the pads the person's hand is inside the left sleeve for 30% of the run, never without;
# the left arm reaches 100% in, 62% without). The pads are collision spheres too, so
# that planning keeps them off the person like the rest of the robot.
HANGER_PAD_RADIUS_M = 0.03
HANGER_PAD_HALF_LENGTH_M = 0.06


def _with_hanger(link: Link, tool_offset: np.ndarray) -> Link:
    """``link`` carrying the hanger (link frame): the bar along the tool frame's y axis,
    ``HANGER_DROP_M`` back along its z axis, a clip from each end down to its grip point,
    and a pad along the bar at each grip point."""
    w, r, c = HANGER_WIDTH_M / 2, HANGER_RADIUS_M, HANGER_CLIP_RADIUS_M
    pr, pl = HANGER_PAD_RADIUS_M, HANGER_PAD_HALF_LENGTH_M

    def at(y: float, z: float) -> tuple[float, float, float]:
        return tuple(float(v) for v in (tool_offset @ [0.0, y, z, 1.0])[:3])

    capsules = [Capsule(at(-w, -HANGER_DROP_M), at(w, -HANGER_DROP_M), r)]
    spheres = _spheres_along(at(-w, -HANGER_DROP_M), at(w, -HANGER_DROP_M), r, int(2 * w / r) + 1)
    for y in (-w, w):
        capsules.append(Capsule(at(y, -HANGER_DROP_M), at(y, 0.0), c))
        spheres += _spheres_along(at(y, -HANGER_DROP_M), at(y, 0.0), c, int(HANGER_DROP_M / c) + 1)
        capsules.append(Capsule(at(y - pl, 0.0), at(y + pl, 0.0), pr))
        spheres += _spheres_along(at(y - pl, 0.0), at(y + pl, 0.0), pr, int(2 * pl / pr) + 1)
    return replace(link, capsules=link.capsules + tuple(capsules), spheres=link.spheres + spheres)


def _tool_facts(tool: str) -> dict:
    """The RobotModel fields that follow from the tool."""
    if tool != "hanger":
        return {"tool": tool}
    return {
        "tool": tool,
        "tool_mass_kg": HANGER_MASS_KG,
        "grip_points": (
            ("tool", (0.0, 0.0, 0.0)),
            ("left_clamp", (0.0, HANGER_WIDTH_M / 2, 0.0)),
            ("right_clamp", (0.0, -HANGER_WIDTH_M / 2, 0.0)),
        ),
    }


def ur5e(tool_length: float = 0.15, tool: str = "gripper") -> RobotModel:
    """Universal Robots UR5e with a tool ``tool_length`` metres past the flange.

    ``tool`` is ``"gripper"`` (a parallel gripper: one grip point, ``tool``) or
    ``"hanger"`` (a bar of :data:`HANGER_WIDTH_M` across the tool frame's y axis with a
    clamp at each end: grip points ``left_clamp`` (+y), ``right_clamp`` (-y) and ``tool``
    at its middle).
    """
    d = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
    a = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
    alpha = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]
    radii = [0.06, 0.055, 0.045, 0.045, 0.045, 0.04]
    names = [
        "shoulder_pan",
        "shoulder_lift",
        "elbow",
        "wrist_1",
        "wrist_2",
        "wrist_3",
    ]
    links = []
    origin = np.eye(4)
    for i in range(6):
        end = (a[i], 0.0, d[i])
        if i == 5:  # the gripper extends the last link
            end = (0.0, 0.0, d[i] + tool_length)
        n_sph = max(2, int(np.ceil(np.linalg.norm(end) / radii[i])) + 1)
        capsules = (Capsule((0.0, 0.0, 0.0), end, radii[i]),)
        spheres = _spheres_along((0, 0, 0), end, radii[i], n_sph)
        links.append(
            Link(
                name=names[i],
                parent=i - 1,
                origin=origin,
                axis=Z,
                lower=-2 * np.pi,
                upper=2 * np.pi,
                max_velocity=np.pi,
                capsules=capsules,
                spheres=spheres,
            )
        )
        origin = _dh_fixed(d[i], a[i], alpha[i])
    tool_offset = transform(None, (0, 0, d[5] + tool_length))
    if tool == "hanger":
        links[5] = _with_hanger(links[5], tool_offset)
    tree = KinematicTree(
        links, base_name="ur5e_base", base_capsules=(Capsule((0, 0, 0), (0, 0, 0.09), 0.075),)
    )
    return RobotModel(
        name="ur5e",
        tree=tree,
        tool_link=5,
        tool_offset=tool_offset,
        home=np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]),
        max_acceleration=np.full(6, 40.0),
        max_jerk=np.full(6, 400.0),
        controller_rate_hz=500.0,
        reach_m=0.85,
        payload_kg=5.0,
        description="Universal Robots UR5e (e-Series), DH parameters from Universal Robots",
        **_tool_facts(tool),
    )


def open_manipulator_x(tool: str = "gripper") -> RobotModel:
    """ROBOTIS OpenMANIPULATOR-X: four XM430-W350-T joints and a gripper (``tool =
    "gripper"``) or a hanger (see :func:`ur5e`; its bar lies along the pitch axes, so it
    stays level)."""
    offsets = [(0.012, 0.0, 0.017), (0.0, 0.0, 0.0595), (0.024, 0.0, 0.128), (0.124, 0.0, 0.0)]
    axes = [Z, Y, Y, Y]
    # ROBOTIS's open_manipulator_x joint limits, as fractions of pi.
    limits = [(-0.9, 0.9), (-0.57, 0.5), (-0.3, 0.44), (-0.57, 0.65)]
    ends = [(0.0, 0.0, 0.0595), (0.024, 0.0, 0.128), (0.124, 0.0, 0.0), (0.126, 0.0, 0.0)]
    names = ["joint1", "joint2", "joint3", "joint4"]
    xm430_speed = 46 * 2 * np.pi / 60  # rad/s, no load at 12 V
    links = [
        Link(
            name=names[i],
            parent=i - 1,
            origin=transform(None, offsets[i]),
            axis=axes[i],
            lower=limits[i][0] * np.pi,
            upper=limits[i][1] * np.pi,
            max_velocity=0.8 * xm430_speed,
            capsules=(Capsule((0, 0, 0), ends[i], 0.022),),
            spheres=_spheres_along(
                (0, 0, 0), ends[i], 0.022, 3 + int(np.linalg.norm(ends[i]) / 0.03)
            ),
        )
        for i in range(4)
    ]
    tool_offset = transform(None, (0.126, 0.0, 0.0))
    if tool == "hanger":
        links[3] = _with_hanger(links[3], tool_offset)
    tree = KinematicTree(
        links, base_name="omx_base", base_capsules=(Capsule((0, 0, 0), (0, 0, 0.017), 0.03),)
    )
    return RobotModel(
        name="open-manipulator-x",
        tree=tree,
        tool_link=3,
        tool_offset=tool_offset,
        home=np.zeros(4),
        max_acceleration=np.full(4, 10.0),
        max_jerk=np.full(4, 100.0),
        controller_rate_hz=100.0,
        reach_m=0.38,
        payload_kg=0.5,
        servo_ids=(11, 12, 13, 14),
        description="ROBOTIS OpenMANIPULATOR-X (XM430-W350-T), kinematics from the ROBOTIS e-Manual",
        **_tool_facts(tool),
    )


_FACTORIES = {"ur5e": ur5e, "open-manipulator-x": open_manipulator_x}


def robot_names() -> tuple[str, ...]:
    """Names accepted by :func:`get_robot`."""
    return tuple(_FACTORIES)


# The tools each robot can carry (the first is its default).
TOOLS = {"ur5e": ("gripper", "hanger"), "open-manipulator-x": ("gripper", "hanger")}


def get_robot(name: str, tool: str | None = None) -> RobotModel:
    """The robot model called ``name``, carrying ``tool`` (its default when None).

    Raises:
        KeyError: for an unknown name or a tool the robot cannot carry, listing the known ones.
    """
    if name not in _FACTORIES:
        raise KeyError(f"unknown robot {name!r}; expected one of: {', '.join(_FACTORIES)}")
    if tool is None or tool == TOOLS[name][0]:
        return _FACTORIES[name]()
    if tool not in TOOLS[name]:
        raise KeyError(
            f"unknown tool {tool!r} for {name}; expected one of: {', '.join(TOOLS[name])}"
        )
    return _FACTORIES[name](tool=tool)
