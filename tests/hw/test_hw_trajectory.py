"""The assistdress.trajectory/1 format: round trip and validation errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hw.trajectory import FORMAT, Trajectory, TrajectoryError

pytestmark = pytest.mark.hw


def _write(path, **overrides):
    data = {
        "format": FORMAT,
        "robot": "open-manipulator-x",
        "joint_names": ["joint1", "joint2", "joint3", "joint4"],
        "times": [0.0, 0.5, 1.0],
        "positions": [[0, 0, 0, 0], [0.1, 0.1, 0.1, 0.1], [0.2, 0.2, 0.2, 0.2]],
    }
    data.update(overrides)
    path.write_text(json.dumps(data))
    return path


def test_save_load_round_trip_is_exact_and_atomic(tmp_path, omx):
    t = np.linspace(0, 1, 11)
    q = np.outer(t, [0.1, -0.2, 0.3, 0.05])
    traj = Trajectory.from_arrays(omx.name, omx.joint_names, t, q, model=omx)
    path = tmp_path / "sub" / "traj.json"
    traj.save(path)
    back = Trajectory.load(path)
    np.testing.assert_array_equal(back.times, traj.times)
    np.testing.assert_array_equal(back.positions, traj.positions)
    assert back.joint_names == omx.joint_names
    assert sorted(p.name for p in path.parent.iterdir()) == ["traj.json"]  # no temp file left
    assert json.loads(path.read_text())["format"] == FORMAT


def test_the_tool_travels_with_the_trajectory(tmp_path):
    from robots import get_robot

    hanger = get_robot("ur5e", "hanger")
    t = np.linspace(0, 1, 5)
    q = hanger.home + np.outer(t, [0.1, 0, 0, 0, 0, 0])
    Trajectory.from_arrays("ur5e", hanger.joint_names, t, q, tool="hanger").save(
        tmp_path / "h.json"
    )
    assert json.loads((tmp_path / "h.json").read_text())["tool"] == "hanger"
    assert Trajectory.load(tmp_path / "h.json").tool == "hanger"
    Trajectory.from_arrays("ur5e", hanger.joint_names, t, q).save(tmp_path / "g.json")
    assert "tool" not in json.loads((tmp_path / "g.json").read_text())  # the default
    assert Trajectory.load(tmp_path / "g.json").tool == "gripper"
    data = json.loads((tmp_path / "h.json").read_text()) | {"tool": "mop"}
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(TrajectoryError, match=r'bad\.json.*key "tool".*unknown tool \'mop\''):
        Trajectory.load(tmp_path / "bad.json")


def test_arrays_are_read_only(omx):
    traj = Trajectory.from_arrays(omx.name, omx.joint_names, [0, 1], np.zeros((2, 4)))
    with pytest.raises(ValueError):
        traj.positions[0, 0] = 1.0


@pytest.mark.parametrize(
    ("overrides", "expected"),
    [
        ({"format": "other/1"}, 'key "format": expected'),
        ({"times": [0.0, 0.5, 0.5]}, "sample 2: times: expected strictly increasing"),
        ({"times": [0.0, 0.5]}, "expected shape (2, 4)"),
        ({"joint_names": ["a", "b", "c", "d"]}, "joint_names: expected ['joint1'"),
        ({"times": [0.0, "x", 1.0]}, "sample 1"),
        ({"robot": "no-such-robot"}, "unknown robot"),
    ],
)
def test_validation_errors_name_file_and_sample(tmp_path, overrides, expected):
    path = _write(tmp_path / "bad.json", **overrides)
    with pytest.raises(TrajectoryError) as err:
        Trajectory.load(path)
    assert str(path) in str(err.value)
    assert expected in str(err.value)


def test_non_finite_position_names_sample_and_joint(tmp_path):
    path = tmp_path / "nan.json"
    path.write_text(
        json.dumps(
            {
                "format": FORMAT,
                "robot": "open-manipulator-x",
                "joint_names": ["joint1", "joint2", "joint3", "joint4"],
                "times": [0.0, 1.0],
                "positions": [[0, 0, 0, 0], [0, 0, float("nan"), 0]],
            }
        )
    )
    with pytest.raises(
        TrajectoryError, match=r"sample 1, joint 'joint3': position: expected a finite"
    ):
        Trajectory.load(path)


def test_position_limit_error_names_file_sample_joint_and_limit(tmp_path, omx):
    upper2 = float(omx.upper[1])
    path = _write(
        tmp_path / "far.json", positions=[[0, 0, 0, 0], [0, upper2 + 0.1, 0, 0], [0, 0, 0, 0]]
    )
    with pytest.raises(TrajectoryError) as err:
        Trajectory.load(path)
    msg = str(err.value)
    assert str(path) in msg and "sample 1" in msg and "'joint2'" in msg
    assert f"upper position limit {upper2:.6g} rad" in msg
