"""Sweeps: dotted keys and typed values, the cross product, the table and plot outputs
(fake point runner), and one real two-point sweep feeding bench/report.py (sim tier)."""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from assistdress.sweep import SweepTask, add_sweep_commands, cross_product, run_sweep
from assistdress.variations import VariationError, apply_overrides, parse_vary, variable_fields

ROOT = Path(__file__).resolve().parents[2]


def fake_point(task: SweepTask) -> dict:
    """Metrics that depend on the point: more triangles cost more; denim crashes."""
    o = dict(task.overrides)
    if o.get("garment.material") == "denim":
        raise RuntimeError("denim is not supported by the fake")
    tri = o.get("garment.triangles", 2000)
    Path(task.folder).mkdir(parents=True, exist_ok=True)
    return {
        "status": "ok",
        "reason": "",
        "triangles": tri,
        "ms_per_step": tri / 100.0,
        "actions_failed": 0,
        "all_limbs_dressed": tri >= 600,
        "limbs": {"left_arm": {"dressed_fraction": min(1.0, tri / 1000)}},
    }


def test_keys_and_values():
    key, values = parse_vary("garment.triangles=300,600")
    assert (key, values) == ("garment.triangles", [300, 600])
    assert parse_vary("human.height_m=1.6,1.9")[1] == [1.6, 1.9]
    assert parse_vary("assistant.position=[-1,0,0],[-0.8,0.1,0]")[1] == [
        (-1.0, 0.0, 0.0),
        (-0.8, 0.1, 0.0),
    ]
    assert parse_vary("garment.material=none,denim")[1] == [None, "denim"]
    assert parse_vary("sim.video=false")[1] == [False]
    assert {"seed", "garment.triangles", "human.height_m", "assistant.position"} <= set(
        variable_fields()
    )


def test_bad_keys_and_values_are_clear():
    with pytest.raises(
        VariationError, match="unknown scenario key 'garment.tri'; valid keys: .*garment.triangles"
    ):
        parse_vary("garment.tri=3")
    with pytest.raises(VariationError, match="seed: expected an integer, got '1.5'"):
        parse_vary("seed=1.5")
    with pytest.raises(VariationError, match="within 50..200000"):
        parse_vary("garment.triangles=10")
    with pytest.raises(VariationError, match="unknown material 'silk'; known: cotton, denim"):
        parse_vary("garment.material=silk")
    with pytest.raises(VariationError, match="expected 3 values"):
        parse_vary("assistant.position=[1,0]")
    with pytest.raises(VariationError, match="KEY=V1,V2"):
        parse_vary("seed")


def test_overrides_reach_the_scenario():
    from assistdress.scenario import load_scenario

    sc = apply_overrides(
        load_scenario("robe-assisted"),
        {"garment.triangles": "400", "human.height_m": 1.6, "assistant.position": "[-0.9,0,0]"},
    )
    assert sc.garment.triangles == 400 and sc.human.height_m == 1.6
    assert sc.assistant.position == (-0.9, 0.0, 0.0) and sc.garment.kind == "robe"


def test_cross_product_order():
    pts = cross_product([("seed", [1, 2, 3]), ("garment.triangles", [300, 600])])
    assert len(pts) == 6
    assert pts[0] == (("seed", 1), ("garment.triangles", 300))
    assert pts[-1] == (("seed", 3), ("garment.triangles", 600))
    with pytest.raises(VariationError, match="varied twice"):
        cross_product([("seed", [1]), ("seed", [2])])


def test_sweep_outputs_with_a_failing_point(tmp_path):
    varies = [
        parse_vary("garment.triangles=300,600,1200"),
        parse_vary("garment.material=terry,denim"),
    ]
    rows = run_sweep(
        "robe-assisted",
        varies,
        tmp_path,
        workers=2,
        point_runner=fake_point,
        metric="limbs.left_arm.dressed_fraction",
    )
    assert len(rows) == 6 and [r["case"] for r in rows] == [f"p{i:03d}" for i in range(6)]
    denim = [r for r in rows if r["garment.material"] == "denim"]
    assert all(r["status"] == "crashed" and "denim" in r["reason"] for r in denim)
    terry = {r["garment.triangles"]: r for r in rows if r["garment.material"] == "terry"}
    assert [terry[t]["success"] for t in (300, 600, 1200)] == [False, True, True]
    assert terry[600]["limbs.left_arm.dressed_fraction"] == 0.6
    assert terry[1200]["ms_per_step"] == 12.0

    lines = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert sorted(x["case"] for x in lines) == [r["case"] for r in rows]
    with open(tmp_path / "results.csv") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 6 and {"garment.triangles", "garment.material", "success"} <= set(table[0])
    png = (tmp_path / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert json.loads((tmp_path / "sweep.json").read_text())["points"] == 6


def test_bad_key_fails_before_running(tmp_path):
    with pytest.raises(VariationError, match="valid keys"):
        run_sweep("robe-assisted", [("garment.colour", ["red"])], tmp_path, point_runner=fake_point)
    assert not (tmp_path / "results.jsonl").exists()


@pytest.mark.sim
def test_real_sweep_and_bench_report(tmp_path, capsys):
    """Two coarse robes for 0.3 s via the command; then bench/report.py over their folders."""
    p = argparse.ArgumentParser()
    add_sweep_commands(p.add_subparsers(dest="command"))
    out = tmp_path / "sweep"
    args = p.parse_args(
        ["sweep", "robe-assisted", "--vary", "garment.triangles=300,500", "--max-sim-s", "0.3"]
        + ["--jobs", "2", "--out", str(out), "--timeout-s", "120"]
    )
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "p000" in text and "p001" in text and "stopped" in text
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert {r["status"] for r in rows} == {"stopped"}
    assert all((out / r["case"] / "metrics.json").is_file() for r in rows)

    report = tmp_path / "report"
    # A cloth_step.py result of our own: bench/results/ is not in version control.
    cloth_step = tmp_path / "cloth_step.json"
    row = {
        "target_triangles": 500,
        "triangles": 494,
        "vertices": 278,
        "material": "terry",
        "dt_s": 1 / 300,
        "steps": 200,
        "wrapper_ms_per_step": 0.9,
        "bare_ms_per_step": 0.7,
        "wrapper_over_bare": 1.28,
        "with_body_ms_per_step": 15.3,
        "load_s": {"wrapper": 0.04, "bare": 0.05, "with_body": 0.05},
    }
    cloth_step.write_text(
        json.dumps(
            {"benchmark": "cloth_step", "note": "test", "machine": {}, "wall_s": 1.0, "rows": [row]}
        )
    )
    res = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "report.py"), str(out / "p000"), str(out / "p001")]
        + ["--cloth-step", str(cloth_step)]
        + ["--out", str(report)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads((report / "report.json").read_text())
    assert len(doc["runs"]) == 2 and doc["runs"][0]["paper_example"] == "robe"
    assert doc["cloth_step"]["rows"] and doc["paper_table2"][0]["example"] == "jacket"
    md = (report / "report.md").read_text()
    assert "Table 2" in md and "robe" in md and "ms/step" in md
    assert (report / "cost_vs_triangles.png").read_bytes()[:4] == b"\x89PNG"


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (Linux /proc)."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.sim
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_a_terminated_sweep_stops_its_workers(tmp_path, wait_for_log):
    # `kill` (SIGTERM) to the sweep alone, not its process group: the workers must not go
    # on simulating without their parent.
    import os
    import signal
    import time

    log = tmp_path / "out.txt"
    with log.open("wb") as sink:
        proc = subprocess.Popen(
            [sys.executable, "-m", "assistdress.cli", "sweep", "robe-assisted", "--jobs", "1"]
            + ["--vary", "garment.triangles=300", "--out", str(tmp_path / "sweep")],
            cwd=ROOT,
            stdout=sink,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
    workers: list[int] = []
    try:
        logs = wait_for_log(proc, tmp_path, "sweep/*/run.log", "start action 1")
        assert proc.poll() is None and logs, log.read_text()
        workers = [p for p in _children(proc.pid) if _alive(p)]
        assert workers  # the point's run, in a process of its own
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(p) for p in workers):
            time.sleep(0.1)
        left = [p for p in workers if _alive(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in workers:  # leave nothing running, whatever happened
            if _alive(p):
                os.kill(p, signal.SIGKILL)
    assert proc.returncode != 0, log.read_text()
    assert not left, f"workers {left} still running after the sweep was terminated"
