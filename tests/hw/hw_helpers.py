"""Helpers shared by the hw tests."""

from __future__ import annotations

import threading
import time

import numpy as np


def later(delay_s: float, fn) -> threading.Thread:
    """Run ``fn`` after ``delay_s`` in a daemon thread; the thread records the time it fired."""
    return once_then(lambda: True, delay_s, fn)


def once_then(condition, delay_s: float, fn, timeout_s: float = 10.0) -> threading.Thread:
    """Like :func:`later`, but the delay counts from when ``condition()`` first holds.

    Faults meant for the streaming loop wait for it to begin: a timer alone can fire
    during the driver's setup writes on a loaded machine.
    """

    def run() -> None:
        end = time.monotonic() + timeout_s
        while not condition() and time.monotonic() < end:
            time.sleep(0.005)
        time.sleep(delay_s)
        th.fired_at = time.monotonic()
        fn()

    th = threading.Thread(target=run, daemon=True)
    th.fired_at = None
    th.start()
    return th


def smooth_move(model, offsets, duration_s: float = 2.0, rate_hz: float = 50.0):
    """A rest-to-rest move (sin^2 profile) from the model's home pose; a Trajectory."""
    from hw.trajectory import Trajectory

    t = np.linspace(0.0, duration_s, int(duration_s * rate_hz) + 1)
    s = np.sin(0.5 * np.pi * t / duration_s) ** 2
    q = np.asarray(model.home) + np.outer(s, offsets)
    return Trajectory.from_arrays(model.name, model.joint_names, t, q, model=model)
