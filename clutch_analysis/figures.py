"""Paper-like figures from time series (matplotlib, Agg backend; no computation here).

* :func:`speeds_figure`  - engine, clutch and sliding angular speed (paper Figs. 6, 9, 12),
  with the controller's references (dashed) when the series has them
* :func:`torque_figure`  - clutch torque, with capacity and engine torque (Figs. 7, 10, 13)
* :func:`heat_figure`    - thermal power Q = T_fc omega_sl and heat flux per contact pair
  (Figs. 8, 11, 14)
* :func:`temperature_figure` - interface (solid) and cushion-side (dashed) temperatures
  over repeated engagements (Figs. 16, 18, 19), when present

``series`` is a mapping of 1-D arrays with the keys of
:data:`clutch_sim.simulator.SERIES_KEYS` (``t_s``, ``omega_engine_rad_s``, ...).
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
    """Speeds (top) and, when the series has references, the tracking errors (bottom panel).

    The references are drawn in black on top of the measured speeds (they coincide where
    the tracking is good), so the lower panel shows how far apart they are.
    """
    s = _select(series, engagement)
    plt = _plt()
    refs = [(key, meas, ls, label) for key, meas, ls, label in (
        ("omega_engine_ref_rad_s", "omega_engine_rad_s", "--", "engine reference"),
        ("omega_clutch_ref_rad_s", "omega_clutch_rad_s", "-.", "clutch reference"))
        if key in s and np.any(np.isfinite(s[key]))]
    if refs:
        fig, (ax, axe) = plt.subplots(2, 1, figsize=(7, 5.2), sharex=True,
                                      gridspec_kw={"height_ratios": [3, 1.2]})
    else:
        fig, ax = plt.subplots(figsize=(7, 4))
        axe = None
    t = s["t_s"] - s["t_s"][0]
    ax.plot(t, s["omega_engine_rad_s"], color="C0", lw=2.0, label="engine $\\omega_e$")
    ax.plot(t, s["omega_clutch_rad_s"], color="C1", lw=2.0, label="clutch $\\omega_c$")
    ax.plot(t, s["omega_engine_rad_s"] - s["omega_clutch_rad_s"], color="C2", ls=":", lw=1.8,
            label="sliding $\\omega_{sl} = \\omega_e - \\omega_c$")
    for key, meas, ls, label in refs:
        ax.plot(t, s[key], color="k", ls=ls, lw=1.0, zorder=3, label=label)
        axe.plot(t, s[meas] - s[key], color="C0" if "engine" in key else "C1", ls=ls, lw=1.0,
                 label=label.replace("reference", "speed - reference"))
    ax.set_ylabel("angular speed [rad/s]")
    ax.set_title(title or "Angular speeds")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if axe is not None:
        axe.set_ylabel("error [rad/s]")
        axe.grid(True, alpha=0.3)
        axe.legend(fontsize=7)
        axe.set_xlabel("time [s]")
    else:
        ax.set_xlabel("time [s]")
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
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, [l1[0] + " = $T_{fc}\\,\\omega_{sl}$ (eq. 4)", l2[0] + " = Q / 2 / A"], fontsize=8)
    return _finish(fig, path)


def temperature_figure(series, path, title=""):
    """Interface (solid) and cushion side (dashed) at the three radii, colour = radius."""
    s = {k: np.asarray(v) for k, v in series.items()}
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.4))
    t = s["t_s"]
    for kind, ls, lw, what in (("interface", "-", 1.6, "interface"), ("cushion", (0, (4, 2)), 1.4, "cushion side")):
        for i, r in enumerate(("inner", "mean", "outer")):
            if f"{kind}_{r}_k" in s:
                # later radii drawn thinner, so coinciding curves (cushion inner ~ outer) stay visible
                ax.plot(t, s[f"{kind}_{r}_k"], color=f"C{i}", ls=ls, lw=lw + 1.0 - 0.5 * i,
                        label=f"{what}, {r} radius")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("temperature [K]")
    ax.set_title(title or "Temperatures over repeated engagements")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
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
