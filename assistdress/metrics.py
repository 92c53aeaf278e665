"""What "dressed" means: pure functions on arrays, and the per-run metric summary.

Per limb, the *dressed fraction* is the share of the limb's length (wrist to shoulder,
ankle to hip) that lies inside its sleeve or leg tube. A sleeve is cut to the wrist, so an
arm is judged against its whole length; a leg tube may be cut short (shorts cover a
quarter of the leg), so a leg is judged against what its tube covers worn as cut
(:func:`limbs_as_cut`). A point on the limb is inside the
tube when the tube's triangles surround it: rays fanned out across the limb from that
point hit the tube in (nearly) every direction (:func:`surrounded`). This needs no
topology from the deformed cloth, so it holds however the sleeve folds. An arm of a
sleeveless garment (a vest) has no tube around it: it is judged by how much of it has come
out through its armhole (:func:`through_fraction`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planners.geometry import fan_crossings, surrounded, tube_faces  # noqa: F401  (part of this API)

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


# The end effector beyond each limb's distal joint (the hand that goes in first).
LIMB_EFFECTORS = {
    "left_arm": "l_hand",
    "right_arm": "r_hand",
    "left_leg": "l_foot",
    "right_leg": "r_foot",
}

# Limbs judged against what their tube covers worn as cut rather than the whole limb.
MEASURED_AS_CUT = ("left_leg", "right_leg")
# The end loop (cuff, leg opening) must lie within this of where it belongs along the limb.
END_TOLERANCE_M = 0.12


def polyline_samples(
    points: np.ndarray, n: int, span: tuple[float, float] = (0.0, 1.0)
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points evenly spaced along a polyline and the unit tangent at each; ``span``
    limits them to that share of the length (0 = first point, 1 = last)."""
    seg = np.diff(points, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.linspace(span[0] * cum[-1], span[1] * cum[-1], n)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - cum[k]) / np.maximum(lengths[k], 1e-12)
    samples = points[k] + seg[k] * t[:, None]
    tangents = seg[k] / np.maximum(lengths[k], 1e-12)[:, None]
    return samples, tangents


def dressed_fraction(
    limb_points: np.ndarray,
    vertices: np.ndarray,
    faces: np.ndarray,
    samples: int = 24,
    span: tuple[float, float] = (0.0, 1.0),
) -> float:
    """Share of the limb polyline (distal to proximal), or of its ``span``, that the
    tube's triangles surround."""
    pts, tangents = polyline_samples(limb_points, samples, span)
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


# A sleeveless garment's arm (a vest) counts as dressed when it is through its armhole
# past the threshold and the armhole's centroid lies within this of the shoulder joint
# (the generated vest worn as cut: 0.14 m, its armhole hanging 22 cm deep).
ARMHOLE_AT_SHOULDER_M = 0.25


def through_fraction(
    limb_points: np.ndarray, loop_points: np.ndarray, beyond: np.ndarray | None = None
) -> float:
    """Share of the limb's length (polyline, distal to proximal) that has come out
    through an opening with no tube behind it (a vest's armhole): from the distal end to
    where the limb, followed from its proximal end, first crosses the surface the loop
    spans (:func:`planners.geometry.fan_crossings`); 0 when it does not cross. With
    ``beyond`` (a point inside the trunk past the proximal joint: an arm's clavicle root),
    an opening that has slid past the proximal joint (an armhole in the armpit of a raised
    arm) counts as the whole limb through, 1.0.

    Example:
        >>> t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        >>> ring = np.stack([np.full(12, 0.5), 0.1 * np.cos(t), 0.1 * np.sin(t)], axis=1)
        >>> arm = np.array([[0.0, 0, 0], [0.6, 0, 0], [1.0, 0, 0]])  # wrist, elbow, shoulder
        >>> through_fraction(arm, ring)  # the armhole at half the arm
        0.5
        >>> through_fraction(arm, ring + [2.0, 0, 0])  # the hand not through yet
        0.0
        >>> through_fraction(arm, ring + [0.7, 0, 0], beyond=[1.5, 0, 0])  # past the shoulder
        1.0
    """
    pts = np.asarray(limb_points, dtype=float)
    loop = np.asarray(loop_points, dtype=float)
    if beyond is not None and len(fan_crossings(np.asarray(beyond, float), pts[-1], loop)):
        return 1.0
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    total = float(seg.sum())
    for k in range(len(pts) - 2, -1, -1):  # proximal segment first, from its proximal end
        t = fan_crossings(pts[k + 1], pts[k], loop)
        if len(t):
            along = float(seg[: k + 1].sum() - t[0] * seg[k])
            return round(along / max(total, 1e-12), 6)
    return 0.0


def end_along_limb(limb_points: np.ndarray, end_loop: np.ndarray) -> float:
    """How far the end loop's centroid lies from the proximal joint, along the proximal
    segment (hip to knee, shoulder to elbow)."""
    proximal, middle = limb_points[-1], limb_points[-2]
    axis = (middle - proximal) / max(np.linalg.norm(middle - proximal), 1e-9)
    return float((end_loop.mean(axis=0) - proximal) @ axis)


def limbs_as_cut(human, garment, limbs=MEASURED_AS_CUT, samples: int = 48) -> dict:
    """What each tube covers when the garment is worn as cut: its rest shape, in the frame
    it is cut in (:class:`sim.garments.GarmentSizing`: the person standing at the origin).

    Per limb of ``limbs`` the garment has: the share of the standing limb its tube
    surrounds (``fraction``), the stretch of the limb that is (``span``: from the distal
    end, as shares of the limb's length) and the end loop's distance from the proximal
    joint along the limb (``end_from_proximal_m``). Call it before the garment is placed.
    """
    q = human.standing()
    out = {}
    for limb in limbs:
        region, _opening, end, chain = LIMBS[limb]
        if region not in garment.regions or end not in garment.features:
            continue
        pts = _joint_points(human, q, chain)
        tube = tube_faces(garment.faces, garment.regions[region])
        sp, axes = polyline_samples(pts, samples)
        inside = np.flatnonzero(surrounded(sp, axes, garment.vertices, tube))
        if len(inside) == 0:
            continue  # the tube does not fit this limb as cut: judged by the whole limb
        out[limb] = {
            "fraction": round(len(inside) / samples, 3),
            "span": [round(inside[0] / (samples - 1), 3), round(inside[-1] / (samples - 1), 3)],
            "end_from_proximal_m": round(
                end_along_limb(pts, garment.vertices[garment.features[end].vertices]), 3
            ),
        }
    return out


def limb_dressed(
    fraction: float,
    end_beyond: float,
    end_from_proximal: float = 0.0,
    as_cut: dict | None = None,
    cut_covered: float = 0.0,
) -> bool:
    """The dressed rule.

    An arm: at least :data:`DRESSED_THRESHOLD` of wrist-to-shoulder (``fraction``) in its
    sleeve, and the cuff beyond the wrist or within :data:`END_TOLERANCE_M` of it
    (``end_beyond``). A leg measured against its cut (``as_cut``, from
    :func:`limbs_as_cut`): at least that share of the stretch its tube covers worn as cut
    is inside the tube (``cut_covered``), and the leg opening is within
    :data:`END_TOLERANCE_M` of where it sits worn as cut, or further down the leg
    (``end_from_proximal``).

    Example:
        >>> cut = {"fraction": 0.25, "span": [0.5, 0.75], "end_from_proximal_m": 0.30}
        >>> limb_dressed(0.25, -0.5, 0.28, cut, cut_covered=0.9)  # a leg of shorts
        True
        >>> limb_dressed(0.25, -0.5, 0.10, cut, cut_covered=0.9)  # bunched up at the hip
        False
        >>> limb_dressed(0.25, 0.0)  # an arm a quarter in
        False
    """
    if as_cut is not None:
        return bool(
            cut_covered >= DRESSED_THRESHOLD
            and end_from_proximal > as_cut["end_from_proximal_m"] - END_TOLERANCE_M
        )
    return bool(fraction >= DRESSED_THRESHOLD and end_beyond > -END_TOLERANCE_M)


def tube_axis_position(
    point: np.ndarray, opening_pts: np.ndarray, end_pts: np.ndarray
) -> tuple[float, float]:
    """Where ``point`` (a hand, a foot) is along a tube's axis, the line from its opening's
    centroid to its far end's: ``(along, off)``, ``along`` the share of the way from the
    opening (0) to the end (1; below 0 before the opening, above 1 past the end) and ``off``
    its distance from that line (m).

    A hand that has crossed an armhole and goes down the sleeve's length but 8 cm off its
    axis is beside the sleeve, or pressing its wall, not in it: the dressed fraction shows
    this only once the arm is out again.
    """
    a = opening_pts.mean(axis=0)
    axis = end_pts.mean(axis=0) - a
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        return 0.0, float(np.linalg.norm(point - a))
    u = axis / length
    d = np.asarray(point, dtype=float) - a
    along = float(d @ u)
    return along / length, float(np.linalg.norm(d - along * u))


def tool_speeds(times: np.ndarray, tool_positions: np.ndarray) -> np.ndarray:
    dt = np.diff(times)
    d = np.linalg.norm(np.diff(tool_positions, axis=0), axis=1)
    return d / np.maximum(dt, 1e-9)


# -- the run summary ------------------------------------------------------------------------
def _joint_points(actor, q: np.ndarray, names) -> np.ndarray:
    """World positions of joints ``names``: ``actor`` is a planning actor or a bare human
    model (whose pose carries its own root)."""
    T = actor.fk(q) if hasattr(actor, "fk") else actor.tree.fk(q)
    return np.array([T[actor.tree.index(n), :3, 3] for n in names])


def _effector_centre(actor, q: np.ndarray, eff) -> tuple[np.ndarray, np.ndarray]:
    T = actor.fk(q) if hasattr(actor, "fk") else actor.tree.fk(q)
    return T[eff.link, :3, :3] @ np.asarray(eff.center) + T[eff.link, :3, 3], T


def effector_inside(actor, q: np.ndarray, eff, distal_joint: str, frame, tube) -> bool:
    """Whether ``tube``'s triangles surround the centre of end effector ``eff`` (a hand or
    foot of ``actor`` at pose ``q``), across the line from ``distal_joint`` to it."""
    centre, T = _effector_centre(actor, q, eff)
    axis = centre - T[actor.tree.index(distal_joint), :3, 3]
    return bool(surrounded(centre[None], axis[None], frame, tube)[0])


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
        if region not in garment.regions and opening in garment.features and "arm" in limb:
            ok = _armhole_limb(out, limb, human, garment, frame_q, frames, chain)
            dressed_limbs.append(ok)
            continue
        if region not in garment.regions or end not in garment.features:
            continue
        tube = tube_faces(garment.faces, garment.regions[region])
        limb_pts = [_joint_points(human, q, chain) for q in frame_q]  # per frame, once
        hist = [dressed_fraction(lp, f, tube) for lp, f in zip(limb_pts, frames, strict=True)]
        final = frames[-1]
        pts = limb_pts[-1]
        distal, proximal = pts[0], pts[-1]
        opening_pts = final[garment.features[opening].vertices]
        end_pts = final[garment.features[end].vertices]
        axis = (distal - pts[1]) / max(np.linalg.norm(distal - pts[1]), 1e-9)
        end_beyond = float((end_pts.mean(axis=0) - distal) @ axis)
        end_from_proximal = end_along_limb(pts, end_pts)
        frac = hist[-1]
        as_cut = models.limbs_as_cut.get(limb)  # legs only (MEASURED_AS_CUT)
        covered = 0.0
        cut_hist = None
        if as_cut is not None:
            span = tuple(as_cut["span"])
            # A leg is judged by this share, so its history is the one to plot (the whole
            # leg's share of shorts worn as cut is about a quarter).
            cut_hist = [
                dressed_fraction(lp, f, tube, span=span)
                for lp, f in zip(limb_pts, frames, strict=True)
            ]
            covered = cut_hist[-1]
        ok = limb_dressed(frac, end_beyond, end_from_proximal, as_cut, covered)
        out["limbs"][limb] = {
            "dressed_fraction": round(frac, 3),
            "max_dressed_fraction": round(max(hist), 3),
            "opening_to_proximal_joint_m": round(loop_near(opening_pts, proximal), 3),
            "end_beyond_distal_joint_m": round(end_beyond, 3),
            "dressed": ok,
        }
        if as_cut is not None:
            out["limbs"][limb]["cut_covered_fraction"] = round(covered, 3)
            out["limbs"][limb]["end_from_proximal_joint_m"] = round(end_from_proximal, 3)
            out["limbs"][limb]["as_cut"] = as_cut
        out["history"][limb] = np.round(hist, 3).tolist()
        if cut_hist is not None:
            out["history"][f"{limb}_cut_covered"] = np.round(cut_hist, 3).tolist()
            out["limbs"][limb]["max_cut_covered_fraction"] = round(max(cut_hist), 3)
        if LIMB_EFFECTORS[limb] in getattr(human, "effectors", {}):
            # Whether the hand (foot) itself is in its tube: an Align can cross an opening
            # with the hand outside the sleeve (docs/resolution.md), which the fraction
            # (wrist to shoulder) shows only later, if at all.
            eff = human.effector(LIMB_EFFECTORS[limb])
            inside = [
                effector_inside(human, q, eff, chain[0], f, tube)
                for q, f in zip(frame_q, frames, strict=True)
            ]
            out["history"][f"{limb}_effector_inside"] = inside
            out["limbs"][limb]["effector_inside_share"] = round(float(np.mean(inside)), 3)
            # ... and where it is along its tube's axis, and how far off it
            opening_ids = garment.features[opening].vertices
            end_ids = garment.features[end].vertices
            along_off = np.array(
                [
                    tube_axis_position(_effector_centre(human, q, eff)[0], f[opening_ids], f[end_ids])
                    for q, f in zip(frame_q, frames, strict=True)
                ]
            )  # fmt: skip
            out["history"][f"{limb}_effector_along"] = np.round(along_off[:, 0], 3).tolist()
            out["history"][f"{limb}_effector_off_axis_m"] = np.round(along_off[:, 1], 4).tolist()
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


def _armhole_limb(out: dict, limb: str, human, garment, frame_q, frames, chain) -> bool:
    """An arm of a sleeveless garment: how much of it is through its armhole
    (:func:`through_fraction`) over the run, and whether it ends dressed (past the
    threshold, the armhole at the shoulder)."""
    loop_ids = garment.features[LIMBS[limb][1]].vertices
    root = f"{chain[0][0]}_clavicle_elevation"  # the clavicle's root, inside the trunk
    hist = []
    for q, f in zip(frame_q, frames, strict=True):
        pts = _joint_points(human, q, (*chain, root))
        hist.append(through_fraction(pts[:-1], f[loop_ids], beyond=pts[-1]))
    shoulder = _joint_points(human, frame_q[-1], chain)[-1]
    near = loop_near(frames[-1][loop_ids], shoulder)
    ok = bool(hist[-1] >= DRESSED_THRESHOLD and near <= ARMHOLE_AT_SHOULDER_M)
    out["limbs"][limb] = {
        "dressed_fraction": round(hist[-1], 3),
        "max_dressed_fraction": round(max(hist), 3),
        "opening_to_proximal_joint_m": round(near, 3),
        "measure": "through the armhole",
        "dressed": ok,
    }
    out["history"][limb] = np.round(hist, 3).tolist()
    return ok


# The person's bodies an assistant's clearance is measured against.
HEAD_BODIES = ("head", "neck")


def head_clearance(
    assistant_centers: np.ndarray,
    assistant_radii: np.ndarray,
    head_centers: np.ndarray,
    head_radii: np.ndarray,
) -> np.ndarray:
    """Per frame, the gap between the assistant's collision surface and the head's (m).

    Args:
        assistant_centers: (F, A, 3) the assistant's collision spheres, frame by frame.
        assistant_radii: (A,) their radii.
        head_centers: (F, H, 3) the person's head and neck spheres, frame by frame.
        head_radii: (H,) their radii.

    Returns:
        (F,) the smallest surface-to-surface distance; negative where they overlap (by
        that much): a robot parked where the person's head then goes.
    """
    d = np.linalg.norm(assistant_centers[:, :, None] - head_centers[:, None], axis=3)
    gap = d - assistant_radii[None, :, None] - head_radii[None, None, :]
    return gap.reshape(len(gap), -1).min(axis=1)


def _assistant_metrics(ctx, traj: dict, human_frame_q) -> dict:
    a = ctx.actors["assistant"]
    h = ctx.actors["human"]
    q = np.array(traj["assistant"]["positions"])
    t = np.array(traj["assistant"]["times"])
    hq = np.array(traj["human"]["positions"])
    # A robot: every grip point of its tool (a hanger's clamps too); a helper: its left hand.
    names = list(a.effectors) if a.is_robot else [next(iter(a.effectors))]
    head = np.array([h.effector_position("head", qi) for qi in hq])
    speeds, gaps = [np.zeros(1)], []
    for name in names:
        pos = np.array([a.effector_position(name, qi) for qi in q])
        n = min(len(pos), len(head))
        gaps.append(np.linalg.norm(pos[:n] - head[:n], axis=1))
        if len(t) > 1:
            speeds.append(tool_speeds(t, pos))
    speeds, gap = np.concatenate(speeds), np.concatenate(gaps)
    n = min(len(q), len(hq))
    head = np.isin(np.array(h.tree.bodies)[h.tree.sphere_link], HEAD_BODIES)
    clearance = head_clearance(
        np.array([a.tree.sphere_centers(a.fk(qi)) for qi in q[:n]]),
        a.tree.sphere_radius,
        np.array([h.tree.sphere_centers(h.fk(qi))[head] for qi in hq[:n]]),
        h.tree.sphere_radius[head],
    )
    return {
        "effector": ", ".join(names),
        "peak_tool_speed_mps": round(float(speeds.max()), 4),
        # from a grip point to the head's effector point (its centre)
        "closest_to_head_m": round(float(gap.min()), 4),
        # from the assistant's whole collision surface to the head's and neck's
        "head_clearance_m": round(float(clearance.min()), 4),
    }


def write_plots(folder: Path, metrics: dict) -> None:
    """``progress.png``: dressed fraction per limb (with a strip below zero where its hand
    or foot is inside the tube), how far each hand or foot is off its tube's axis, and the
    largest edge strain over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hist = metrics.get("history", {})
    if not hist.get("times"):
        return
    off_axis = [limb for limb in LIMBS if f"{limb}_effector_off_axis_m" in hist]
    rows = 3 if off_axis else 2
    fig, axes = plt.subplots(rows, 1, figsize=(7, 2.5 * rows), sharex=True)
    ax1, ax2 = axes[0], axes[-1]
    t = hist["times"]
    for limb in LIMBS:
        if limb in hist:
            cut = hist.get(f"{limb}_cut_covered")  # a leg: judged against its cut
            label = limb.replace("_", " ") + (" (of what its tube covers as cut)" if cut else "")
            (line,) = ax1.plot(t, cut or hist[limb], label=label)
            inside = hist.get(f"{limb}_effector_inside")
            if inside:  # a strip under the axis: where the hand (foot) is in its tube
                y = -0.04 - 0.03 * (list(LIMBS).index(limb) % 4)
                ax1.fill_between(
                    t, y - 0.012, y + 0.012, where=inside, color=line.get_color(),
                    step="mid", lw=0, alpha=0.8,
                )  # fmt: skip
    ax1.axhline(DRESSED_THRESHOLD, color="grey", ls="--", lw=0.8, label="dressed threshold")
    if any(k.endswith("_effector_inside") for k in hist):
        ax1.plot([], [], color="grey", lw=5, label="below 0: hand / foot inside its tube")
    ax1.set_ylabel("dressed fraction")
    ax1.set_ylim(-0.14, 1.02)
    ax1.legend(loc="upper left", fontsize=8)
    ax1.set_title(f"{metrics['scenario']}: {metrics['triangles']} triangles")
    if off_axis:  # how far each hand (foot) is from its tube's axis
        for limb in off_axis:  # drawn where it is along the tube, not before or past it
            off = np.array(hist[f"{limb}_effector_off_axis_m"], dtype=float)
            along = np.array(hist.get(f"{limb}_effector_along", np.zeros(len(off))), dtype=float)
            off[(along < -0.25) | (along > 1.25)] = np.nan
            axes[1].plot(t, off, label=limb.replace("_", " "))
        axes[1].set_ylabel("hand / foot off its\ntube's axis, along it (m)")
        axes[1].set_ylim(bottom=0.0)
        axes[1].legend(loc="upper left", fontsize=8)
    ax2.plot(t, hist.get("max_edge_strain", []), color="tab:red")
    ax2.set_ylabel("largest edge strain")
    ax2.set_xlabel("simulated time (s)")
    fig.tight_layout()
    tmp = folder / ".progress.png.tmp.png"
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(folder / "progress.png")
