"""What "dressed" means: pure functions on arrays, and the per-run metric summary.

Per limb, the *dressed fraction* is the share of the limb's length (wrist to shoulder,
ankle to hip) that lies inside its sleeve or leg tube. A point on the limb is inside the
tube when the tube's triangles surround it: rays fanned out across the limb from that
point hit the tube in (nearly) every direction (:func:`surrounded`). This needs no
topology from the deformed cloth, so it holds however the sleeve folds.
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


def surrounded(
    points: np.ndarray,
    axes: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    rays: int = 8,
    max_radius: float = 0.25,
    min_hits: int = 5,
) -> np.ndarray:
    """Which ``points`` the cloth surface surrounds, across each point's ``axes``.

    From each point, ``rays`` rays fan out evenly in the plane across its axis; the point
    is inside when at least ``min_hits`` of them hit a triangle within ``max_radius``.
    From outside a (convex) tube the tube covers less than half the circle, so at most 4
    of 8 evenly spaced rays can hit it: 5 of 8 tells inside from beside it, and still
    counts a point near a tube's obliquely cut end (a cuff or an armhole seam), where a
    few rays leave through the opening. Testing triangles rather than vertices keeps the
    answer right for a coarse mesh and for a wide sleeve whose wall the limb touches.
    """
    import open3d as o3d  # lazy: heavy, and needs libusb at import time

    points = np.atleast_2d(np.asarray(points, dtype=float))
    axes = np.atleast_2d(np.asarray(axes, dtype=float))
    if len(faces) == 0 or len(points) == 0:
        return np.zeros(len(points), dtype=bool)
    axes = axes / np.maximum(np.linalg.norm(axes, axis=1, keepdims=True), 1e-12)
    helper = np.where(np.abs(axes[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(axes, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(axes, e1)
    ang = 2 * np.pi * np.arange(rays) / rays
    dirs = np.cos(ang)[None, :, None] * e1[:, None] + np.sin(ang)[None, :, None] * e2[:, None]
    origins = np.repeat(points[:, None], rays, axis=1)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
    )
    query = np.concatenate([origins, dirs], axis=2).reshape(-1, 6).astype(np.float32)
    t_hit = scene.cast_rays(o3d.core.Tensor(query))["t_hit"].numpy().reshape(len(points), rays)
    return (t_hit <= max_radius).sum(axis=1) >= min_hits


def tube_faces(faces: np.ndarray, region: np.ndarray) -> np.ndarray:
    """The triangles of a tube region (a boolean vertex mask): every face touching it,
    so that the strip stitched to the opening's loop belongs to the tube."""
    return faces[region[faces].any(axis=1)]


def dressed_fraction(
    limb_points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, samples: int = 24
) -> float:
    """Share of the limb polyline (distal to proximal) that the tube's triangles surround."""
    pts, tangents = polyline_samples(limb_points, samples)
    return float(np.mean(surrounded(pts, tangents, vertices, faces)))


def edge_strain(rest: np.ndarray, current: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Relative stretch |e| / |e0| - 1 of every edge."""
    l0 = np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1)
    l1 = np.linalg.norm(current[edges[:, 0]] - current[edges[:, 1]], axis=1)
    return l1 / np.maximum(l0, 1e-12) - 1.0


def loop_near(loop_points: np.ndarray, target: np.ndarray) -> float:
    """Distance from a loop's centroid to ``target``."""
    return float(np.linalg.norm(loop_points.mean(axis=0) - target))


# The waistband is "at the waist" when it encircles the trunk with its centroid no more
# than this far below the lumbar joint (a pair of shorts sits 5 cm above it as cut).
WAIST_TOLERANCE_M = 0.08


def waistband_fit(
    loop_points: np.ndarray, hip_center: np.ndarray, waist: np.ndarray, neck: np.ndarray
) -> dict:
    """Where a waistband loop sits on the trunk.

    The trunk axis runs from ``hip_center`` (between the hip joints) to ``neck``; the loop
    encircles the trunk when that segment passes through the loop's best-fit polygon
    (the Align success test). ``height_above_waist_m`` is the loop centroid's signed
    distance above the lumbar joint ``waist`` along the axis.

    Example:
        >>> t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        >>> loop = np.stack([0.15 * np.cos(t), 0.2 * np.sin(t), np.full(16, 1.1)], axis=1)
        >>> fit = waistband_fit(loop, [0, 0, 0.93], [0, 0, 1.05], [0, 0, 1.5])
        >>> fit["around_trunk"], fit["height_above_waist_m"], fit["at_waist"]
        (True, 0.05, True)
    """
    from planners.geometry import segment_crosses_loop

    loop, hip_center, waist, neck = (
        np.asarray(v, dtype=float) for v in (loop_points, hip_center, waist, neck)
    )
    axis = (neck - hip_center) / max(np.linalg.norm(neck - hip_center), 1e-12)
    around = bool(segment_crosses_loop(hip_center, neck, loop))
    height = float((loop.mean(axis=0) - waist) @ axis)
    return {
        "around_trunk": around,
        "height_above_waist_m": round(height, 3),
        "at_waist": bool(around and height >= -WAIST_TOLERANCE_M),
    }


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
    positions, collar, waistband, over-stretch, and the assistant's speed and head
    clearance."""
    garment = models.garment
    human = ctx.actors["human"]
    hq = np.array(traj["human"]["positions"])
    ht = np.array(traj["human"]["times"])
    frame_q = hq[np.clip(np.searchsorted(ht, times - 1e-9), 0, len(hq) - 1)]
    out: dict = {"limbs": {}, "history": {"times": np.round(times, 4).tolist()}}
    edges = garment.edges()
    dressed_limbs = []
    for limb, (region, opening, end, chain) in LIMBS.items():
        if region not in garment.regions or end not in garment.features:
            continue
        tube = tube_faces(garment.faces, garment.regions[region])
        hist = [
            dressed_fraction(_joint_points(human, q, chain), f, tube)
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
    if "waistband" in garment.features:
        hips, waist, neck = _joint_points(
            human, frame_q[-1], ["pelvis_rx", "spine_flexion", "neck_flexion"]
        )
        out["waistband"] = waistband_fit(
            frames[-1][garment.features["waistband"].vertices], hips, waist, neck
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
