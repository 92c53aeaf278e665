"""Branches: simulate a queue's shared beginning once, then fork one process per ending.

    assistdress branch BASE.toml TAIL1.toml TAIL2.toml [--at-action K] [--jobs 2] [--out DIR]

Tuning the end of a long queue (the second sleeve of a jacket, after 14 s of simulated
dressing) otherwise re-simulates the same beginning for every try. Each TAIL is a whole
scenario file that agrees with BASE on everything but the action queue from action K on
(numbered from 0, as ``assistdress show`` lists them; by default the first action in which
a tail differs) and the reference motions after the branch point. BASE is simulated up to
the start of action K; the process then forks, once per tail, and each child plays its own
queue from there and writes its own run folder, ``<out>/<tail name>/``: the folder that
``assistdress run TAIL`` would write, the same simulation to the bit (timings aside). A
fork copies the whole simulator, the cloth's velocities included, which no saved state can
(PyBullet's ``saveState`` leaves soft bodies out, and ``resetMeshData`` sets positions
only). ``<out>/base/`` holds the shared beginning; ``<out>/results.json`` one row per
tail.

A tail whose reference motion differs from BASE's before the branch point (a changed
keyframe that an interpolating curve feels earlier) is refused at the branch point with
the time and joint where it differs, and the other tails go on.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np

from assistdress.folders import new_folder
from assistdress.regress import COMPLETED
from assistdress.scenario import Scenario, ScenarioError

# Scenario fields a tail may change; everything else must match the base.
TAIL_FIELDS = ("name", "description", "path", "actions", "human_motion", "assistant_motion")
# How closely a tail's reference motion must match the base's before the branch (rad or m).
MOTION_TOL = 1e-9


def first_difference(base: Scenario, tail: Scenario) -> int:
    """The index of the first action in which ``tail``'s queue differs from ``base``'s
    (``len`` of the shorter queue where one queue starts the other)."""
    for i, (a, b) in enumerate(zip(base.actions, tail.actions, strict=False)):
        if (a.type, a.params) != (b.type, b.params):
            return i
    return min(len(base.actions), len(tail.actions))


def _fields(sc: Scenario) -> dict:
    from assistdress.runner import _jsonable

    d = {f.name: _jsonable(getattr(sc, f.name)) for f in dataclasses.fields(sc)}
    return {k: v for k, v in d.items() if k not in TAIL_FIELDS}


def _diff_key(a, b, prefix: str = "") -> str | None:
    """The dotted key of the first place two jsonable values differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _diff_key(a.get(k), b.get(k), f"{prefix}.{k}" if prefix else k)
            if d is not None:
                return d
        return None
    return None if a == b else prefix


def check_tails(base: Scenario, tails: list[Scenario], at_action: int | None) -> int:
    """The branch point (an action index), after checking that every tail may branch there.

    Raises:
        ScenarioError: naming the tail file and the key that keeps it from branching off
            ``base``: a setting other than the queue and the motions, an action before the
            branch point, a branch point past a queue's end, two tails with one name, or no
            tail that differs from the base before the end of its queue.
    """
    if not tails:
        raise ScenarioError("branch: expected at least one tail scenario file")
    base_fields = _fields(base)
    names = {}
    for tail in tails:
        key = _diff_key(base_fields, _fields(tail))
        if key is not None:
            raise ScenarioError(
                f"{tail.path.name}: {key}: differs from {base.path.name}'s; a tail may change "
                "only the action queue and the reference motions"
            )
        if tail.name in names:
            raise ScenarioError(
                f"{tail.path.name}: [scenario].name: {tail.name!r} is also the name of "
                f"{names[tail.name].path.name}; each tail writes a folder of that name"
            )
        names[tail.name] = tail
    auto = min(first_difference(base, t) for t in tails)
    if at_action is None:
        if all(first_difference(base, t) >= len(t.actions) for t in tails):
            raise ScenarioError(
                f"branch: every tail's queue is {base.path.name}'s from its start "
                "(give --at-action for tails that change the motions only)"
            )
        at_action = auto
    if at_action < 0 or at_action > len(base.actions):
        raise ScenarioError(
            f"{base.path.name}: --at-action: expected 0 to {len(base.actions)} "
            f"(its queue has {len(base.actions)} actions), got {at_action}"
        )
    for tail in tails:
        d = first_difference(base, tail)
        if d < at_action:
            a = tail.actions[d] if d < len(tail.actions) else None
            raise ScenarioError(
                f"{tail.path.name}: [[actions]] {d} ({a.type if a else 'missing'}): differs from "
                f"{base.path.name}'s before the branch point (action {at_action}); "
                f"branch at --at-action {d} or earlier"
            )
        if at_action > len(tail.actions):
            raise ScenarioError(
                f"{tail.path.name}: [[actions]]: {len(tail.actions)} actions end before "
                f"the branch point (action {at_action})"
            )
    return at_action


def motion_mismatch(base_motion, tail_motion, until: float, step: float) -> str | None:
    """Where ``tail_motion`` leaves ``base_motion`` on ``[0, until]`` (sampled every
    ``step`` s and at ``until``), as text; None where they agree."""
    if base_motion is None and tail_motion is None:
        return None
    if (base_motion is None) != (tail_motion is None):
        return "one of the two has no reference motion"
    ts = np.append(np.arange(0.0, until, step), until)
    for t in ts:
        a, b = base_motion.at(t), tail_motion.at(t)
        if a.shape != b.shape:
            return "the two motions move different joint sets"
        bad = np.flatnonzero(np.abs(a - b) > MOTION_TOL)
        if bad.size:
            j = base_motion.tree.joint_names[bad[0]]
            return f"at t = {t:.3f} s, joint {j}: {a[bad[0]]:.6f} (base) vs {b[bad[0]]:.6f}"
    return None


@dataclasses.dataclass
class Tail:
    """One ending: its scenario, its run folder, and its built motions (by actor)."""

    scenario: Scenario
    folder: Path
    motions: dict


@dataclasses.dataclass
class Branching:
    """What the runner needs to fork at action ``at_action`` (see :func:`run_branches`)."""

    at_action: int
    tails: list[Tail]
    jobs: int = 1
    on_finish: Callable[[Tail, dict], None] | None = None
    on_start: Callable[[Tail, float], None] | None = None
    results: list[dict] = dataclasses.field(default_factory=list)
    forked: bool = False  # the beginning reached the branch point

    def fork(self, ctx) -> Tail | None:
        """Fork one child per tail (``jobs`` at a time) and wait for them all.

        Returns the child's tail in the child (its actors' motions already replaced), and
        None in the parent once every child has ended.
        """
        self.forked = True
        running: dict[int, Tail] = {}
        pending = list(self.tails)
        try:
            while pending or running:
                while pending and len(running) < max(1, self.jobs):
                    tail = pending.pop(0)
                    why = self._mismatch(ctx, tail)
                    if why is not None:
                        self._finish(tail, {"status": "refused", "reason": why})
                        continue
                    if self.on_start is not None:
                        self.on_start(tail, ctx.time)
                    sys.stdout.flush()
                    sys.stderr.flush()
                    pid = os.fork()
                    if pid == 0:
                        for name, motion in tail.motions.items():
                            if name in ctx.actors:
                                ctx.actors[name].motion = motion
                        return tail
                    running[pid] = tail
                if not running:
                    break
                pid, status = os.waitpid(-1, 0)
                tail = running.pop(pid, None)
                if tail is not None:
                    self._finish(tail, self._outcome(tail, status))
        except BaseException:
            for pid in running:
                try:
                    os.kill(pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
            for pid, tail in list(running.items()):
                try:
                    _, status = os.waitpid(pid, 0)
                except ChildProcessError:
                    continue
                self._finish(tail, self._outcome(tail, status))  # what it wrote when stopped
            raise
        return None

    def _mismatch(self, ctx, tail: Tail) -> str | None:
        for name, actor in ctx.actors.items():
            why = motion_mismatch(actor.motion, tail.motions.get(name), actor.clock, ctx.control_dt)
            if why is not None:
                return (
                    f"{tail.scenario.path.name}: the {name}'s reference motion differs from the "
                    f"base's before the branch point (its clock at {actor.clock:.3f} s): {why}"
                )
        return None

    def _outcome(self, tail: Tail, status: int) -> dict:
        path = tail.folder / "metrics.json"
        if os.WIFSIGNALED(status):
            return {"status": "crashed", "reason": f"killed by signal {os.WTERMSIG(status)}"}
        if not path.is_file():
            return {"status": "crashed", "reason": f"exit {os.WEXITSTATUS(status)}, no metrics"}
        return json.loads(path.read_text())

    def _finish(self, tail: Tail, metrics: dict) -> None:
        row = {"tail": tail.scenario.name, "file": str(tail.scenario.path), **metrics}
        row.pop("history", None)
        self.results.append(row)
        if self.on_finish is not None:
            self.on_finish(tail, metrics)


def child_exit(result_ok: bool) -> None:
    """End a forked child without returning into its parent's call stack."""
    exc = sys.exc_info()[1]
    if exc is not None and not isinstance(exc, KeyboardInterrupt):
        traceback.print_exc()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0 if result_ok and exc is None else 1)


def run_branches(
    base: Scenario,
    tails: list[Scenario],
    out: Path,
    at_action: int | None = None,
    jobs: int = 1,
    quiet: bool = False,
    on_finish: Callable[[Tail, dict], None] | None = None,
    on_start: Callable[[Tail, float], None] | None = None,
) -> tuple[int, list[dict]]:
    """Simulate ``base`` up to ``at_action`` and every tail from there (see the module).

    Returns:
        The branch point and one result row per tail (its metrics, or why it has none).
    """
    from assistdress.build import build_models
    from assistdress.runner import atomic_write, run_scenario

    k = check_tails(base, tails, at_action)
    out = Path(out)
    built = []
    for tail in tails:
        m = build_models(tail)
        motions = {"human": m.human_motion}
        if m.assistant is not None:
            motions["assistant"] = m.assistant_motion
        built.append(Tail(tail, out / tail.name, motions))
    br = Branching(k, built, jobs, on_finish, on_start)
    t0 = time.perf_counter()
    res = run_scenario(base, out, video=False, quiet=quiet, folder=out / "base", branching=br)
    ran = {r["tail"] for r in br.results}
    for tail in built:
        if tail.scenario.name not in ran:  # the beginning blew up, or the command stopped
            where = "at action" if br.forked else "before action"
            br._finish(
                tail,
                {
                    "status": "not_run",
                    "reason": f"not started: the shared beginning ended {where} {k}: "
                    f"{res.metrics['status']} {res.metrics['reason']}".strip(),
                },
            )
    order = {t.name: i for i, t in enumerate(tails)}
    rows = sorted(br.results, key=lambda r: order[r["tail"]])
    summary = {
        "base": str(base.path),
        "at_action": k,
        "wall_s": round(time.perf_counter() - t0, 3),
        "tails": rows,
    }
    atomic_write(out / "results.json", json.dumps(summary, indent=1))
    return k, rows


def add_branch_commands(subparsers) -> None:
    """Add ``assistdress branch`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "branch",
        help="simulate a queue's shared beginning once, then each ending from there",
        description="Simulate BASE up to the first action in which the TAIL files differ "
        "(or --at-action), then fork: each TAIL plays its own queue from there and writes "
        "the run folder `assistdress run TAIL` would, into OUT/<tail name>/.",
    )
    p.add_argument("base", help="scenario file or shipped name: the shared beginning")
    p.add_argument("tails", nargs="+", help="scenario files that differ from BASE at the end")
    p.add_argument(
        "--at-action", type=int, help="branch before this action (0-based; default: auto)"
    )
    p.add_argument("--jobs", type=int, default=1, help="tails simulated at once (default 1)")
    p.add_argument("--triangles", type=int, help="override [garment].triangles of every file")
    p.add_argument("--seed", type=int, help="override [scenario].seed of every file")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--out", help="output folder (default runs/branch/<base>-<time>)")
    p.set_defaults(func=cmd_branch)


def cmd_branch(args) -> int:
    import argparse

    from assistdress.cli import _scenario  # the --triangles and --seed overrides of `run`
    from assistdress.pool import sigterm_as_interrupt

    def load(name):
        return _scenario(
            argparse.Namespace(scenario=name, triangles=args.triangles, seed=args.seed)
        )

    if args.jobs < 1:
        raise ScenarioError(f"--jobs: expected a number >= 1, got {args.jobs}")
    base = load(args.base)
    tails = [load(t) for t in args.tails]
    out = Path(args.out) if args.out else new_folder(Path("runs") / "branch", base.name)

    def on_finish(tail: Tail, m: dict) -> None:
        print(f"  {tail.scenario.name}: {_row_text(m)}  ({tail.folder})", file=sys.stderr)

    def on_start(tail: Tail, t: float) -> None:
        print(f"  {tail.scenario.name}: simulating from t = {t:.2f} s", file=sys.stderr)

    k = check_tails(base, tails, args.at_action)
    print(
        f"branch {base.path.name}: {len(tails)} tail(s) from action {k} into {out}",
        file=sys.stderr,
    )
    with sigterm_as_interrupt():
        _, rows = run_branches(base, tails, out, k, args.jobs, args.quiet, on_finish, on_start)
    print(branch_table(rows))
    print(f"results: {out / 'results.json'}")
    return 0 if all(r.get("status") == "ok" for r in rows) else 1


def _limbs(m: dict) -> str:
    limbs = m.get("limbs") or {}
    parts = []
    for name, d in limbs.items():
        if isinstance(d, dict) and "dressed_fraction" in d:
            mark = " dressed" if d.get("dressed") else ""
            most = 100 * d.get("max_dressed_fraction", d["dressed_fraction"])
            parts.append(f"{name} {100 * d['dressed_fraction']:.0f}%{mark} ({most:.0f}% most)")
    return ", ".join(parts)


def _row_text(m: dict) -> str:
    text = m.get("status", "?")
    if m.get("status") not in COMPLETED:
        text += f" ({m.get('reason', '')})"
    if "actions_failed" in m:
        text += f", {m['actions_failed']}/{m['actions']} actions failed"
    limbs = _limbs(m)
    return f"{text}, {limbs}" if limbs else text


def branch_table(rows: list[dict]) -> str:
    """One line per tail: status, failed actions, each limb's final dressed fraction."""
    width = max([len(r["tail"]) for r in rows] + [4])
    lines = [f"{'tail':<{width}}  result"]
    lines += [f"{r['tail']:<{width}}  {_row_text(r)}" for r in rows]
    return "\n".join(lines)
