"""Reports of graph runs: the per-engagement table printed by ``clutch run`` / ``clutch analyze``,
the observer-vs-truth figure and the Markdown summary of several bags (``bags/summary.md``).

Input is the report dict of :func:`clutch_analysis.bag.analyze_bag`; units as its keys say.
"""

from __future__ import annotations

import json

import numpy as np
from pathlib import Path

__all__ = ["print_report", "observer_figure", "summary_markdown", "correction_curve_figure"]


def _f(v, fmt):
    return "-" if v is None else format(v, fmt)


def print_report(report: dict, as_json: bool = False) -> None:
    if as_json:
        print(json.dumps(report, indent=2))
        return
    print(f"{report['bag']}: {report['scenario']}, {report['mode']}, {report['steps']}/{report['steps_planned']} "
          f"control periods ({report['simulated_s']:.2f} s), truth thermal model {report['truth_thermal_model']}")
    print(f"{'#':>2} {'slip_s':>6} {'energy_kJ':>9} {'q_peak_kW/m2':>12} {'T_if_true_K':>11} {'T_if_obs_K':>10} "
          f"{'obs_err_K':>9} {'track_rad/s':>11} {'jerk_m/s3':>9} {'missed':>6}")
    for e in report["engagements"]:
        print(f"{e['engagement'] + 1:>2} {_f(e['slip_time_s'], '6.2f')} {_f(e['energy_j'] and e['energy_j'] / 1e3, '9.2f')} "
              f"{_f(e['peak_heat_flux_w_m2'] and e['peak_heat_flux_w_m2'] / 1e3, '12.1f')} "
              f"{_f(e['interface_peak_truth_k'], '11.1f')} {_f(e['interface_peak_est_k'], '10.1f')} "
              f"{_f(e['observer_error_max_k'], '9.2f')} {_f(e['tracking_rms_rad_s'], '11.2f')} "
              f"{_f(e['lockup_jerk_m_s3'], '9.2f')} {_f(e['missed_deadlines'], '6d')}")
    for f in report["faults"]:
        print(f"  {f['t_s']:8.2f} s {f['node']}: {f['level'].upper()}: {f['message']}")


def observer_figure(series, path, title=""):
    """Observer (ROM from the TCU's torque estimate) against the plant's FE truth."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(series["t_s"])
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, surf in enumerate(("interface", "cushion")):
        ax.plot(t, series[f"{surf}_mean_k"], color=f"C{i}", label=f"{surf}, mean radius: plant truth (FE)")
        ax.plot(t, series[f"est_{surf}_mean_k"], color=f"C{i}", ls="--", label=f"{surf}: observer (ROM)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("temperature [K]")
    ax.set_title(title or "Thermal observer vs truth")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def summary_markdown(reports) -> str:
    """Markdown table of several reports: per engagement slip time, energy, interface peaks."""
    lines = ["| scenario | # | slip time [s] | energy [kJ] | interface peak truth (FE) [K] | "
             "observer (ROM) [K] | observer max error [K] | missed deadlines |",
             "|---|---|---|---|---|---|---|---|"]
    for r in reports:
        for e in r["engagements"]:
            lines.append(f"| {r['scenario']} | {e['engagement'] + 1} | {_f(e['slip_time_s'], '.2f')} | "
                         f"{_f(e['energy_j'] and e['energy_j'] / 1e3, '.1f')} | {_f(e['interface_peak_truth_k'], '.1f')} | "
                         f"{_f(e['interface_peak_est_k'], '.1f')} | {_f(e['observer_error_max_k'], '.2f')} | "
                         f"{_f(e['missed_deadlines'], 'd')} |")
    return "\n".join(lines) + "\n"


def correction_curve_figure(curves: list[tuple[str, dict]], path) -> bool:
    """The fitted correction curves of ``clutch diagnose`` (``(cause name, curve dict)`` with
    ``temp_c``, ``value``, ``lo``, ``hi``, ``quantity``, ``unit``, ``level``), one panel each, the band
    shaded; returns False (nothing written) when there is no curve."""
    curves = [(n, c) for n, c in curves if c]
    if not curves:
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curves), figsize=(5.0 * len(curves), 3.6), squeeze=False)
    for ax, (name, c) in zip(axes[0], curves):
        t = np.asarray(c["temp_c"], float)
        ax.fill_between(t, c["lo"], c["hi"], color="tab:blue", alpha=0.25, lw=0,
                        label=f"{100 * c['level']:.0f} % band")
        ax.plot(t, c["value"], color="tab:blue", lw=1.5, label="fitted correction")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(f"{c['over'].replace('_', ' ')}erature [degC]")
        ax.set_ylabel(f"{c['quantity']} [{c['unit']}]", fontsize=7)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True
