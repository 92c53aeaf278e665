"""One benchmark report: cloth cost, control share, per-example times against the paper.

Gathers
  - cloth ms/step against triangles from ``bench/results/cloth_step.json`` (written by
    ``bench/cloth_step.py``; ``--run-cloth-step`` runs it first);
  - from run folders (or their ``metrics.json``, or folders of run folders such as a sweep's
    or a regression suite's output) given on the command line: ms/step, control time as a
    share of cloth simulation time, and wall times per example next to the paper's Table 2
    (Clegg et al. 2015: triangles, actions, animation time, simulation time, control time);
  - how cost grows with resolution: power-law exponents fitted on log-log axes, and a plot.

Writes ``report.md``, ``report.json`` and ``cost_vs_triangles.png`` into ``--out``
(default ``bench/results/``).

    python bench/report.py runs/robe-assisted-20260101-120000 runs/sweep/robe-* [--run-cloth-step]
    python bench/report.py baselines/full   # Table 2 from the full suite's recorded runs
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"


def _hm(h: int = 0, m: int = 0) -> float:
    return 3600.0 * h + 60.0 * m


# Clegg et al. 2015, Table 2 (simulation and control times on their machine).
PAPER_TABLE2 = [
    {
        "example": "jacket",
        "triangles": 23_200,
        "actions": 10,
        "animation_s": 18,
        "simulation_s": _hm(30, 23),
        "control_s": _hm(0, 14),
    },
    {
        "example": "jacket low-res",
        "triangles": 2_700,
        "actions": 10,
        "animation_s": 18,
        "simulation_s": _hm(2, 58),
        "control_s": _hm(0, 1),
    },
    {
        "example": "shorts sitting",
        "triangles": 14_900,
        "actions": 10,
        "animation_s": 16,
        "simulation_s": _hm(8, 41),
        "control_s": _hm(0, 4),
    },
    {
        "example": "shorts standing",
        "triangles": 14_900,
        "actions": 10,
        "animation_s": 15,
        "simulation_s": _hm(7, 52),
        "control_s": _hm(0, 3),
    },
    {
        "example": "vest",
        "triangles": 6_570,
        "actions": 14,
        "animation_s": 13,
        "simulation_s": _hm(3, 53),
        "control_s": _hm(0, 1),
    },
    {
        "example": "robe",
        "triangles": 31_700,
        "actions": 11,
        "animation_s": 14,
        "simulation_s": _hm(20, 40),
        "control_s": _hm(0, 19),
    },
]
PAPER = {r["example"]: r for r in PAPER_TABLE2}


def paper_example(m: dict) -> str | None:
    """Which Table 2 example a run corresponds to, from its scenario name and size."""
    name = str(m.get("scenario", "")).lower()
    if "robe" in name:
        return "robe"
    if "vest" in name:
        return "vest"
    if "shorts" in name:
        return "shorts sitting" if "sit" in name else "shorts standing"
    if "jacket" in name:
        low = "low" in name or int(m.get("triangles", 0)) <= 6000
        return "jacket low-res" if low else "jacket"
    return None


def duration(seconds: float | None) -> str:
    """``30h23m``, ``14m``, ``42.0s``."""
    if seconds is None or (isinstance(seconds, float) and math.isnan(seconds)):
        return "-"
    if seconds < 1:
        return f"{seconds:.3f}s"
    if seconds < 60:
        return f"{seconds:.1f}s"
    h, rest = divmod(int(round(seconds)), 3600)
    m = rest // 60
    return f"{h}h{m:02d}m" if h else f"{m}m{rest % 60:02d}s"


def find_metrics(paths: list[str]) -> list[Path]:
    """``metrics.json`` files: given directly, in a run folder, or one level below; or a
    regression suite's baselines (``baselines/full``: one JSON per case, its recorded
    metrics under ``"metrics"``)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_file():
            out.append(p)
        elif (p / "metrics.json").is_file():
            out.append(p / "metrics.json")
        elif p.is_dir():
            found = sorted(p.glob("*/metrics.json")) or sorted(p.glob("*.json"))
            if not found:
                raise SystemExit(
                    f"report: {p}: no metrics.json in it or its sub-folders, and no baselines"
                )
            out += found
        else:
            raise SystemExit(f"report: {p}: no such file or folder")
    return out


def run_row(path: Path) -> dict:
    m = json.loads(path.read_text())
    source = str(path.parent)
    if isinstance(m.get("metrics"), dict) and "suite" in m:  # a regression baseline
        commit = m.get("recorded", {}).get("commit", "commit not recorded")
        source = f"baseline {m['suite']}/{m.get('case', path.stem)} ({commit})"
        m = m["metrics"]
    sim = float(m.get("simulated_s") or 0.0)
    cloth = float(m.get("cloth_sim_s") or 0.0)
    ex = paper_example(m)
    row = {
        "source": source,
        "scenario": m.get("scenario"),
        "status": m.get("status"),
        "paper_example": ex,
        "triangles": m.get("triangles"),
        "actions": m.get("actions"),
        "simulated_s": sim,
        "wall_s": m.get("wall_s"),
        "cloth_sim_s": cloth,
        "control_s": m.get("control_s"),
        "ms_per_step": m.get("ms_per_step"),
        "control_share_of_sim": m.get("control_share_of_sim"),
        "cloth_s_per_simulated_s": round(cloth / sim, 3) if sim > 0 else None,
    }
    if ex is not None and sim > 0:
        p = PAPER[ex]
        paper_rate = p["simulation_s"] / p["animation_s"]
        row["paper_sim_s_per_animation_s"] = round(paper_rate, 1)
        row["speedup_vs_paper"] = round(paper_rate / (cloth / sim), 1) if cloth > 0 else None
        # what this run's rate would cost for the paper's whole animation
        row["projected_sim_s_for_paper_animation"] = round(cloth / sim * p["animation_s"], 1)
    return row


def power_fit(xs, ys) -> float | None:
    """Exponent b of y = a x^b by least squares in log-log; None with under two sizes."""
    pts = [(x, y) for x, y in zip(xs, ys, strict=True) if x and y and x > 0 and y > 0]
    if len({x for x, _ in pts}) < 2:
        return None
    lx, ly = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return round(float(np.polyfit(lx, ly, 1)[0]), 3)


def growth(cloth_rows: list[dict], runs: list[dict]) -> dict:
    series = {}
    for key, label in (
        ("wrapper_ms_per_step", "cloth alone (World)"),
        ("bare_ms_per_step", "cloth alone (bare PyBullet)"),
        ("with_body_ms_per_step", "cloth around the body"),
    ):
        pts = [(r["triangles"], r[key]) for r in cloth_rows if r.get(key)]
        if pts:
            series[label] = {"points": pts, "exponent": power_fit(*zip(*pts, strict=True))}
    pts = [(r["triangles"], r["ms_per_step"]) for r in runs if r.get("ms_per_step")]
    if pts:
        series["scenario runs"] = {"points": pts, "exponent": power_fit(*zip(*pts, strict=True))}
    paper = [(r["triangles"], r["simulation_s"] / r["animation_s"]) for r in PAPER_TABLE2]
    ours = [
        (r["triangles"], r["cloth_s_per_simulated_s"])
        for r in runs
        if r.get("cloth_s_per_simulated_s")
    ]
    return {
        "ms_per_step": series,
        "sim_s_per_animation_s": {
            "paper": {"points": paper, "exponent": power_fit(*zip(*paper, strict=True))},
            "ours": {
                "points": ours,
                "exponent": power_fit(*zip(*ours, strict=True)) if ours else None,
            },
        },
    }


def plot(g: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.4))
    for label, s in g["ms_per_step"].items():
        pts = sorted(s["points"])
        exp = f" (slope {s['exponent']:.2f})" if s["exponent"] is not None else ""
        style = "o" if label == "scenario runs" else "o-"
        a.plot([p[0] for p in pts], [p[1] for p in pts], style, label=label + exp)
    a.set_xscale("log")
    a.set_yscale("log")
    a.set_xlabel("triangles")
    a.set_ylabel("ms per physics step")
    a.set_title("cloth cost per step")
    a.legend(fontsize=8)
    for label, marker in (("paper", "s"), ("ours", "o")):
        s = g["sim_s_per_animation_s"][label]
        if not s["points"]:
            continue
        pts = sorted(s["points"])
        exp = f" (slope {s['exponent']:.2f})" if s["exponent"] is not None else ""
        name = "Clegg et al. 2015, Table 2" if label == "paper" else "this simulator"
        b.plot([p[0] for p in pts], [p[1] for p in pts], marker, label=name + exp)
    b.set_xscale("log")
    b.set_yscale("log")
    b.set_xlabel("triangles")
    b.set_ylabel("simulation wall s per animated s")
    b.set_title("cost of one second of animation")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _md_table(head: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    out += ["| " + " | ".join("-" if c is None else str(c) for c in r) + " |" for r in rows]
    return out


def markdown(doc: dict) -> str:
    L = ["# AssistDress benchmark report", ""]
    L += [
        f"Generated {doc['generated']} on {doc['machine']['platform']} "
        f"(Python {doc['machine']['python']}).",
        "",
    ]
    L += ["## Cloth cost per step", ""]
    cs = doc["cloth_step"]
    if cs["rows"]:
        L += [f"From `{cs['source']}` (robe hung from world grips; dt from the material rule).", ""]
        L += _md_table(
            ["triangles", "dt (s)", "World ms/step", "bare PyBullet ms/step", "with body ms/step"],
            [
                [
                    r["triangles"],
                    f"1/{round(1 / r['dt_s'])}",
                    r["wrapper_ms_per_step"],
                    r["bare_ms_per_step"],
                    r["with_body_ms_per_step"],
                ]
                for r in cs["rows"]
            ],
        )
    else:
        L += [
            f"No cloth_step results ({cs['source']}): run `python bench/cloth_step.py` "
            "or pass `--run-cloth-step`."
        ]
    L += ["", "## Runs: control time as a share of simulation time", ""]
    runs = doc["runs"]
    if runs:
        L += _md_table(
            [
                "run",
                "status",
                "triangles",
                "actions",
                "simulated",
                "wall",
                "cloth sim",
                "control",
                "ms/step",
                "control / cloth",
            ],
            [
                [
                    Path(r["source"]).name,
                    r["status"],
                    r["triangles"],
                    r["actions"],
                    duration(r["simulated_s"]),
                    duration(r["wall_s"]),
                    duration(r["cloth_sim_s"]),
                    duration(r["control_s"]),
                    r["ms_per_step"],
                    f"{100 * r['control_share_of_sim']:.2f}%"
                    if r["control_share_of_sim"] is not None
                    else None,
                ]
                for r in runs
            ],
        )
    else:
        L += ["No run folders given: `python bench/report.py RUN_FOLDER ...`."]
    L += ["", "## Per example against the paper's Table 2", ""]
    L += [
        "Paper times are Clegg et al. 2015, Table 2 (their simulator and machine). Runs cut "
        "short by `max_sim_s` are compared per simulated second: *projected* is this run's "
        "cloth time per simulated second times the paper's animation length; "
        "*extrapolated* also scales it to the paper's triangle count with the exponent fitted "
        "to our runs below (our garments are 10x and more coarser, so raw ratios mislead). "
        "Wall times depend on the machine and on what else ran at the same time.",
        "",
    ]
    rows = []
    for p in PAPER_TABLE2:
        mine = [r for r in runs if r["paper_example"] == p["example"]]
        rows.append(
            [
                p["example"],
                "paper",
                p["triangles"],
                p["actions"],
                duration(p["animation_s"]),
                duration(p["simulation_s"]),
                duration(p["control_s"]),
                round(p["simulation_s"] / p["animation_s"], 1),
                duration(p["simulation_s"]),
                duration(p["simulation_s"]),
            ]
        )
        for r in mine:
            rows.append(
                [
                    p["example"],
                    Path(r["source"]).name,
                    r["triangles"],
                    r["actions"],
                    duration(r["simulated_s"]),
                    duration(r["cloth_sim_s"]),
                    duration(r["control_s"]),
                    r["cloth_s_per_simulated_s"],
                    duration(r.get("projected_sim_s_for_paper_animation")),
                    duration(r.get("extrapolated_sim_s_at_paper_triangles")),
                ]
            )
    L += _md_table(
        [
            "example",
            "source",
            "triangles",
            "actions",
            "animation",
            "simulation",
            "control",
            "sim s per animated s",
            "projected, paper's animation",
            "extrapolated, paper's triangles",
        ],
        rows,
    )
    unmatched = [Path(r["source"]).name for r in runs if r["paper_example"] is None]
    if unmatched:
        L += ["", f"Runs with no paper counterpart: {', '.join(unmatched)}."]
    L += ["", "## How cost grows with resolution", ""]
    g = doc["growth"]
    for label, s in g["ms_per_step"].items():
        L.append(f"- ms/step, {label}: exponent {s['exponent']} over {len(s['points'])} sizes")
    for label, s in g["sim_s_per_animation_s"].items():
        L.append(
            f"- simulation s per animated s, {label}: exponent {s['exponent']} "
            f"over {len(s['points'])} points"
        )
    L += [
        "",
        "Exponent b of cost = a * triangles^b, least squares on log-log axes "
        "(1 is linear in the triangle count).",
        "",
        "![cost against triangles](cost_vs_triangles.png)",
        "",
    ]
    return "\n".join(L)


def extrapolate(runs: list[dict], exponent: float | None) -> None:
    """Per run: its cloth time per simulated second scaled to the paper's triangle count
    with the fitted exponent (resolutions differ by 10x and more, so raw ratios mislead)."""
    for r in runs:
        ex, rate = r.get("paper_example"), r.get("cloth_s_per_simulated_s")
        if ex is None or not rate or exponent is None or not r.get("triangles"):
            continue
        p = PAPER[ex]
        scaled = rate * (p["triangles"] / r["triangles"]) ** exponent
        r["extrapolated_sim_s_at_paper_triangles"] = round(scaled * p["animation_s"], 1)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "runs", nargs="*", help="run folders, metrics.json files, or folders of run folders"
    )
    p.add_argument(
        "--cloth-step", default=str(RESULTS / "cloth_step.json"), help="cloth_step.py results"
    )
    p.add_argument("--run-cloth-step", action="store_true", help="run bench/cloth_step.py first")
    p.add_argument("--out", default=str(RESULTS), help="output folder (default bench/results)")
    args = p.parse_args(argv)
    cloth_path = Path(args.cloth_step)
    if args.run_cloth_step:
        subprocess.run(
            [sys.executable, str(ROOT / "bench" / "cloth_step.py"), "--out", str(cloth_path)],
            check=True,
        )
    cloth_rows = json.loads(cloth_path.read_text())["rows"] if cloth_path.is_file() else []
    runs = [run_row(f) for f in find_metrics(args.runs)]
    doc = {
        "report": "assistdress benchmark",
        "generated": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": {"platform": platform.platform(), "python": platform.python_version()},
        "cloth_step": {"source": str(cloth_path), "rows": cloth_rows},
        "runs": runs,
        "paper_table2": PAPER_TABLE2,
        "growth": growth(cloth_rows, runs),
    }
    extrapolate(runs, doc["growth"]["sim_s_per_animation_s"]["ours"]["exponent"])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot(doc["growth"], out / "cost_vs_triangles.png")
    (out / "report.json").write_text(json.dumps(doc, indent=1) + "\n")
    (out / "report.md").write_text(markdown(doc))
    print(markdown(doc))
    print(
        f"wrote {out / 'report.md'}, {out / 'report.json'}, {out / 'cost_vs_triangles.png'}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
