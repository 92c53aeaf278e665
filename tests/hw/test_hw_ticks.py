"""Radians <-> Dynamixel ticks per joint mapping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hw.drivers.dynamixel import ServoJoint, hardware_error_text

pytestmark = pytest.mark.hw


@pytest.mark.parametrize(
    "joint",
    [
        ServoJoint(11),
        ServoJoint(12, zero_offset_rad=0.3, direction=-1),
        ServoJoint(13, zero_offset_rad=-1.0, gear_ratio=3.5),
        ServoJoint(14, direction=-1, gear_ratio=0.5),
    ],
)
def test_round_trip_within_half_a_tick(joint):
    for q in np.linspace(-2.5, 2.5, 101):
        ticks = joint.to_ticks(q)
        assert isinstance(ticks, int)
        assert abs(joint.to_radians(ticks) - q) <= 0.5 / joint.ticks_per_rad + 1e-12
        assert joint.to_ticks(joint.to_radians(ticks)) == ticks


def test_centre_direction_and_scale():
    j = ServoJoint(1, zero_offset_rad=0.5, direction=-1, gear_ratio=2.0)
    assert j.to_ticks(0.5) == 2048
    assert (
        j.to_ticks(0.5 + math.pi / 2) == 2048 - 2048
    )  # quarter turn of the joint, half of the servo
    assert ServoJoint(1).to_ticks(math.pi) == 4096


def test_bad_mapping_is_refused():
    with pytest.raises(ValueError, match="direction"):
        ServoJoint(1, direction=2)
    with pytest.raises(ValueError, match="gear_ratio"):
        ServoJoint(1, gear_ratio=0)


def test_hardware_error_names():
    assert hardware_error_text(0x20) == "overload"
    assert hardware_error_text(0x24) == "overheating, overload"
