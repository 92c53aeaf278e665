"""Play reports as a text table, JSON and a plot (commanded vs measured, tracking error)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from hw.play import PlayReport


def format_table(report: PlayReport) -> str:
    """A plain-text table of the report."""
    lines = []
    status = "completed" if report.completed else f"STOPPED: {report.stop_reason.kind}"
    lines.append(f"robot {report.robot} at {report.rate_hz:g} Hz: {status}")
    if report.stop_reason is not None:
        lines.append(f"  reason: {report.stop_reason.detail}")
    if report.stop is not None:
        lat = report.stop_latency_s or 0.0
        lines.append(
            f"  stop: {report.stop.method}, confirmed={report.stop.confirmed}, "
            f"{lat * 1e3:.1f} ms after the failed check; {report.stop.detail}"
        )
    lines.append(
        f"  samples sent {report.samples_sent}/{report.samples_planned} "
        f"in {report.elapsed_s:.2f} s; period {report.period_mean_s * 1e3:.3f} ms, "
        f"jitter {report.period_jitter_s * 1e3:.3f} ms, late cycles {report.late_cycles}"
    )
    width = max(len(n) for n in report.joint_names)
    lines.append(f"  {'joint'.ljust(width)}  max err (mrad)  rms err (mrad)")
    for name, mx, rms in zip(
        report.joint_names, report.tracking_max_rad, report.tracking_rms_rad, strict=True
    ):
        lines.append(f"  {name.ljust(width)}  {mx * 1e3:14.2f}  {rms * 1e3:14.2f}")
    if report.margins is not None:
        m = report.margins
        parts = [
            f"position {m.position:.0%}",
            f"velocity {m.velocity:.0%}",
            f"acceleration {m.acceleration:.0%}",
            f"jerk {m.jerk:.0%}",
        ]
        if m.tool_speed is not None:
            parts.append(f"tool speed {m.tool_speed:.0%} ({m.peak_tool_speed_m_s:.3f} m/s)")
        if m.keep_out_clearance_m is not None:
            parts.append(f"keep-out clearance {m.keep_out_clearance_m:.3f} m")
        lines.append("  limits used: " + ", ".join(parts))
    return "\n".join(lines)


def write_report(report: PlayReport, out_dir: str | os.PathLike, extra: dict | None = None) -> dict:
    """Write ``report.json`` and ``tracking.png`` into ``out_dir``.

    Returns:
        Paths written, as ``{"json": ..., "plot": ...}``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = report.as_dict()
    if extra:
        data.update(extra)
    json_path = out / "report.json"
    tmp = json_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, json_path)
    plot_path = out / "tracking.png"
    _plot(report, plot_path)
    return {"json": str(json_path), "plot": str(plot_path)}


def _plot(report: PlayReport, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = report.log_t
    fig, (ax_q, ax_e) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, name in enumerate(report.joint_names):
        c = colors[j % len(colors)]
        ax_q.plot(t, report.log_commanded[:, j], color=c, lw=1.2, label=f"{name} commanded")
        ax_q.plot(t, report.log_measured[:, j], color=c, lw=1.0, ls="--")
        ax_e.plot(
            t,
            np.abs(report.log_commanded[:, j] - report.log_measured[:, j]) * 1e3,
            color=c,
            lw=1.0,
            label=name,
        )
    ax_q.set_ylabel("joint angle (rad)\nsolid: commanded, dashed: measured")
    ax_e.set_ylabel("|tracking error| (mrad)")
    ax_e.set_xlabel("time (s)")
    ax_e.legend(fontsize=7, ncol=3)
    title = f"{report.robot}: " + (
        "completed" if report.completed else f"stopped ({report.stop_reason.kind})"
    )
    ax_q.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
