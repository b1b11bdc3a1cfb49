"""Figures like the paper's 16-19 (temperatures vs time) and 17 (field). matplotlib Agg.

Computation lives in the models; this module only draws arrays it is given.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_temperatures", "plot_field"]

_RADII = ("inner", "mean", "outer")


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_temperatures(t_s: np.ndarray, temps_k: np.ndarray, path: str | Path, title: str = "") -> Path:
    """Interface (solid) and cushion side (dashed) vs time at Ri, Rm, Re; ``temps_k`` (n, 6)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, name in enumerate(_RADII):
        line, = ax.plot(t_s, temps_k[:, j], "-", label=f"interface {name}")
        ax.plot(t_s, temps_k[:, 3 + j], "--", color=line.get_color(), label=f"cushion side {name}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("temperature [K]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_field(field: dict, path: str | Path, title: str = "") -> Path:
    """Temperature field of facing and plate (``model.field()``), r and z in mm."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    vals = np.concatenate([field["facing"][2], field["plate"][2]])
    vmin, vmax = float(vals.min()), float(vals.max())
    for body in ("facing", "plate"):
        p, t, T = field[body]
        tri = np.vstack([t[[0, 1, 2]].T, t[[0, 2, 3]].T])
        pc = ax.tripcolor(p[0] * 1e3, p[1] * 1e3, tri, T, shading="gouraud", vmin=vmin, vmax=vmax, cmap="inferno")
    fig.colorbar(pc, ax=ax, label="temperature [K]")
    ax.set_xlabel("r [mm]")
    ax.set_ylabel("z [mm] (friction surface z = 0)")
    ax.set_aspect("equal")
    ax.set_title(title or f"t = {field.get('t_s', 0.0):.1f} s")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
