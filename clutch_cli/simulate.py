"""``clutch simulate SCENARIO``: batch simulation in-process (no DDS).

Writes into ``--out DIR`` (default ``results/<scenario>``): ``timeseries.csv`` (one row
per control period, columns :data:`clutch_sim.simulator.SERIES_KEYS`), figures like
the paper's Figures 6-14 (and 16 when temperatures are modelled) and ``summary.json``;
prints the summary (``--json``: as JSON on stdout).

Everything is validated and simulated before anything is written; outputs go to a
temporary directory next to DIR and are then moved in (one ``os.replace`` per file),
so a failed run leaves DIR as it was.  Bad input raises
:class:`~clutch_core.config.ConfigError` (one line, exit code 2 from ``clutch``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from clutch_analysis.figures import write_figures
from clutch_analysis.metrics import run_summary
from clutch_core.config import ConfigError
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_sim.factory import DEFAULT_CONTROLLER, THERMAL_KINDS
from clutch_sim.run import run_closed_loop
from clutch_sim.simulator import DEFAULT_TEMPS, SERIES_KEYS, TEMPS_KINDS

__all__ = ["add_parser", "run", "run_summary", "write_csv"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("simulate", help="batch-simulate a manoeuvre (no ROS)",
                              description="Simulate SCENARIO closed loop, N load cycles.")
    p.add_argument("scenario", metavar="SCENARIO",
                   help="shipped name (launch1, launch2, launch_upshift) or path to a scenario YAML")
    p.add_argument("--engagements", "-n", type=int, default=None,
                   help="number of load cycles (default: the scenario's load_cycles, 5 as the paper's section 5)")
    p.add_argument("--out", default=None, help="output directory (default results/<scenario>)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--controller", default=DEFAULT_CONTROLLER,
                   help=f"controller name (default {DEFAULT_CONTROLLER}; baseline = PI comparator)")
    p.add_argument("--thermal", default=None, choices=THERMAL_KINDS,
                   help="truth thermal model (default: full, the FE model)")
    p.add_argument("--temps", default=DEFAULT_TEMPS, choices=TEMPS_KINDS,
                   help=f"temperatures the controller sees (default {DEFAULT_TEMPS}: the thermal observer's "
                        "estimate, as in the ROS graph; truth: the truth thermal model's)")
    return p


def write_csv(series, path) -> None:
    keys = [k for k in SERIES_KEYS if k in series]
    cols = np.column_stack([np.asarray(series[k], dtype=float) for k in keys])
    np.savetxt(path, cols, delimiter=",", header=",".join(keys), comments="", fmt="%.9g")


def _print_table(summary) -> None:
    print(f"{summary['scenario']}: {summary['n_engagements']} engagement(s), controller "
          f"{summary['controller']}, thermal {summary['thermal']}, "
          f"{summary['simulated_s']:.2f} s simulated in {summary['wall_s']:.2f} s")
    # jerk [m/s^3] (all lock-ups), trk_rms [rad/s] speed tracking, p99_ms controller step time
    hdr = f"{'#':>2} {'slip_s':>7} {'energy_kJ':>9} {'peakQ_kW':>8} {'peak_q_kW/m2':>12} {'min_we':>7} {'jerk':>6} {'T_if_K':>7} {'T_cs_K':>7} {'trk_rms':>7} {'p99_ms':>6}"
    print(hdr)
    f = lambda v, fmt: ("-" if v is None else format(v, fmt))  # noqa: E731
    for e in summary["engagements"]:
        print(f"{e['engagement'] + 1:>2} {f(e['slip_time_s'], '7.2f')} {e['energy_j'] / 1e3:9.2f} "
              f"{e['peak_power_w'] / 1e3:8.2f} {e['peak_heat_flux_w_m2'] / 1e3:12.1f} "
              f"{e['min_engine_speed_rad_s']:7.1f} {f(e['lockup_jerk_m_s3'], '6.2f')} "
              f"{f(e.get('interface_peak_k'), '7.1f')} {f(e.get('cushion_peak_k'), '7.1f')} "
              f"{f(e.get('tracking_rms_rad_s'), '7.2f')} {f(e.get('mpc_solve_p99_ms'), '6.2f')}")


def _write_outputs(out: Path, series, summary, name) -> list[Path]:
    out = out.resolve()
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: --out: cannot create ({exc.strerror})") from None
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: --out: exists and is not a directory")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=parent))
    try:
        write_csv(series, tmp / "timeseries.csv")
        write_figures(series, tmp, name)
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if not out.exists():
            os.replace(tmp, out)
        else:
            for f in sorted(tmp.iterdir()):
                os.replace(f, out / f.name)
            tmp.rmdir()
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return sorted(out.iterdir())


def run(args) -> int:
    scenario = load_scenario(args.scenario)
    params = scenario_plant_params(scenario)
    outcome = run_closed_loop(scenario, params, args.engagements, controller=args.controller,
                              thermal=args.thermal, temps=args.temps)
    summary = run_summary(scenario.name, outcome)
    result = outcome.result
    out = Path(args.out) if args.out else Path("results") / scenario.name
    _write_outputs(out, result.series, summary, scenario.name)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_table(summary)
        print(f"wrote {out}/ (timeseries.csv, summary.json, *.png)")
    return 0
