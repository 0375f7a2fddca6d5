"""The antenna measurement's figures (matplotlib, Agg): the samples on the (theta, phi) plane
coloured by their position sigma against the requirement, and theta against sample with psi."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_theta_phi(values, in_view, position_sigma, requirement: float = 0.01, k: float = 2.0):
    """The samples at (theta cos phi, theta sin phi) in degrees (the pattern's plane seen from
    above the AUT), coloured by ``k`` x the position sigma over ``requirement``."""
    th, ph = np.degrees(np.asarray(values["theta"])), np.asarray(values["phi"])
    ratio = k * np.asarray(position_sigma) / requirement
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    sc = ax.scatter(th * np.cos(ph), th * np.sin(ph), c=np.clip(ratio, 0, 2), cmap="RdYlGn_r", vmin=0, vmax=2,
                    s=4, marker="o")
    out = ~np.asarray(in_view, bool)
    if out.any():
        ax.scatter(th[out] * np.cos(ph[out]), th[out] * np.sin(ph[out]), s=14, facecolors="none", edgecolors="k",
                   linewidths=0.4, label="no landmarks in view (dead-reckoned)")
        ax.legend(loc="upper right", fontsize=8)
    for r in (15, 30, 45, 60):
        a = np.linspace(0, 2 * np.pi, 200)
        ax.plot(r * np.cos(a), r * np.sin(a), color="0.85", lw=0.6, zorder=0)
    cb = fig.colorbar(sc, ax=ax)
    cb.set_label(f"{k:g} sigma / {100 * requirement:g} cm (position)")
    ax.set_aspect("equal")
    ax.set_xlabel("theta cos(phi) [deg]  (AUT x)")
    ax.set_ylabel("theta sin(phi) [deg]  (AUT y)")
    ax.set_title("samples on the (theta, phi) plane")
    return fig


def plot_cuts(values, in_view):
    """theta (degrees) against sample index, psi (degrees) on the second axis."""
    n = len(values["theta"])
    i = np.arange(n)
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.plot(i, np.degrees(values["theta"]), color="tab:blue", lw=1, label="theta")
    ax.set_xlabel("sample")
    ax.set_ylabel("theta [deg]", color="tab:blue")
    ax2 = ax.twinx()
    ax2.plot(i, np.degrees(values["psi"]), color="tab:orange", lw=1, label="psi")
    ax2.set_ylabel("psi [deg]", color="tab:orange")
    out = ~np.asarray(in_view, bool)
    if out.any():
        ax.fill_between(i, 0, 1, where=out, color="0.9", transform=ax.get_xaxis_transform(), zorder=0)
    ax.set_title("theta and the polarisation angle psi along the samples (grey: no landmarks in view)")
    return fig
