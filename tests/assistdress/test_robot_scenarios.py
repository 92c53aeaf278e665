"""Robot assistants (sim tier): each shipped robot scenario on a coarse robe, for its first
seconds. The robot takes hold of the robe, moves under the tool-speed cap near the person,
keeps clear of the head, and writes a trajectory the hardware layer accepts."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from assistdress.runner import run_scenario
from assistdress.scenario import load_scenario
from hw.safety import CartesianLimits, SafetyEnvelope, check_trajectory, resample
from hw.trajectory import Trajectory
from robots import get_robot

pytestmark = pytest.mark.sim

CASES = {
    # scenario: (triangles, simulated seconds: past the robot's first motion)
    # into the lift (each holds still while the arms go in)
    # 588 triangles: with each hand and wrist guided along its sleeve's axis (as shipped)
    # both arms are 79% in at 9 s; the 396-triangle robe's sleeves do not ride up (25% / 50%
    # at the end)
    "robe-robot-ur5e": (540, 9.0),
    # 564 triangles: at 452 a 4e-15 rad change of the robot's path took the right arm
    # from 58% to 33% at 9 s; at 564 both are 83% either way
    "robe-robot-dynamixel": (560, 9.0),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def robot_run(request, tmp_path_factory):
    name = request.param
    triangles, max_sim_s = CASES[name]
    sc = load_scenario(name)
    sc = dataclasses.replace(sc, garment=dataclasses.replace(sc.garment, triangles=triangles))
    folder = tmp_path_factory.mktemp(name) / "run"
    res = run_scenario(sc, video=False, quiet=True, folder=folder, max_sim_s=max_sim_s)
    return name, sc, res


def test_the_robot_takes_hold_of_the_robe(robot_run):
    _, _, res = robot_run
    assert res.metrics["status"] == "stopped", res.metrics["reason"]  # at max_sim_s, no blow-up
    records = json.loads((res.folder / "actions.json").read_text())
    grip = records[0]
    assert grip["type"] == "grip" and grip["status"] == "done", grip["reason"]
    assert grip["details"]["distance_to_feature_m"] < 0.12


def test_the_robot_keeps_its_tool_slow_and_away_from_the_head(robot_run):
    _, sc, res = robot_run
    a = res.metrics["assistant"]
    # Every grip point the speed and head measures cover: a hanger's clamps as well.
    want = "tool, left_clamp, right_clamp" if sc.assistant.tool == "hanger" else "tool"
    assert a["effector"] == want
    assert a["peak_tool_speed_mps"] < 0.25
    assert a["closest_to_head_m"] > 0.15
    assert a["head_clearance_m"] > 0.0  # no part of the robot ever inside the head or neck


def test_the_robot_trajectory_passes_the_hardware_safety_check(robot_run):
    _, sc, res = robot_run
    robot = get_robot(sc.assistant.robot, sc.assistant.tool)  # a hanger's clamps are checked too
    traj = Trajectory.load(res.folder / "assistant_trajectory.json", model=robot)
    assert traj.robot == robot.name and len(traj.times) > 10
    assert np.ptp(traj.positions, axis=0).max() > 0.1  # it lifts (rad)
    envelope = SafetyEnvelope.from_model(robot, cartesian=CartesianLimits())
    check_trajectory(resample(traj, robot.controller_rate_hz), envelope)


def test_the_valet_gets_both_arms_into_their_sleeves(robot_run):
    _, _, res = robot_run
    # By 9 s the lift has brought both sleeves up both arms (the UR5e at 588 triangles:
    # 79% / 79%; the one-arm-after-the-other valet of session 13 had the right arm at 0%
    # at 320; the OpenMANIPULATOR-X at 564: 83% / 83%, session 13's collar hold 0% / 0%).
    limbs = res.metrics["limbs"]
    assert limbs["left_arm"]["dressed_fraction"] >= 0.5, limbs["left_arm"]
    assert limbs["right_arm"]["dressed_fraction"] >= 0.5, limbs["right_arm"]
