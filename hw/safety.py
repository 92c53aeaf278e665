"""The safety envelope: joint and Cartesian limits a trajectory must keep before anything moves.

Joint limits (position, velocity, acceleration, jerk) come from the robot model; velocity,
acceleration and jerk are finite differences of the samples. Cartesian limits are optional:
a tool-speed cap (default 0.25 m/s, the customary reduced speed for a tool near a person) and
keep-out volumes (spheres, axis-aligned boxes, e.g. around the head) checked against the
model's forward kinematics (``tool_pose`` and ``link_points``).

Example:
    >>> from robots import get_robot
    >>> m = get_robot("open-manipulator-x")
    >>> env = SafetyEnvelope.from_model(m, cartesian=CartesianLimits())
    >>> env.cartesian.tool_speed_max_m_s
    0.25
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from hw.trajectory import Trajectory

DEFAULT_TOOL_SPEED_M_S = 0.25
"""Tool-speed cap near a person: 250 mm/s, the customary reduced speed (see docs/hw.md)."""

_REL_TOL = 1e-9


class ArmModel(Protocol):
    """What the envelope needs from a robot model (see ``robots.RobotModel``)."""

    name: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    max_jerk: np.ndarray

    def tool_pose(self, q: np.ndarray) -> np.ndarray: ...

    def link_points(self, q: np.ndarray) -> np.ndarray: ...


class SafetyViolation(ValueError):
    """A trajectory that breaks the envelope; nothing was sent to the robot.

    Attributes:
        sample: index of the first sample of the offending finite-difference stencil.
        joint: joint name (``None`` for Cartesian limits).
        quantity: ``"position"``, ``"velocity"``, ``"acceleration"``, ``"jerk"``,
            ``"tool_speed"`` or ``"keep_out"``.
        value: the value found.
        limit: the limit broken.
    """

    def __init__(
        self,
        source: str,
        sample: int,
        time_s: float,
        quantity: str,
        value: float,
        limit: float,
        unit: str,
        joint: str | None = None,
        note: str = "",
    ) -> None:
        who = f"joint {joint!r}" if joint else "tool"
        msg = (
            f"{source}: sample {sample} (t={time_s:.4f} s), {who}: {quantity} {value:.6g} {unit} "
            f"breaks the limit {limit:.6g} {unit}"
        )
        if note:
            msg += f" ({note})"
        super().__init__(msg)
        self.source = source
        self.sample = sample
        self.time_s = time_s
        self.joint = joint
        self.quantity = quantity
        self.value = value
        self.limit = limit


@dataclass(frozen=True)
class KeepOutSphere:
    """A sphere no arm point may enter (base frame, metres)."""

    name: str
    center: tuple[float, float, float]
    radius_m: float

    def depth(self, points: np.ndarray) -> np.ndarray:
        """How far each point is inside (positive) or outside (negative)."""
        return self.radius_m - np.linalg.norm(points - np.asarray(self.center), axis=-1)


@dataclass(frozen=True)
class KeepOutBox:
    """An axis-aligned box no arm point may enter (base frame, metres)."""

    name: str
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def depth(self, points: np.ndarray) -> np.ndarray:
        """How far each point is inside (positive, distance to the nearest face) or outside."""
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        inside = np.minimum(points - lo, hi - points).min(axis=-1)
        return inside


KeepOut = KeepOutSphere | KeepOutBox


@dataclass(frozen=True)
class CartesianLimits:
    """Optional Cartesian limits.

    Attributes:
        tool_speed_max_m_s: tool-speed cap (default 0.25 m/s).
        speed_zone: where the cap applies; ``None`` means everywhere (the assistant always
            works near the person).
        keep_out: volumes no arm point (``link_points``) nor the tool may enter.
        margin_m: extra clearance added to every keep-out volume.
    """

    tool_speed_max_m_s: float = DEFAULT_TOOL_SPEED_M_S
    speed_zone: KeepOutSphere | None = None
    keep_out: tuple[KeepOut, ...] = ()
    margin_m: float = 0.0


@dataclass(frozen=True)
class SafetyEnvelope:
    """Joint limits (from the model, optionally scaled down) plus optional Cartesian limits."""

    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    max_jerk: np.ndarray
    joint_names: tuple[str, ...]
    cartesian: CartesianLimits | None = None
    model: ArmModel | None = field(default=None, repr=False, compare=False)

    @classmethod
    def from_model(
        cls,
        model: ArmModel,
        *,
        cartesian: CartesianLimits | None = None,
        dynamic_scale: float = 1.0,
    ) -> SafetyEnvelope:
        """Envelope from a robot model's limits.

        Args:
            model: the robot model.
            cartesian: optional Cartesian limits (checked with the model's kinematics).
            dynamic_scale: fraction (0, 1] of the model's velocity, acceleration and jerk
                limits to allow.
        """
        if not 0 < dynamic_scale <= 1:
            raise ValueError(f"dynamic_scale: expected a number in (0, 1], got {dynamic_scale}")
        return cls(
            lower=np.asarray(model.lower, float),
            upper=np.asarray(model.upper, float),
            max_velocity=np.asarray(model.max_velocity, float) * dynamic_scale,
            max_acceleration=np.asarray(model.max_acceleration, float) * dynamic_scale,
            max_jerk=np.asarray(model.max_jerk, float) * dynamic_scale,
            joint_names=tuple(model.joint_names),
            cartesian=cartesian,
            model=model,
        )


@dataclass(frozen=True)
class LimitMargins:
    """Peak fraction of each limit a trajectory uses (1.0 = at the limit).

    ``keep_out_clearance_m`` is the smallest distance between an arm point and a keep-out
    volume (``None`` without keep-out volumes).
    """

    velocity: float
    acceleration: float
    jerk: float
    position: float
    tool_speed: float | None = None
    peak_tool_speed_m_s: float | None = None
    keep_out_clearance_m: float | None = None

    def as_dict(self) -> dict[str, float | None]:
        return {
            "position": self.position,
            "velocity": self.velocity,
            "acceleration": self.acceleration,
            "jerk": self.jerk,
            "tool_speed": self.tool_speed,
            "peak_tool_speed_m_s": self.peak_tool_speed_m_s,
            "keep_out_clearance_m": self.keep_out_clearance_m,
        }


def finite_differences(times: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, ...]:
    """Velocity, acceleration and jerk by finite differences on a (possibly uneven) grid.

    Row ``i`` of each result belongs to the stencil that starts at sample ``i``.

    Returns:
        (velocity (n-1, j), acceleration (n-2, j), jerk (n-3, j)) in rad/s, rad/s^2, rad/s^3.
    """
    t = np.asarray(times, float)
    q = np.asarray(positions, float)
    v = np.diff(q, axis=0) / np.diff(t)[:, None]
    tv = 0.5 * (t[1:] + t[:-1])
    a = np.diff(v, axis=0) / np.diff(tv)[:, None] if len(tv) > 1 else np.zeros((0, q.shape[1]))
    ta = 0.5 * (tv[1:] + tv[:-1])
    j = np.diff(a, axis=0) / np.diff(ta)[:, None] if len(ta) > 1 else np.zeros((0, q.shape[1]))
    return v, a, j


def _first_breach(values: np.ndarray, limit: np.ndarray) -> tuple[int, int] | None:
    over = np.abs(values) > limit * (1 + _REL_TOL)
    if not over.any():
        return None
    i, j = np.argwhere(over)[0]
    return int(i), int(j)


def check_trajectory(traj: Trajectory, envelope: SafetyEnvelope, *, note: str = "") -> LimitMargins:
    """Refuse a trajectory that breaks the envelope; return the margins it keeps.

    Args:
        traj: the trajectory.
        envelope: limits to keep.
        note: added to the error message (e.g. ``"after resampling to 500 Hz"``).

    Raises:
        SafetyViolation: the earliest broken limit, naming sample, joint and limit.
    """
    if tuple(traj.joint_names) != envelope.joint_names:
        raise ValueError(
            f"{traj.source}: joint names {list(traj.joint_names)} do not match the envelope's "
            f"{list(envelope.joint_names)}"
        )
    src, t, q, names = traj.source, traj.times, traj.positions, traj.joint_names
    for mask, limit, word in (
        (q < envelope.lower - _REL_TOL, envelope.lower, "lower"),
        (q > envelope.upper + _REL_TOL, envelope.upper, "upper"),
    ):
        if mask.any():
            i, j = (int(x) for x in np.argwhere(mask)[0])
            raise SafetyViolation(
                src, i, t[i], f"position ({word} limit)", q[i, j], limit[j], "rad", names[j], note
            )
    v, a, jk = finite_differences(t, q)
    for values, limit, quantity, unit in (
        (v, envelope.max_velocity, "velocity", "rad/s"),
        (a, envelope.max_acceleration, "acceleration", "rad/s^2"),
        (jk, envelope.max_jerk, "jerk", "rad/s^3"),
    ):
        hit = _first_breach(values, limit)
        if hit is not None:
            i, j = hit
            raise SafetyViolation(
                src, i, t[i], quantity, abs(values[i, j]), limit[j], unit, names[j], note
            )
    span = np.maximum(envelope.upper - envelope.lower, 1e-12)
    centre = 0.5 * (envelope.upper + envelope.lower)
    margins = dict(
        position=float(np.max(np.abs(q - centre) / (0.5 * span))),
        velocity=_peak_ratio(v, envelope.max_velocity),
        acceleration=_peak_ratio(a, envelope.max_acceleration),
        jerk=_peak_ratio(jk, envelope.max_jerk),
    )
    cart = envelope.cartesian
    if cart is None:
        return LimitMargins(**margins)
    if envelope.model is None:
        raise ValueError("Cartesian limits need the envelope's robot model (use from_model)")
    return LimitMargins(**margins, **_check_cartesian(traj, envelope.model, cart, note))


def _peak_ratio(values: np.ndarray, limit: np.ndarray) -> float:
    if values.size == 0:
        return 0.0
    return float(np.max(np.abs(values) / limit))


def _check_cartesian(
    traj: Trajectory, model: ArmModel, cart: CartesianLimits, note: str
) -> dict[str, float | None]:
    src, t, q = traj.source, traj.times, traj.positions
    # Every point of the tool that holds cloth (a hanger's two clamps, not only its middle).
    points_of = getattr(model, "grip_point_positions", None)
    tool = np.array(
        [points_of(row) if points_of else model.tool_pose(row)[None, :3, 3] for row in q]
    )  # (k, g, 3)
    point_speed = np.linalg.norm(np.diff(tool, axis=0), axis=2) / np.diff(t)[:, None]
    if cart.speed_zone is not None:
        mid = 0.5 * (tool[1:] + tool[:-1])
        in_zone = (cart.speed_zone.depth(mid.reshape(-1, 3)) >= 0).reshape(point_speed.shape)
    else:
        in_zone = np.ones(point_speed.shape, bool)
    speed = point_speed.max(axis=1)
    capped = np.where(in_zone, point_speed, 0.0).max(axis=1)
    over = np.flatnonzero(capped > cart.tool_speed_max_m_s * (1 + _REL_TOL))
    if over.size:
        i = int(over[0])
        raise SafetyViolation(
            src, i, t[i], "tool_speed", speed[i], cart.tool_speed_max_m_s, "m/s", None, note
        )
    clearance = None
    if cart.keep_out:
        clearance = np.inf
        for i, row in enumerate(q):
            pts = np.vstack([model.link_points(row), tool[i]])
            for vol in cart.keep_out:
                d = vol.depth(pts) + cart.margin_m
                deepest = float(d.max())
                clearance = min(clearance, -deepest)
                if deepest > 0:
                    raise SafetyViolation(
                        src,
                        i,
                        t[i],
                        "keep_out",
                        deepest,
                        0.0,
                        "m",
                        None,
                        f"an arm point is {deepest:.3f} m inside keep-out volume {vol.name!r}"
                        + (f"; {note}" if note else ""),
                    )
    return dict(
        tool_speed=float(capped.max() / cart.tool_speed_max_m_s) if capped.size else 0.0,
        peak_tool_speed_m_s=float(speed.max()) if speed.size else 0.0,
        keep_out_clearance_m=None if clearance is None else float(clearance),
    )


def resample(
    traj: Trajectory, rate_hz: float, envelope: SafetyEnvelope | None = None
) -> Trajectory:
    """Resample to a controller rate with a C2 cubic spline, then re-check the envelope.

    The spline is clamped (zero velocity) at an end where the trajectory is at rest there,
    otherwise "not-a-knot". Cubic splines can overshoot between samples, so the result is
    checked again: a trajectory that keeps its limits only at its own samples is refused.

    Args:
        traj: the trajectory.
        rate_hz: controller rate (500 for UR e-Series, 125 for CB-series, the bus rate for
            Dynamixel).
        envelope: limits to re-check (recommended; ``None`` skips the check).

    Returns:
        A new trajectory on an even grid ``t0, t0 + 1/rate, ...`` ending exactly at the last
        sample time.

    Raises:
        SafetyViolation: the resampled trajectory breaks a limit.
    """
    from scipy.interpolate import CubicSpline

    if rate_hz <= 0:
        raise ValueError(f"rate_hz: expected a positive rate, got {rate_hz}")
    t, q = traj.times, traj.positions
    dt = 1.0 / rate_hz
    n = int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    grid = t[0] + dt * np.arange(n)
    if grid[-1] < t[-1] - 1e-9:
        grid = np.append(grid, t[-1])
    at_rest = lambda a, b: bool(np.all(np.abs(q[b] - q[a]) < 1e-9))  # noqa: E731
    start = (1, np.zeros(q.shape[1])) if at_rest(0, 1) else "not-a-knot"
    end = (1, np.zeros(q.shape[1])) if at_rest(-2, -1) else "not-a-knot"
    if len(t) < 4 and (start == "not-a-knot" or end == "not-a-knot"):
        start = end = "natural" if len(t) == 2 else "not-a-knot"
    spline = CubicSpline(t, q, axis=0, bc_type=(start, end))
    out = Trajectory(traj.robot, traj.joint_names, grid, spline(grid), traj.source)
    if envelope is not None:
        check_trajectory(out, envelope, note=f"after resampling to {rate_hz:g} Hz")
    return out


def min_jerk_segment(
    q_from: Sequence[float],
    q_to: Sequence[float],
    envelope: SafetyEnvelope,
    rate_hz: float,
    *,
    speed_fraction: float = 0.2,
) -> tuple[np.ndarray, np.ndarray]:
    """A rest-to-rest minimum-jerk move between two poses, slow enough for the envelope.

    Used to bring the arm to a trajectory's first sample. The duration is chosen so that
    peak velocity, acceleration and jerk stay below ``speed_fraction`` of every joint limit.

    Returns:
        (times (n,), positions (n, joints)) sampled at ``rate_hz``.
    """
    a, b = np.asarray(q_from, float), np.asarray(q_to, float)
    dist = np.abs(b - a)
    # Peak |d^k s/dt^k| of the minimum-jerk profile for unit distance and unit duration.
    peaks = (1.875, 5.7735, 60.0)
    f = speed_fraction
    need = [
        np.max(dist * peaks[0] / (f * envelope.max_velocity)),
        np.max(np.sqrt(dist * peaks[1] / (f * envelope.max_acceleration))),
        np.max(np.cbrt(dist * peaks[2] / (f * envelope.max_jerk))),
    ]
    duration = max(0.2, *need)
    n = int(np.ceil(duration * rate_hz)) + 1
    times = np.linspace(0.0, duration, n)
    s = times / duration
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    return times, a + np.outer(shape, b - a)
