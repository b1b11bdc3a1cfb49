"""Benchmark: batch simulation speed of the plant with the baseline controller.

1. ``launch1`` x 5 (42.25 s simulated), baseline controller, lumped thermal model:
   wall time and real-time factor (target >= 200x on the 2-core machine).  The same with
   the FE model of ``clutch_thermal`` when available, for information.
2. Peer measured in the same run: the slipping-phase ODE of the plant (engine, clutch
   disc, wheels, drive-shaft twist; eq. (3) friction) integrated by
   ``scipy.integrate.solve_ivp`` (RK45 and LSODA, rtol 1e-6) versus the plant's own
   fixed-step integrator (``Plant.step_replay``, 5 ms) on the same inputs: wall times,
   their ratio and the difference of the final speeds.

3. The shipped manoeuvres (baseline controller, FE thermal model, x 5): slip time, energy,
   peak power and flux of the first engagement, interface peak of the first and the last,
   the interface rise per slip.

Run: ``.venv/bin/python bench/bench_plant.py [--write-docs]``.  Prints figures (with
``--write-docs`` also to ``docs/figures/bench_plant.md``); asserts nothing.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from clutch_plant import clutch_model as cm  # noqa: E402
from clutch_plant.lumped_thermal import LumpedThermalModel  # noqa: E402
from clutch_plant.plant import Plant  # noqa: E402
from clutch_plant.scenario import load_scenario, scenario_plant_params  # noqa: E402
from clutch_sim.simulator import simulate  # noqa: E402
from clutch_tcu.controllers import make_controller  # noqa: E402
from clutch_core.interface import ClutchTemps  # noqa: E402
from clutch_analysis.metrics import engagement_metrics  # noqa: E402
from clutch_sim.factory import make_thermal  # noqa: E402

import docs_figures  # noqa: E402  (bench/docs_figures.py)


def best_of(fn, n=3):
    best, out = math.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_batch():
    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)

    def run(thermal):
        return simulate(sc, pp, make_controller("baseline", sc, pp), thermal, 5, temps="truth")

    wall, res = best_of(lambda: run(LumpedThermalModel(pp, pp.sim.control_period_s)))
    sim_s = float(res.series["t_s"][-1])
    print(f"launch1 x5, baseline + lumped thermal: {sim_s:.2f} s simulated in {wall:.3f} s "
          f"-> real-time factor {sim_s / wall:.0f}x (target >= 200x)")
    print(f"  energy per engagement {engagement_metrics(res.series)[0]['energy_j'] / 1e3:.2f} kJ, "
          f"plant sub-steps {int(round(sim_s / pp.sim.substep_s))}, "
          f"{wall / (sim_s / pp.sim.substep_s) * 1e6:.1f} us per sub-step incl. controller")
    wall_fe, _ = best_of(lambda: run(make_thermal("full", pp)[0]), n=1)
    print(f"launch1 x5, baseline + FE thermal (clutch_thermal 'full'): {wall_fe:.3f} s "
          f"-> real-time factor {sim_s / wall_fe:.0f}x")
    return sim_s / wall


def shipped_scenarios(n: int = 5):
    """Per-engagement figures of the shipped manoeuvres: baseline controller, FE thermal model."""
    print(f"\nshipped scenarios, baseline controller, FE thermal model, x {n} (clutch simulate SCENARIO "
          f"--controller baseline -n {n}):")
    print("| scenario | slip [s] | energy [kJ] | peak power [kW] / flux per pair [W/m2] "
          "| interface peak, cycle 1 -> last [K] | rise per slip [K] |")
    print("|---|---|---|---|---|---|")
    for name in ("launch1", "launch2", "launch_upshift"):
        sc = load_scenario(name)
        pp = scenario_plant_params(sc)
        res = simulate(sc, pp, make_controller("baseline", sc, pp), make_thermal("full", pp)[0], n, temps="truth")
        e = engagement_metrics(res.series)
        first, last = e[0], e[-1]
        rises = [m["interface_rise_k"] for m in e]
        print(f"| {name} | {first['slip_time_s']:.2f} | {first['energy_j'] / 1e3:.1f} "
              f"| {first['peak_power_w'] / 1e3:.1f} / {first['peak_heat_flux_w_m2']:.2g} "
              f"| {first['interface_peak_k']:.1f} -> {last['interface_peak_k']:.1f} "
              f"| {min(rises):.1f}-{max(rises):.1f} |")


def slip_ode(pp, y_of_t, te, temps):
    """Right-hand side of the slipping, geared plant (same equations as clutch_plant.plant)."""
    m = cm.model_for(pp)
    e, d, v = pp.engine, pp.driveline, pp.vehicle
    je = e.inertia_kg_m2
    j1 = d.disc_inertia_kg_m2 + d.gearbox_input_inertia_kg_m2
    r = v.tyre_radius_m
    j2 = v.mass_kg * r * r + v.wheel_inertia_kg_m2
    i = pp.gear_ratio(1)
    k, c = d.shaft_stiffness_nm_rad, d.shaft_damping_nm_s_rad
    mg, crr, eps = v.mass_kg * v.gravity_m_s2, v.rolling_coeff, v.rolling_speed_eps_m_s
    aero = 0.5 * v.air_density_kg_m3 * v.drag_area_m2

    def rhs(t, x):
        we, wc, ww, th = x
        s = we - wc
        tf = math.copysign(m.capacity(y_of_t(t), temps.cushion_temp_k, temps.facing_temp_k, s), s)
        ts = k * th + c * (wc / i - ww)
        vv = ww * r
        tr = (mg * crr * math.tanh(vv / eps) + aero * vv * abs(vv)) * r
        return [(te - tf) / je, (tf - ts / i) / j1, (ts - tr) / j2, wc / i - ww]
    return rhs


def bench_peer():
    pp = scenario_plant_params(load_scenario("launch1"))
    temps = ClutchTemps(330.0, 310.0)
    te, t_end = 105.0, 2.5
    y0 = cm.touch_point_actuator_m(temps.cushion_temp_k, pp)
    y1 = cm.actuator_position_for_torque_m(100.0, temps.cushion_temp_k, temps.facing_temp_k, 100.0, pp)

    def y_of_t(t):
        return y0 + (y1 - y0) * min(1.0, t / 0.5)

    w0 = 250.0
    dt = pp.sim.substep_s
    n = int(round(t_end / dt))

    def run_plant():
        plant = Plant(pp)
        plant.reset(engine_speed_rad_s=w0)
        for k in range(n):
            plant.step_replay(y_of_t((k + 1) * dt), te, 1, temps, dt)
        return np.array([plant.we, plant.wc, plant.ww])

    rhs = slip_ode(pp, y_of_t, te, temps)
    x0 = [w0, 0.0, 0.0, 0.0]
    wall_p, xp = best_of(run_plant)
    print(f"slipping-phase ODE, {t_end} s, same inputs:")
    print(f"  plant fixed step {dt * 1e3:.0f} ms (implicit midpoint): {wall_p * 1e3:.1f} ms")
    for method in ("RK45", "LSODA"):
        wall_i, sol = best_of(lambda: solve_ivp(rhs, (0.0, t_end), x0, method=method,
                                                rtol=1e-6, atol=1e-6))
        xi = sol.y[:3, -1]
        print(f"  scipy solve_ivp {method:5s} rtol 1e-6: {wall_i * 1e3:.1f} ms, {sol.nfev} f-evals; "
              f"plant is {wall_i / wall_p:.1f}x faster; final speeds differ by "
              f"{np.max(np.abs(xp - xi)):.3f} rad/s (plant {xp.round(2)}, scipy {xi.round(2)})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engagements", type=int, default=5, help="load cycles of the shipped-scenario table")
    docs_figures.add_argument(ap)
    args = ap.parse_args(argv)
    with docs_figures.recorded("bench_plant", args.write_docs):
        bench_batch()
        bench_peer()
        shipped_scenarios(args.engagements)
    return 0


if __name__ == "__main__":
    sys.exit(main())
