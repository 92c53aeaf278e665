"""Regression suites: run scenario cases, compare their metrics with stored baselines.

A suite is a TOML file (shipped ones in ``assistdress/suites/``; format in
``docs/regress.md``): cases (a scenario plus overrides) and per-metric tolerances.
Baselines live under version control as ``baselines/<suite>/<case>.json``.

Verdicts, per metric: ``pass``; ``REGRESSION`` (outside its tolerance, or gone from the
run); ``new`` (no baseline value: not a pass, record it with ``--update-baselines``);
``info`` (wall-clock metrics: reported, never failing). A case whose simulation crashed,
blew up or hung past its time limit is ``FAILED`` with its reason; the other cases still
run. ``assistdress regress`` exits 1 unless every case passes.

>>> tol = {"steps": Tolerance(abs=2), "status": Tolerance(mode="exact")}
>>> rows = compare({"steps": 100, "status": "ok"}, {"steps": 103, "status": "ok"}, tol)
>>> [r.verdict for r in rows]
['REGRESSION', 'pass']
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
import math
import os
import platform
import subprocess
import sys
import time
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from assistdress import blas_kernels, cpuinfo
from assistdress.folders import new_folder
from assistdress.pool import Job, JobResult, execute, sigterm_as_interrupt
from assistdress.scenario import ScenarioError

SUITES = resources.files("assistdress") / "suites"
# Wall-clock read-outs vary with the machine and its load: reported, never compared.
WALL_CLOCK_METRICS = frozenset(
    {
        "wall_s",
        "cloth_sim_s",
        "control_s",
        "render_s",
        "setup_s",
        "ms_per_step",
        "control_share_of_sim",
    }
)
COMPLETED = ("ok", "stopped")  # run statuses of a simulation that ran to its end or limit
DEFAULT_TIMEOUT_S = 600.0


class SuiteError(ScenarioError):
    """A suite file that cannot be used: names the file, the key and what was expected."""


@dataclass(frozen=True)
class Tolerance:
    """How far a metric may move: ``|now - baseline| <= max(abs, rel * |baseline|)``.

    ``mode`` is ``numeric`` (the rule above), ``exact`` (equality: strings, booleans,
    counts) or ``report`` (shown, never failing).
    """

    abs: float = 0.0
    rel: float = 0.0
    mode: str = "numeric"

    def allows(self, baseline: Any, now: Any) -> bool:
        if self.mode == "report":
            return True
        numeric = all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in (baseline, now)
        )
        if self.mode == "exact" or not numeric:
            return baseline == now
        if math.isnan(baseline) or math.isnan(now):
            return math.isnan(baseline) and math.isnan(now)
        return abs(now - baseline) <= max(self.abs, self.rel * abs(baseline)) + 1e-12

    def __str__(self) -> str:
        if self.mode != "numeric":
            return self.mode
        parts = [f"abs {self.abs:g}"] if self.abs else []
        parts += [f"rel {self.rel:g}"] if self.rel else []
        return ", ".join(parts) or "abs 0"


@dataclass(frozen=True)
class SuiteCase:
    """One case: ``scenario`` (shipped name or file) with ``overrides`` (dotted keys)."""

    name: str
    scenario: str
    overrides: tuple[tuple[str, Any], ...] = ()
    max_sim_s: float | None = None
    video: bool = False
    timeout_s: float = DEFAULT_TIMEOUT_S
    tolerances: tuple[tuple[str, Tolerance], ...] = ()
    optional: bool = False  # a scenario that is not (yet) shipped is skipped, not failed


@dataclass(frozen=True)
class Suite:
    name: str
    path: Path
    description: str = ""
    cases: tuple[SuiteCase, ...] = ()
    tolerances: tuple[tuple[str, Tolerance], ...] = ()
    notes: tuple[str, ...] = ()  # what loading found (e.g. shipped scenarios added)

    def tolerances_for(self, case: SuiteCase) -> dict[str, Tolerance]:
        """The suite's tolerances with the case's own on top."""
        return {**dict(self.tolerances), **dict(case.tolerances)}


@dataclass(frozen=True)
class CaseTask:
    """What a worker receives: the case and the folder to write its run into."""

    case: SuiteCase
    folder: str


@dataclass
class Row:
    """One line of the comparison table."""

    case: str
    metric: str
    baseline: Any
    now: Any
    verdict: str
    tolerance: str = ""

    @property
    def failing(self) -> bool:
        return self.verdict in ("REGRESSION", "FAILED")


@dataclass
class CaseOutcome:
    case: SuiteCase
    status: str  # the run's status, or crashed / timeout / skipped / invalid
    reason: str = ""
    folder: str = ""
    metrics: dict = field(default_factory=dict)  # flattened
    rows: list[Row] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def failed(self) -> bool:
        return self.status not in COMPLETED and self.status != "skipped"

    @property
    def verdict(self) -> str:
        if self.status == "skipped":
            return "skipped"
        if self.failed:
            return "FAILED"
        if any(r.verdict == "REGRESSION" for r in self.rows):
            return "REGRESSION"
        if any(r.verdict == "new" for r in self.rows):
            return "new"
        return "pass"


# ---------------------------------------------------------------- suite files


def _tolerance(file: str, where: str, key: str, v: Any) -> Tolerance:
    def err(expected: str) -> SuiteError:
        return SuiteError(f"{file}: {where}.{key!r}: expected {expected}, got {v!r}")

    if isinstance(v, str):
        if v not in ("exact", "report"):
            raise err("'exact', 'report' or a table { abs = ..., rel = ... }")
        tol = Tolerance(mode=v)
    elif isinstance(v, dict):
        unknown = set(v) - {"abs", "rel"}
        if unknown or not v:
            raise err("a table with abs and/or rel")
        for k in v:
            if not isinstance(v[k], int | float) or isinstance(v[k], bool) or v[k] < 0:
                raise err(f"{k} as a non-negative number")
        tol = Tolerance(abs=float(v.get("abs", 0.0)), rel=float(v.get("rel", 0.0)))
    else:
        raise err("'exact', 'report' or a table { abs = ..., rel = ... }")
    if tol.mode != "report" and any(fnmatch.fnmatch(w, key) for w in WALL_CLOCK_METRICS):
        raise SuiteError(
            f"{file}: {where}.{key!r}: wall-clock metrics "
            f"({', '.join(sorted(WALL_CLOCK_METRICS))}) are reported, never compared: use 'report'"
        )
    return tol


def _tolerances(file: str, where: str, data: Any) -> tuple[tuple[str, Tolerance], ...]:
    if not isinstance(data, dict):
        raise SuiteError(f"{file}: {where}: expected a table of metric = tolerance")
    return tuple((k, _tolerance(file, where, k, v)) for k, v in data.items())


def _number(file, where, data, key, default, lo=0.0):
    v = data.get(key, default)
    if v is None:
        return None
    if not isinstance(v, int | float) or isinstance(v, bool) or v <= lo:
        raise SuiteError(f"{file}: {where}.{key}: expected a number > {lo:g}, got {v!r}")
    return float(v)


CASE_KEYS = {"name", "scenario", "triangles", "seed", "max_sim_s", "video", "timeout_s"}
CASE_KEYS |= {"set", "tolerances", "optional"}


def parse_suite(text: str, path: Path | str = "<suite>") -> Suite:
    """Parse suite TOML ``text``; ``path`` names the file in errors.

    Raises:
        SuiteError: malformed TOML, unknown keys, bad tolerances or overrides.
    """
    from assistdress.scenario import shipped_scenarios
    from assistdress.variations import VariationError, parse_value

    path = Path(path)
    file = path.name
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SuiteError(f"{file}: not valid TOML: {exc}") from None
    unknown = set(data) - {"suite", "tolerances", "cases"}
    if unknown:
        raise SuiteError(
            f"{file}: unknown table(s) {sorted(unknown)}; expected suite, tolerances, cases"
        )
    head = data.get("suite", {})
    known = {"name", "description", "timeout_s", "max_sim_s", "video", "all_shipped"}
    if set(head) - known:
        raise SuiteError(
            f"{file}: [suite]: unknown key(s) {sorted(set(head) - known)}; expected {sorted(known)}"
        )
    name = head.get("name", path.stem)
    timeout_s = _number(file, "[suite]", head, "timeout_s", DEFAULT_TIMEOUT_S)
    max_sim_s = _number(file, "[suite]", head, "max_sim_s", None)
    video = head.get("video", False)
    if not isinstance(video, bool):
        raise SuiteError(f"{file}: [suite].video: expected true or false, got {video!r}")
    tolerances = _tolerances(file, "[tolerances]", data.get("tolerances", {}))

    cases, seen = [], set()
    raw_cases = data.get("cases", [])
    if not isinstance(raw_cases, list):
        raise SuiteError(f"{file}: cases: expected an array of [[cases]] tables")
    for i, c in enumerate(raw_cases):
        where = f"cases[{i}]"
        if not isinstance(c, dict):
            raise SuiteError(f"{file}: {where}: expected a table")
        if set(c) - CASE_KEYS:
            raise SuiteError(
                f"{file}: {where}: unknown key(s) {sorted(set(c) - CASE_KEYS)}; "
                f"expected {sorted(CASE_KEYS)}"
            )
        if not isinstance(c.get("scenario"), str):
            raise SuiteError(f"{file}: {where}: missing key 'scenario' (a shipped name or a file)")
        overrides: dict[str, Any] = {}
        sets = c.get("set", {})
        if not isinstance(sets, dict):
            raise SuiteError(f"{file}: {where}.set: expected a table of dotted key = value")
        try:
            for k, v in sets.items():
                overrides[k] = parse_value(k, v)
            if "triangles" in c:
                overrides["garment.triangles"] = parse_value("garment.triangles", c["triangles"])
            if "seed" in c:
                overrides["seed"] = parse_value("seed", c["seed"])
        except VariationError as exc:
            raise SuiteError(f"{file}: {where}: {exc}") from None
        cname = c.get("name", c["scenario"])
        if cname in seen:
            raise SuiteError(f"{file}: {where}: duplicate case name {cname!r}")
        seen.add(cname)
        cvideo = c.get("video", video)
        if not isinstance(cvideo, bool):
            raise SuiteError(f"{file}: {where}.video: expected true or false, got {cvideo!r}")
        cases.append(
            SuiteCase(
                name=cname,
                scenario=c["scenario"],
                overrides=tuple(overrides.items()),
                max_sim_s=_number(file, where, c, "max_sim_s", max_sim_s),
                video=cvideo,
                timeout_s=_number(file, where, c, "timeout_s", timeout_s),
                tolerances=_tolerances(file, f"{where}.tolerances", c.get("tolerances", {})),
                optional=bool(c.get("optional", False)),
            )
        )
    notes = []
    if head.get("all_shipped", False):
        listed = {c.scenario for c in cases}
        added = [s for s in shipped_scenarios() if s not in listed]
        for s in added:
            cases.append(SuiteCase(s, s, (), max_sim_s, video, timeout_s))
        notes.append(f"shipped scenarios added: {', '.join(added) or 'none'}")
    if not cases:
        raise SuiteError(f"{file}: no [[cases]] (and all_shipped is not set)")
    return Suite(name, path, head.get("description", ""), tuple(cases), tolerances, tuple(notes))


def shipped_suites() -> list[str]:
    """Names of the suites shipped with the package (``fast``, ``full``)."""
    return sorted(f.name[:-5] for f in SUITES.iterdir() if f.name.endswith(".toml"))


def load_suite(name_or_path: str | Path) -> Suite:
    """A suite file, or a shipped suite by name."""
    p = Path(name_or_path)
    if not p.suffix and not p.exists():
        shipped = SUITES / f"{p.name}.toml"
        if not shipped.is_file():
            raise SuiteError(
                f"no suite file {str(p)!r} and no shipped suite of that name; "
                f"shipped: {', '.join(shipped_suites())}"
            )
        p = Path(str(shipped))
    try:
        text = p.read_text()
    except OSError as exc:
        raise SuiteError(f"{p}: cannot read suite: {exc.strerror}") from None
    return parse_suite(text, p)


# ---------------------------------------------------------------- metrics


def flatten(metrics: dict, prefix: str = "") -> dict[str, Any]:
    """Scalar metrics as dotted keys (``limbs.left_arm.dressed_fraction``); lists dropped."""
    out: dict[str, Any] = {}
    for k, v in metrics.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, f"{key}."))
        elif v is None or isinstance(v, bool | int | float | str):
            out[key] = v
    return out


def compare(
    baseline: dict[str, Any] | None,
    now: dict[str, Any],
    tolerances: dict[str, Tolerance],
    case: str = "",
) -> list[Row]:
    """Table rows for every metric a tolerance names (patterns like ``limbs.*.dressed``).

    Wall-clock metrics are always ``info``. With no baseline every row is ``new``.
    """
    rows, done = [], set()
    keys = list(now) + [k for k in (baseline or {}) if k not in now]
    for pattern, tol in tolerances.items():
        for key in keys:
            if key in done or not fnmatch.fnmatchcase(key, pattern):
                continue
            done.add(key)
            b = None if baseline is None else baseline.get(key, ...)
            n = now.get(key, ...)
            if tol.mode == "report" or key in WALL_CLOCK_METRICS:
                verdict = "info"
            elif baseline is None or b is ...:
                verdict = "new"
            elif n is ...:
                verdict = "REGRESSION"  # the run no longer reports it
            else:
                verdict = "pass" if tol.allows(b, n) else "REGRESSION"
            rows.append(
                Row(case, key, None if b is ... else b, None if n is ... else n, verdict, str(tol))
            )
    return rows


# ---------------------------------------------------------------- baselines


def baseline_path(root: Path, suite: Suite, case: SuiteCase) -> Path:
    return Path(root) / suite.name / f"{case.name}.json"


def read_baseline(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None
    except (OSError, json.JSONDecodeError) as exc:
        raise SuiteError(f"{path}: unreadable baseline: {exc}") from None


def _recorded() -> dict:
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).parent,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return {
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "commit": commit or None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "pybullet": _version("pybullet"),
        "numpy": _version("numpy"),
        "cpu": cpuinfo("model name") or platform.processor() or None,
        "blas_kernels": blas_kernels(),
        "numpy_simd_off": os.environ.get("NPY_DISABLE_CPU_FEATURES", ""),
    }


def _version(package: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(package)
    except PackageNotFoundError:
        return None


def baseline_doc(suite: Suite, outcome: CaseOutcome) -> dict:
    c = outcome.case
    return {
        "suite": suite.name,
        "case": c.name,
        "scenario": c.scenario,
        "overrides": dict(c.overrides),
        "max_sim_s": c.max_sim_s,
        "recorded": _recorded(),
        "metrics": outcome.metrics,
    }


def baseline_diff(old: dict | None, new: dict) -> list[str]:
    """Human-readable lines: what an update changes (wall-clock values left out)."""
    if old is None:
        return ["new baseline"]
    lines = []
    for k in ("scenario", "overrides", "max_sim_s"):
        if old.get(k) != new.get(k):
            lines.append(f"{k}: {old.get(k)!r} -> {new.get(k)!r}")
    om, nm = old.get("metrics", {}), new["metrics"]
    for k in sorted(set(om) | set(nm)):
        if k in WALL_CLOCK_METRICS or om.get(k, ...) == nm.get(k, ...):
            continue
        if k not in om:
            lines.append(f"+ {k}: {_fmt(nm[k])}")
        elif k not in nm:
            lines.append(f"- {k}: {_fmt(om[k])}")
        else:
            lines.append(f"  {k}: {_fmt(om[k])} -> {_fmt(nm[k])}")
    return lines


def update_baselines(
    suite: Suite, outcomes: list[CaseOutcome], root: Path, stream=None
) -> list[Path]:
    """Write the baseline of every completed case whose compared values changed; print diffs."""
    from assistdress.runner import atomic_write

    stream = stream or sys.stdout
    written = []
    for o in outcomes:
        path = baseline_path(root, suite, o.case)
        if o.failed or o.status == "skipped":
            print(f"{path}: not written: case {o.status}: {o.reason}", file=stream)
            continue
        old = read_baseline(path)
        doc = baseline_doc(suite, o)
        diff = baseline_diff(old, doc)
        if not diff:
            print(f"{path}: unchanged", file=stream)
            continue
        atomic_write(path, json.dumps(doc, indent=1, sort_keys=False) + "\n")
        written.append(path)
        print(f"{path}: {'written' if old is None else 'updated'}", file=stream)
        for line in diff:
            print(f"    {line}", file=stream)
    return written


# ---------------------------------------------------------------- running


def run_case(task: CaseTask) -> dict:
    """Simulate one case into ``task.folder``; returns the run's ``metrics.json``."""
    from assistdress.runner import run_scenario
    from assistdress.scenario import load_scenario
    from assistdress.variations import apply_overrides

    c = task.case
    sc = apply_overrides(load_scenario(c.scenario), c.overrides)
    res = run_scenario(
        sc, folder=Path(task.folder), video=c.video, quiet=True, max_sim_s=c.max_sim_s
    )
    return res.metrics


def _prepare(case: SuiteCase) -> str | None:
    """Why ``case`` cannot run (unknown scenario, bad override), or None."""
    from assistdress.scenario import load_scenario
    from assistdress.variations import apply_overrides

    try:
        apply_overrides(load_scenario(case.scenario), case.overrides)
    except ScenarioError as exc:
        return str(exc)
    return None


def append_jsonl(path: Path, record: dict) -> None:
    """Append one JSON line and flush it to disk: a finished case is never lost."""
    import os

    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fh.write(json.dumps(record, default=str) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def run_suite(
    suite: Suite,
    baselines: Path | str = "baselines",
    out_dir: Path | str | None = None,
    workers: int | None = None,
    ray_address: str | None = None,
    case_runner: Callable[[CaseTask], dict] = run_case,
    only: list[str] | None = None,
    timeout_s: float | None = None,
    stream=None,
) -> list[CaseOutcome]:
    """Run the cases of ``suite`` (in parallel) and compare each with its baseline.

    Args:
        suite: the suite.
        baselines: root of ``<suite>/<case>.json``.
        out_dir: run folders (``<out_dir>/<case>/``) and ``results.jsonl``, appended to as
            each case finishes (default ``runs/regress/<suite>-<timestamp>``).
        workers: concurrent cases (default: the local cores, or the Ray cluster's CPUs).
        ray_address: run on Ray (``local`` starts an instance here) instead of local processes.
        case_runner: ``fn(CaseTask) -> metrics`` at module level (picklable); tests pass fakes.
        only: run just these case names.
        timeout_s: override every case's time limit.

    Returns:
        One outcome per case, in suite order.
    """
    stream = stream or sys.stderr
    out = Path(out_dir) if out_dir else new_folder(Path("runs") / "regress", suite.name)
    out.mkdir(parents=True, exist_ok=True)
    results_file = out / "results.jsonl"
    cases = list(suite.cases)
    if only:
        unknown = sorted(set(only) - {c.name for c in cases})
        if unknown:
            raise SuiteError(
                f"{suite.path.name}: no case(s) {', '.join(unknown)}; cases: "
                + ", ".join(c.name for c in cases)
            )
        cases = [c for c in cases if c.name in only]
    by_name = {c.name: c for c in cases}
    outcomes: dict[str, CaseOutcome] = {}
    n_total = len(cases)

    def record(o: CaseOutcome) -> None:
        base = read_baseline(baseline_path(baselines, suite, o.case))
        if not o.failed and o.status != "skipped":
            o.rows = compare(
                None if base is None else base.get("metrics", {}),
                o.metrics,
                suite.tolerances_for(o.case),
                o.case.name,
            )
        outcomes[o.case.name] = o
        append_jsonl(
            results_file,
            {
                "case": o.case.name,
                "scenario": o.case.scenario,
                "status": o.status,
                "reason": o.reason,
                "verdict": o.verdict,
                "folder": o.folder,
                "wall_s": o.wall_s,
                "metrics": o.metrics,
                "rows": [dataclasses.asdict(r) for r in o.rows],
            },
        )
        tail = f": {o.reason.splitlines()[0]}" if o.reason and o.verdict != "pass" else ""
        print(
            f"[{len(outcomes)}/{n_total}] {o.case.name}: {o.verdict} "
            f"({o.status}, {o.wall_s:.1f} s){tail}",
            file=stream,
        )

    jobs = []
    for c in cases:
        why = _prepare(c)
        if why is not None:
            status = "skipped" if c.optional else "invalid"
            record(CaseOutcome(c, status, why))
            continue
        folder = out / c.name
        jobs.append(Job(c.name, case_runner, CaseTask(c, str(folder)), timeout_s or c.timeout_s))

    def on_result(r: JobResult) -> None:
        c = by_name[r.id]
        folder = str(out / c.name)
        if r.status != "done":
            record(CaseOutcome(c, r.status, r.reason.strip(), folder, {}, wall_s=r.wall_s))
            return
        m = flatten(r.value or {})
        status = str(m.get("status", "ok"))
        record(CaseOutcome(c, status, str(m.get("reason", "")), folder, m, wall_s=r.wall_s))

    execute(jobs, workers, ray_address, on_result)
    return [outcomes[c.name] for c in cases]


# ---------------------------------------------------------------- reporting


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def table(outcomes: list[CaseOutcome], all_rows: bool = False) -> str:
    """The comparison table: case, metric, baseline, now, verdict.

    Without ``all_rows`` passing metrics of a case collapse into one ``(N metrics)`` row.
    """
    rows = []
    for o in outcomes:
        if o.status == "skipped" or o.failed:
            first = o.reason.splitlines()[0] if o.reason else ""
            rows.append(
                (o.case.name, "status", "", o.status, f"{o.verdict.upper()}: {first}"[:160])
            )
            continue
        n_pass = 0
        for r in o.rows:
            if r.verdict == "pass" and not all_rows:
                n_pass += 1
                continue
            verdict = r.verdict if r.verdict != "REGRESSION" else f"REGRESSION ({r.tolerance})"
            rows.append((r.case, r.metric, _fmt(r.baseline), _fmt(r.now), verdict))
        if n_pass:
            rows.append((o.case.name, f"({n_pass} metrics)", "", "", "pass"))
    head = ("case", "metric", "baseline", "now", "verdict")
    widths = [
        max(len(head[i]), *(len(str(r[i])) for r in rows)) if rows else len(head[i])
        for i in range(5)
    ]
    widths[4] = len(head[4])
    line = lambda r: "  ".join(f"{str(x):<{w}}" for x, w in zip(r, widths, strict=True)).rstrip()  # noqa: E731
    out = [line(head), line(tuple("-" * w for w in widths))]
    out += [line(r) for r in rows]
    return "\n".join(out)


def summary(suite: Suite, outcomes: list[CaseOutcome]) -> str:
    counts: dict[str, int] = {}
    for o in outcomes:
        counts[o.verdict] = counts.get(o.verdict, 0) + 1
    parts = ", ".join(f"{n} {v}" for v, n in sorted(counts.items()))
    return f"suite {suite.name}: {len(outcomes)} case(s): {parts}"


def exit_code(outcomes: list[CaseOutcome]) -> int:
    """0 when every case passes (skipped ones aside), else 1."""
    return 0 if all(o.verdict in ("pass", "skipped") for o in outcomes) else 1


# ---------------------------------------------------------------- command line


def add_regress_commands(subparsers) -> None:
    """Add ``assistdress regress`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "regress",
        help="run a regression suite and compare with stored baselines",
        description="Run a suite of scenario cases and compare each run's metrics with "
        "baselines/<suite>/<case>.json. Exits 1 on a regression, a failed case or a case "
        "without a baseline ('new').",
    )
    p.add_argument(
        "suite", nargs="?", default="fast", help="shipped suite name or TOML file (default fast)"
    )
    p.add_argument(
        "--update-baselines",
        action="store_true",
        help="rewrite the baselines from this run, showing the diff",
    )
    p.add_argument("--baselines", default="baselines", help="baseline root (default ./baselines)")
    p.add_argument(
        "--out", help="run folders and results.jsonl (default runs/regress/<suite>-<time>)"
    )
    p.add_argument("--jobs", type=int, help="concurrent cases (default: the local cores)")
    p.add_argument("--ray", metavar="ADDRESS", help="run on a Ray cluster; 'local' starts one here")
    p.add_argument("--case", action="append", help="run only this case (repeatable)")
    p.add_argument("--timeout-s", type=float, help="time limit per case, overriding the suite's")
    p.add_argument("--all", action="store_true", help="show every metric, passing ones too")
    p.add_argument(
        "--list", action="store_true", help="list the shipped suites and this suite's cases"
    )
    p.set_defaults(func=cmd_regress)


def cmd_regress(args) -> int:
    suite = load_suite(args.suite)
    if args.list:
        print(f"shipped suites: {', '.join(shipped_suites())}")
        print(f"{suite.name} ({suite.path}): {suite.description}")
        for c in suite.cases:
            ov = ", ".join(f"{k}={v}" for k, v in c.overrides)
            print(f"  {c.name:<28} {c.scenario} {ov} max_sim_s={c.max_sim_s}")
        return 0
    for note in suite.notes:
        print(f"{suite.name}: {note}", file=sys.stderr)
    with sigterm_as_interrupt():  # a killed suite stops its workers too
        outcomes = run_suite(
            suite,
            baselines=args.baselines,
            out_dir=args.out,
            workers=args.jobs,
            ray_address=args.ray,
            only=args.case,
            timeout_s=args.timeout_s,
        )
    print(table(outcomes, all_rows=args.all))
    print(summary(suite, outcomes))
    if args.update_baselines:
        update_baselines(suite, outcomes, Path(args.baselines))
        return 1 if any(o.failed for o in outcomes) else 0
    code = exit_code(outcomes)
    if any(o.verdict == "new" for o in outcomes):
        print(
            "cases without a baseline are 'new': record them with --update-baselines",
            file=sys.stderr,
        )
    return code
