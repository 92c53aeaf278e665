"""Regression suites: suite files, metric comparison, baselines, isolation of failing cases
(fake case runners, no PyBullet), one real short case (sim tier) and the Ray backend."""

from __future__ import annotations

import argparse
import json
import os
import signal
import time
from pathlib import Path

import pytest

from assistdress.regress import (
    CaseTask,
    SuiteError,
    Tolerance,
    add_regress_commands,
    compare,
    exit_code,
    flatten,
    load_suite,
    parse_suite,
    run_suite,
    shipped_suites,
    table,
    update_baselines,
)
from assistdress.scenario import shipped_scenarios

ROOT = Path(__file__).resolve().parents[2]

SUITE = """
[suite]
name = "unit"
timeout_s = 30
max_sim_s = 1.0

[tolerances]
status = "exact"
steps = { abs = 2 }
max_edge_strain = { rel = 0.1 }
"limbs.*.dressed_fraction" = { abs = 0.05 }
wall_s = "report"
"""


def toml_value(v) -> str:
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    return json.dumps(v)


def case_block(name: str, **extra) -> str:
    lines = ["[[cases]]", f'name = "{name}"', 'scenario = "robe-assisted"']
    lines += [f"{k} = {toml_value(v)}" for k, v in extra.items()]
    return "\n".join(lines) + "\n"


def write_suite(tmp_path: Path, *cases: str, text: str = SUITE) -> Path:
    path = tmp_path / "unit.toml"
    path.write_text(text + "\n".join(cases))
    return path


# Fake case runners: module level so spawned workers (and Ray workers) can import them.
STEPS_FILE_ENV = "ASSISTDRESS_TEST_STEPS"


def fake_metrics(steps: int = 100) -> dict:
    return {
        "status": "ok",
        "reason": "",
        "steps": steps,
        "max_edge_strain": 0.2,
        "wall_s": 1.0 + 0.1 * steps,
        "limbs": {"left_arm": {"dressed_fraction": 0.9}, "right_arm": {"dressed_fraction": 0.8}},
        "history": {"times": [0.0, 0.1]},
    }


def fake_runner(task: CaseTask) -> dict:
    """Metrics without a simulator; the case name says how the case behaves."""
    name = task.case.name
    if name.startswith("crash"):
        raise RuntimeError("controller raised on purpose")
    if name.startswith("hang"):
        time.sleep(3600)
    if name.startswith("segv"):
        os.kill(os.getpid(), signal.SIGSEGV)
    m = fake_metrics(int(os.environ.get(STEPS_FILE_ENV, "100")))
    if name.startswith("blowup"):
        m.update(status="blown_up", reason="cloth vertex speed 80 m/s over the limit")
    Path(task.folder).mkdir(parents=True, exist_ok=True)
    return m


# ---------------------------------------------------------------- suite files


def test_shipped_suites_load():
    assert {"fast", "full"} <= set(shipped_suites())
    fast = load_suite("fast")
    assert fast.cases and all(c.max_sim_s for c in fast.cases)
    assert all(dict(c.overrides).get("garment.triangles", 10**6) <= 1200 for c in fast.cases)
    full = load_suite("full")
    assert {c.scenario for c in full.cases} == set(shipped_scenarios())
    assert all(c.max_sim_s is None and not c.overrides for c in full.cases)


def test_fast_baselines_are_committed_for_every_case():
    fast = load_suite("fast")
    for c in fast.cases:
        doc = json.loads((ROOT / "baselines" / "fast" / f"{c.name}.json").read_text())
        assert doc["case"] == c.name and doc["scenario"] == c.scenario
        assert doc["overrides"] == {k: v for k, v in c.overrides}
        assert doc["metrics"]["status"] in ("ok", "stopped")


def test_suite_errors_name_file_and_key(tmp_path):
    with pytest.raises(SuiteError, match=r"unit.toml: \[tolerances\].'wall_s'.*reported"):
        parse_suite(SUITE.replace('wall_s = "report"', "wall_s = { abs = 1 }"), "unit.toml")
    with pytest.raises(SuiteError, match="unknown scenario key 'garment.tris'.*garment.triangles"):
        parse_suite(SUITE + case_block("a", set={"garment.tris": 3}), "unit.toml")
    with pytest.raises(SuiteError, match=r"cases\[0\]: unknown key\(s\) \['trianglez'\]"):
        parse_suite(SUITE + case_block("a", trianglez=3), "unit.toml")
    with pytest.raises(SuiteError, match="duplicate case name 'a'"):
        parse_suite(SUITE + case_block("a") + case_block("a"), "unit.toml")
    with pytest.raises(SuiteError, match="'exact', 'report' or a table"):
        parse_suite(SUITE.replace('status = "exact"', 'status = "same"'), "unit.toml")


def test_case_overrides_are_typed():
    s = parse_suite(
        SUITE + case_block("a", triangles=400, seed=3, set={"garment.material": "denim"}), "u.toml"
    )
    assert dict(s.cases[0].overrides) == {
        "garment.material": "denim",
        "garment.triangles": 400,
        "seed": 3,
    }
    assert s.cases[0].max_sim_s == 1.0 and s.cases[0].timeout_s == 30


# ---------------------------------------------------------------- comparison


def test_compare_tolerances():
    tol = {
        "steps": Tolerance(abs=2),
        "strain": Tolerance(rel=0.1),
        "status": Tolerance(mode="exact"),
        "limbs.*.f": Tolerance(abs=0.05),
        "wall_s": Tolerance(mode="report"),
        "gone": Tolerance(abs=1),
        "absent_everywhere": Tolerance(abs=1),
    }
    base = {"steps": 100, "strain": 0.2, "status": "ok", "limbs.l.f": 0.9, "limbs.r.f": 0.8}
    base |= {"wall_s": 10.0, "gone": 1.0}
    now = {"steps": 102, "strain": 0.23, "status": "ok", "limbs.l.f": 0.9, "limbs.r.f": 0.7}
    now |= {"wall_s": 99.0, "fresh": 1}
    verdicts = {r.metric: r.verdict for r in compare(base, now, tol)}
    assert verdicts == {
        "steps": "pass",  # within abs 2
        "strain": "REGRESSION",  # 15% > rel 10%
        "status": "pass",
        "limbs.l.f": "pass",
        "limbs.r.f": "REGRESSION",
        "wall_s": "info",  # wall-clock: reported only
        "gone": "REGRESSION",  # the run stopped reporting it
    }
    assert {r.verdict for r in compare(None, now, tol)} == {"new", "info"}


# ---------------------------------------------------------------- running suites (fakes)


def test_regression_flagged_and_baselines_updated(tmp_path, monkeypatch, capsys):
    suite = load_suite(write_suite(tmp_path, case_block("good"), case_block("other")))
    base = tmp_path / "baselines"
    first = run_suite(suite, base, tmp_path / "r1", workers=2, case_runner=fake_runner)
    assert [o.verdict for o in first] == ["new", "new"] and exit_code(first) == 1

    written = update_baselines(suite, first, base)
    assert sorted(p.name for p in written) == ["good.json", "other.json"]
    doc = json.loads((base / "unit" / "good.json").read_text())
    assert doc["metrics"]["steps"] == 100 and "history.times" not in doc["metrics"]
    assert "new baseline" in capsys.readouterr().out

    second = run_suite(suite, base, tmp_path / "r2", workers=2, case_runner=fake_runner)
    assert [o.verdict for o in second] == ["pass", "pass"] and exit_code(second) == 0
    assert update_baselines(suite, second, base) == []  # wall-clock alone changes nothing

    monkeypatch.setenv("ASSISTDRESS_TEST_STEPS", "110")  # spawned workers inherit it
    third = run_suite(suite, base, tmp_path / "r3", workers=2, case_runner=fake_runner)
    assert [o.verdict for o in third] == ["REGRESSION", "REGRESSION"] and exit_code(third) == 1
    text = table(third)
    assert "REGRESSION (abs 2)" in text and "100" in text and "110" in text
    row = next(r for r in third[0].rows if r.metric == "steps")
    assert (row.baseline, row.now) == (100, 110)

    capsys.readouterr()
    update_baselines(suite, third, base)
    assert "steps: 100 -> 110" in capsys.readouterr().out
    assert json.loads((base / "unit" / "good.json").read_text())["metrics"]["steps"] == 110


def test_failing_cases_are_isolated(tmp_path):
    """A raising, a blown-up, a segfaulting and a hanging case fail with their reasons;
    the good case still passes and every finished case is in results.jsonl."""
    cases = [
        case_block("good"),
        case_block("crash"),
        case_block("blowup"),
        case_block("segv"),
        case_block("hang", timeout_s=3),
    ]
    suite = load_suite(write_suite(tmp_path, *cases))
    base = tmp_path / "baselines"
    (base / "unit").mkdir(parents=True)
    good = {"case": "good", "scenario": "robe-assisted", "overrides": {}, "max_sim_s": 1.0}
    good["metrics"] = flatten(fake_metrics())
    (base / "unit" / "good.json").write_text(json.dumps(good))
    t0 = time.monotonic()
    out = run_suite(suite, base, tmp_path / "run", workers=3, case_runner=fake_runner)
    assert time.monotonic() - t0 < 20  # the hang was killed at its limit
    by = {o.case.name: o for o in out}
    assert by["good"].verdict == "pass"
    assert by["crash"].status == "crashed" and "controller raised on purpose" in by["crash"].reason
    assert by["blowup"].status == "blown_up" and "80 m/s" in by["blowup"].reason
    assert by["segv"].status == "crashed" and "SIGSEGV" in by["segv"].reason
    assert by["hang"].status == "timeout" and "time limit of 3 s" in by["hang"].reason
    assert all(by[n].verdict == "FAILED" for n in ("crash", "blowup", "segv", "hang"))
    assert exit_code(out) == 1
    lines = [json.loads(x) for x in (tmp_path / "run" / "results.jsonl").read_text().splitlines()]
    assert sorted(x["case"] for x in lines) == sorted(by)
    text = table(out)
    assert "FAILED: controller raised on purpose" in text or "FAILED: RuntimeError" in text
    assert update_baselines(suite, out, base) == []  # failed cases never become baselines


def test_missing_scenario_fails_or_is_skipped(tmp_path):
    suite = load_suite(
        write_suite(
            tmp_path,
            case_block("good"),
            "[[cases]]\nname = 'later'\nscenario = 'jacket-not-yet'\noptional = true\n",
            "[[cases]]\nname = 'typo'\nscenario = 'robe-asisted'\n",
        )
    )
    out = run_suite(suite, tmp_path / "b", tmp_path / "r", workers=1, case_runner=fake_runner)
    by = {o.case.name: o for o in out}
    assert by["later"].verdict == "skipped" and "no shipped scenario" in by["later"].reason
    assert by["typo"].verdict == "FAILED" and "robe-asisted" in by["typo"].reason
    assert by["good"].verdict == "new"


def test_command_line(tmp_path, monkeypatch, capsys):
    """``regress`` exits 1 on new cases, 0 after --update-baselines, 1 on a regression."""
    import assistdress.regress as R

    real = R.run_suite

    def with_fake(*a, **k):
        return real(*a, **{**k, "case_runner": fake_runner})

    monkeypatch.setattr(R, "run_suite", with_fake)
    p = argparse.ArgumentParser()
    add_regress_commands(p.add_subparsers(dest="command"))
    path = write_suite(tmp_path, case_block("good"))
    argv = ["regress", str(path), "--baselines", str(tmp_path / "b"), "--jobs", "1"]

    def run(*extra):
        args = p.parse_args([*argv, "--out", str(tmp_path / f"r{len(extra)}"), *extra])
        return args.func(args)

    assert run() == 1
    assert "new" in capsys.readouterr().out
    assert run("--update-baselines") == 0
    assert (tmp_path / "b" / "unit" / "good.json").is_file()
    assert run("--all") == 0
    out = capsys.readouterr().out
    assert "steps" in out and "pass" in out
    monkeypatch.setenv(STEPS_FILE_ENV, "150")
    assert run("--case", "good") == 1
    assert "REGRESSION" in capsys.readouterr().out


# ---------------------------------------------------------------- a real case (sim)


@pytest.mark.sim
def test_real_short_case(tmp_path):
    """One coarse robe case for 0.5 s through the real runner: baseline, then a pass."""
    suite = load_suite(
        write_suite(
            tmp_path,
            case_block("robe-400", triangles=400, max_sim_s=0.5, timeout_s=120),
            text=(ROOT / "assistdress" / "suites" / "fast.toml")
            .read_text()
            .split("[[cases]]")[0]
            .replace('name = "fast"', 'name = "unit"'),
        )
    )
    base = tmp_path / "b"
    first = run_suite(suite, base, tmp_path / "r1", workers=1)
    assert first[0].status == "stopped", first[0].reason
    assert first[0].verdict == "new"
    assert (tmp_path / "r1" / "robe-400" / "metrics.json").is_file()
    update_baselines(suite, first, base)
    second = run_suite(suite, base, tmp_path / "r2", workers=1)
    assert second[0].verdict == "pass", table(second, all_rows=True)
    steps = next(r for r in second[0].rows if r.metric == "steps")
    assert steps.now == pytest.approx(150, abs=2)


# ---------------------------------------------------------------- Ray


@pytest.mark.slow
def test_ray_local_instance(tmp_path):
    """The same isolation on a local Ray instance: a pass, a crash and a killed hang."""
    pytest.importorskip("ray", reason="the Ray backend needs: pip install 'assistdress[ray]'")
    suite = load_suite(
        write_suite(
            tmp_path, case_block("good"), case_block("crash"), case_block("hang", timeout_s=4)
        )
    )
    base = tmp_path / "b"
    (base / "unit").mkdir(parents=True)
    good = {"metrics": flatten(fake_metrics())}
    (base / "unit" / "good.json").write_text(json.dumps(good))
    out = run_suite(
        suite, base, tmp_path / "r", workers=2, ray_address="local", case_runner=fake_runner
    )
    by = {o.case.name: o for o in out}
    assert by["good"].verdict == "pass"
    assert by["crash"].status == "crashed" and "controller raised" in by["crash"].reason
    assert by["hang"].status == "timeout"
    lines = (tmp_path / "r" / "results.jsonl").read_text().splitlines()
    assert len(lines) == 3
