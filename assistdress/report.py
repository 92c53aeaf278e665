"""Small text reports for people: the run summary table."""

from __future__ import annotations


def summary_table(m: dict) -> str:
    """A short table of a run's metrics (``metrics.json``)."""
    rows = [
        ("scenario", m["scenario"]),
        ("status", m["status"] + (f" ({m['reason']})" if m.get("reason") else "")),
        ("triangles", m["triangles"]),
        (
            "simulated",
            f"{m['simulated_s']:.2f} s in {m['steps']} steps of {m['time_step_s']:.5f} s",
        ),
        (
            "wall time",
            f"{m['wall_s']:.1f} s (cloth {m['cloth_sim_s']:.1f} s, control {m['control_s']:.1f} s, "
            f"render {m['render_s']:.1f} s)",
        ),
        ("cloth step", f"{m['ms_per_step']:.1f} ms"),
        ("control / cloth", f"{100 * m['control_share_of_sim']:.1f}%"),
        ("actions", f"{m['actions']} ({m['actions_failed']} failed)"),
    ]
    for limb, d in m.get("limbs", {}).items():
        cut = (
            f" ({100 * d['cut_covered_fraction']:.0f}% of what the tube covers as cut)"
            if "cut_covered_fraction" in d
            else ""
        )
        rows.append(
            (
                limb,
                f"{100 * d['dressed_fraction']:.0f}% "
                f"{d.get('measure', 'in')}{cut} "
                f"({'dressed' if d['dressed'] else 'not dressed'}), "
                f"opening {d['opening_to_proximal_joint_m']:.2f} m from the joint"
                + (
                    f", {'hand' if 'arm' in limb else 'foot'} in the tube "
                    f"{100 * d['effector_inside_share']:.0f}% of the run"
                    if "effector_inside_share" in d
                    else ""
                ),
            )
        )
    if "all_limbs_dressed" in m:
        rows.append(("all limbs dressed", "yes" if m["all_limbs_dressed"] else "no"))
    if "collar_behind_neck" in m:
        rows.append(("collar behind neck", "yes" if m["collar_behind_neck"] else "no"))
    if "waistband" in m:
        w = m["waistband"]
        rows.append(
            (
                "waistband",
                f"{'at the waist' if w['at_waist'] else 'not at the waist'} "
                f"({'around' if w['around_trunk'] else 'not around'} the trunk, "
                f"{w['height_above_waist_m']:+.2f} m from the waist)",
            )
        )
    if "max_edge_strain" in m:
        rows.append(("largest edge strain", f"{100 * m['max_edge_strain']:.1f}%"))
    fp = m.get("final_penetration", {})
    if fp:
        rows.append(
            (
                "cloth inside body",
                f"max {1000 * fp['max_m']:.1f} mm, {100 * fp['fraction_over_5mm']:.2f}% of vertices > 5 mm",
            )
        )
    if "assistant" in m:
        a = m["assistant"]
        rows.append(
            (
                "assistant",
                f"peak {a['effector']} speed {a['peak_tool_speed_mps']:.2f} m/s, "
                f"closest to head {a['closest_to_head_m']:.2f} m (grip point to its centre)",
            )
        )
        rows.append(
            (
                "head clearance",
                _head_clearance(a.get("head_clearance_m")),
            )
        )
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"  {k:<{width}}  {v}" for k, v in rows)


def _head_clearance(gap: float | None) -> str:
    if gap is None:
        return "not measured"
    if gap < 0:
        return f"OVERLAP: the assistant {100 * -gap:.1f} cm inside the head or neck"
    return f"{100 * gap:.1f} cm between the assistant and the head or neck"


def timeline(m: dict, actions: list[dict], every_s: float = 1.0) -> str:
    """What happened when, from a run's ``metrics.json`` and ``actions.json``: each limb's
    dressed fraction, whether its hand (foot) is inside the tube, how far along the tube
    it is and how far off its axis, every ``every_s`` seconds; then the actions in order.
    """
    if every_s <= 0:
        raise ValueError(f"every_s must be > 0, got {every_s}")
    h = m.get("history", {})
    times = h.get("times", [])
    limbs = list(m.get("limbs", {}))
    cols = ("", "_effector_inside", "_effector_along", "_effector_off_axis_m")
    lines = []
    if times and limbs:
        heads = []
        for limb in limbs:
            end = "hand" if "arm" in limb else "foot"
            heads.append(
                f"{limb[:14]:<14} " + " ".join(f"{n:>6}" for n in ("in%", end, "along", "off_cm"))
            )
        lines.append("   time_s " + " | ".join(heads))
        nxt = times[0]
        for i, t in enumerate(times):
            if t + 1e-9 < nxt and i != len(times) - 1:
                continue
            nxt = t + every_s
            cells = []
            for limb in limbs:
                vals = [_cell(h.get(limb + key), i, key) for key in cols]
                cells.append(f"{'':<14} " + " ".join(f"{v:>6}" for v in vals))
            lines.append(f"  {t:7.2f} " + " | ".join(cells))
    for a in actions:
        why = f": {a['reason']}" if a.get("reason") else ""
        lines.append(
            f"  {a['index']:3d} {a['start_time_s']:7.2f}-{a['end_time_s']:7.2f} s  "
            f"{a['status']:<8} {a['description']}{why}"
        )
    return "\n".join(lines)


def _cell(series, i: int, key: str) -> str:
    if series is None or i >= len(series) or series[i] is None:
        return "-"
    v = series[i]
    if key == "":
        return f"{100 * v:.0f}"
    if key == "_effector_inside":
        return "in" if v else "out"
    if key == "_effector_off_axis_m":
        return f"{100 * v:.1f}"
    return f"{v:.2f}"
