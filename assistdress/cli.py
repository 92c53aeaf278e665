"""The ``assistdress`` command line.

assistdress run [SCENARIO] [--out DIR] [--no-video] [--gui] [--triangles N] [--seed N]
assistdress check SCENARIO         parse and resolve a scenario without simulating
assistdress list                   shipped scenarios and garment kinds
assistdress garment KIND --out DIR [--triangles N] [--symmetric] [--even-sleeves]
    [--fixed-armholes]
assistdress branch BASE TAIL...    simulate BASE's beginning once, then each TAIL's ending
assistdress hw dry-run|play ...    see ``assistdress hw --help``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from assistdress.pool import sigterm_as_interrupt

DEFAULT_SCENARIO = "robe-assisted"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="assistdress", description="Simulated and robot-assisted dressing (Clegg et al. 2015)."
    )
    sub = p.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="simulate a scenario and write a run folder")
    run.add_argument(
        "scenario",
        nargs="?",
        default=DEFAULT_SCENARIO,
        help=f"scenario file or shipped name (default {DEFAULT_SCENARIO})",
    )
    run.add_argument(
        "--out", default="runs", help="parent folder of the run folder (default runs/)"
    )
    run.add_argument("--no-video", action="store_true", help="skip the MP4")
    run.add_argument("--gui", action="store_true", help="show PyBullet's GUI")
    run.add_argument("--triangles", type=int, help="override [garment].triangles")
    run.add_argument("--seed", type=int, help="override [scenario].seed")
    run.add_argument(
        "--no-feedback", action="store_true", help="ablation: Align moves straight at the feature"
    )
    run.add_argument("--max-sim-s", type=float, help="stop after this many simulated seconds")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.set_defaults(func=cmd_run)

    chk = sub.add_parser("check", help="parse and resolve a scenario without simulating")
    chk.add_argument("scenario")
    chk.set_defaults(func=cmd_check)

    ren = sub.add_parser("render", help="re-render a finished run at chosen times (a PNG sheet)")
    ren.add_argument("folder", help="a run folder")
    ren.add_argument("--times", type=float, nargs="+", required=True, help="simulated times (s)")
    ren.add_argument(
        "--yaw", type=float, nargs="+", default=[140.0, 60.0], help="camera yaws (deg)"
    )
    ren.add_argument("--pitch", type=float, default=-20.0, help="camera pitch (deg)")
    ren.add_argument("--out", default=None, help="PNG path (default RUN_FOLDER/sheet.png)")
    ren.set_defaults(func=cmd_render)

    show = sub.add_parser(
        "show", help="a finished run's summary, per-limb timeline and actions, as text"
    )
    show.add_argument("folder", help="a run folder (holds metrics.json)")
    show.add_argument(
        "--every", type=float, default=1.0, help="timeline rows every this many simulated s"
    )
    show.set_defaults(func=cmd_show)

    ls = sub.add_parser("list", help="shipped scenarios and garment kinds")
    ls.set_defaults(func=cmd_list)

    gar = sub.add_parser("garment", help="write a generated garment as OBJ + features JSON")
    gar.add_argument("kind", help="robe, jacket, vest or shorts")
    gar.add_argument("--out", required=True, help="output folder")
    gar.add_argument("--triangles", type=int, default=2000)
    gar.add_argument(
        "--height-m", type=float, default=1.75, help="height of the person it is cut for"
    )
    gar.add_argument(
        "--symmetric", action="store_true", help="mirror-symmetric triangulation (torso kinds)"
    )
    gar.add_argument(
        "--even-sleeves",
        action="store_true",
        help="sleeve rings spaced by the armhole's arc length (torso kinds)",
    )
    gar.add_argument(
        "--fixed-armholes",
        action="store_true",
        help="armholes on grid lines: the same rectangle at every resolution (torso kinds)",
    )
    gar.set_defaults(func=cmd_garment)

    from hw.cli import add_hw_commands

    add_hw_commands(sub)

    from assistdress.branch import add_branch_commands
    from assistdress.regress import add_regress_commands
    from assistdress.sweep import add_sweep_commands

    add_regress_commands(sub)
    add_sweep_commands(sub)
    add_branch_commands(sub)
    return p


def _scenario(args):
    from assistdress.scenario import load_scenario, without_feedback

    sc = load_scenario(args.scenario)
    if getattr(args, "triangles", None):
        sc = dataclasses.replace(
            sc, garment=dataclasses.replace(sc.garment, triangles=args.triangles)
        )
    if getattr(args, "seed", None) is not None:
        sc = dataclasses.replace(sc, seed=args.seed)
    if getattr(args, "no_feedback", False):
        sc = without_feedback(sc)
    return sc


def cmd_run(args) -> int:
    from assistdress.report import summary_table
    from assistdress.runner import run_scenario

    sc = _scenario(args)
    print(
        f"assistdress: running {sc.name} ({sc.garment.kind or sc.garment.file}, {sc.garment.triangles} triangles)",
        file=sys.stderr,
    )
    with sigterm_as_interrupt():
        res = run_scenario(
            sc,
            out_root=args.out,
            gui=args.gui,
            video=False if args.no_video else None,
            quiet=args.quiet,
            max_sim_s=args.max_sim_s,
        )
    print(summary_table(res.metrics))
    print(f"run folder: {res.folder}")
    if res.metrics["status"] not in ("ok", "stopped"):
        print(f"assistdress: run {res.metrics['status']}: {res.metrics['reason']}", file=sys.stderr)
        return 1
    return 0


def cmd_render(args) -> int:
    from assistdress.replay import render_run

    out = Path(args.out) if args.out else Path(args.folder) / "sheet.png"
    render_run(Path(args.folder), args.times, [(y, args.pitch) for y in args.yaw], out, (400, 300))
    print(out)
    return 0


def cmd_show(args) -> int:
    from assistdress.report import summary_table, timeline

    folder = Path(args.folder)
    path = folder / "metrics.json"
    if not path.is_file():
        print(
            f"assistdress: error: {path}: no such file (expected a run folder written by "
            "`assistdress run`)",
            file=sys.stderr,
        )
        return 2
    if args.every <= 0:
        print(
            f"assistdress: error: --every: expected a number > 0, got {args.every}", file=sys.stderr
        )
        return 2
    try:
        m = json.loads(path.read_text())
        apath = folder / "actions.json"
        actions = json.loads(apath.read_text()) if apath.is_file() else []
    except json.JSONDecodeError as exc:
        print(f"assistdress: error: {folder}: unreadable JSON: {exc}", file=sys.stderr)
        return 2
    print(summary_table(m))
    print(timeline(m, actions, args.every))
    return 0


def cmd_check(args) -> int:
    from assistdress.build import build_models
    from planners.action import action_class

    sc = _scenario(args)
    m = build_models(sc)
    for a in sc.actions:
        action_class(a.type)
    for w in m.warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(
        f"{sc.path}: ok: {len(sc.actions)} actions, garment {m.garment.name} "
        f"({m.garment.n_triangles} triangles, {m.material.name}), assistant {sc.assistant.kind}"
    )
    return 0


def cmd_list(args) -> int:
    from assistdress.scenario import load_scenario, shipped_scenarios
    from sim.garments import GARMENT_KINDS

    print("scenarios:")
    for name in shipped_scenarios():
        sc = load_scenario(name)
        print(f"  {name:<24} {sc.description}")
    print("garments:")
    for k in GARMENT_KINDS:
        print(f"  {k}")
    return 0


def cmd_garment(args) -> int:
    from humans import BodyShape, Human
    from sim.garment import save_garment
    from sim.garments import GarmentSizing, make_garment

    sizing = GarmentSizing.for_human(Human(BodyShape(args.height_m)))
    try:
        g = make_garment(
            args.kind,
            sizing,
            args.triangles,
            symmetric=args.symmetric,
            even_sleeves=args.even_sleeves,
            fixed_armholes=args.fixed_armholes,
        )
    except ValueError as exc:  # an option the kind does not take
        print(f"assistdress: error: {exc}", file=sys.stderr)
        return 2
    obj, side = save_garment(g, Path(args.out) / f"{g.name}.obj")
    print(
        json.dumps(
            {
                "obj": str(obj),
                "features": str(side),
                "triangles": g.n_triangles,
                "vertices": len(g.vertices),
                "feature_names": sorted(g.features),
            },
            indent=1,
        )
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    from assistdress.scenario import ScenarioError
    from sim.garment import FeatureError, MeshError

    args = _parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ScenarioError, MeshError, FeatureError, KeyError, NotImplementedError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        print(f"assistdress: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
