"""Paper-like figures from time series (matplotlib, Agg backend; no computation here).

* :func:`speeds_figure`  - engine, clutch and sliding angular speed (paper Figs. 6, 9, 12),
  with the controller's references (dashed) when the series has them
* :func:`torque_figure`  - clutch torque, with capacity and engine torque (Figs. 7, 10, 13)
* :func:`heat_figure`    - thermal power Q = T_fc omega_sl and heat flux per contact pair
  (Figs. 8, 11, 14)
* :func:`temperature_figure` - interface (solid) and cushion-side (dashed) temperatures
  over repeated engagements (Figs. 16, 18, 19), when present

``series`` is a mapping of 1-D arrays with the keys of
:data:`clutch_plant.simulator.SERIES_KEYS` (``t_s``, ``omega_engine_rad_s``, ...).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["speeds_figure", "torque_figure", "heat_figure", "temperature_figure", "write_figures"]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _select(series, engagement):
    if engagement is None or "engagement" not in series:
        return {k: np.asarray(v) for k, v in series.items()}
    m = np.asarray(series["engagement"]) == engagement
    return {k: np.asarray(v)[m] for k, v in series.items()}


def _finish(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return Path(path)


def speeds_figure(series, path, title="", engagement=0):
    s = _select(series, engagement)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    t = s["t_s"] - s["t_s"][0]
    ax.plot(t, s["omega_engine_rad_s"], label="engine $\\omega_e$")
    ax.plot(t, s["omega_clutch_rad_s"], label="clutch $\\omega_c$")
    ax.plot(t, s["omega_engine_rad_s"] - s["omega_clutch_rad_s"], "--", label="sliding $\\omega_{sl}$")
    for key, color, label in (("omega_engine_ref_rad_s", "C0", "engine reference"),
                              ("omega_clutch_ref_rad_s", "C1", "clutch reference")):
        if key in s and np.any(np.isfinite(s[key])):
            ax.plot(t, s[key], color=color, ls=(0, (2, 2)), lw=0.9, alpha=0.8, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("angular speed [rad/s]")
    ax.set_title(title or "Angular speeds")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _finish(fig, path)


def torque_figure(series, path, title="", engagement=0):
    s = _select(series, engagement)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    t = s["t_s"] - s["t_s"][0]
    ax.plot(t, s["clutch_torque_nm"], label="clutch torque $T_{fc}$")
    if "engine_torque_nm" in s:
        ax.plot(t, s["engine_torque_nm"], alpha=0.7, label="engine torque $T_e$")
    if "clutch_capacity_nm" in s:
        ax.plot(t, s["clutch_capacity_nm"], ":", label="capacity, eq. (3)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [N m]")
    ax.set_title(title or "Clutch torque")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _finish(fig, path)


def heat_figure(series, path, title="", engagement=0):
    s = _select(series, engagement)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    t = s["t_s"] - s["t_s"][0]
    ax.plot(t, s["heat_power_w"] / 1e3, color="C3", label="thermal power Q")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("thermal power [kW]", color="C3")
    ax2 = ax.twinx()
    ax2.plot(t, s["heat_flux_w_m2"] / 1e3, color="C0", ls="--", label="heat flux per contact pair")
    ax2.set_ylabel("heat flux per contact pair [kW/m$^2$]", color="C0")
    ax.set_title(title or "Thermal power and heat flux")
    ax.grid(True, alpha=0.3)
    return _finish(fig, path)


def temperature_figure(series, path, title=""):
    s = {k: np.asarray(v) for k, v in series.items()}
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    t = s["t_s"]
    for i, r in enumerate(("inner", "mean", "outer")):
        if f"interface_{r}_k" in s:
            ax.plot(t, s[f"interface_{r}_k"], color=f"C{i}", label=f"interface, {r} radius")
        if f"cushion_{r}_k" in s:
            ax.plot(t, s[f"cushion_{r}_k"], color=f"C{i}", ls="--", label=f"cushion side, {r} radius")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("temperature [K]")
    ax.set_title(title or "Temperatures over repeated engagements")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _finish(fig, path)


def write_figures(series, out_dir, name="") -> list[Path]:
    """All figures of one run into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    label = f"{name} - " if name else ""
    paths = [
        speeds_figure(series, out / "speeds.png", f"{label}angular speeds (engagement 1)"),
        torque_figure(series, out / "clutch_torque.png", f"{label}clutch torque (engagement 1)"),
        heat_figure(series, out / "heat.png", f"{label}thermal power and heat flux (engagement 1)"),
    ]
    if "interface_mean_k" in series:
        paths.append(temperature_figure(series, out / "temperatures.png", f"{label}temperatures"))
    return paths
