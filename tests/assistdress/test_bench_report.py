"""bench/report.py over a suite's baselines: each case's recorded metrics become a row
next to the paper's Table 2 (what `make bench` reports)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_report_reads_a_suites_baselines_as_table2_rows(tmp_path):
    base = tmp_path / "full"
    base.mkdir()
    metrics = {
        "scenario": "shorts-standing",
        "status": "ok",
        "triangles": 592,
        "actions": 10,
        "simulated_s": 10.7,
        "wall_s": 92.0,
        "cloth_sim_s": 70.0,
        "control_s": 0.5,
        "ms_per_step": 13.6,
        "control_share_of_sim": 0.007,
    }
    case = {"suite": "full", "case": "shorts-standing", "recorded": {"commit": "abc1234"}}
    (base / "shorts-standing.json").write_text(json.dumps(case | {"metrics": metrics}))
    out = tmp_path / "report"
    subprocess.run(
        [sys.executable, str(ROOT / "bench" / "report.py"), str(base), "--out", str(out)],
        check=True,
        capture_output=True,
        cwd=ROOT,
    )
    (row,) = json.loads((out / "report.json").read_text())["runs"]
    assert row["source"] == "baseline full/shorts-standing (abc1234)"
    assert row["paper_example"] == "shorts standing"
    assert (row["triangles"], row["actions"], row["cloth_sim_s"]) == (592, 10, 70.0)
    assert "| shorts standing | shorts-standing" in (out / "report.md").read_text()
