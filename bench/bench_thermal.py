"""Thermal benchmark (issue #3): convergence study, full vs ROM cost and error, paper figures.

    .venv/bin/python bench/bench_thermal.py [--out results/bench_thermal] [--synthetic]

Heat input: the plant's own manoeuvres (clutch_sim.simulator.simulate with the baseline
controller and the full FE model closed loop, 5 engagements); the recorded per-pair flux is
then replayed open loop into the full model and the ROM.  ``--synthetic`` uses the
development stand-in fluxes instead (clutch_thermal.flux.synthetic_launch).
Timing: min over repeats of the mean step time, full and ROM measured in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clutch_core import jit  # noqa: E402
from clutch_thermal import make_model  # noqa: E402
from clutch_cli.thermal import run_flux  # noqa: E402
from clutch_thermal.fe import FullThermalModel, assemble_contact_pair  # noqa: E402
from clutch_thermal.flux import repeat_cycle, synthetic_launch  # noqa: E402
from clutch_plant.params import facing_radii
from clutch_thermal.params import load_thermal_params  # noqa: E402
from clutch_thermal.rom import ReducedThermalModel  # noqa: E402
from clutch_plant.params import load_plant_params  # noqa: E402
import docs_figures  # noqa: E402  (bench/docs_figures.py)

MANOEUVRES = ("launch1", "launch2", "launch_upshift")


def plant_fluxes(dt, n_eng):
    from clutch_plant.scenario import load_scenario, scenario_plant_params
    from clutch_sim.simulator import simulate
    from clutch_tcu.controllers import make_controller
    out = {}
    for name in MANOEUVRES:
        try:
            sc = load_scenario(name)
        except Exception as exc:  # scenario not shipped yet
            print(f"  {name}: not available ({exc})")
            continue
        pp = scenario_plant_params(sc)
        th = make_model("full", facing_radii(pp), dt_s=dt)
        ctrl = make_controller("baseline", sc, pp)
        t0 = time.perf_counter()
        res = simulate(sc, pp, ctrl, th, n_eng)
        s = res.series
        q = np.asarray(s["heat_flux_w_m2"])  # per control period (10 ms) = thermal dt
        eng = np.asarray(s["engagement"])
        e_j = [float(np.sum(q[eng == k]) * dt * pp.clutch.area_m2 * pp.clutch.n_pairs) for k in range(n_eng)]
        print(f"  {name}: simulated {len(q) * dt:.1f} s in {time.perf_counter() - t0:.1f} s, "
              f"heat per engagement (both pairs) {np.mean(e_j) / 1e3:.1f} kJ")
        out[name] = dict(q=q, energy_j=e_j, closed_loop=np.column_stack([s[k] for k in (
            "interface_inner_k", "interface_mean_k", "interface_outer_k",
            "cushion_inner_k", "cushion_mean_k", "cushion_outer_k")]), cycle_s=sc.cycle_s)
    return out


def synthetic_fluxes(dt, n_eng, area):
    spec = {"launch1": (17.5e3, 3.45, 0.3, 5.0), "launch2": (22e3, 2.7, 0.5, 5.0), "launch_upshift": (12e3, 2.0, 0.3, 6.0)}
    return {k: dict(q=repeat_cycle(synthetic_launch(e, area, s, r, g, dt), n_eng), energy_j=[2 * e] * n_eng,
                    cycle_s=s + g) for k, (e, s, r, g) in spec.items()}


def per_cycle_rise(y, n_eng, column=1):
    """Max minus start of each of the ``n_eng`` equal cycles of output ``column`` (1: Rm)."""
    n = len(y) // n_eng
    rises = []
    for k in range(n_eng):
        seg = y[k * n:(k + 1) * n, column]
        rises.append(float(seg.max() - seg[0]))
    return rises


def timed(model, q, repeats=3):
    best = np.inf
    for _ in range(repeats):
        model.reset()
        t0 = time.perf_counter()
        for v in q:
            model.step(v)
        best = min(best, (time.perf_counter() - t0) / len(q))
    return best


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results/bench_thermal")
    ap.add_argument("--synthetic", action="store_true")
    ap.add_argument("--engagements", type=int, default=5)
    docs_figures.add_argument(ap)
    a = ap.parse_args(argv)
    with docs_figures.recorded("bench_thermal", a.write_docs):
        return _bench(a)


def _bench(a) -> int:
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    p = load_thermal_params()
    dt = p.dt_s
    radii = facing_radii(load_plant_params())
    print(f"facing radii {radii.inner_m} / {radii.outer_m} m (plant), dt {dt} s")
    fl = synthetic_fluxes(dt, a.engagements, radii.area_m2) if a.synthetic else plant_fluxes(dt, a.engagements)
    report = {"dt_s": dt, "source": "synthetic" if a.synthetic else "plant", "manoeuvres": {}}

    # -- convergence study on launch 1 -----------------------------------------------------
    q1 = fl["launch1"]["q"]
    fine_mesh = dc.replace(p, mesh=dc.replace(p.mesh, radial_size_m=0.0005, first_layer_m=2e-5, growth_ratio=1.1, max_layer_m=3e-4))
    ref = run_flux(FullThermalModel(fine_mesh, radii, dt), q1)
    conv = []
    print("mesh study (launch 1 x5, vs a fine mesh, same dt):")
    for refine in (0.5, 0.75, 1.0, 1.5, 2.0):
        m = FullThermalModel(p, radii, dt, refine=refine)
        err = float(np.abs(run_flux(m, q1) - ref).max())
        us = timed(m, q1, 1) * 1e6
        conv.append({"refine": refine, "dofs": m.sys.n, "max_err_k": err, "step_us": us})
        print(f"  refine {refine:4}: {m.sys.n:5d} dofs, max err {err:.3f} K, {us:.0f} us/step")
    print("time-step study (launch 1 x5, nominal mesh, vs dt/8; flux = step means of the 10 ms record):")
    tconv = []
    base = FullThermalModel(p, radii, dt / 8)
    refy = run_flux(base, np.repeat(q1, 8))[7::8]
    for f in (1, 2, 4):
        m = FullThermalModel(p, radii, dt * f)
        qq = q1[: len(q1) // f * f].reshape(-1, f).mean(axis=1)
        y = run_flux(m, qq)
        err = float(np.abs(y - refy[f - 1::f][: len(y)]).max())
        tconv.append({"dt_s": dt * f, "max_err_k": err})
        print(f"  dt {dt * f:.3f} s: max err {err:.4f} K")
    report["mesh_study"], report["time_study"] = conv, tconv

    # -- full vs ROM ------------------------------------------------------------------------
    sys_ = assemble_contact_pair(p, radii)
    full = FullThermalModel(p, radii, dt, system=sys_)
    t0 = time.perf_counter()
    rom = ReducedThermalModel.build(p, radii, dt, system=sys_)
    t_build = time.perf_counter() - t0
    pod = ReducedThermalModel.build(p, radii, dt, system=sys_, method="pod", training_flux_w_m2=q1)
    from clutch_analysis.thermal_figures import plot_field, plot_temperatures
    worst, worst_pod = 0.0, 0.0
    print(f"ROM: krylov({rom.info['krylov_order']}) + balanced truncation -> order {rom.order}, built in {t_build:.2f} s")
    for name, d in fl.items():
        q = d["q"]
        yf, yr, yp = run_flux(full, q), run_flux(rom, q), run_flux(pod, q)
        e, ep = float(np.abs(yf - yr).max()), float(np.abs(yf - yp).max())
        worst, worst_pod = max(worst, e), max(worst_pod, ep)
        rises = per_cycle_rise(yf, a.engagements)
        tt = np.arange(1, len(q) + 1) * dt
        plot_temperatures(tt, yf, out / f"{name}_temperatures.png", f"{name} x{a.engagements} (full FE, {report['source']} flux)")
        rec = {"energy_per_engagement_j": d["energy_j"], "rise_per_slip_k": rises,
               "interface_final_peak_k": float(yf[:, :3].max()), "cushion_peak_k": float(yf[:, 3:].max()),
               "peaks_k_inner_mean_outer": [float(yf[:, j].max()) for j in range(3)],
               "rom_max_err_k": e, "pod_max_err_k": ep}
        report["manoeuvres"][name] = rec
        print(f"  {name}: {np.mean(d['energy_j']) / 1e3:.1f} kJ/eng, rise per slip {np.round(rises, 1).tolist()} K, "
              f"peak {rec['interface_final_peak_k']:.1f} K (inner/mean/outer {np.round(rec['peaks_k_inner_mean_outer'], 1).tolist()}), "
              f"ROM err {e:.4f} K, POD(trained on launch1) err {ep:.4f} K")
    conj = FullThermalModel(p, radii, dt, interface_model="conjugate")
    for name, d in fl.items():
        yc = run_flux(conj, d["q"])
        report["manoeuvres"][name]["conjugate_peaks_k"] = [float(yc[:, j].max()) for j in range(6)]
        report["manoeuvres"][name]["charron_peaks_k"] = [float(v) for v in run_flux(full, d["q"]).max(axis=0)]
        print(f"  {name}: peaks charron {np.round(report['manoeuvres'][name]['charron_peaks_k'], 1).tolist()} K, "
              f"conjugate {np.round(report['manoeuvres'][name]['conjugate_peaks_k'], 1).tolist()} K (interface i/m/o, cushion i/m/o)")
    if "launch1" in fl:
        m = FullThermalModel(p, radii, dt)
        n25 = int(round(25.3 / dt))
        m.reset()
        for v in fl["launch1"]["q"][:n25]:
            m.step(v)
        plot_field(m.field(), out / "launch1_field_25p3s.png", "launch 1: temperature field at t = 25.3 s")
    # the ROM step's compiled mat-vec (rom.kernel: numba), when numba imports
    rom_nb = None
    if jit.numba_module() is not None:
        p_nb = dc.replace(p, rom=dc.replace(p.rom, kernel="numba"))
        rom_nb = ReducedThermalModel.build(p_nb, radii, dt, system=dc.replace(sys_, params=p_nb))
        rom_nb.step(0.0)
    # interleaved repeats (same machine load for all), min of each
    tfs, trs, tns = [], [], []
    for _ in range(5):
        tfs.append(timed(full, q1, 1))
        trs.append(timed(rom, q1, 1))
        if rom_nb is not None:
            tns.append(timed(rom_nb, q1, 1))
    tf, tr = min(tfs), min(trs)
    print(f"step cost repeats: full {np.round(np.array(tfs) * 1e6, 1).tolist()} us, ROM {np.round(np.array(trs) * 1e6, 2).tolist()} us")
    print(f"step cost: full {tf * 1e6:.1f} us ({sys_.n} dofs), ROM {tr * 1e6:.2f} us (order {rom.order}, kernel "
          f"{rom.kernel}), ratio {tf / tr:.1f}x")
    if rom_nb is not None:
        err_nb = float(np.abs(run_flux(rom_nb, q1) - run_flux(rom, q1)).max())
        print(f"ROM step, compiled mat-vec (rom.kernel numba): {min(tns) * 1e6:.2f} us, numpy / numba "
              f"{tr / min(tns):.2f}x; outputs differ by {err_nb:.1e} K")
    print(f"full launch 1 x{a.engagements}: {tf * len(q1):.3f} s wall for {len(q1) * dt:.1f} s simulated")
    print(f"ROM worst error over manoeuvres: {worst:.4f} K (POD: {worst_pod:.4f} K)")
    report.update(full_step_us=tf * 1e6, rom_step_us=tr * 1e6, ratio=tf / tr, rom_order=rom.order,
                  rom_worst_err_k=worst, pod_worst_err_k=worst_pod, dofs=sys_.n)
    (out / "bench_thermal.json").write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
