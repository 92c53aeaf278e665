"""The hw commands: dry-run end to end, and play's refusal without the confirmation flag."""

from __future__ import annotations

import argparse
import json
import os

import pytest

from hw.cli import CONFIRM_FLAG, EXIT_COMPLETED, EXIT_REFUSED, add_hw_commands, main

pytestmark = pytest.mark.hw


def _parse(argv):
    parser = argparse.ArgumentParser()
    add_hw_commands(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(argv)


def test_play_refuses_without_the_confirmation_flag(tmp_path, capsys, monkeypatch):
    import hw.drivers.ur as ur

    def no_connect(*a, **k):
        raise AssertionError("play must not connect without the confirmation flag")

    monkeypatch.setattr(ur.URDriver, "connect", no_connect)
    args = _parse(["hw", "play", str(tmp_path / "t.json"), "--robot", "ur5e", "--host", "10.0.0.2"])
    assert args.func(args) == EXIT_REFUSED
    assert CONFIRM_FLAG in capsys.readouterr().err


def test_play_needs_host_or_port():
    with pytest.raises(SystemExit):
        _parse(["hw", "play", "t.json", "--robot", "ur5e", CONFIRM_FLAG])


def test_dry_run_open_manipulator_end_to_end(tmp_path, capsys):
    traj = tmp_path / "omx.json"
    assert main(["example-trajectory", "--robot", "open-manipulator-x", str(traj)]) == 0
    out = tmp_path / "out"
    assert (
        main(["dry-run", str(traj), "--robot", "open-manipulator-x", "--out", str(out)])
        == EXIT_COMPLETED
    )
    text = capsys.readouterr().out
    assert "completed" in text and "joint4" in text
    report = json.loads((out / "report.json").read_text())
    assert report["completed"] and report["samples_sent"] == report["samples_planned"]
    assert (out / "tracking.png").stat().st_size > 10_000


def test_dry_run_refuses_a_trajectory_over_the_tool_speed_cap(tmp_path, capsys):
    traj = tmp_path / "omx.json"
    main(["example-trajectory", "--robot", "open-manipulator-x", str(traj)])
    code = main(["dry-run", str(traj), "--robot", "open-manipulator-x", "--tool-speed-max", "0.05"])
    assert code == EXIT_REFUSED
    assert "tool_speed" in capsys.readouterr().err


def test_dry_run_checks_each_clip_of_a_hanger_the_file_names(tmp_path, capsys):
    import numpy as np

    from hw.cli import _setup
    from hw.safety import check_trajectory
    from hw.trajectory import Trajectory
    from robots import get_robot

    ur = get_robot("ur5e")
    t = np.linspace(0.0, 2.0, 101)
    # The wrist turns in place: the tool centre stays still, a hanger's clips sweep.
    q = ur.home + np.outer(np.sin(0.5 * np.pi * t / 2.0) ** 2, [0, 0, 0, 0, 0, 2.0])
    gripper, hanger = tmp_path / "gripper.json", tmp_path / "hanger.json"
    Trajectory.from_arrays("ur5e", ur.joint_names, t, q).save(gripper)
    Trajectory.from_arrays("ur5e", ur.joint_names, t, q, tool="hanger").save(hanger)
    _, traj, envelope, _ = _setup(_parse(["hw", "dry-run", str(gripper), "--robot", "ur5e"]))
    assert check_trajectory(traj, envelope).tool_speed < 0.01
    assert main(["dry-run", str(hanger), "--robot", "ur5e"]) == EXIT_REFUSED
    assert "tool_speed" in capsys.readouterr().err


@pytest.mark.serial
def test_dry_run_ur5e_end_to_end(tmp_path, capsys):
    traj = tmp_path / "ur5e.json"
    main(["example-trajectory", "--robot", "ur5e", str(traj)])
    out = tmp_path / "out"
    # The emulator is another process: on a loaded machine its clock can stall past the
    # default 50 ms (measured: 82 ms beside a simulation); the 50 ms stop itself is
    # tested with an injected freeze (test_hw_ur.py).
    args = ["dry-run", str(traj), "--robot", "ur5e", "--out", str(out), "--max-data-age-ms", "250"]
    assert main(args) == EXIT_COMPLETED
    assert json.loads((out / "report.json").read_text())["rate_hz"] == 500.0


def test_the_progress_line_off_a_terminal_is_one_line_per_period():
    import io

    from hw.cli import _ProgressLine

    stream = io.StringIO()
    line = _ProgressLine(stream)
    line(10, 100)  # within the first period: a short run prints nothing
    assert stream.getvalue() == ""
    line.every_s = 0.0
    line(50, 100)
    line(100, 100)
    line.done()
    assert stream.getvalue() == (
        "playing: sent 50/100 samples (50%)\nplaying: sent 100/100 samples (100%)\n"
    )


def test_importing_hw_loads_no_vendor_sdk():
    import subprocess
    import sys

    sdks = "('rtde_control', 'rtde_receive', 'dynamixel_sdk')"
    code = f"import hw, hw.drivers, hw.cli, sys; print([m for m in {sdks} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "[]", out.stderr


def test_reports_started_in_the_same_second_get_folders_of_their_own(tmp_path, monkeypatch):
    from hw import cli

    monkeypatch.setattr(cli.time, "strftime", lambda fmt: "20261224-101500")
    made = {cli._new_report_folder("dry-run", str(tmp_path / "runs")) for _ in range(3)}
    assert len(made) == 3
    stamp = "hw-dry-run-20261224-101500-"
    assert all(os.path.isdir(p) and os.path.basename(p).startswith(stamp) for p in made)
