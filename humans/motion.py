"""Reference motion: keyframes interpolated smoothly, and poses sampled from mocap.

A :class:`ReferenceMotion` maps time to a full joint vector. Keyframes name only the joints
they move; the others keep the ``base`` pose. Interpolation is a cubic spline with zero
velocity at the first and last keyframe (C2-smooth between them), clamped to the joint
limits; or, with ``rest_to_rest``, a minimum-jerk move from each keyframe to the next that
stops at every keyframe (a robot's: its motion between two keyframes then depends on
those two alone); or, with ``local``, a shape-preserving cubic (PCHIP slopes, zero at the
first and last keyframe) that passes through the keyframes, stopping only where a joint
turns back (so it overshoots none of them), and whose stretch between two keyframes
depends on those two and one either side alone (C1-smooth), so a queue's later keyframes
can be tuned without moving what comes before.

A keyframe marked ``rest`` stops every joint there, whichever interpolation: the spline
is cut at it into pieces, each clamped at its ends, so the motion up to a rest keyframe
does not depend on any keyframe after it (a queue can be extended past a pose that works
without changing how it gets there).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PchipInterpolator


@dataclass(frozen=True)
class Keyframe:
    """Named joint values (rad, m) at ``time_s``; ``rest``: every joint stops there."""

    time_s: float
    joints: Mapping[str, float]
    rest: bool = False


class ReferenceMotion:
    """Time -> joint vector for one kinematic tree.

    Args:
        tree: a ``robots.kinematics.KinematicTree`` (names and limits).
        base: the pose joints not named by any keyframe keep (full vector).
        keyframes: at least one keyframe; times strictly increasing.
        rest_to_rest: stop at every keyframe (minimum-jerk moves between them).
        local: a local shape-preserving cubic instead of one spline through all keyframes.

    Example:
        >>> from humans import Human
        >>> h = Human()
        >>> m = ReferenceMotion(h.tree, h.standing(), [Keyframe(0, {}), Keyframe(1, {"l_elbow": 1.0})])
        >>> round(float(m.at(1.0)[h.tree.index("l_elbow")]), 3)
        1.0
    """

    def __init__(
        self,
        tree,
        base: np.ndarray,
        keyframes: Sequence[Keyframe],
        rest_to_rest: bool = False,
        local: bool = False,
    ) -> None:
        if not keyframes:
            raise ValueError("a reference motion needs at least one keyframe")
        times = np.array([k.time_s for k in keyframes], dtype=float)
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"keyframe times must increase strictly, got {times.tolist()}")
        self.tree = tree
        self.times = times
        self.base = np.asarray(base, dtype=float)
        # Each keyframe carries the previous keyframe's values for joints it omits.
        rows = []
        current = self.base.copy()
        for k in keyframes:
            current = current.copy()
            for name, value in k.joints.items():
                current[tree.index(name)] = value
            rows.append(current)
        self.poses = np.array(rows)
        self.rest_to_rest = rest_to_rest
        rests = [0] + [i for i, k in enumerate(keyframes) if k.rest and 0 < i < len(times) - 1]
        rests.append(len(times) - 1)
        # Pieces between rest keyframes (the first and last are at rest too): (end time, curve).
        self._pieces = []
        if len(times) > 1 and not rest_to_rest:
            if local:
                slopes = PchipInterpolator(times, self.poses, axis=0).derivative()(times)
                slopes[rests] = 0.0
            for a, b in zip(rests[:-1], rests[1:], strict=True):
                t, poses = times[a : b + 1], self.poses[a : b + 1]
                if local:
                    piece = CubicHermiteSpline(t, poses, slopes[a : b + 1], axis=0)
                else:
                    piece = CubicSpline(t, poses, axis=0, bc_type="clamped")
                self._pieces.append((times[b], piece))

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def at(self, t: float) -> np.ndarray:
        """The reference pose at time ``t`` (held constant outside the keyframes)."""
        t = float(np.clip(t, self.times[0], self.times[-1]))
        if self.rest_to_rest and len(self.times) > 1:
            k, s, _ = self._segment(t)
            a, b = self.poses[k], self.poses[k + 1]
            return self.tree.clamp(a + (b - a) * (10 * s**3 - 15 * s**4 + 6 * s**5))
        if not self._pieces:
            return self.tree.clamp(self.poses[0])
        return self.tree.clamp(self._curve(t)(t))

    def velocity(self, t: float) -> np.ndarray:
        if len(self.times) == 1 or t <= self.times[0] or t >= self.times[-1]:
            return np.zeros(self.tree.n)
        if self.rest_to_rest:
            k, s, span = self._segment(float(t))
            a, b = self.poses[k], self.poses[k + 1]
            return (b - a) * (30 * s**2 - 60 * s**3 + 30 * s**4) / span
        return self._curve(t)(t, 1)

    def _curve(self, t: float):
        """The piece of the spline that holds time ``t``."""
        for end, curve in self._pieces:
            if t <= end:
                return curve
        return self._pieces[-1][1]

    def _segment(self, t: float) -> tuple[int, float, float]:
        """(index of the keyframe before ``t``, progress 0..1 to the next, span in s)."""
        k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))
        span = float(self.times[k + 1] - self.times[k])
        return k, (t - self.times[k]) / span, span


def keyframes_from_tables(
    tables: Sequence[Mapping], tree, source: str = "motion"
) -> list[Keyframe]:
    """Keyframes from parsed tables ``{time_s, joints_deg = {...}, joints_m = {...}}``.

    Angles of revolute joints are given in degrees (``joints_deg``), positions of
    prismatic joints (the pelvis translation) in metres (``joints_m``).

    Raises:
        ValueError: naming ``source``, the keyframe and the key that is wrong.
        KeyError: for an unknown joint name.
    """
    out = []
    for i, tab in enumerate(tables):
        where = f"{source}: keyframes[{i}]"
        if not isinstance(tab.get("time_s"), int | float):
            raise ValueError(f"{where}.time_s: expected a number of seconds")
        unknown = set(tab) - {"time_s", "joints_deg", "joints_m", "rest"}
        if unknown:
            raise ValueError(
                f"{where}: unknown key(s) {sorted(unknown)}; "
                "expected time_s, joints_deg, joints_m, rest"
            )
        if not isinstance(tab.get("rest", False), bool):
            raise ValueError(f"{where}.rest: expected true or false, got {tab['rest']!r}")
        joints = {}
        for key, kind, scale in (
            ("joints_deg", "revolute", np.pi / 180),
            ("joints_m", "prismatic", 1.0),
        ):
            for name, value in tab.get(key, {}).items():
                try:
                    link = tree.links[tree.index(name)]
                except KeyError as exc:
                    raise KeyError(f"{where}.{key}.{name}: {exc.args[0]}") from None
                if link.kind != kind:
                    other = "joints_m" if key == "joints_deg" else "joints_deg"
                    raise ValueError(
                        f"{where}.{key}.{name}: a {link.kind} joint belongs in {other}"
                    )
                if not isinstance(value, int | float) or isinstance(value, bool):
                    raise ValueError(f"{where}.{key}.{name}: expected a number, got {value!r}")
                joints[name] = float(value) * scale
        out.append(Keyframe(float(tab["time_s"]), joints, bool(tab.get("rest", False))))
    return out
