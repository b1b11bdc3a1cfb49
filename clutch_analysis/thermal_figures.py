"""Figures like the paper's 16-19 (temperatures vs time) and 17 (field). matplotlib Agg.

Computation lives in the models; this module only draws arrays it is given.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from clutch_analysis.figures import temperature_figure
from clutch_thermal.fe import OUTPUT_NAMES
from clutch_core.geometry import uniform_pressure_mean_radius_m

__all__ = ["plot_temperatures", "plot_field"]



def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_temperatures(t_s: np.ndarray, temps_k: np.ndarray, path: str | Path, title: str = "") -> Path:
    """Interface (solid) and cushion side (dashed) vs time at Ri, Rm, Re; ``temps_k`` (n, 6)
    in ``fe.OUTPUT_NAMES`` order.  Drawn by :func:`clutch_analysis.figures.temperature_figure`
    (one figure style for ``clutch simulate`` and ``clutch thermal``)."""

    series = {"t_s": np.asarray(t_s, float)}
    series.update({name: np.asarray(temps_k)[:, j] for j, name in enumerate(OUTPUT_NAMES)})
    return temperature_figure(series, Path(path), title)


def _radii_mm(r_facing_mm):
    """Inner, mean (uniform-pressure R_m) and outer radius of the facing [mm]."""
    ri, re = float(r_facing_mm.min()), float(r_facing_mm.max())
    return ri, uniform_pressure_mean_radius_m(ri, re), re


def plot_field(field: dict, path: str | Path, title: str = "") -> Path:
    """Temperature field of facing and plate (``model.field()``), r and z in mm.

    Dotted white lines mark Ri, Rm, Re, the radii of the interface/cushion outputs."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    vals = np.concatenate([field["facing"][2], field["plate"][2]])
    vmin, vmax = float(vals.min()), float(vals.max())
    for body in ("facing", "plate"):
        p, t, T = field[body]
        tri = np.vstack([t[[0, 1, 2]].T, t[[0, 2, 3]].T])
        pc = ax.tripcolor(p[0] * 1e3, p[1] * 1e3, tri, T, shading="gouraud", vmin=vmin, vmax=vmax, cmap="inferno")
    fig.colorbar(pc, ax=ax, label="temperature [K]", shrink=0.7)
    zf = field["facing"][0][1] * 1e3
    zp = field["plate"][0][1] * 1e3
    rf = field["facing"][0][0] * 1e3
    for r in _radii_mm(rf):                      # Ri, Rm, Re: where the outputs are taken
        ax.axvline(r, color="w", lw=0.6, ls=":", alpha=0.8)
    ax.text(rf.min() + 0.5, zf.min() + 0.4, "facing (disc mid-plane at bottom)", fontsize=7, color="w")
    rp = field["plate"][0][0] * 1e3
    top = rp[zp >= zp.max() - 1e-9]             # label inside the thickest zone of the plate
    ax.text(0.5 * (top.min() + top.max()), 0.5 * zp.max(), "pressure plate", fontsize=7, color="k",
            ha="center", va="center")
    ax.set_xlabel("r [mm]")
    ax.set_aspect(2.0)                           # z drawn 2x: the 3.5 mm facing stays readable
    ax.set_ylabel("z [mm, drawn 2x] (friction surface z = 0)")
    ax.set_title(title or f"t = {field.get('t_s', 0.0):.1f} s")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
