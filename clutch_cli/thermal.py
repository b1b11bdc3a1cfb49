"""``clutch thermal``: run the thermal model alone on a heat-flux history.

    clutch thermal --flux FILE.csv [--model full|rom] [--out DIR] [--json]

FILE has the columns ``time_s,heat_flux_w_m2`` (flux generated at the friction surface of
one contact pair, before partition).  Writes ``DIR/thermal.csv`` (``time_s`` and the six
ThermalState columns) and ``DIR/temperatures.png``, ``DIR/field_end.png``; ``--json``
prints the peaks.  Bad input: one line on stderr, exit code 2.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from clutch_core.config import ConfigError

from clutch_thermal.fe import OUTPUT_NAMES
from clutch_thermal.flux import read_flux_csv, step_means
from clutch_plant.params import facing_radii, load_plant_params
from clutch_thermal import make_model
from clutch_thermal.params import load_thermal_params
from clutch_analysis.thermal_figures import plot_field, plot_temperatures

__all__ = ["add_parser", "run", "run_flux"]


def add_parser(subparsers):
    p = subparsers.add_parser("thermal", help="run the thermal FE model / ROM on a heat-flux CSV",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--flux", required=True, help="CSV with columns time_s,heat_flux_w_m2")
    p.add_argument("--model", choices=("full", "rom"), default="full", help="FE model or its ROM")
    p.add_argument("--out", default="results/thermal", help="output directory (created)")
    p.add_argument("--json", action="store_true", help="print the peaks as JSON")
    p.add_argument("--config", default=None, help="thermal parameters (default config/thermal.yaml)")
    p.add_argument("--interface", choices=("charron", "conjugate"), default=None,
                   help="override interface.model of the config")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    return p


def run_flux(model, q_steps: np.ndarray) -> np.ndarray:
    """Step ``model`` through step-mean fluxes; (n, 6) outputs (order ``OUTPUT_NAMES``)."""
    model.reset()
    out = np.empty((len(q_steps), 6))
    for k, q in enumerate(q_steps):
        model.step(q)
        out[k] = model.outputs()
    return out


def _atomic_write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def run(args) -> int:
    t, q = read_flux_csv(args.flux)
    params = load_thermal_params(args.config)
    # the facing radii are the plant's (config/plant.yaml), the one definition
    model = make_model(args.model, facing_radii(load_plant_params()), params, interface_model=args.interface)
    t_end, q_steps = step_means(t, q, model.dt_s)
    if len(q_steps) == 0:
        raise ConfigError(f"{args.flux}: history shorter than one model step ({model.dt_s:g} s)")
    Y = run_flux(model, q_steps)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{out}: --out: cannot create output directory ({exc.strerror})") from None
    lines = ["time_s," + ",".join(OUTPUT_NAMES)]
    lines += [f"{tt:.6f}," + ",".join(f"{v:.6f}" for v in row) for tt, row in zip(t_end, Y)]
    _atomic_write(out / "thermal.csv", "\n".join(lines) + "\n")
    if not args.no_figures:
        plot_temperatures(t_end, Y, out / "temperatures.png", f"clutch thermal ({args.model}): {Path(args.flux).name}")
        plot_field(model.field(), out / "field_end.png")
    peaks = {name: float(Y[:, j].max()) for j, name in enumerate(OUTPUT_NAMES)}
    summary = {"model": args.model, "steps": int(len(q_steps)), "dt_s": model.dt_s,
               "interface_peak_k": max(peaks[n] for n in OUTPUT_NAMES[:3]),
               "cushion_peak_k": max(peaks[n] for n in OUTPUT_NAMES[3:]),
               "peaks_k": peaks, "csv": str(out / "thermal.csv")}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"thermal: {len(q_steps)} steps, interface peak {summary['interface_peak_k']:.2f} K, "
              f"cushion peak {summary['cushion_peak_k']:.2f} K -> {out / 'thermal.csv'}")
    return 0
