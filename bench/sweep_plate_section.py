"""Pressure-plate section sweep and identification against the paper's headline figures (issue #3).

    .venv/bin/python bench/sweep_plate_section.py [--identify] [--out results/plate_section]

The paper (sec. 5.1) gives no drawing of its pressure-plate section, only "a reduced thickness
in the internal zone".  Its figures fix, with the plant's own heat, how much of each slip's
rise must stay in the plate until the next slip.  This script

* replays the plant's launch 1, launch 2 and launch + up-shift heat flux (baseline controller,
  full FE closed loop, 5 engagements; ``bench_thermal.plant_fluxes``) open loop into the full FE
  model for a list of sections and prints, per section, the rise per slip at Ri / Rm / Re,
  the peaks after five engagements, launch 2 and the ring mass (markdown table,
  docs/thermal.md "Plate section");
* with ``--identify``, searches the three-zone section (zone thicknesses, zone edges, overhangs;
  the configured section is in the initial population) that maximises the smallest margin to the paper's bands (scipy differential evolution, seeded,
  ~13 min on 2 cores): launch 1 rises 30-35 K and peaks 430-450 K at Ri and Rm; launch 2 rises
  30-40 K there and ends hotter; the outer radius >= 10 K cooler; the up-shift cycle >= 15 K
  cooler.  The margins are printed for every row.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_thermal import per_cycle_rise, plant_fluxes  # noqa: E402
from clutch_cli.thermal import run_flux  # noqa: E402
from clutch_thermal.fe import FullThermalModel  # noqa: E402
from clutch_thermal.geometry import build_geometry  # noqa: E402
from clutch_plant.params import facing_radii, load_plant_params
from clutch_thermal.params import load_thermal_params  # noqa: E402

N_ENG = 5
MARGIN_NAMES = ("L1 rise >= 30", "L1 rise <= 35", "L1 peak >= 430", "L1 peak <= 450", "L2 rise >= 30",
                "L2 rise <= 40", "L2 hotter by 2", "Re 10 K cooler", "up-shift 15 K cooler")


def section_params(base, edges, thick_m, inner_overhang_m, outer_overhang_m):
    plate = dc.replace(base.plate, zone_edges_fraction=tuple(float(e) for e in edges),
                       zone_thickness_m=tuple(float(t) for t in thick_m),
                       inner_overhang_m=float(inner_overhang_m), outer_overhang_m=float(outer_overhang_m))
    return dc.replace(base, plate=plate)


def ring_mass_kg(p, radii) -> float:
    g = build_geometry(p, radii)
    b = np.concatenate([[g.plate_inner_m], g.plate_zone_edges_m, [g.plate_outer_m]])
    return float(p.plate.material.density_kg_m3 * np.pi * np.sum((b[1:] ** 2 - b[:-1] ** 2) * g.plate_zone_thickness_m))


def evaluate(p, radii, fluxes):
    """Rises per slip (engagement x [Ri, Rm, Re]) and interface peaks per manoeuvre."""
    m = FullThermalModel(p, radii, p.dt_s)
    out = {}
    for name, d in fluxes.items():
        y = run_flux(m, d["q"])
        rises = np.column_stack([per_cycle_rise(y, N_ENG, j) for j in range(3)])
        out[name] = (rises, y[:, :3].max(axis=0))
    return out


def margins(out) -> np.ndarray:
    r1, p1 = out["launch1"]
    r2, p2 = out["launch2"]
    _, p3 = out["launch_upshift"]
    return np.array([r1[:, :2].min() - 30.0, 35.0 - r1[:, :2].max(), p1[:2].min() - 430.0, 450.0 - p1[:2].max(),
                     r2[:, :2].min() - 30.0, 40.0 - r2[:, :2].max(), (p2[:2] - p1[:2]).min() - 2.0,
                     p1[:2].min() - 10.0 - p1[2], p1[:2].min() - 15.0 - p3[:2].max()])


def row(label, p, radii, out) -> str:
    r1, p1 = out["launch1"]
    r2, p2 = out["launch2"]
    m = margins(out)
    rng = lambda a: f"{a.min():.1f}-{a.max():.1f}"  # noqa: E731
    return (f"| {label} | {rng(r1[:, 0])} / {rng(r1[:, 1])} / {rng(r1[:, 2])} | {p1[0]:.1f} / {p1[1]:.1f} / {p1[2]:.1f} | "
            f"{rng(r2[:, 0])} / {rng(r2[:, 1])} | {p2[0]:.1f} / {p2[1]:.1f} | {ring_mass_kg(p, radii):.2f} | "
            f"{m.min():+.2f} ({MARGIN_NAMES[int(np.argmin(m))]}) |")


def label_of(p) -> str:
    pp = p.plate
    t = "/".join(f"{v * 1e3:.3g}" for v in pp.zone_thickness_m)
    e = "/".join(f"{v:.3g}" for v in pp.zone_edges_fraction)
    return f"{t} mm @ {e}, overhangs {pp.inner_overhang_m * 1e3:.3g}/{pp.outer_overhang_m * 1e3:.3g} mm"


SECTIONS = [  # (edges, thicknesses [mm], inner overhang [mm], outer overhang [mm], note)
    ((0.30, 0.60), (5, 8, 12), 3, 6, "production-like"),
    ((0.35, 0.60), (3, 7, 12), 3, 6, "previous config (session 3)"),
    ((0.5,), (5, 5), 3, 6, "uniform 5 mm"),
    ((0.5,), (6, 6), 3, 6, "uniform 6 mm"),
    ((0.5,), (7, 7), 3, 6, "uniform 7 mm"),
    ((0.5,), (6, 6), 2, 2, "uniform 6 mm, 2 mm overhangs"),
]


def _unpack(v):
    t1, t2, t3, e1, w2, oi, oo = v
    return (e1, min(e1 + w2, 0.97)), (t1 * 1e-3, t2 * 1e-3, t3 * 1e-3), oi * 1e-3, oo * 1e-3


class _Objective:
    """Minus the smallest margin (then 0.1 x the next one); a module-level class so that the
    worker processes of differential evolution can unpickle it."""

    def __init__(self, base, radii, fluxes):
        self.base, self.radii, self.fluxes = base, radii, fluxes

    def __call__(self, v):
        try:
            m = np.sort(margins(evaluate(section_params(self.base, *_unpack(v)), self.radii, self.fluxes)))
        except Exception:   # a section the mesher rejects (ValueError) or whose outputs skfem cannot locate
            return 1e6
        return -(m[0] + 0.1 * m[1])


def identify(base, radii, fluxes, seed=4, maxiter=30):
    from scipy.optimize import differential_evolution

    bounds = [(2.5, 8), (3.5, 10), (5, 16), (0.1, 0.8), (0.05, 0.8), (1.5, 6), (1.5, 8)]
    pp = base.plate
    e, t = pp.zone_edges_fraction, pp.zone_thickness_m
    x0 = None
    if len(t) == 3:   # the configured section joins the initial population (clipped to the bounds)
        x0 = np.clip([t[0] * 1e3, t[1] * 1e3, t[2] * 1e3, e[0], e[1] - e[0],
                      pp.inner_overhang_m * 1e3, pp.outer_overhang_m * 1e3], *np.array(bounds).T)
    fl = {k: {"q": np.asarray(d["q"])} for k, d in fluxes.items()}
    res = differential_evolution(_Objective(base, radii, fl), bounds, maxiter=maxiter, popsize=8, seed=seed,
                                 workers=2, updating="deferred", polish=False, tol=1e-8, x0=x0)
    return section_params(base, *_unpack(res.x)), res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--identify", action="store_true", help="run the section identification (~13 min on 2 cores)")
    ap.add_argument("--out", default="results/plate_section")
    a = ap.parse_args(argv)
    base = load_thermal_params()
    radii = facing_radii(load_plant_params())
    fluxes = plant_fluxes(base.dt_s, N_ENG)
    print("| section | L1 rise Ri / Rm / Re [K] | L1 peak Ri / Rm / Re [K] | L2 rise Ri / Rm [K] | L2 peak Ri / Rm [K] | ring [kg] | smallest margin [K] |")
    print("|---|---|---|---|---|---|---|")
    rows = []
    todo = [(section_params(base, e, np.array(t) * 1e-3, oi * 1e-3, oo * 1e-3), note) for e, t, oi, oo, note in SECTIONS]
    todo.append((base, "**config**"))
    for p, note in todo:
        out = evaluate(p, radii, fluxes)
        line = row(f"{label_of(p)} ({note})", p, radii, out)
        rows.append(line)
        print(line, flush=True)
    result = {"rows": rows}
    if a.identify:
        p, res = identify(base, radii, fluxes)
        out = evaluate(p, radii, fluxes)
        line = row(f"{label_of(p)} (identified)", p, radii, out)
        print(line)
        print("margins:", dict(zip(MARGIN_NAMES, np.round(margins(out), 2).tolist())))
        result.update(identified=line, x=res.x.tolist(), evaluations=int(res.nfev))
    outdir = Path(a.out)
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / "plate_section.json").write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
