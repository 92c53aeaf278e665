"""End to end (sim tier): the shipped scenario on a coarse robe, its run folder, a
same-seed determinism check, and the command line."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from assistdress.cli import main
from assistdress.runner import run_scenario
from assistdress.scenario import load_scenario

pytestmark = pytest.mark.sim

TRIANGLES = 500
MAX_SIM_S = 1.0
WALL_KEYS = {
    "wall_s",
    "cloth_sim_s",
    "control_s",
    "render_s",
    "setup_s",
    "ms_per_step",
    "control_share_of_sim",
}


SLICE = Path(__file__).parent / "scenarios" / "robe-slice.toml"


def coarse_scenario():
    sc = load_scenario(SLICE)
    return dataclasses.replace(sc, garment=dataclasses.replace(sc.garment, triangles=TRIANGLES))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same scenario and seed run twice, video on."""
    root = tmp_path_factory.mktemp("runs")
    sc = coarse_scenario()
    return [
        run_scenario(sc, root, video=True, quiet=True, folder=root / name, max_sim_s=MAX_SIM_S)
        for name in ("first", "second")
    ]


def test_run_folder_contents(runs):
    res = runs[0]
    f = res.folder
    for name in (
        "metrics.json",
        "actions.json",
        "run.log",
        "cloth.npz",
        "video.mp4",
        "scenario.toml",
        "scenario.resolved.json",
        "trajectories/human.json",
        "trajectories/assistant.json",
    ):
        assert (f / name).is_file(), name
    assert not list(f.glob(".*"))  # no temporary files left behind
    m = json.loads((f / "metrics.json").read_text())
    assert m == res.metrics
    assert m["status"] == "stopped" and "max_sim_s" in m["reason"]
    assert m["scenario"] == "robe-slice" and m["seed"] == 1
    assert abs(m["triangles"] - TRIANGLES) < 0.2 * TRIANGLES
    assert m["steps"] > 0 and m["simulated_s"] == pytest.approx(MAX_SIM_S, abs=0.05)
    assert m["steps"] * m["time_step_s"] == pytest.approx(m["simulated_s"], abs=1e-3)
    for key in ("wall_s", "cloth_sim_s", "control_s"):
        assert m[key] >= 0.0, key
    assert m["cloth_sim_s"] + m["control_s"] <= m["wall_s"]
    assert m["health"] and m["health"]["max_speed"] < 25.0
    assert (f / "scenario.toml").read_text() == coarse_scenario().path.read_text()


def test_trajectories(runs):
    f = runs[0].folder
    from humans import Human

    for actor in ("human", "assistant"):
        tr = json.loads((f / "trajectories" / f"{actor}.json").read_text())
        assert tr["joint_names"] == list(Human().joint_names)
        times, q = np.array(tr["times"]), np.array(tr["positions"])
        assert q.shape == (len(times), len(tr["joint_names"]))
        assert times[0] == 0.0 and np.all(np.diff(times) > 0)
        assert times[-1] == pytest.approx(MAX_SIM_S, abs=0.05)
        assert np.all(np.isfinite(q))
    human = json.loads((f / "trajectories" / "human.json").read_text())
    q = np.array(human["positions"])
    # The person stands still during the 0.5 s idle, then starts tracking the motion.
    i = human["joint_names"].index("l_elbow")
    t = np.array(human["times"])
    assert np.ptp(q[t < 0.5, i]) == 0.0
    assert np.ptp(q[t > 0.6, i]) > 0.0


def test_cloth_frames_and_actions(runs):
    f = runs[0].folder
    with np.load(f / "cloth.npz") as d:
        times, pos, faces = d["times"], d["positions"], d["faces"]
    m = runs[0].metrics
    assert pos.shape[1:] == (m["vertices"], 3) and len(times) == len(pos) >= 25
    assert faces.shape == (m["triangles"], 3)
    assert np.all(np.isfinite(pos))
    assert np.abs(pos[-1] - pos[0]).max() > 0.005  # the cloth moved
    actions = json.loads((f / "actions.json").read_text())
    assert [a["type"] for a in actions] == ["grip", "grip", "idle", "track"]
    assert [a["status"] for a in actions[:3]] == ["done", "done", "done"]
    assert actions[3]["status"] == "failed" and "max_sim_s" in actions[3]["reason"]
    log = (f / "run.log").read_text()
    assert "start action 0" in log and "triangles" in log


def test_video_is_readable(runs):
    import imageio.v3 as iio

    path = runs[0].folder / "video.mp4"
    assert path.stat().st_size > 1000
    frames = iio.imread(path, plugin="pyav") if _has_pyav() else _ffmpeg_frames(path)
    assert len(frames) >= 20
    assert frames[0].shape == (480, 640, 3)
    assert frames[0].std() > 5  # not a blank image


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _ffmpeg_frames(path):
    import imageio.v2 as imageio

    with imageio.get_reader(str(path)) as reader:
        return [frame for frame in reader]


def test_same_seed_same_run(runs):
    a, b = runs
    with np.load(a.folder / "cloth.npz") as da, np.load(b.folder / "cloth.npz") as db:
        np.testing.assert_array_equal(da["times"], db["times"])
        np.testing.assert_array_equal(da["positions"], db["positions"])
    strip = lambda m: {k: v for k, v in m.items() if k not in WALL_KEYS}  # noqa: E731
    assert strip(a.metrics) == strip(b.metrics)
    for actor in ("human", "assistant"):
        ta = json.loads((a.folder / "trajectories" / f"{actor}.json").read_text())
        tb = json.loads((b.folder / "trajectories" / f"{actor}.json").read_text())
        assert ta == tb


# -- the command line ---------------------------------------------------------------------
def test_a_blown_up_run_keeps_the_cloth_of_its_last_control_steps(tmp_path, monkeypatch, runs):
    from assistdress.runner import BLOWUP_KEEP_S
    from sim.world import SimulationBlowUp, World

    real = World.check_health
    calls = []

    def blows_up_at_the_40th_check(self, positions, elapsed):
        calls.append(positions.copy())
        if len(calls) == 40:
            raise SimulationBlowUp(f"t={self.time:.3f}s: a cloth vertex moved at 99.0 m/s")
        return real(self, positions, elapsed)

    monkeypatch.setattr(World, "check_health", blows_up_at_the_40th_check)
    folder = tmp_path / "blown"
    run_scenario(coarse_scenario(), tmp_path, video=False, quiet=True, folder=folder)
    m = json.loads((folder / "metrics.json").read_text())
    assert m["status"] == "blown_up" and "99.0 m/s" in m["reason"]
    z = np.load(folder / "blowup.npz")
    control_dt = 1.0 / 60.0
    n = int(np.ceil(BLOWUP_KEEP_S / control_dt)) + 1
    assert z["times"].shape == (n,) and z["positions"].shape[0] == n
    np.testing.assert_allclose(np.diff(z["times"]), control_dt, rtol=1e-6)
    assert z["times"][-1] == pytest.approx(m["simulated_s"], abs=1e-3)
    # Every control step's cloth, the failing one last.
    np.testing.assert_allclose(z["positions"], np.stack(calls[-n:]), atol=1e-6)
    assert z["faces"].shape[1] == 3
    assert not any((r.folder / "blowup.npz").exists() for r in runs)  # only on a blow-up


def test_cli_show_reads_a_finished_run_folder(runs, capsys, tmp_path):
    folder = runs[0].folder
    assert main(["show", str(folder), "--every", "0.5"]) == 0
    out = capsys.readouterr().out
    assert runs[0].metrics["scenario"] in out and "left_arm" in out
    actions = json.loads((Path(folder) / "actions.json").read_text())
    for a in actions:
        assert a["description"] in out
    assert main(["show", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "metrics.json") in err and "assistdress run" in err


def test_cli_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "robe-assisted" in out
    for kind in ("robe", "jacket", "vest", "shorts"):
        assert f"  {kind}\n" in out


def test_cli_garment(tmp_path, capsys):
    from sim.garment import load_garment

    assert main(["garment", "robe", "--out", str(tmp_path), "--triangles", "400"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert (tmp_path / "robe.obj").is_file() and (tmp_path / "robe.features.json").is_file()
    g = load_garment(tmp_path / "robe.obj")
    assert g.n_triangles == info["triangles"] and len(g.vertices) == info["vertices"]
    assert sorted(g.features) == info["feature_names"]
    assert {"left_sleeve", "right_sleeve", "torso"} == set(g.regions)


def test_cli_garment_takes_the_mesh_options(tmp_path, capsys):
    from humans import BodyShape, Human
    from sim.garments import GarmentSizing, make_garment

    args = ["garment", "jacket", "--out", str(tmp_path), "--triangles", "600"]
    assert main([*args, "--even-sleeves", "--symmetric", "--fixed-armholes"]) == 0
    written = json.loads(capsys.readouterr().out)
    sizing = GarmentSizing.for_human(Human(BodyShape(1.75)))
    want = make_garment(
        "jacket", sizing, 600, symmetric=True, even_sleeves=True, fixed_armholes=True
    )
    assert written["vertices"] == len(want.vertices)
    obj = (tmp_path / "jacket.obj").read_text().splitlines()
    v = np.array([[float(x) for x in ln.split()[1:4]] for ln in obj if ln.startswith("v ")])
    np.testing.assert_allclose(v, want.vertices, atol=1e-5)
    assert main(["garment", "shorts", "--out", str(tmp_path), "--even-sleeves"]) == 2
    assert "even_sleeves is for robe, jacket and vest" in capsys.readouterr().err


def test_cli_garment_unknown_kind(tmp_path, capsys):
    assert main(["garment", "cape", "--out", str(tmp_path)]) == 2
    assert "unknown garment kind 'cape'" in capsys.readouterr().err


def test_cli_check(tmp_path, capsys):
    assert main(["check", str(SLICE)]) == 0
    assert "ok: 7 actions" in capsys.readouterr().out
    bad = tmp_path / "broken.toml"
    bad.write_text(SLICE.read_text().replace("height_m = 1.75", "height_m = 7"))
    assert main(["check", str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "broken.toml: [human].height_m: expected a number within 0.5..2.5, got 7" in captured.err
    bad.write_text("[scenario\n")
    assert main(["check", str(bad)]) == 2
    assert "broken.toml: not valid TOML" in capsys.readouterr().err


def test_a_terminated_run_still_writes_its_folder(tmp_path, wait_for_log):
    # SIGTERM (from a scheduler or `timeout`) ends a run like Ctrl-C: what was recorded is
    # written, with the reason, and the command exits non-zero.
    import os
    import signal
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen(
        [sys.executable, "-m", "assistdress.cli", "run", str(SLICE), "--triangles", "300"]
        + ["--no-video", "--quiet", "--out", str(tmp_path)],
        cwd=root,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    try:
        logs = wait_for_log(proc, tmp_path, "*/run.log", "start action 2")
        assert proc.poll() is None, proc.stdout.read().decode()
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, out.decode()
    m = json.loads((logs[0].parent / "metrics.json").read_text())
    assert m["status"] == "interrupted" and "SIGTERM" in m["reason"], m["reason"]
    assert m["steps"] > 0 and (logs[0].parent / "cloth.npz").exists()


def test_importing_the_package_first_pins_the_blas_kernels_and_keeps_a_choice_made():
    import os
    import subprocess
    import sys

    code = "import assistdress, numpy; print(assistdress.blas_kernels())"
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_CORETYPE"}
    got = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    flags = open("/proc/cpuinfo").read().split() if os.path.exists("/proc/cpuinfo") else []
    expected = "Haswell" if {"avx2", "fma"} <= set(flags) else "auto"
    assert got.stdout.strip() == expected, got.stderr
    # numpy's own loops are kept to AVX2 alongside (unless the user chose otherwise).
    simd = "import assistdress, os; print(os.environ.get('NPY_DISABLE_CPU_FEATURES', '-'))"
    env.pop("NPY_DISABLE_CPU_FEATURES", None)
    got = subprocess.run([sys.executable, "-c", simd], env=env, capture_output=True, text=True)
    assert ("AVX512_ICL" in got.stdout) == (expected == "Haswell"), got.stdout + got.stderr
    got = subprocess.run(
        [sys.executable, "-c", simd],
        env={**env, "NPY_DISABLE_CPU_FEATURES": "X86_V4"},
        capture_output=True,
        text=True,
    )
    assert got.stdout.strip() == "X86_V4", got.stderr
    env["OPENBLAS_CORETYPE"] = "Zen"
    got = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert got.stdout.strip() == "Zen", got.stderr
    # An OpenBLAS choice made beforehand (the development machines preset Haswell) does
    # not skip numpy's pin: it did until session 38, and runs differed on an AVX-512 EPYC.
    got = subprocess.run([sys.executable, "-c", simd], env=env, capture_output=True, text=True)
    assert ("AVX512_ICL" in got.stdout) == (expected == "Haswell"), got.stdout + got.stderr
    if expected == "Haswell":  # too late once numpy is loaded: it says so and pins nothing
        late = "import numpy, assistdress; print(assistdress.blas_kernels())"
        del env["OPENBLAS_CORETYPE"]
        got = subprocess.run([sys.executable, "-c", late], env=env, capture_output=True, text=True)
        assert got.stdout.strip() == "auto" and "imported after numpy" in got.stderr


def test_two_runs_started_in_the_same_second_keep_their_own_folders(tmp_path, monkeypatch):
    from assistdress import folders

    monkeypatch.setattr(folders.time, "strftime", lambda fmt: "20261224-101500")
    sc = coarse_scenario()
    first = run_scenario(sc, tmp_path, video=False, quiet=True, max_sim_s=0.05)
    second = run_scenario(
        dataclasses.replace(sc, seed=2), tmp_path, video=False, quiet=True, max_sim_s=0.05
    )
    assert first.folder != second.folder
    assert [p.name for p in sorted(tmp_path.iterdir())] == [
        f"{sc.name}-20261224-101500",
        f"{sc.name}-20261224-101500-2",
    ]
    seeds = [json.loads((r.folder / "metrics.json").read_text())["seed"] for r in (first, second)]
    assert seeds == [1, 2]
