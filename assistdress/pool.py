"""Run independent cases in isolated worker processes, locally or on a Ray cluster.

Each case is one call ``fn(arg) -> dict`` of a module-level (picklable) function. A case
runs in a process of its own (``spawn``: PyBullet is single-threaded and keeps C state
that a fork would share), so a crash, a segfault or a hang in one case never takes the
others down: a case past its time limit has its process killed and is reported as
``timeout``; one whose process dies is reported as ``crashed`` with the exit code; an
exception is reported as ``crashed`` with its type and message. ``on_result`` is called
as each case finishes, so callers can append it to a results file at once.

>>> from assistdress.pool import Job, run_jobs
>>> [r.status for r in run_jobs([Job("a", abs, -1)], workers=1)]
['done']
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any

KILL_GRACE_S = 2.0


@contextlib.contextmanager
def sigterm_as_interrupt():
    """SIGTERM (a batch scheduler's, ``timeout``'s or ``kill``'s stop) ends the command as
    Ctrl-C does: a run writes everything recorded so far (status ``interrupted``), and a
    pool of workers is stopped instead of left running without its parent."""

    def on_term(signum, frame):
        raise KeyboardInterrupt("terminated (SIGTERM)")

    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@dataclass(frozen=True)
class Job:
    """One case: ``fn(arg)`` under ``id``, killed after ``timeout_s`` (None: no limit)."""

    id: str
    fn: Callable[[Any], Any]
    arg: Any
    timeout_s: float | None = None


@dataclass
class JobResult:
    """``status`` is ``done`` (``value`` holds the return), ``crashed`` or ``timeout``."""

    id: str
    status: str
    value: Any = None
    reason: str = ""
    wall_s: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status == "done"


def default_workers() -> int:
    """The local cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _call(fn, arg):
    """Run in the worker: never raises, so the parent always learns why a case failed."""
    try:
        return ("done", fn(arg), "")
    except BaseException as exc:  # noqa: BLE001 - a case's failure is data
        tb = traceback.format_exc(limit=8)
        return ("crashed", None, f"{type(exc).__name__}: {exc}\n{tb}")


def _child(fn, arg, conn) -> None:
    conn.send(_call(fn, arg))
    conn.close()


def _signal_reason(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"worker killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"worker killed by signal {-code}"
    return f"worker exited with code {code} before reporting"


def run_jobs(
    jobs: Iterable[Job],
    workers: int | None = None,
    on_result: Callable[[JobResult], None] | None = None,
) -> list[JobResult]:
    """Run ``jobs`` on up to ``workers`` local processes; results in ``jobs`` order.

    Args:
        jobs: the cases.
        workers: concurrent processes (default: the usable cores).
        on_result: called in this process as each case finishes.
    """
    jobs = list(jobs)
    workers = workers or default_workers()
    ctx = mp.get_context("spawn")
    queue = list(jobs)
    running: dict[Any, tuple[Job, Any, Any, float]] = {}  # conn -> (job, process, conn, t0)
    results: dict[str, JobResult] = {}

    def finish(job: Job, res: JobResult) -> None:
        results[job.id] = res
        if on_result is not None:
            on_result(res)

    def stop(proc) -> None:
        proc.terminate()
        proc.join(KILL_GRACE_S)
        if proc.is_alive():
            proc.kill()
            proc.join()

    try:
        while queue or running:
            while queue and len(running) < workers:
                job = queue.pop(0)
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(
                    target=_child, args=(job.fn, job.arg, send), name=f"case-{job.id}", daemon=True
                )
                proc.start()
                send.close()  # the child holds the only write end: EOF when it dies
                running[recv] = (job, proc, recv, time.monotonic())
            now = time.monotonic()
            deadlines = [
                t0 + job.timeout_s - now for job, _, _, t0 in running.values() if job.timeout_s
            ]
            ready = wait(list(running), timeout=max(0.0, min(deadlines)) if deadlines else None)
            now = time.monotonic()
            for conn in ready:
                job, proc, _, t0 = running.pop(conn)
                try:
                    status, value, reason = conn.recv()
                except (EOFError, OSError):
                    proc.join(KILL_GRACE_S)
                    status, value, reason = "crashed", None, _signal_reason(proc.exitcode)
                conn.close()
                proc.join(KILL_GRACE_S)
                if proc.is_alive():
                    stop(proc)
                finish(job, JobResult(job.id, status, value, reason, round(now - t0, 3)))
            for conn, (job, proc, _, t0) in list(running.items()):
                if job.timeout_s and now - t0 >= job.timeout_s:
                    running.pop(conn)
                    stop(proc)
                    conn.close()
                    finish(
                        job,
                        JobResult(
                            job.id,
                            "timeout",
                            None,
                            f"killed after its time limit of {job.timeout_s:g} s",
                            round(now - t0, 3),
                        ),
                    )
    finally:  # interrupted: leave no worker behind
        for _job, proc, conn, _t0 in running.values():
            stop(proc)
            conn.close()
    return [results[j.id] for j in jobs]


def run_jobs_ray(
    jobs: Iterable[Job],
    address: str = "local",
    workers: int | None = None,
    on_result: Callable[[JobResult], None] | None = None,
) -> list[JobResult]:
    """Run ``jobs`` as Ray tasks: ``address`` of a cluster, or ``local`` to start one here.

    At most as many tasks as the cluster has CPUs are in flight, so a task starts when it
    is submitted and its time limit counts from then; a task past its limit is cancelled
    with its worker process killed. The case function must be importable on the cluster's
    nodes (install assistdress there).

    Needs the ``ray`` extra: ``pip install 'assistdress[ray]'``.
    """
    try:
        import ray
    except ImportError:
        raise RuntimeError(
            "the Ray backend needs ray: pip install 'assistdress[ray]' (or 'ray[default]')"
        ) from None
    jobs = list(jobs)
    started_here = not ray.is_initialized()
    if started_here:
        if address == "local":
            # Workers on this machine import what this process can: same sys.path.
            path = os.pathsep.join(p for p in sys.path if p)
            ray.init(
                num_cpus=workers or default_workers(),
                include_dashboard=False,
                log_to_driver=False,
                runtime_env={"env_vars": {"PYTHONPATH": path}},
            )
        else:
            ray.init(address=address, log_to_driver=False)
    try:
        capacity = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        remote = ray.remote(num_cpus=1, max_retries=0)(_call)
        queue = list(jobs)
        running: dict[Any, tuple[Job, float]] = {}
        results: dict[str, JobResult] = {}

        def finish(job: Job, res: JobResult) -> None:
            results[job.id] = res
            if on_result is not None:
                on_result(res)

        while queue or running:
            while queue and len(running) < capacity:
                job = queue.pop(0)
                running[remote.remote(job.fn, job.arg)] = (job, time.monotonic())
            now = time.monotonic()
            deadlines = [t0 + j.timeout_s - now for j, t0 in running.values() if j.timeout_s]
            timeout = max(0.05, min(deadlines)) if deadlines else None
            ready, _ = ray.wait(list(running), num_returns=1, timeout=timeout)
            now = time.monotonic()
            for ref in ready:
                job, t0 = running.pop(ref)
                try:
                    status, value, reason = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - a dead worker (segfault, OOM kill)
                    status, value, reason = "crashed", None, f"{type(exc).__name__}: {exc}"
                finish(job, JobResult(job.id, status, value, reason, round(now - t0, 3)))
            for ref, (job, t0) in list(running.items()):
                if job.timeout_s and now - t0 >= job.timeout_s:
                    running.pop(ref)
                    ray.cancel(ref, force=True)
                    finish(
                        job,
                        JobResult(
                            job.id,
                            "timeout",
                            None,
                            f"killed after its time limit of {job.timeout_s:g} s",
                            round(now - t0, 3),
                        ),
                    )
        return [results[j.id] for j in jobs]
    finally:
        if started_here:
            ray.shutdown()


def execute(
    jobs: Iterable[Job],
    workers: int | None = None,
    ray_address: str | None = None,
    on_result: Callable[[JobResult], None] | None = None,
) -> list[JobResult]:
    """:func:`run_jobs` locally, or :func:`run_jobs_ray` when ``ray_address`` is given."""
    if ray_address:
        return run_jobs_ray(jobs, ray_address, workers, on_result)
    return run_jobs(jobs, workers, on_result)
