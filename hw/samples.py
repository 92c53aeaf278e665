"""Small demonstration trajectories (for dry runs and tests), built from a robot model."""

from __future__ import annotations

import numpy as np

from hw.trajectory import Trajectory

_DEMO_OFFSETS = {
    "ur5e": (0.25, 0.15, -0.2, 0.15, 0.1, 0.2),
    "open-manipulator-x": (0.4, 0.25, -0.25, 0.2),
}


def demo_trajectory(model, *, duration_s: float = 3.0, rate_hz: float = 50.0) -> Trajectory:
    """A smooth rest-to-rest out-and-back move from the model's home pose.

    The tool stays below 0.25 m/s for both built-in robots.
    """
    offsets = np.asarray(_DEMO_OFFSETS.get(model.name, [0.2] * len(model.joint_names)), float)
    t = np.linspace(0.0, duration_s, int(round(duration_s * rate_hz)) + 1)
    s = np.sin(np.pi * t / duration_s) ** 2  # 0 -> 1 -> 0 with zero velocity at both ends
    q = np.asarray(model.home, float) + np.outer(s, offsets)
    return Trajectory.from_arrays(model.name, model.joint_names, t, q, model=model, source="<demo>")
