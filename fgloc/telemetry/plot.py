"""A figure of an imported autopilot log: attitude, velocity and heading against time, with
the gaps shaded and camera triggers marked.  The only telemetry module importing matplotlib."""
from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import numpy as np  # noqa: E402

from fgloc.atomic import write_bytes  # noqa: E402


def telemetry_figure(result) -> Figure:
    """Three panels for a :class:`~fgloc.telemetry.TelemetryImport`: roll/pitch/yaw (deg),
    NED velocity (m/s) and, when present, heading (deg); gaps longer than ``max_gap`` are
    shaded grey, camera triggers drawn as ticks along the top."""
    tel, rep = result.telemetry, result.report
    n_panels = 3 if tel.heading is not None else 2
    fig, axes = plt.subplots(n_panels, 1, figsize=(10, 2.6 * n_panels), sharex=True, constrained_layout=True)
    t = tel.t
    for name, col, c in zip(("roll", "pitch", "yaw"), tel.rpy.T, ("tab:red", "tab:green", "tab:blue")):
        axes[0].plot(t, np.rad2deg(col), ".", ms=2, color=c, label=name)
    axes[0].set_ylabel("attitude [deg]\n(FRD in NED)")
    axes[0].set_title(f"{Path(rep.path).name}: {rep.used['attitude']} + {rep.used['velocity']}, "
                      f"{rep.rows} rows, {rep.rate_hz:.1f} Hz")
    for name, col, c in zip(("vn", "ve", "vd"), tel.v_ned.T, ("tab:red", "tab:green", "tab:blue")):
        axes[1].plot(t, col, "-", lw=0.8, color=c, label=name)
    axes[1].set_ylabel("velocity NED [m/s]")
    if tel.heading is not None:
        axes[2].plot(t, np.rad2deg(tel.heading), ".", ms=2, color="black", label="heading")
        axes[2].set_ylabel("heading [deg]")
    for ax in axes:
        for a, b in rep.gaps:
            ax.axvspan(a, b, color="0.85", zorder=0)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=3)
    if rep.camera is not None and rep.camera.t is not None and len(rep.camera.t):
        axes[0].plot(rep.camera.t, np.full(len(rep.camera.t), 1.0), "|", color="tab:purple", ms=8,
                     transform=axes[0].get_xaxis_transform(), label="camera")
    axes[-1].set_xlabel("time on the autopilot clock [s]")
    return fig


def save_telemetry_figure(result, path) -> Path:
    """Write :func:`telemetry_figure` as a PNG atomically; returns the path."""
    fig = telemetry_figure(result)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return write_bytes(path, buf.getvalue())
