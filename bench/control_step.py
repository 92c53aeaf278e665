"""Per-control-step cost of alignment (feedback render + geodesic lookup, IK) against the
cloth simulation it steers, at several robe resolutions.

    python bench/control_step.py [--sizes 2000 8000] [--steps 20]

For each size it builds the shipped robe-assisted world, puts the person in the pose where
the left hand starts searching for the armhole, and runs the Align action for ``--steps``
control steps, timing each part. Prints a table and writes bench/results/control_step.json.
The goal (issue 3): control under 10% of the cloth simulation time at every resolution.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from assistdress.build import build_context, build_models
from assistdress.runner import _advance
from assistdress.scenario import ActionSpec, load_scenario
from planners.align import Align
from sim.world import World

RESULTS = Path(__file__).parent / "results"


def measure(triangles: int, steps: int) -> dict:
    sc = load_scenario("robe-assisted")
    sc = dataclasses.replace(sc, garment=dataclasses.replace(sc.garment, triangles=triangles))
    models = build_models(sc)
    g = models.garment
    node_mass = models.material.mass_per_area * g.area() / len(g.vertices)
    dt = models.material.stable_time_step(node_mass)
    substeps = max(1, int(round((1.0 / sc.sim.control_rate_hz) / dt)))
    with World(time_step=dt) as world:
        t = time.perf_counter()
        ctx = build_context(sc, models, world, substeps * dt)
        load_s = time.perf_counter() - t
        human = ctx.actors["human"]
        align_spec = next(a for a in sc.actions if a.type == "align")
        # Start where the reference motion has the hand before the first alignment.
        track_time = sum(
            float(a.get("duration_s")) for a in sc.actions[: align_spec.index] if a.type == "track"
        )
        human.q = human.motion.at(track_time)
        human.body.set_state(human.q)
        action = Align(ActionSpec("align", align_spec.params, 0))
        t = time.perf_counter()
        action.start(ctx)
        setup_ms = 1000 * (time.perf_counter() - t)
        control = []
        for _ in range(steps):
            t = time.perf_counter()
            done = action.update(ctx)
            control.append(time.perf_counter() - t)
            _advance(ctx, world, substeps, {"cloth_sim_s": 0.0})
            if done:
                break
        # Cloth cost per control step, measured separately so control is not included.
        t = time.perf_counter()
        for _ in range(3):
            world.step()
        cloth_step_ms = 1000 * (time.perf_counter() - t) / 3
        n = max(action.timing["steps"], 1)
        feedback_ms = action.timing["feedback_ms"] / n
        ik_ms = action.timing["ik_ms"] / n
    cloth_ms = cloth_step_ms * substeps
    control_ms = 1000 * float(np.mean(control))
    return {
        "triangles": int(g.n_triangles),
        "time_step_s": dt,
        "substeps_per_control_step": substeps,
        "load_s": round(load_s, 2),
        "geodesic_setup_ms": round(setup_ms, 2),
        "feedback_ms_per_control_step": round(feedback_ms, 3),
        "ik_ms_per_control_step": round(ik_ms, 3),
        "control_ms_per_control_step": round(control_ms, 3),
        "cloth_ms_per_step": round(cloth_step_ms, 3),
        "cloth_ms_per_control_step": round(cloth_ms, 3),
        "control_share": round(control_ms / cloth_ms, 4),
        "control_steps_measured": len(control),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[2000, 8000])
    p.add_argument("--steps", type=int, default=20)
    args = p.parse_args()
    rows = [measure(n, args.steps) for n in args.sizes]
    head = f"{'triangles':>9} {'dt':>8} {'feedback ms':>11} {'IK ms':>7} {'control ms':>10} {'cloth ms':>9} {'control/cloth':>13}"
    print(head)
    for r in rows:
        print(
            f"{r['triangles']:>9} 1/{1 / r['time_step_s']:<6.0f} {r['feedback_ms_per_control_step']:>11.2f} "
            f"{r['ik_ms_per_control_step']:>7.2f} {r['control_ms_per_control_step']:>10.2f} "
            f"{r['cloth_ms_per_control_step']:>9.1f} {100 * r['control_share']:>12.1f}%"
        )
    print("(per control step: cloth = substeps x cloth step; goal: control < 10% of cloth)")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "control_step.json").write_text(json.dumps(rows, indent=1))
    print(f"wrote {RESULTS / 'control_step.json'}")


if __name__ == "__main__":
    main()
