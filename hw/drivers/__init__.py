"""Arm drivers sharing one interface (:class:`ArmDriver`).

Vendor SDKs (``rtde_control``, ``rtde_receive``, ``dynamixel_sdk``) are imported inside the
driver methods that need them, never when this package is imported.
"""

from hw.drivers.base import (
    ArmDriver,
    ArmState,
    ConnectTimeout,
    DriverError,
    DriverStopped,
    StopOutcome,
)
from hw.drivers.dynamixel import DynamixelDriver, ServoJoint
from hw.drivers.simulated import SimulatedArm
from hw.drivers.ur import URDriver

__all__ = [
    "ArmDriver",
    "ArmState",
    "ConnectTimeout",
    "DriverError",
    "DriverStopped",
    "DynamixelDriver",
    "ServoJoint",
    "SimulatedArm",
    "StopOutcome",
    "URDriver",
]
