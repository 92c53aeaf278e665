"""Hardware layer: trajectory files, the safety envelope, the run monitor, drivers, emulators.

Depends only on trajectories and on the robot models in ``robots/`` (never on ``sim`` or
``planners``). Importing ``hw`` does not import any vendor SDK: ``rtde_control``,
``rtde_receive`` and ``dynamixel_sdk`` load inside the driver methods that use them.
"""

from hw.monitor import MonitorConfig, RunMonitor, StopReason
from hw.play import PlayRefused, PlayReport, play
from hw.safety import (
    CartesianLimits,
    KeepOutBox,
    KeepOutSphere,
    SafetyEnvelope,
    SafetyViolation,
    check_trajectory,
    resample,
)
from hw.trajectory import FORMAT, Trajectory, TrajectoryError

__all__ = [
    "FORMAT",
    "CartesianLimits",
    "KeepOutBox",
    "KeepOutSphere",
    "MonitorConfig",
    "PlayRefused",
    "PlayReport",
    "RunMonitor",
    "SafetyEnvelope",
    "SafetyViolation",
    "StopReason",
    "Trajectory",
    "TrajectoryError",
    "check_trajectory",
    "play",
    "resample",
]
