"""What "dressed" means: pure functions on arrays, and the per-run metric summary.

Per limb, the *dressed fraction* is the share of the limb's length (wrist to shoulder,
ankle to hip) that lies inside its sleeve or leg tube. A point on the limb is inside the
tube when the tube's cloth surrounds it: the tube's vertices in a thin slice across the
limb at that point cover at least ``min_coverage`` of the directions around it within
``max_radius``. This needs no topology from the deformed cloth, so it holds however the
sleeve folds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# A limb counts as dressed above this fraction: the sleeve covers the forearm and most of
# the upper arm (a robe's sleeve ends a few cm short of the wrist by design).
DRESSED_THRESHOLD = 0.7

LIMBS = {
    # limb: (tube region, opening loop, end loop, joint chain from distal to proximal)
    "left_arm": (
        "left_sleeve",
        "left_armhole",
        "left_cuff",
        ("l_wrist_flexion", "l_elbow", "l_shoulder_flexion"),
    ),
    "right_arm": (
        "right_sleeve",
        "right_armhole",
        "right_cuff",
        ("r_wrist_flexion", "r_elbow", "r_shoulder_flexion"),
    ),
    "left_leg": (
        "left_leg",
        "waistband",
        "left_leg_opening",
        ("l_ankle_flexion", "l_knee", "l_hip_flexion"),
    ),
    "right_leg": (
        "right_leg",
        "waistband",
        "right_leg_opening",
        ("r_ankle_flexion", "r_knee", "r_hip_flexion"),
    ),
}


def polyline_samples(points: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points evenly spaced along a polyline and the unit tangent at each."""
    seg = np.diff(points, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.linspace(0.0, cum[-1], n)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - cum[k]) / np.maximum(lengths[k], 1e-12)
    samples = points[k] + seg[k] * t[:, None]
    tangents = seg[k] / np.maximum(lengths[k], 1e-12)[:, None]
    return samples, tangents


def enclosed(
    point: np.ndarray,
    axis: np.ndarray,
    cloth: np.ndarray,
    slab: float = 0.03,
    max_radius: float = 0.2,
    bins: int = 8,
    min_coverage: float = 0.75,
) -> bool:
    """Whether ``cloth`` points surround ``point`` in the slice across ``axis``."""
    rel = cloth - point
    along = rel @ axis
    near = np.abs(along) < slab
    if not near.any():
        return False
    radial = rel[near] - np.outer(along[near], axis)
    dist = np.linalg.norm(radial, axis=1)
    radial = radial[dist < max_radius]
    if len(radial) < 3:
        return False
    e1 = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(axis, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    ang = np.arctan2(radial @ e2, radial @ e1)
    occupied = np.unique(((ang + np.pi) / (2 * np.pi) * bins).astype(int) % bins)
    return len(occupied) >= min_coverage * bins


def dressed_fraction(
    limb_points: np.ndarray, tube_vertices: np.ndarray, samples: int = 24, slab: float = 0.03
) -> float:
    """Share of the limb polyline (distal to proximal) enclosed by the tube's cloth.

    ``slab`` is the half-thickness of each slice; use about the mesh's edge length so
    that a coarse tube still has a ring of vertices in every slice.
    """
    pts, tangents = polyline_samples(limb_points, samples)
    inside = [enclosed(p, t, tube_vertices, slab=slab) for p, t in zip(pts, tangents, strict=True)]
    return float(np.mean(inside))


def edge_strain(rest: np.ndarray, current: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Relative stretch |e| / |e0| - 1 of every edge."""
    l0 = np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1)
    l1 = np.linalg.norm(current[edges[:, 0]] - current[edges[:, 1]], axis=1)
    return l1 / np.maximum(l0, 1e-12) - 1.0


def loop_near(loop_points: np.ndarray, target: np.ndarray) -> float:
    """Distance from a loop's centroid to ``target``."""
    return float(np.linalg.norm(loop_points.mean(axis=0) - target))


def tool_speeds(times: np.ndarray, tool_positions: np.ndarray) -> np.ndarray:
    dt = np.diff(times)
    d = np.linalg.norm(np.diff(tool_positions, axis=0), axis=1)
    return d / np.maximum(dt, 1e-9)


# -- the run summary ------------------------------------------------------------------------
def _joint_points(actor, q: np.ndarray, names) -> np.ndarray:
    T = actor.fk(q)
    return np.array([T[actor.tree.index(n), :3, 3] for n in names])


def scenario_metrics(ctx, models, frames: np.ndarray, times: np.ndarray, traj: dict) -> dict:
    """Dressing metrics over a run: per-limb dressed fraction and its history, opening
    positions, collar, over-stretch, and the assistant's speed and head clearance."""
    garment = models.garment
    human = ctx.actors["human"]
    hq = np.array(traj["human"]["positions"])
    ht = np.array(traj["human"]["times"])
    frame_q = hq[np.clip(np.searchsorted(ht, times - 1e-9), 0, len(hq) - 1)]
    out: dict = {"limbs": {}, "history": {"times": np.round(times, 4).tolist()}}
    edges = garment.edges()
    edge_len = np.linalg.norm(garment.vertices[edges[:, 0]] - garment.vertices[edges[:, 1]], axis=1)
    slab = max(0.03, 0.75 * float(np.median(edge_len)))
    dressed_limbs = []
    for limb, (region, opening, end, chain) in LIMBS.items():
        if region not in garment.regions or end not in garment.features:
            continue
        tube = garment.regions[region]
        hist = [
            dressed_fraction(_joint_points(human, q, chain), f[tube], slab=slab)
            for q, f in zip(frame_q, frames, strict=True)
        ]
        final = frames[-1]
        pts = _joint_points(human, frame_q[-1], chain)
        distal, proximal = pts[0], pts[-1]
        opening_pts = final[garment.features[opening].vertices]
        end_pts = final[garment.features[end].vertices]
        axis = (distal - pts[1]) / max(np.linalg.norm(distal - pts[1]), 1e-9)
        end_beyond = float((end_pts.mean(axis=0) - distal) @ axis)
        frac = hist[-1]
        ok = frac >= DRESSED_THRESHOLD and end_beyond > -0.12
        out["limbs"][limb] = {
            "dressed_fraction": round(frac, 3),
            "max_dressed_fraction": round(max(hist), 3),
            "opening_to_proximal_joint_m": round(loop_near(opening_pts, proximal), 3),
            "end_beyond_distal_joint_m": round(end_beyond, 3),
            "dressed": bool(ok),
        }
        out["history"][limb] = np.round(hist, 3).tolist()
        dressed_limbs.append(ok)
    strain = np.array([edge_strain(garment.vertices, f, edges).max() for f in frames])
    out["max_edge_strain"] = round(float(strain.max()), 4)
    out["history"]["max_edge_strain"] = np.round(strain, 4).tolist()
    if "collar" in garment.features:
        neck = _joint_points(human, frame_q[-1], ["neck_flexion"])[0]
        T = human.fk(frame_q[-1])
        facing = T[human.tree.index("spine_twist"), :3, 0]
        collar = frames[-1][garment.features["collar"].vertices].mean(axis=0)
        out["collar_behind_neck"] = bool(
            (collar - neck) @ facing < 0.02 and np.linalg.norm(collar - neck) < 0.25
        )
    if dressed_limbs:
        out["all_limbs_dressed"] = bool(all(dressed_limbs))
    if "assistant" in ctx.actors:
        out["assistant"] = _assistant_metrics(ctx, traj, frame_q)
    return out


def _assistant_metrics(ctx, traj: dict, human_frame_q) -> dict:
    a = ctx.actors["assistant"]
    h = ctx.actors["human"]
    q = np.array(traj["assistant"]["positions"])
    t = np.array(traj["assistant"]["times"])
    hq = np.array(traj["human"]["positions"])
    effs = list(a.effectors)
    tool = "tool" if "tool" in a.effectors else effs[0]
    tool_pos = np.array([a.effector_position(tool, qi) for qi in q])
    head = np.array([h.effector_position("head", qi) for qi in hq])
    n = min(len(tool_pos), len(head))
    gap = np.linalg.norm(tool_pos[:n] - head[:n], axis=1)
    speeds = tool_speeds(t, tool_pos) if len(t) > 1 else np.zeros(1)
    return {
        "effector": tool,
        "peak_tool_speed_mps": round(float(speeds.max()), 4),
        "closest_to_head_m": round(float(gap.min()), 4),
    }


def write_plots(folder: Path, metrics: dict) -> None:
    """``progress.png``: dressed fraction per limb and largest edge strain over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hist = metrics.get("history", {})
    if not hist.get("times"):
        return
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    t = hist["times"]
    for limb in LIMBS:
        if limb in hist:
            ax1.plot(t, hist[limb], label=limb.replace("_", " "))
    ax1.axhline(DRESSED_THRESHOLD, color="grey", ls="--", lw=0.8, label="dressed threshold")
    ax1.set_ylabel("dressed fraction")
    ax1.set_ylim(-0.02, 1.02)
    ax1.legend(loc="upper left", fontsize=8)
    ax1.set_title(f"{metrics['scenario']}: {metrics['triangles']} triangles")
    ax2.plot(t, hist.get("max_edge_strain", []), color="tab:red")
    ax2.set_ylabel("largest edge strain")
    ax2.set_xlabel("simulated time (s)")
    fig.tight_layout()
    tmp = folder / ".progress.png.tmp.png"
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(folder / "progress.png")
