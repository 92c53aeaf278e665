"""Joint trajectories as data: the ``assistdress.trajectory/1`` JSON format.

A trajectory file is one JSON object::

    {
      "format": "assistdress.trajectory/1",
      "robot": "ur5e",
      "joint_names": ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"],
      "times": [0.0, 0.01, ...],
      "positions": [[0.0, -1.57, 1.57, -1.57, -1.57, 0.0], ...]
    }

``times`` are seconds from the start (finite, strictly increasing, the first one >= 0);
``positions`` holds one row of joint angles in radians per time. Loading checks the shapes,
that every number is finite, that the joint names equal the robot model's (same order) and
that every sample lies inside the model's position limits. Dynamic limits (velocity,
acceleration, jerk, Cartesian) are the safety envelope's job: see :mod:`hw.safety`.

Example:
    >>> import numpy as np
    >>> from robots import get_robot
    >>> m = get_robot("open-manipulator-x")
    >>> t = Trajectory.from_arrays("open-manipulator-x", m.joint_names, [0.0, 1.0],
    ...                            np.zeros((2, 4)), model=m)
    >>> t.duration_s
    1.0
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

FORMAT = "assistdress.trajectory/1"


class JointModel(Protocol):
    """What trajectory validation needs from a robot model (see ``robots.RobotModel``)."""

    name: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray


class TrajectoryError(ValueError):
    """A trajectory file or array that does not follow ``assistdress.trajectory/1``.

    Attributes:
        source: the file (or ``"<arrays>"``) the trajectory came from.
        sample: index of the offending sample, if one is to blame.
        joint: name of the offending joint, if one is to blame.
    """

    def __init__(
        self,
        source: str,
        problem: str,
        *,
        sample: int | None = None,
        joint: str | None = None,
    ) -> None:
        where = source
        if sample is not None:
            where += f", sample {sample}"
        if joint is not None:
            where += f", joint {joint!r}"
        super().__init__(f"{where}: {problem}")
        self.source = source
        self.sample = sample
        self.joint = joint


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A validated joint-space trajectory.

    Attributes:
        robot: robot model name (``"ur5e"``, ``"open-manipulator-x"``).
        joint_names: joint names, in the order of the position columns.
        times: shape (n,), seconds, strictly increasing.
        positions: shape (n, joints), radians.
        source: where it was loaded from (used in error messages).
        tool: the tool the arm carries (``"gripper"``, ``"hanger"``); the file's optional
            ``"tool"`` key, written only for a tool other than the gripper.
    """

    robot: str
    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    source: str = "<arrays>"
    tool: str = "gripper"

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint_names", tuple(str(n) for n in self.joint_names))
        object.__setattr__(self, "times", _readonly(self.times))
        object.__setattr__(self, "positions", _readonly(self.positions))
        _check_structure(self)

    @property
    def n_samples(self) -> int:
        return int(self.times.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.times[-1] - self.times[0])

    @classmethod
    def from_arrays(
        cls,
        robot: str,
        joint_names: Sequence[str],
        times: Sequence[float] | np.ndarray,
        positions: Sequence[Sequence[float]] | np.ndarray,
        *,
        model: JointModel | None = None,
        source: str = "<arrays>",
        tool: str = "gripper",
    ) -> Trajectory:
        """Build and validate a trajectory from arrays.

        Args:
            robot: robot model name.
            joint_names: one name per position column.
            times: seconds, strictly increasing.
            positions: (n, joints) radians.
            model: if given, joint names and position limits are checked against it.
            source: name used in error messages.
            tool: the tool the arm carries.

        Raises:
            TrajectoryError: naming the sample, the joint and what was expected.
        """
        try:
            t = np.asarray(times, dtype=float)
            q = np.asarray(positions, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(source, f"times and positions must be numbers ({exc})") from None
        traj = cls(robot, tuple(joint_names), t, q, source, tool)
        if model is not None:
            check_against_model(traj, model)
        return traj

    @classmethod
    def load(cls, path: str | os.PathLike, model: JointModel | None = None) -> Trajectory:
        """Load and validate a trajectory file.

        Args:
            path: a JSON file in the ``assistdress.trajectory/1`` format.
            model: the robot model to validate against; by default
                ``robots.get_robot(<the file's "robot">, <its "tool">)``.

        Raises:
            TrajectoryError: naming the file, the sample, the joint and the limit.
        """
        source = str(path)
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise TrajectoryError(source, f"cannot read file ({exc.strerror})") from None
        except json.JSONDecodeError as exc:
            raise TrajectoryError(source, f"not valid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise TrajectoryError(source, "expected a JSON object at the top level")
        fmt = data.get("format")
        if fmt != FORMAT:
            raise TrajectoryError(source, f'key "format": expected {FORMAT!r}, got {fmt!r}')
        for key in ("robot", "joint_names", "times", "positions"):
            if key not in data:
                raise TrajectoryError(source, f'missing key "{key}"')
        if not isinstance(data["robot"], str):
            raise TrajectoryError(source, 'key "robot": expected a string')
        tool = data.get("tool", "gripper")
        if not isinstance(tool, str):
            raise TrajectoryError(source, 'key "tool": expected a string')
        names = data["joint_names"]
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise TrajectoryError(source, 'key "joint_names": expected a list of strings')
        times = _numbers(source, "times", data["times"], depth=1)
        positions = _numbers(source, "positions", data["positions"], depth=2)
        if model is None:
            from robots import get_robot

            try:
                model = get_robot(data["robot"])
            except KeyError as exc:
                raise TrajectoryError(source, f'key "robot": {exc.args[0]}') from None
            try:
                model = model if tool == model.tool else get_robot(data["robot"], tool)
            except KeyError as exc:
                raise TrajectoryError(source, f'key "tool": {exc.args[0]}') from None
        return cls.from_arrays(
            data["robot"], names, times, positions, model=model, source=source, tool=tool
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON-ready dictionary of this trajectory."""
        out = {"format": FORMAT, "robot": self.robot}
        if self.tool != "gripper":
            out["tool"] = self.tool
        return out | {
            "joint_names": list(self.joint_names),
            "times": [float(t) for t in self.times],
            "positions": [[float(v) for v in row] for row in self.positions],
        }

    def save(self, path: str | os.PathLike) -> None:
        """Write the trajectory atomically (temporary file in the same folder + ``os.replace``)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(self.to_dict(), fh)
                fh.write("\n")
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise


def _numbers(source: str, key: str, value: Any, depth: int) -> list:
    """Check a (nested) JSON list holds only numbers (no bools, no strings, no nulls)."""
    if not isinstance(value, list) or not value:
        raise TrajectoryError(source, f'key "{key}": expected a non-empty list')
    if depth == 1:
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise TrajectoryError(
                    source, f'key "{key}": expected a number, got {v!r}', sample=i
                )
        return value
    for i, row in enumerate(value):
        if not isinstance(row, list):
            raise TrajectoryError(source, f'key "{key}": expected a list of numbers', sample=i)
        for v in row:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise TrajectoryError(
                    source, f'key "{key}": expected a number, got {v!r}', sample=i
                )
    return value


def _check_structure(traj: Trajectory) -> None:
    src, t, q, names = traj.source, traj.times, traj.positions, traj.joint_names
    if t.ndim != 1 or t.shape[0] < 2:
        raise TrajectoryError(src, f"times: expected a list of at least 2 numbers, got {t.shape}")
    if len(set(names)) != len(names) or not names:
        raise TrajectoryError(src, f"joint_names: expected distinct names, got {list(names)}")
    if q.ndim != 2 or q.shape != (t.shape[0], len(names)):
        raise TrajectoryError(
            src,
            f"positions: expected shape ({t.shape[0]}, {len(names)}) "
            f"(one row per time, one column per joint), got {q.shape}",
        )
    bad_t = np.flatnonzero(~np.isfinite(t))
    if bad_t.size:
        raise TrajectoryError(
            src, f"times: expected a finite number, got {t[bad_t[0]]}", sample=int(bad_t[0])
        )
    if t[0] < 0:
        raise TrajectoryError(src, f"times: expected the first time >= 0 s, got {t[0]}", sample=0)
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise TrajectoryError(
            src, f"times: expected strictly increasing, got {t[i]} after {t[i - 1]}", sample=i
        )
    finite = np.isfinite(q)
    if not finite.all():
        i, j = (int(v) for v in np.argwhere(~finite)[0])
        raise TrajectoryError(
            src, f"position: expected a finite number, got {q[i, j]}", sample=i, joint=names[j]
        )


def check_against_model(traj: Trajectory, model: JointModel) -> None:
    """Check joint names and position limits against a robot model.

    Raises:
        TrajectoryError: naming the sample, the joint and the limit broken.
    """
    src = traj.source
    if traj.robot != model.name:
        raise TrajectoryError(src, f"robot: expected {model.name!r}, got {traj.robot!r}")
    if tuple(traj.joint_names) != tuple(model.joint_names):
        raise TrajectoryError(
            src,
            f"joint_names: expected {list(model.joint_names)} (robot {model.name}), "
            f"got {list(traj.joint_names)}",
        )
    lower, upper = np.asarray(model.lower, float), np.asarray(model.upper, float)
    below = traj.positions < lower
    above = traj.positions > upper
    for mask, word, limit in ((below, "lower", lower), (above, "upper", upper)):
        if mask.any():
            i, j = (int(v) for v in np.argwhere(mask)[0])
            raise TrajectoryError(
                src,
                f"position {traj.positions[i, j]:.6g} rad breaks the {word} position limit "
                f"{limit[j]:.6g} rad of {model.name}",
                sample=i,
                joint=traj.joint_names[j],
            )
    if not math.isfinite(traj.duration_s):  # pragma: no cover - structure check covers it
        raise TrajectoryError(src, "duration is not finite")
