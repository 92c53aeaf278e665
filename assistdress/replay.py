"""Re-render a finished run at chosen times from chosen cameras (no simulation).

assistdress render RUN_FOLDER --times 1.5 3.0 --yaw 140 --pitch -20 --out sheet.png
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from assistdress.build import build_models, capsule_specs
from assistdress.scenario import load_scenario


def load_run_scenario(folder: Path):
    """The scenario a run folder was made with, overrides (triangles, seed, name) applied."""
    import dataclasses

    folder = Path(folder)
    sc = load_scenario(folder / "scenario.toml")
    resolved = json.loads((folder / "scenario.resolved.json").read_text())
    garment = dataclasses.replace(sc.garment, triangles=resolved["garment"]["triangles"])
    return dataclasses.replace(sc, garment=garment, seed=resolved["seed"], name=resolved["name"])


def render_run(
    folder: Path,
    times,
    cameras,
    out: Path,
    size=(480, 360),
    target=None,
    distance: float | None = None,
) -> Path:
    """A contact sheet (rows: times, columns: cameras) of a run folder, as PNG."""
    import imageio.v3 as iio

    from humans import Human
    from sim.garment import Garment
    from sim.render import Camera, render_frame
    from sim.world import World

    folder = Path(folder)
    sc = load_run_scenario(folder)
    models = build_models(sc)
    data = np.load(folder / "cloth.npz")
    frame_t, frames, faces = data["times"], data["positions"], data["faces"]
    trajs = {p.stem: json.loads(p.read_text()) for p in (folder / "trajectories").glob("*.json")}
    rows = []
    for t in times:
        k = int(np.argmin(np.abs(frame_t - t)))
        with World(time_step=1e-3) as w:
            for name, model in (("human", models.human), ("assistant", models.assistant)):
                if model is None or name not in trajs:
                    continue
                tr = trajs[name]
                j = int(np.argmin(np.abs(np.array(tr["times"]) - frame_t[k])))
                if isinstance(model, Human):
                    rgba = (0.85, 0.68, 0.55, 1.0) if name == "human" else (0.55, 0.62, 0.8, 1.0)
                    body = w.add_kinematic(
                        name,
                        model.urdf(name, rgba),
                        capsule_specs(model.tree),
                        joint_order=model.tree.joint_names,
                    )
                else:
                    pos = models.assistant_base[:3, 3]
                    body = w.add_kinematic(
                        name,
                        model.urdf,
                        capsule_specs(model.tree),
                        tuple(pos),
                        np.radians(sc.assistant.yaw_deg),
                        joint_order=model.tree.joint_names,
                    )
                body.set_state(np.array(tr["positions"][j]))
            g = models.garment
            w.add_floor()
            w.add_cloth(
                Garment(g.name, frames[k].astype(float), faces, {}, {}, g.material), models.material
            )
            row = []
            for yaw, pitch in cameras:
                cam = Camera(
                    target or sc.sim.camera_target,
                    distance or sc.sim.camera_distance_m,
                    yaw,
                    pitch,
                    size[0],
                    size[1],
                )
                row.append(render_frame(w, cam))
            rows.append(np.concatenate(row, axis=1))
    sheet = np.concatenate(rows, axis=0)
    iio.imwrite(out, sheet)
    return out
