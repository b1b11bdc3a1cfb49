"""``clutch analyze BAG [BAG ...] [--plots DIR] [--json] [--summary FILE]``: report of graph-run bags.

Reads only the bag (:func:`clutch_analysis.bag.analyze_bag`; no simulation, no ROS
needed) and prints, per engagement: slip time, dissipated energy (eq. 4), peak heat flux
per contact pair, peak interface temperature of the plant's truth and of the observer,
the observer's error, speed tracking error, lock-up jerk and missed control deadlines;
then the faults the nodes reported on ``diagnostics``.  ``--plots DIR`` draws the
paper's figures from the bag (:func:`clutch_analysis.figures.write_figures`: Figs. 6-14
and 16-19) plus the observer against the truth; ``--summary FILE`` writes one Markdown
table of every bag given (the README's main job).  A truncated or corrupt bag: one line
on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from clutch_plant.config import ConfigError

__all__ = ["add_parser", "run", "print_report", "observer_figure"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("analyze", help="per-engagement report and figures from a graph run's bag",
                              description="Analyze a rosbag2 written by `clutch run` (reads only the bag).")
    p.add_argument("bag", metavar="BAG", nargs="+", help="rosbag2 directory (or its .mcap file); several: one report each")
    p.add_argument("--plots", metavar="DIR", default=None,
                   help="write the paper's figures into DIR (DIR/<scenario>/ for several bags)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--summary", metavar="FILE", default=None,
                   help="also write a Markdown table (per engagement: slip time, energy, interface "
                        "peak truth vs observer) of all the bags to FILE")
    return p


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
    import numpy as np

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


def _bag_dir(b) -> Path:
    b = Path(b)
    return b.parent if b.is_file() and b.suffix == ".mcap" else b


def run(args) -> int:
    from clutch_analysis.bag import analyze_bag

    reports = []
    for b in args.bag:
        bag = _bag_dir(b)
        report = analyze_bag(bag)
        if args.plots:
            out = Path(args.plots)
            if len(args.bag) > 1:
                out = out / (report["scenario"] or bag.name)
            _figures(bag, out, report)
        reports.append(report)
    if args.json:
        print(json.dumps(reports[0] if len(reports) == 1 else reports, indent=2))
    else:
        for r in reports:
            print_report(r)
            if "figures" in r:
                print(f"wrote {len(r['figures'])} figures to {Path(r['figures'][0]).parent}/")
    if args.summary:
        text = summary_markdown(reports)
        try:
            Path(args.summary).write_text(text)
        except OSError as exc:
            raise ConfigError(f"{args.summary}: --summary: cannot write ({exc.strerror})") from None
        if not args.json:
            print(text, end="")
    return 0


def _figures(bag: Path, out: Path, report: dict) -> None:
    """The paper's figures from the bag's series, plus the observer against the truth."""
    from clutch_analysis.bag import read_bag
    from clutch_analysis.figures import write_figures

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: --plots: cannot create ({exc.strerror})") from None
    series = read_bag(bag).series
    valid = series["engagement"] >= 0
    series = {k: v[valid] for k, v in series.items()}
    paths = write_figures(series, out, report["scenario"] or "")
    paths.append(observer_figure(series, out / "observer.png", f"{report['scenario']} - observer vs truth"))
    report["figures"] = [str(p) for p in paths]
