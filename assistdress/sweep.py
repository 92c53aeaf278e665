"""Sweeps: run a scenario over the cross product of variations, tabulate and plot.

    assistdress sweep robe-assisted --vary garment.triangles=300,600,1200 \\
        --vary garment.material=terry,denim --max-sim-s 2 --jobs 4 --out runs/sweep

writes ``<out>/results.jsonl`` (one line per finished point, appended as it finishes),
``<out>/results.csv`` (the same table, flat), ``<out>/sweep.png`` (success, and a chosen
metric, against each varied parameter) and a run folder per point (``<out>/p000/``...).

``success`` is a run that reached the end of its action queue (status ``ok``) with no
failed action and, where the scenario measures it, every limb dressed. A run cut short by
``--max-sim-s`` is ``completed`` (no crash, blow-up or time-out) but not a success.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from assistdress.folders import new_folder
from assistdress.pool import Job, JobResult, execute, sigterm_as_interrupt
from assistdress.regress import COMPLETED, append_jsonl, flatten
from assistdress.variations import VariationError

# Metrics copied into every table row (when the run reports them).
TABLE_METRICS = (
    "triangles",
    "steps",
    "simulated_s",
    "wall_s",
    "cloth_sim_s",
    "control_s",
    "ms_per_step",
    "control_share_of_sim",
    "actions",
    "actions_failed",
    "all_limbs_dressed",
    "collar_behind_neck",
    "waistband.at_waist",
    "max_edge_strain",
    "final_penetration.max_m",
    "assistant.peak_tool_speed_mps",
    "assistant.closest_to_head_m",
    "assistant.head_clearance_m",
)


@dataclass(frozen=True)
class SweepTask:
    """One point of the sweep, as a worker receives it."""

    scenario: str
    overrides: tuple[tuple[str, Any], ...]
    folder: str
    max_sim_s: float | None = None
    video: bool = False


def cross_product(varies: list[tuple[str, list[Any]]]) -> list[tuple[tuple[str, Any], ...]]:
    """Every combination of the varied values, the first key varying slowest.

    >>> cross_product([("seed", [1, 2]), ("garment.triangles", [300, 600])])[1]
    (('seed', 1), ('garment.triangles', 600))
    """
    keys = [k for k, _ in varies]
    if len(set(keys)) != len(keys):
        raise VariationError(f"a key is varied twice: {keys}")
    return [
        tuple(zip(keys, combo, strict=True)) for combo in itertools.product(*(v for _, v in varies))
    ]


def run_point(task: SweepTask) -> dict:
    """Simulate one point into ``task.folder``; returns the run's metrics."""
    from assistdress.runner import run_scenario
    from assistdress.scenario import load_scenario
    from assistdress.variations import apply_overrides

    sc = apply_overrides(load_scenario(task.scenario), task.overrides)
    res = run_scenario(
        sc, folder=Path(task.folder), video=task.video, quiet=True, max_sim_s=task.max_sim_s
    )
    return res.metrics


def success(m: dict) -> bool:
    """A run that finished its queue with every action and (where measured) limb done."""
    return (
        m.get("status") == "ok"
        and m.get("actions_failed", 0) == 0
        and m.get("all_limbs_dressed", True) is True
    )


def _cell(v: Any) -> Any:
    if isinstance(v, tuple | list):
        return "[" + ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) + "]"
    return v


def table_row(point_id: str, point, result: JobResult, folder: str, metric: str | None) -> dict:
    """One row of the sweep table for a finished point (metrics flattened)."""
    m = flatten(result.value) if result.ok and isinstance(result.value, dict) else {}
    status = str(m.get("status", "ok")) if result.ok else result.status
    reason = str(m.get("reason", "")) if result.ok else result.reason.strip().splitlines()[0]
    row: dict[str, Any] = {"case": point_id}
    row.update({k: _cell(v) for k, v in point})
    row.update(
        {
            "status": status,
            "reason": reason,
            "completed": status in COMPLETED,
            "success": bool(m) and success(m),
            "case_wall_s": result.wall_s,
        }
    )
    fracs = [v for k, v in m.items() if k.startswith("limbs.") and k.endswith(".dressed_fraction")]
    row["mean_dressed_fraction"] = round(sum(fracs) / len(fracs), 4) if fracs else None
    for k in TABLE_METRICS:
        row[k] = m.get(k)
    if metric and metric not in row:
        row[metric] = m.get(metric)
    row["folder"] = folder
    return row


def write_csv(rows: list[dict], path: Path) -> None:
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in keys})


def _numeric(values: list[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def plot(rows: list[dict], keys: list[str], metric: str, path: Path) -> Path:
    """Success and completion rate, and mean ``metric``, against each varied key."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(keys), figsize=(4.2 * len(keys), 6.2), squeeze=False)
    for j, key in enumerate(keys):
        values = list(dict.fromkeys(r[key] for r in rows))
        numeric = _numeric(values)
        if numeric:
            values.sort()
        xs = values if numeric else list(range(len(values)))
        groups = [[r for r in rows if r[key] == v] for v in values]
        succ = [sum(r["success"] for r in g) / len(g) for g in groups]
        comp = [sum(r["completed"] for r in g) / len(g) for g in groups]
        top, bottom = axes[0][j], axes[1][j]
        top.plot(xs, succ, "o-", label="success")
        top.plot(xs, comp, "s--", label="completed", alpha=0.7)
        top.set_ylim(-0.05, 1.05)
        top.set_ylabel("fraction of runs")
        top.set_title(key)
        top.legend(fontsize=8)
        pts = [
            (x, r[metric])
            for x, g in zip(xs, groups, strict=True)
            for r in g
            if isinstance(r.get(metric), int | float) and not isinstance(r.get(metric), bool)
        ]
        means = []
        for g in groups:
            vals = [r[metric] for r in g if isinstance(r.get(metric), int | float)]
            means.append(sum(vals) / len(vals) if vals else math.nan)
        if pts:
            bottom.scatter([p[0] for p in pts], [p[1] for p in pts], s=12, alpha=0.5)
        bottom.plot(xs, means, "o-")
        bottom.set_ylabel(metric)
        bottom.set_xlabel(key)
        for ax in (top, bottom):
            if not numeric:
                ax.set_xticks(xs)
                ax.set_xticklabels([str(v) for v in values], rotation=20, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_sweep(
    scenario: str,
    varies: list[tuple[str, list[Any]]],
    out_dir: Path | str,
    max_sim_s: float | None = None,
    workers: int | None = None,
    ray_address: str | None = None,
    timeout_s: float | None = None,
    metric: str = "ms_per_step",
    video: bool = False,
    point_runner: Callable[[SweepTask], dict] = run_point,
    stream=None,
) -> list[dict]:
    """Run every point of the cross product; write the table and the plot into ``out_dir``.

    Args:
        scenario: shipped name or file.
        varies: (dotted key, typed values) pairs, e.g. from
            :func:`assistdress.variations.parse_vary`.
        out_dir: results and run folders.
        max_sim_s: stop each run after this much simulated time.
        workers: concurrent runs (default: local cores, or the Ray cluster's CPUs).
        ray_address: run on Ray (``local`` starts an instance here).
        timeout_s: wall-clock limit per point (its worker is killed past it).
        metric: the metric (dotted key) plotted under the success rate.
        point_runner: ``fn(SweepTask) -> metrics``, module level; tests pass fakes.

    Returns:
        The table rows, in point order.
    """
    from assistdress.scenario import load_scenario
    from assistdress.variations import apply_overrides

    stream = stream or sys.stderr
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    points = cross_product(varies)
    base = load_scenario(scenario)
    for p in points:  # fail before simulating anything
        apply_overrides(base, p)
    ids = [f"p{i:03d}" for i in range(len(points))]
    by_id = dict(zip(ids, points, strict=True))
    results_file = out / "results.jsonl"
    (out / "sweep.json").write_text(
        json.dumps(
            {
                "scenario": scenario,
                "vary": {k: [_cell(x) for x in v] for k, v in varies},
                "max_sim_s": max_sim_s,
                "metric": metric,
                "points": len(points),
                "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            },
            indent=1,
        )
    )
    rows: dict[str, dict] = {}

    def on_result(r: JobResult) -> None:
        row = table_row(r.id, by_id[r.id], r, str(out / r.id), metric)
        rows[r.id] = row
        append_jsonl(results_file, row)
        shown = ", ".join(f"{k}={_cell(v)}" for k, v in by_id[r.id])
        print(
            f"[{len(rows)}/{len(points)}] {r.id} {shown}: {row['status']}"
            f"{' (success)' if row['success'] else ''} in {r.wall_s:.1f} s"
            + (f": {row['reason']}" if row["status"] not in COMPLETED else ""),
            file=stream,
        )

    jobs = [
        Job(i, point_runner, SweepTask(scenario, p, str(out / i), max_sim_s, video), timeout_s)
        for i, p in zip(ids, points, strict=True)
    ]
    execute(jobs, workers, ray_address, on_result)
    ordered = [rows[i] for i in ids]
    write_csv(ordered, out / "results.csv")
    plot(ordered, [k for k, _ in varies], metric, out / "sweep.png")
    return ordered


def summary_table(rows: list[dict], keys: list[str], metric: str) -> str:
    """A text table of the sweep: point, varied values, status, success, metric."""
    head = ["case", *keys, "status", "success", metric]
    body = [
        [
            str(r["case"]),
            *(str(r[k]) for k in keys),
            r["status"],
            "yes" if r["success"] else "no",
            "-"
            if r.get(metric) is None
            else f"{r[metric]:.4g}"
            if isinstance(r[metric], float)
            else str(r[metric]),
        ]
        for r in rows
    ]
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    fmt = lambda cells: "  ".join(f"{c:<{w}}" for c, w in zip(cells, widths, strict=True)).rstrip()  # noqa: E731
    return "\n".join([fmt(head), fmt(["-" * w for w in widths]), *(fmt(b) for b in body)])


def add_sweep_commands(subparsers) -> None:
    """Add ``assistdress sweep`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "sweep",
        help="run a scenario over the cross product of variations",
        description="Run SCENARIO for every combination of --vary values; write results.jsonl "
        "(as points finish), results.csv and sweep.png into --out.",
    )
    p.add_argument("scenario", help="scenario file or shipped name")
    p.add_argument(
        "--vary",
        action="append",
        required=True,
        metavar="KEY=V1,V2",
        help="dotted scenario key and values, e.g. garment.triangles=300,600 or "
        "assistant.position=[-1,0,0],[-0.8,0,0] (repeatable: cross product)",
    )
    p.add_argument(
        "--max-sim-s", type=float, help="stop each run after this many simulated seconds"
    )
    p.add_argument("--jobs", type=int, help="concurrent runs (default: the local cores)")
    p.add_argument("--ray", metavar="ADDRESS", help="run on a Ray cluster; 'local' starts one here")
    p.add_argument("--timeout-s", type=float, help="wall-clock limit per run (killed past it)")
    p.add_argument(
        "--metric", default="ms_per_step", help="metric plotted with success (default ms_per_step)"
    )
    p.add_argument("--video", action="store_true", help="write each run's MP4 (off by default)")
    p.add_argument("--out", help="output folder (default runs/sweep/<scenario>-<time>)")
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    from assistdress.variations import parse_vary

    varies = [parse_vary(v) for v in args.vary]
    name = Path(args.scenario).stem
    out = Path(args.out) if args.out else new_folder(Path("runs") / "sweep", name)
    n = math.prod(len(v) for _, v in varies)
    print(f"sweep {args.scenario}: {n} point(s) into {out}", file=sys.stderr)
    with sigterm_as_interrupt():  # a killed sweep stops its workers too
        rows = run_sweep(
            args.scenario,
            varies,
            out,
            max_sim_s=args.max_sim_s,
            workers=args.jobs,
            ray_address=args.ray,
            timeout_s=args.timeout_s,
            metric=args.metric,
            video=args.video,
        )
    print(summary_table(rows, [k for k, _ in varies], args.metric))
    print(f"table: {out / 'results.csv'} and {out / 'results.jsonl'}; plot: {out / 'sweep.png'}")
    return 0 if all(r["completed"] for r in rows) else 1
