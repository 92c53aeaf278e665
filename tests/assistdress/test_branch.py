"""Branches (``assistdress branch``): a queue's beginning simulated once, each ending
forked from it, and every ending's run folder the same as its own full run's."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from assistdress.branch import check_tails, first_difference
from assistdress.cli import main
from assistdress.regress import WALL_CLOCK_METRICS
from assistdress.runner import run_scenario
from assistdress.scenario import ScenarioError, load_scenario

SLICE = Path(__file__).parent / "scenarios" / "robe-slice.toml"
TRIANGLES = 300
# The slice's queue ends: ... track (3), release l_hand (4), release r_hand (5), idle 1 s (6).
SHORTER_IDLE = ('type = "idle"\nduration_s = 1.0', 'type = "idle"\nduration_s = 0.6')
HOLD_ON = (
    '[[actions]]\ntype = "release"\nactor = "assistant"\neffector = "l_hand"\n',
    '[[actions]]\ntype = "idle"\nduration_s = 0.3\n',
)


def write_tail(folder: Path, name: str, *edits: tuple[str, str]) -> Path:
    text = SLICE.read_text().replace('name = "robe-slice"', f'name = "{name}"')
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def coarse(path: Path):
    sc = load_scenario(path)
    return dataclasses.replace(sc, garment=dataclasses.replace(sc.garment, triangles=TRIANGLES))


# -- which tails may branch where (no simulation) ------------------------------------------
def test_the_branch_point_is_the_first_action_a_tail_changes(tmp_path):
    base = coarse(SLICE)
    a = coarse(write_tail(tmp_path, "a", SHORTER_IDLE))
    b = coarse(write_tail(tmp_path, "b", HOLD_ON))
    assert first_difference(base, a) == 6 and first_difference(base, b) == 4
    assert check_tails(base, [a], None) == 6
    assert check_tails(base, [a, b], None) == 4
    assert check_tails(base, [a, b], 2) == 2  # earlier is allowed: the queues still agree


def test_tails_that_cannot_branch_are_refused_with_file_and_key(tmp_path):
    base = coarse(SLICE)
    a = coarse(write_tail(tmp_path, "a", SHORTER_IDLE))
    with pytest.raises(ScenarioError, match=r"a\.toml: \[\[actions\]\] 6 \(idle\).*--at-action 6"):
        check_tails(base, [a], 7)
    finer = dataclasses.replace(a, garment=dataclasses.replace(a.garment, triangles=500))
    with pytest.raises(ScenarioError, match=r"a\.toml: garment\.triangles: differs"):
        check_tails(base, [finer], None)
    seeded = dataclasses.replace(a, seed=7)
    with pytest.raises(ScenarioError, match=r"a\.toml: seed: differs"):
        check_tails(base, [seeded], None)
    (tmp_path / "other").mkdir()
    twin = coarse(write_tail(tmp_path / "other", "a", HOLD_ON))
    with pytest.raises(ScenarioError, match=r"\[scenario\]\.name: 'a' is also the name"):
        check_tails(base, [a, twin], None)
    with pytest.raises(ScenarioError, match=r"--at-action: expected 0 to 7.*got 9"):
        check_tails(base, [a], 9)
    with pytest.raises(ScenarioError, match="every tail's queue is"):
        check_tails(base, [coarse(write_tail(tmp_path, "same"))], None)
    with pytest.raises(ScenarioError, match="at least one tail"):
        check_tails(base, [], None)


# -- a branched ending is its full run ------------------------------------------------------
pytestmark_sim = pytest.mark.sim


@pytest.fixture(scope="module")
def branched(tmp_path_factory):
    """Tails a and b branched off the slice (and a third whose motion changed before the
    branch point), and a and b each run whole."""
    root = tmp_path_factory.mktemp("branch")
    a = write_tail(root, "a", SHORTER_IDLE)
    b = write_tail(root, "b", HOLD_ON)
    moved = write_tail(root, "moved", HOLD_ON, ("spine_twist = 25", "spine_twist = 30"))
    code = main(
        [
            "branch",
            str(SLICE),
            str(a),
            str(b),
            str(moved),
            "--triangles",
            str(TRIANGLES),
            "--jobs",
            "2",
            "--quiet",
            "--out",
            str(root / "out"),
        ]
    )
    full = {
        n: run_scenario(coarse(p), root, video=False, quiet=True, folder=root / "full" / n)
        for n, p in (("a", a), ("b", b))
    }
    return root, code, full


@pytestmark_sim
@pytest.mark.parametrize("name", ["a", "b"])
def test_a_branched_tail_writes_the_run_folder_of_its_full_run(branched, name):
    root, _, full = branched
    f, g = full[name].folder, root / "out" / name
    strip = lambda m: {k: v for k, v in m.items() if k not in WALL_CLOCK_METRICS}  # noqa: E731
    assert strip(json.loads((g / "metrics.json").read_text())) == strip(full[name].metrics)
    with np.load(f / "cloth.npz") as da, np.load(g / "cloth.npz") as db:
        np.testing.assert_array_equal(da["times"], db["times"])
        np.testing.assert_array_equal(da["positions"], db["positions"])
    for rel in ("actions.json", "trajectories/human.json", "trajectories/assistant.json"):
        assert json.loads((f / rel).read_text()) == json.loads((g / rel).read_text()), rel
    assert (g / "scenario.toml").read_text() == (root / f"{name}.toml").read_text()
    log = (g / "run.log").read_text()
    assert "start action 0:" in log and "end action 6:" in log  # the shared beginning too


@pytestmark_sim
def test_the_base_folder_holds_the_shared_beginning_and_results_name_every_tail(branched):
    root, code, _ = branched
    out = root / "out"
    base = json.loads((out / "base" / "metrics.json").read_text())
    assert base["status"] == "stopped" and "before action 4 into 3 tail(s)" in base["reason"]
    actions = json.loads((out / "base" / "actions.json").read_text())
    assert [a["index"] for a in actions] == [0, 1, 2, 3]
    res = json.loads((out / "results.json").read_text())
    assert res["at_action"] == 4 and [r["tail"] for r in res["tails"]] == ["a", "b", "moved"]
    a, b, moved = res["tails"]
    assert a["status"] == "ok" and b["status"] == "ok"
    # A keyframe the branch point has passed (1.5 s < the clock's 3.0 s) changed: refused,
    # and the command says the batch did not all run.
    assert moved["status"] == "refused"
    assert "moved.toml" in moved["reason"] and "spine_twist" in moved["reason"]
    assert not (out / "moved").exists()
    assert code == 1


@pytestmark_sim
def test_tails_the_beginning_never_reached_are_reported_not_run(tmp_path, monkeypatch):
    from assistdress import branch
    from sim.world import SimulationBlowUp, World

    def blow_up(self, pos, dt):
        raise SimulationBlowUp("a cloth vertex at 99 m/s (test)")

    monkeypatch.setattr(World, "check_health", blow_up)
    a = coarse(write_tail(tmp_path, "a", SHORTER_IDLE))
    k, rows = branch.run_branches(coarse(SLICE), [a], tmp_path / "out", quiet=True)
    assert k == 6 and rows[0]["status"] == "not_run"
    assert "ended before action 6: blown_up" in rows[0]["reason"]
    res = json.loads((tmp_path / "out" / "results.json").read_text())
    assert res["tails"][0]["status"] == "not_run"


@pytestmark_sim
def test_a_terminated_branch_stops_its_tails_and_says_so(tmp_path, wait_for_log):
    # SIGTERM to the command (a scheduler's, `timeout`'s) stops the tails running too; each
    # writes what it recorded, and results.json names them interrupted.
    import os
    import signal
    import subprocess
    import sys

    long_idle = ('type = "idle"\nduration_s = 1.0', 'type = "idle"\nduration_s = 60.0')
    a = write_tail(tmp_path, "a", long_idle)
    b = write_tail(tmp_path, "b", HOLD_ON, long_idle)
    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "assistdress.cli", "branch", str(SLICE), str(a), str(b)]
    proc = subprocess.Popen(
        cmd + ["--triangles", str(TRIANGLES), "--jobs", "2", "--quiet", "--out", str(out)],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    try:
        for name in ("a", "b"):  # both tails are past the branch point
            assert wait_for_log(proc, out, f"{name}/run.log", "start action 6"), name
        assert proc.poll() is None, proc.stdout.read().decode()
        proc.send_signal(signal.SIGTERM)  # the parent only
        text, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, text.decode()
    res = json.loads((out / "results.json").read_text())
    assert [r["status"] for r in res["tails"]] == ["interrupted", "interrupted"], text.decode()
    for name in ("a", "b"):
        m = json.loads((out / name / "metrics.json").read_text())
        assert m["status"] == "interrupted" and "SIGTERM" in m["reason"]


@pytestmark_sim
def test_tails_that_only_add_actions_branch_at_the_end_of_the_queue(tmp_path):
    from assistdress import branch

    longer = coarse(
        write_tail(
            tmp_path,
            "longer",
            (
                'type = "idle"\nduration_s = 1.0',
                'type = "idle"\nduration_s = 0.5\n\n[[actions]]\ntype = "idle"\nduration_s = 0.3',
            ),
        )
    )
    # The base is the tail's first seven actions: the tail only adds an eighth.
    short = dataclasses.replace(longer, name="short", actions=longer.actions[:7])
    assert first_difference(short, longer) == 7 == len(short.actions)
    k, rows = branch.run_branches(short, [longer], tmp_path / "out", quiet=True)
    assert k == 7 and rows[0]["status"] == "ok", rows[0]
    actions = json.loads((tmp_path / "out" / "longer" / "actions.json").read_text())
    assert len(actions) == 8 and actions[-1]["status"] == "done"
