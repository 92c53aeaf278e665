"""``assistdress hw ...``: rehearse a trajectory on emulated controllers, or play it for real.

Wire into a CLI with :func:`add_hw_commands`; ``python -m hw ...`` works on its own.

- ``hw dry-run TRAJECTORY --robot ur5e|open-manipulator-x [--out DIR]`` starts the matching
  emulator, plays through the real vendor SDK at the real rate, prints a report table and
  writes ``report.json`` and ``tracking.png``.
- ``hw play TRAJECTORY --robot R (--host H | --port DEV) --i-understand-this-moves-a-real-robot``
  refuses to start without the confirmation flag.
- ``hw example-trajectory --robot R OUT`` writes a small demonstration trajectory.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

CONFIRM_FLAG = "--i-understand-this-moves-a-real-robot"
ROBOTS = ("ur5e", "open-manipulator-x")
EXIT_COMPLETED, EXIT_STOPPED, EXIT_REFUSED = 0, 1, 2


def add_hw_commands(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``hw`` command (with ``dry-run``, ``play``, ``example-trajectory``).

    Each leaf parser sets ``func``: call ``args.func(args)``; it returns an exit code.
    """
    hw = subparsers.add_parser("hw", help="run trajectories on (emulated) robot hardware")
    sub = hw.add_subparsers(dest="hw_command", required=True)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("trajectory", help="assistdress.trajectory/1 JSON file")
        p.add_argument("--robot", choices=ROBOTS, required=True)
        p.add_argument(
            "--tool-speed-max",
            type=float,
            default=0.25,
            metavar="M_S",
            help="tool-speed cap near the person (default 0.25 m/s)",
        )
        p.add_argument(
            "--force-limit",
            type=float,
            default=25.0,
            metavar="N",
            help="tool-force stop limit (default 25 N, must stay below 35 N)",
        )
        p.add_argument(
            "--tracking-tolerance",
            type=float,
            default=0.08,
            metavar="RAD",
            help="largest |commanded - measured| per joint (default 0.08 rad)",
        )
        p.add_argument(
            "--max-data-age-ms",
            type=float,
            default=50.0,
            metavar="MS",
            help="longest the controller's clock may stand still before a stop (default 50 ms)",
        )
        p.add_argument(
            "--out", default=None, metavar="DIR", help="folder for report.json and tracking.png"
        )

    dry = sub.add_parser("dry-run", help="play on an emulated controller through the real SDK")
    common(dry)
    dry.set_defaults(func=run_dry_run)

    play = sub.add_parser("play", help="play on a REAL robot (needs the confirmation flag)")
    common(play)
    where = play.add_mutually_exclusive_group(required=True)
    where.add_argument("--host", help="UR controller address")
    where.add_argument("--port", help="Dynamixel serial device, e.g. /dev/ttyUSB0")
    play.add_argument("--baudrate", type=int, default=1_000_000)
    play.add_argument(
        CONFIRM_FLAG,
        dest="confirmed",
        action="store_true",
        help="required: you checked the workspace and a person can reach the stop",
    )
    play.set_defaults(func=run_play)

    ex = sub.add_parser("example-trajectory", help="write a small demonstration trajectory")
    ex.add_argument("out", help="output JSON file")
    ex.add_argument("--robot", choices=ROBOTS, required=True)
    ex.set_defaults(func=run_example)
    return hw


class _ProgressLine:
    """``sent N/M samples`` on stderr: redrawn each second on a terminal, a line per 5 s off one."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stderr
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.every_s = 1.0 if self.tty else 5.0
        self.last = time.monotonic()  # nothing for the first period: short runs stay quiet
        self.shown = False

    def __call__(self, sent: int, planned: int) -> None:
        now = time.monotonic()
        if now - self.last < self.every_s or planned <= 0:
            return
        self.last = now
        text = f"playing: sent {sent}/{planned} samples ({sent / planned:.0%})"
        self.stream.write("\r" + text if self.tty else text + "\n")
        self.stream.flush()
        self.shown = True

    def done(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")


def _setup(args: argparse.Namespace):
    from hw.monitor import MonitorConfig, RunMonitor
    from hw.safety import CartesianLimits, SafetyEnvelope
    from hw.trajectory import Trajectory, TrajectoryError
    from robots import get_robot

    model = get_robot(args.robot)
    traj = Trajectory.load(args.trajectory, model)
    if traj.tool != model.tool:  # the file names the tool; its clamps are checked too
        try:
            model = get_robot(args.robot, traj.tool)
        except KeyError as exc:
            raise TrajectoryError(traj.source, f'key "tool": {exc.args[0]}') from None
    envelope = SafetyEnvelope.from_model(
        model, cartesian=CartesianLimits(tool_speed_max_m_s=args.tool_speed_max)
    )
    monitor = RunMonitor(
        MonitorConfig(
            force_limit_n=args.force_limit,
            tracking_tolerance_rad=args.tracking_tolerance,
            max_data_age_s=args.max_data_age_ms / 1000.0,
        ),
        joint_names=model.joint_names,
    )
    return model, traj, envelope, monitor


def _finish(report, args: argparse.Namespace, mode: str) -> int:
    from hw.report import format_table, write_report

    print(format_table(report))
    out = args.out or _new_report_folder(mode)
    paths = write_report(report, out, extra={"mode": mode, "trajectory": args.trajectory})
    print(f"wrote {paths['json']} and {paths['plot']}")
    return EXIT_COMPLETED if report.completed else EXIT_STOPPED


def _new_report_folder(mode: str, parent: str = "runs") -> str:
    """A new ``runs/hw-<mode>-<time>-<random>`` folder: two plays started in the same second
    get one each (``mkdtemp`` picks a name no one holds)."""
    Path(parent).mkdir(parents=True, exist_ok=True)
    return tempfile.mkdtemp(prefix=f"hw-{mode}-{time.strftime('%Y%m%d-%H%M%S')}-", dir=parent)


def _refuse(message: str) -> int:
    print(f"refused: {message}", file=sys.stderr)
    return EXIT_REFUSED


def _play_ur(host: str, model, traj, monitor, envelope):
    """Play on a UR controller from a process of its own (:mod:`hw.isolated`).

    ur_rtde can abort its process when the link drops mid-command; this process outlives
    it, stops the program through the dashboard and still writes the report.
    """
    from functools import partial

    from hw.drivers.ur import URDriver, dashboard_stop
    from hw.isolated import PlayJob, play_isolated

    job = PlayJob(partial(URDriver, host, model.joint_names), traj, monitor, envelope)
    line = _ProgressLine()
    try:
        return play_isolated(job, emergency_stop=partial(dashboard_stop, host), on_progress=line)
    finally:
        line.done()


def _play_dynamixel(port, baudrate, model, traj, monitor, envelope, connect_timeout_s=5.0):
    """Play on a Dynamixel chain, in this process (the SDK cannot take it down)."""
    from hw.drivers.dynamixel import DynamixelDriver
    from hw.play import play

    driver = DynamixelDriver.for_model(port, model, baudrate=baudrate)
    line = _ProgressLine()
    try:
        driver.connect(connect_timeout_s)
        return play(traj, driver, monitor, envelope, progress=line)
    finally:
        line.done()
        driver.close()


def run_dry_run(args: argparse.Namespace) -> int:
    """Handler of ``hw dry-run``."""
    from hw.play import PlayRefused
    from hw.safety import SafetyViolation, check_trajectory
    from hw.trajectory import TrajectoryError

    try:
        model, traj, envelope, monitor = _setup(args)
        check_trajectory(traj, envelope)
    except (TrajectoryError, SafetyViolation) as exc:
        return _refuse(str(exc))
    q0 = traj.positions[0]
    try:
        if args.robot == "ur5e":
            from hw.emulators.fake_ur import FakeUR

            with FakeUR(q0) as _fake:
                report = _play_ur("127.0.0.1", model, traj, monitor, envelope)
        else:
            from hw.drivers.dynamixel import joints_for_model
            from hw.emulators.dynamixel_chain import DynamixelChain

            joints = joints_for_model(model)
            ticks = {j.servo_id: j.to_ticks(v) for j, v in zip(joints, q0, strict=True)}
            with DynamixelChain(model.servo_ids, baudrate=1_000_000, initial_ticks=ticks) as chain:
                report = _play_dynamixel(chain.port, 1_000_000, model, traj, monitor, envelope, 2.0)
    except (SafetyViolation, PlayRefused) as exc:
        return _refuse(str(exc))
    except (RuntimeError, TimeoutError) as exc:
        # e.g. the UR ports 29999/30003/30004 are taken by another emulator or test run
        return _refuse(f"the emulator or driver could not start: {exc}")
    return _finish(report, args, "dry-run")


def run_play(args: argparse.Namespace) -> int:
    """Handler of ``hw play``: nothing connects without the confirmation flag."""
    if not args.confirmed:
        return _refuse(
            f"this moves a real robot next to a person; rehearse with 'hw dry-run' first, then "
            f"add {CONFIRM_FLAG}"
        )
    from hw.play import PlayRefused
    from hw.safety import SafetyViolation, check_trajectory
    from hw.trajectory import TrajectoryError

    try:
        model, traj, envelope, monitor = _setup(args)
        check_trajectory(traj, envelope)
    except (TrajectoryError, SafetyViolation) as exc:
        return _refuse(str(exc))
    from hw.drivers.base import DriverError

    if args.robot == "ur5e" and not args.host:
        return _refuse("--robot ur5e needs --host")
    if args.robot != "ur5e" and not args.port:
        return _refuse(f"--robot {args.robot} needs --port")
    try:
        if args.robot == "ur5e":
            report = _play_ur(args.host, model, traj, monitor, envelope)
        else:
            report = _play_dynamixel(args.port, args.baudrate, model, traj, monitor, envelope)
    except (SafetyViolation, PlayRefused, DriverError) as exc:
        return _refuse(str(exc))
    return _finish(report, args, "play")


def run_example(args: argparse.Namespace) -> int:
    """Handler of ``hw example-trajectory``."""
    from hw.samples import demo_trajectory
    from robots import get_robot

    demo_trajectory(get_robot(args.robot)).save(args.out)
    print(f"wrote {args.out}")
    return EXIT_COMPLETED


def main(argv: list[str] | None = None) -> int:
    """``python -m hw ARGS`` is ``assistdress hw ARGS``."""
    parser = argparse.ArgumentParser(prog="python -m hw")
    add_hw_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["hw", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)
