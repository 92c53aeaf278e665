"""Run one scenario: build the world, play the action queue, write the run folder.

The run folder holds ``scenario.toml`` (as given) and ``scenario.resolved.json`` (every
value after defaults), ``metrics.json``, ``actions.json``, ``trajectories/<actor>.json``,
``cloth.npz`` (vertex positions at the frame rate), ``video.mp4``, ``progress.png`` where
dressing metrics exist, and ``run.log``. Files are written atomically; a run that blows
up or is interrupted still writes everything it recorded, with the reason in
``metrics.json``; one that blows up also writes ``blowup.npz``: the cloth at every control
step of its last :data:`BLOWUP_KEEP_S` seconds, the failing step's included (the frames
of ``cloth.npz`` are too sparse to show where a blow-up starts).
"""

from __future__ import annotations

import dataclasses
import io
import json
import logging
import os
import sys
import tempfile
import time
from collections import deque
from pathlib import Path

import numpy as np

from assistdress import metrics as M
from assistdress.build import build_context, build_models
from assistdress.folders import new_folder
from assistdress.scenario import Scenario
from planners.action import action_class
from planners.follow import step_followers

log = logging.getLogger("assistdress")

BLOWUP_KEEP_S = 0.25  # simulated seconds of cloth kept, every control step, for blowup.npz


def atomic_write(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _jsonable(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, tuple | list):
        return [_jsonable(x) for x in obj]
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


class Progress:
    """A progress line on stderr every ``every_s`` wall seconds."""

    def __init__(self, name: str, total_sim_s: float, every_s: float = 2.0, stream=None) -> None:
        self.name, self.total, self.every = name, max(total_sim_s, 1e-6), every_s
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.last = -1e9
        self.last_line = -1e9

    def update(self, sim_t: float, action: str, steps: int, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self.last < self.every:
            return
        self.last = now
        wall = now - self.t0
        frac = min(sim_t / self.total, 1.0)
        eta = wall / frac * (1 - frac) if frac > 0.01 else float("nan")
        ms = 1000 * wall / max(steps, 1)
        eta_s = "?" if np.isnan(eta) else f"{eta / 60:.0f}m{eta % 60:02.0f}s"
        end = "\r" if getattr(self.stream, "isatty", lambda: False)() else "\n"
        if end == "\n" and not force and now - self.t0 > 0 and now - self.last_line < 10.0:
            return
        self.last_line = now
        self.stream.write(
            f"{end}[{self.name}] t={sim_t:6.2f}/{self.total:.1f}s {100 * frac:3.0f}% | {action:<28.28} "
            f"| {ms:5.1f} ms/step | eta {eta_s}   "
        )
        self.stream.flush()

    def done(self) -> None:
        self.stream.write("\n")


def expected_duration(sc: Scenario) -> float:
    total = 0.0
    for a in sc.actions:
        if a.type in ("track", "idle", "drag", "stretch"):
            total += float(a.get("duration_s") or 0.0)
        elif a.type == "align":
            total += 0.5 * float(a.get("time_limit_s"))
    return max(total, 0.1)


@dataclasses.dataclass
class RunResult:
    """What :func:`run_scenario` returns."""

    folder: Path
    metrics: dict
    ok: bool


def run_scenario(
    sc: Scenario,
    out_root: Path | str = "runs",
    gui: bool = False,
    video: bool | None = None,
    quiet: bool = False,
    folder: Path | None = None,
    max_sim_s: float | None = None,
    branching=None,
) -> RunResult:
    """Simulate ``sc`` and write its run folder under ``out_root``.

    Args:
        sc: the scenario.
        out_root: parent of the run folder (``<name>-<timestamp>``, numbered ``-2``, ``-3``
            when a run of the same name started in the same second).
        gui: show PyBullet's GUI.
        video: override the scenario's ``[simulation].video``.
        quiet: no progress line.
        folder: write exactly here instead of a new timestamped folder.
        max_sim_s: stop after this much simulated time (for short tests).
        branching: an ``assistdress.branch.Branching``: stop before its action and fork
            there, one child process per tail (:func:`assistdress.branch.run_branches`).

    Returns:
        The folder, the metrics, and whether every action succeeded.
    """
    wall0 = time.perf_counter()
    if folder:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
    else:
        folder = new_folder(out_root, sc.name)
    handler = logging.FileHandler(folder / "run.log", mode="w")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        return _run(sc, folder, gui, video, quiet, max_sim_s, wall0, branching, handler)
    finally:
        log.removeHandler(handler)
        handler.close()


def _run(sc, folder, gui, video, quiet, max_sim_s, wall0, branching=None, handler=None):
    # PyBullet loads here, not when the module is imported (`import assistdress` stays light).
    from sim.render import Camera, VideoWriter, render_frame
    from sim.world import SimulationBlowUp, World

    try:
        atomic_write(folder / "scenario.toml", Path(sc.path).read_text())
    except OSError:
        pass
    atomic_write(folder / "scenario.resolved.json", json.dumps(_jsonable(sc), indent=1))
    models = build_models(sc)
    for spec in sc.actions:  # refuse unimplemented actions before simulating anything
        action_class(spec.type)
    for w in models.warnings:
        log.warning("%s", w)
    g = models.garment
    node_mass = models.material.mass_per_area * g.area() / len(g.vertices)
    dt = sc.sim.time_step_s or models.material.stable_time_step(node_mass)
    substeps = max(1, int(round((1.0 / sc.sim.control_rate_hz) / dt)))
    control_dt = substeps * dt
    frame_every = max(1, int(round((1.0 / sc.sim.frame_rate_hz) / control_dt)))
    log.info(
        "scenario %s: %d triangles, dt=%.5f s, %d substeps per control step",
        sc.name,
        g.n_triangles,
        dt,
        substeps,
    )

    timing = {"cloth_sim_s": 0.0, "control_s": 0.0, "render_s": 0.0, "setup_s": 0.0}
    records, traj, cloth_frames, frame_times, health_log = [], {}, [], [], []
    recent = deque(maxlen=max(2, int(np.ceil(BLOWUP_KEEP_S / control_dt)) + 1))
    status, reason = "ok", ""
    t_setup = time.perf_counter()
    world = World(gui=gui, time_step=dt, body_velocity=sc.sim.body_velocity)
    writer = None
    cam = Camera(
        sc.sim.camera_target,
        sc.sim.camera_distance_m,
        sc.sim.camera_yaw_deg,
        sc.sim.camera_pitch_deg,
    )
    want_video = sc.sim.video if video is None else video
    progress = None if quiet else Progress(sc.name, min(expected_duration(sc), max_sim_s or 1e9))
    ctx = None
    child = False  # a forked branch (assistdress.branch) ends in os._exit, not in a return
    try:
        ctx = build_context(sc, models, world, control_dt)
        timing["setup_s"] = time.perf_counter() - t_setup
        for name, a in ctx.actors.items():
            traj[name] = {"joint_names": list(a.tree.joint_names), "times": [], "positions": []}
        if want_video:
            writer = VideoWriter(folder / "video.mp4", fps=1.0 / (frame_every * control_dt))
        step_i = 0

        def record(force_frame=False):
            for name, a in ctx.actors.items():
                traj[name]["times"].append(round(ctx.time, 6))
                traj[name]["positions"].append(a.q.tolist())
            if step_i % frame_every == 0 or force_frame:
                pos = ctx.cloth.positions()
                cloth_frames.append(pos.astype(np.float32))
                frame_times.append(ctx.time)
                if writer is not None:
                    t = time.perf_counter()
                    writer.append(render_frame(world, cam))
                    timing["render_s"] += time.perf_counter() - t

        record()
        stop = False
        ai = -1
        # One more turn than actions: a branch point may be the end of the queue (tails that
        # only add actions after it).
        while ai < len(sc.actions):
            ai += 1
            if branching is not None and not child and ai == branching.at_action:
                if progress:
                    progress.update(ctx.time, "branching", world.steps, force=True)
                    progress.done()
                    progress = None
                tail = branching.fork(ctx)
                if tail is None:  # the parent, once every tail has run
                    status = "stopped"
                    reason = f"branched before action {ai} into {len(branching.tails)} tail(s)"
                    break
                child = True
                sc, folder = tail.scenario, tail.folder
                handler = _child_log(folder, handler)
                atomic_write(folder / "scenario.toml", Path(sc.path).read_text())
                atomic_write(folder / "scenario.resolved.json", json.dumps(_jsonable(sc), indent=1))
            if ai >= len(sc.actions):
                break
            spec = sc.actions[ai]
            action = action_class(spec.type)(spec)
            action.record.start_time = ctx.time
            records.append(action.record)
            t = time.perf_counter()
            try:
                action.start(ctx)
            except Exception as exc:  # planning failed: record and go on
                action.finish(ctx, "failed", f"{type(exc).__name__}: {exc}")
                log.warning("action %d %s failed at start: %s", ai, spec, exc)
                timing["control_s"] += time.perf_counter() - t
                continue
            timing["control_s"] += time.perf_counter() - t
            if progress and getattr(action, "path", None) is not None:
                # A robot's move can take longer than asked (its tool-speed cap).
                progress.total += max(
                    0.0, action.path.duration - float(spec.get("duration_s") or 0)
                )
            log.info("t=%.3f start action %d: %s", ctx.time, ai, spec)
            while True:
                t = time.perf_counter()
                for a in ctx.actors.values():
                    a.target = None
                done = action.update(ctx)
                if ctx.followers:  # a helper's hands between its own actions
                    step_followers(ctx)
                timing["control_s"] += time.perf_counter() - t
                _advance(ctx, world, substeps, timing)
                step_i += 1
                record()
                pos = ctx.cloth.positions()
                recent.append((ctx.time, pos.astype(np.float32)))
                h = world.check_health(pos, control_dt)
                if step_i % 30 == 0:
                    health_log.append(
                        {"t": round(ctx.time, 3), **{k: round(v, 5) for k, v in h.items()}}
                    )
                if progress:
                    progress.update(
                        ctx.time, f"{ai + 1}/{len(sc.actions)} {spec.type}", world.steps
                    )
                if max_sim_s is not None and ctx.time >= max_sim_s:
                    stop = True
                    if action.record.status == "running":
                        action.finish(ctx, "failed", f"run stopped at max_sim_s={max_sim_s}")
                    break
                if done:
                    break
            log.info(
                "t=%.3f end action %d: %s (%s) %s",
                ctx.time,
                ai,
                spec.type,
                action.record.status,
                action.record.reason,
            )
            if stop:
                status, reason = "stopped", f"stopped at {max_sim_s} s simulated (max_sim_s)"
                break
    except SimulationBlowUp as exc:
        status, reason = "blown_up", str(exc)
        log.error("simulation blew up: %s", exc)
        if recent:
            _write_npz(
                folder / "blowup.npz",
                times=np.array([t for t, _ in recent]),
                positions=np.stack([p for _, p in recent]),
                faces=g.faces.astype(np.int32),
            )
        if records and records[-1].status == "running":
            records[-1].end_time = ctx.time if ctx else 0.0
            records[-1].status, records[-1].reason = "failed", "simulation blew up"
    except KeyboardInterrupt as exc:
        status = "interrupted"
        reason = f"interrupted: {exc.args[0]}" if exc.args else "interrupted by the user"
        log.error(reason)
    finally:
        if progress:
            progress.update(ctx.time if ctx else 0.0, status, world.steps, force=True)
            progress.done()
        if writer is not None:
            writer.close()
        result = _write_outputs(
            sc,
            folder,
            models,
            ctx,
            world,
            records,
            traj,
            cloth_frames,
            frame_times,
            health_log,
            timing,
            status,
            reason,
            wall0,
            dt,
        )
        world.close()
        if child:
            from assistdress.branch import child_exit

            child_exit(result.ok)
    return result


def _child_log(folder: Path, handler):
    """A forked branch's ``run.log``: the shared beginning's lines, then its own."""
    folder.mkdir(parents=True, exist_ok=True)
    head = ""
    if handler is not None:
        handler.flush()
        log.removeHandler(handler)
        head = Path(handler.baseFilename).read_text()
        handler.close()
    (folder / "run.log").write_text(head)
    new = logging.FileHandler(folder / "run.log", mode="a")
    new.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(new)
    return new


def _write_npz(path: Path, **arrays) -> None:
    """A compressed ``.npz``, written atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write(path, buf.getvalue())


def _advance(ctx, world, substeps: int, timing: dict) -> None:
    """Move every commanded actor to its target over ``substeps`` physics steps."""
    plans = []
    for a in ctx.actors.values():
        if a.target is None:
            plans.append((a, a.q.copy(), np.zeros_like(a.q)))
        else:
            plans.append((a, a.q.copy(), (a.target - a.q) / ctx.control_dt))
    t = time.perf_counter()
    for k in range(1, substeps + 1):
        for a, q0, qdot in plans:
            if k == 1 or np.any(qdot):
                a.body.set_state(q0 + qdot * (k * world.time_step), qdot)
        world.step()
    timing["cloth_sim_s"] += time.perf_counter() - t
    for a, q0, qdot in plans:
        a.q = q0 + qdot * (substeps * world.time_step)
    ctx.time = world.time


def _write_outputs(
    sc,
    folder,
    models,
    ctx,
    world,
    records,
    traj,
    cloth_frames,
    frame_times,
    health_log,
    timing,
    status,
    reason,
    wall0,
    dt,
) -> RunResult:
    g = models.garment
    for name, data in traj.items():
        atomic_write(folder / "trajectories" / f"{name}.json", json.dumps(data))
    if (
        ctx is not None
        and "assistant" in ctx.actors
        and not hasattr(ctx.actors["assistant"].model, "shape")
    ):
        _write_robot_trajectory(folder, ctx.actors["assistant"].model, traj["assistant"])
    if cloth_frames:
        _write_npz(
            folder / "cloth.npz",
            times=np.array(frame_times),
            positions=np.stack(cloth_frames),
            faces=g.faces.astype(np.int32),
        )
    atomic_write(folder / "actions.json", json.dumps([r.as_dict() for r in records], indent=1))
    wall = time.perf_counter() - wall0
    final = cloth_frames[-1] if cloth_frames else g.vertices
    depth = world.penetration_depths(final) if world.client >= 0 and world.bodies else np.zeros(1)
    n_failed = sum(r.status == "failed" for r in records)
    metrics = {
        "scenario": sc.name,
        "status": status,
        "reason": reason,
        "seed": sc.seed,
        "triangles": int(g.n_triangles),
        "vertices": int(len(g.vertices)),
        "material": models.material.name,
        "time_step_s": dt,
        "steps": int(world.steps),
        "simulated_s": round(world.time, 4),
        "wall_s": round(wall, 3),
        "cloth_sim_s": round(timing["cloth_sim_s"], 3),
        "control_s": round(timing["control_s"], 3),
        "render_s": round(timing["render_s"], 3),
        "setup_s": round(timing["setup_s"], 3),
        "ms_per_step": round(1000 * timing["cloth_sim_s"] / max(world.steps, 1), 3),
        "control_share_of_sim": round(timing["control_s"] / max(timing["cloth_sim_s"], 1e-9), 4),
        "actions": len(records),
        "actions_failed": n_failed,
        "final_penetration": {
            "max_m": round(float(depth.max()), 5),
            "fraction_over_5mm": round(float(np.mean(depth > 0.005)), 5),
        },
        "health": health_log[-1] if health_log else {},
    }
    if ctx is not None and cloth_frames:
        metrics.update(
            M.scenario_metrics(ctx, models, np.stack(cloth_frames), np.array(frame_times), traj)
        )
    atomic_write(folder / "metrics.json", json.dumps(metrics, indent=1))
    if ctx is not None and cloth_frames:
        M.write_plots(folder, metrics)
    ok = status == "ok" and n_failed == 0
    return RunResult(folder, metrics, ok)


def _write_robot_trajectory(folder: Path, robot, data: dict) -> None:
    """The assistant's joint trajectory in the hardware layer's file format (validated)."""
    from hw.trajectory import Trajectory

    Trajectory.from_arrays(
        robot.name,
        robot.joint_names,
        data["times"],
        data["positions"],
        model=robot,
        source="assistant trajectory",
        tool=robot.tool,
    ).save(folder / "assistant_trajectory.json")
