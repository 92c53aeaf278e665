"""Cloth cost per physics step: our World wrapper vs a bare PyBullet loop, and with a body.

For the generated robe at about 500 and 2000 triangles (and 8000 with ``--full``, or when
the time budget allows, with few steps) this measures milliseconds per step of

    wrapper    sim.world.World: the robe hanging from world grips, no body;
    bare       the same OBJ and parameters loaded straight into PyBullet, stepSimulation only;
    with body  World with the standing human inside the robe (cloth-body contact).

The time step is the material rule's (``sim.materials.Material.stable_time_step``).
Loading the 8k mesh takes ~8 s per world (PyBullet's load time grows ~quadratically).
Results go to ``bench/results/cloth_step.json``.

    python bench/cloth_step.py [--full] [--steps N] [--budget-s S]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from assistdress.build import capsule_specs  # noqa: E402
from humans import Human  # noqa: E402
from sim.garment import obj_text  # noqa: E402
from sim.garments import GarmentSizing, make_garment  # noqa: E402
from sim.materials import get_material  # noqa: E402

GRIPS = ("grip_left", "grip_right", "grip_collar")
DEFAULT_STEPS = {500: 200, 2000: 60, 8000: 8}
WARMUP = {500: 20, 2000: 10, 8000: 2}


def _timed(step, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        step()
    return 1000.0 * (time.perf_counter() - t0) / n


def bench_wrapper(garment, material, dt, grip_ids, steps, warmup, human=None):
    """ms/step through World; with ``human`` the person stands inside the robe."""
    from sim.world import World

    with World(time_step=dt) as w:
        t0 = time.perf_counter()
        if human is not None:
            body = w.add_kinematic("human", human.urdf(), capsule_specs(human.tree))
            body.set_state(human.standing())
        cloth = w.add_cloth(garment, material)
        cloth.grip(grip_ids, None)
        load_s = time.perf_counter() - t0
        _timed(w.step, warmup)
        ms = _timed(w.step, steps)
        w.check_health(cloth.positions(), (steps + warmup) * dt)
    return ms, load_s


def bench_bare(garment, material, dt, grip_ids, steps, warmup):
    """ms/step of a plain PyBullet loop on the same OBJ with the same parameters."""
    import pybullet as pb

    with tempfile.TemporaryDirectory() as tmp:
        obj = Path(tmp) / "robe.obj"
        obj.write_text(obj_text(garment.vertices, garment.faces))
        c = pb.connect(pb.DIRECT)
        try:
            pb.resetSimulation(pb.RESET_USE_DEFORMABLE_WORLD, physicsClientId=c)
            pb.setGravity(0, 0, -9.81, physicsClientId=c)
            pb.setTimeStep(dt, physicsClientId=c)
            t0 = time.perf_counter()
            uid = pb.loadSoftBody(
                str(obj),
                basePosition=(0, 0, 0),
                scale=1.0,
                mass=material.mass_per_area * garment.area(),
                useMassSpring=1,
                useBendingSprings=1,
                springElasticStiffness=material.stretch_stiffness,
                springDampingStiffness=material.damping,
                springDampingAllDirections=1,
                springBendingStiffness=material.bending_stiffness,
                frictionCoeff=material.friction,
                collisionMargin=material.collision_margin,
                useSelfCollision=0,
                useFaceContact=1,
                physicsClientId=c,
            )
            pb.changeDynamics(
                uid, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, physicsClientId=c
            )
            for v in grip_ids:
                pb.createSoftBodyAnchor(uid, int(v), -1, -1, physicsClientId=c)
            load_s = time.perf_counter() - t0

            def step():
                pb.stepSimulation(physicsClientId=c)

            _timed(step, warmup)
            ms = _timed(step, steps)
        finally:
            pb.disconnect(physicsClientId=c)
    return ms, load_s


def run(sizes, steps_override, budget_s, full):
    human = Human()
    sizing = GarmentSizing.for_human(human)
    rows = []
    t_start = time.perf_counter()
    for target in sizes:
        if target == 8000 and not full:
            spent = time.perf_counter() - t_start
            if spent + 40.0 > budget_s:  # three ~8 s loads plus the steps
                print(
                    f"skipping 8000 triangles: {spent:.0f} s spent of a {budget_s:.0f} s budget",
                    file=sys.stderr,
                )
                continue
        garment = make_garment("robe", sizing, target)
        material = get_material(garment.material)
        node_mass = material.mass_per_area * garment.area() / len(garment.vertices)
        dt = material.stable_time_step(node_mass)
        grip_ids = np.concatenate([garment.features[n].vertices for n in GRIPS])
        steps = steps_override or DEFAULT_STEPS.get(target, 20)
        if target == 8000 and not full:
            steps = min(steps, 5)
        warm = WARMUP.get(target, 5)
        print(
            f"robe {garment.n_triangles} triangles, dt=1/{round(1 / dt)} s, {steps} steps ...",
            file=sys.stderr,
        )
        wrap_ms, wrap_load = bench_wrapper(garment, material, dt, grip_ids, steps, warm)
        bare_ms, bare_load = bench_bare(garment, material, dt, grip_ids, steps, warm)
        body_ms, body_load = bench_wrapper(garment, material, dt, grip_ids, steps, warm, human)
        rows.append(
            {
                "target_triangles": target,
                "triangles": int(garment.n_triangles),
                "vertices": int(len(garment.vertices)),
                "material": material.name,
                "dt_s": dt,
                "steps": steps,
                "wrapper_ms_per_step": round(wrap_ms, 3),
                "bare_ms_per_step": round(bare_ms, 3),
                "wrapper_over_bare": round(wrap_ms / bare_ms, 3),
                "with_body_ms_per_step": round(body_ms, 3),
                "load_s": {
                    "wrapper": round(wrap_load, 3),
                    "bare": round(bare_load, 3),
                    "with_body": round(body_load, 3),
                },
            }
        )
    return rows


def table(rows) -> str:
    head = (
        f"{'triangles':>9} {'dt (s)':>9} {'wrapper ms/step':>16} {'bare ms/step':>13} "
        f"{'ratio':>6} {'with-body ms/step':>18} {'load s':>7}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['triangles']:>9} {'1/' + str(round(1 / r['dt_s'])):>9} "
            f"{r['wrapper_ms_per_step']:>16.2f} {r['bare_ms_per_step']:>13.2f} "
            f"{r['wrapper_over_bare']:>6.2f} {r['with_body_ms_per_step']:>18.2f} "
            f"{r['load_s']['bare']:>7.2f}"
        )
    lines.append(
        "dt: Material.stable_time_step(node mass) for the robe's material (terry); "
        "robe hung from world grips"
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true", help="always include 8000 triangles")
    p.add_argument("--steps", type=int, help="timed steps per case (default by size)")
    p.add_argument(
        "--budget-s",
        type=float,
        default=120.0,
        help="without --full, run 8000 triangles only if this allows (default 120)",
    )
    p.add_argument("--sizes", type=int, nargs="+", default=[500, 2000, 8000])
    p.add_argument("--out", default=str(ROOT / "bench" / "results" / "cloth_step.json"))
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    rows = run(args.sizes, args.steps, args.budget_s, args.full)
    print(table(rows))
    import pybullet as pb  # noqa: F401  (version below)

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "benchmark": "cloth_step",
        "note": "ms per physics step; dt from sim.materials.Material.stable_time_step",
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
        },
        "wall_s": round(time.perf_counter() - t0, 1),
        "rows": rows,
    }
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
