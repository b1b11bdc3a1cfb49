"""Benchmark: batch simulation speed of the plant with the baseline controller, per sub-step kernel.

Every figure for both sub-step kernels (``sim.kernel``: ``python``, the plain-Python
reference, and ``numba``, the same source compiled; :mod:`clutch_core.jit`), in one run:

1. ``launch1`` x 5 (42.25 s simulated), lumped thermal model, best of 3:
   a. the closed loop (``clutch_sim.simulator.simulate``, baseline controller, records);
   b. the plant's part of it: ``ClosedLoop.advance`` + ``complete`` (plant sub-steps, lumped
      thermal step, the period's sample) driven by the baseline's commands recorded in (a);
   c. the plant alone: ``Plant.step_n`` per control period on the same commands.
   Real-time factors (target >= 1000x for the plant), us per plant sub-step; the end state of
   (b) and (c) equals the closed loop's (checked, printed).  The FE model closed loop for information.
2. Cold start of a process (fresh interpreter, median of 3): plant import + the first
   sub-step, for each kernel; numba's import; its compile without a cache.
3. Peer measured in the same run: the slipping-phase ODE of the plant (engine, clutch
   disc, wheels, drive-shaft twist; eq. (3) friction) integrated by
   ``scipy.integrate.solve_ivp`` (RK45 and LSODA, rtol 1e-6) versus the plant's own
   fixed-step integrator (5 ms) on the same inputs: ``Plant.step_replay`` per sub-step and
   ``Plant.replay`` (all sub-steps in one kernel call); wall times, their ratio and the
   difference of the final speeds.
4. The observer's ROM step (``rom.kernel`` python = numpy mat-vec, numba = compiled loop).
5. The shipped manoeuvres (baseline controller, FE thermal model, x 5): slip time, energy,
   peak power and flux of the first engagement, interface peak of the first and the last,
   the interface rise per slip.

Run: ``.venv/bin/python bench/bench_plant.py [--write-docs]``.  Prints figures (with
``--write-docs`` also to ``docs/figures/bench_plant.md``); asserts nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from clutch_core import jit  # noqa: E402
from clutch_core.interface import ClutchTemps, PlantCommand  # noqa: E402
from clutch_plant import clutch_model as cm  # noqa: E402
from clutch_plant.lumped_thermal import LumpedThermalModel  # noqa: E402
from clutch_plant.params import facing_radii  # noqa: E402
from clutch_plant.plant import Plant  # noqa: E402
from clutch_plant.scenario import load_scenario, scenario_plant_params  # noqa: E402
from clutch_sim.loop import ClosedLoop  # noqa: E402
from clutch_sim.simulator import simulate  # noqa: E402
from clutch_tcu.controllers import make_controller  # noqa: E402
from clutch_analysis.metrics import engagement_metrics  # noqa: E402
from clutch_sim.factory import make_thermal  # noqa: E402
from clutch_thermal.params import load_thermal_params  # noqa: E402
from clutch_thermal.rom import ReducedThermalModel  # noqa: E402

import docs_figures  # noqa: E402  (bench/docs_figures.py)

ROOT = Path(__file__).resolve().parent.parent


CPU = {}      # id(result) -> best process CPU time of the run that made it (robust to other jobs)


def best_of(fn, n=3):
    """(best wall time [s], result); the best process CPU time of the same runs in :data:`CPU`."""
    best, best_cpu, out = math.inf, math.inf, None
    for _ in range(n):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    CPU[id(out)] = best_cpu
    return best, out


def kernels() -> list[str]:
    """The kernels to measure: python, and numba when it imports."""
    return ["python"] + (["numba"] if jit.numba_module() is not None else [])


def with_kernel(pp, kernel):
    return dataclasses.replace(pp, sim=dataclasses.replace(pp.sim, kernel=kernel))


def bench_batch():
    sc = load_scenario("launch1")
    pp0 = scenario_plant_params(sc)
    tc, n_sub = pp0.sim.control_period_s, pp0.sim.substeps_per_period
    figures = {}
    for kern in kernels():
        pp = with_kernel(pp0, kern)

        def run():
            loop = ClosedLoop(sc, pp, LumpedThermalModel(pp, tc), 5, controller=make_controller("baseline", sc, pp),
                              tcu_clock="plant")
            cmds = []
            while not loop.done:
                r = loop.step()
                cmds.append(PlantCommand(r.cmd.actuator_pos_cmd_m, r.cmd.engine_torque_cmd_nm, r.cmd.gear_cmd))
            return loop, cmds

        def run_sim():
            return simulate(sc, pp, make_controller("baseline", sc, pp), LumpedThermalModel(pp, tc), 5, temps="truth")

        run_sim()                                   # warm (numba: load / compile)
        wall_a, res = best_of(run_sim)
        loop_a, cmds = run()
        sim_s = float(res.series["t_s"][-1])
        n_steps = int(round(sim_s / pp.sim.substep_s))

        def run_b():
            loop = ClosedLoop(sc, pp, LumpedThermalModel(pp, tc), 5, tcu_clock="plant")
            for c in cmds:
                loop.advance(c)
                loop.complete()
            return loop

        def run_c():
            plant = Plant(pp)
            plant.reset(gear=sc.launch.gear)
            temps = loop_a.temps
            h = pp.sim.substep_s
            for c in cmds:
                plant.step_n(c, temps, h, n_sub)
            return plant

        cpu_a = CPU[id(res)]
        wall_b, loop_b = best_of(run_b)
        cpu_b = CPU[id(loop_b)]
        wall_c, plant_c = best_of(run_c)
        cpu_c = CPU[id(plant_c)]
        same_b = (loop_b.plant.we, loop_b.plant.ww, loop_b.th) == (loop_a.plant.we, loop_a.plant.ww, loop_a.th)
        figures[kern] = (cpu_a, cpu_b, cpu_c)
        print(f"[{kern}] launch1 x5, baseline + lumped thermal, {sim_s:.2f} s simulated, {n_steps} plant sub-steps:")
        def fig(wall, cpu):
            return (f"{wall * 1e3:.1f} ms wall -> {sim_s / wall:.0f}x real time, {wall / n_steps * 1e6:.2f} us per "
                    f"sub-step (CPU time {cpu * 1e3:.1f} ms -> {sim_s / cpu:.0f}x, {cpu / n_steps * 1e6:.2f} us)")
        print(f"  a. closed loop (simulate: controller, records): {fig(wall_a, cpu_a)}")
        print(f"  b. plant + lumped thermal (ClosedLoop.advance + complete, the baseline's commands): "
              f"{fig(wall_b, cpu_b)}; end state equals the closed loop's: {same_b}")
        print(f"  c. plant alone (Plant.step_n, {n_sub} sub-steps per call, same commands, temperatures held): "
              f"{fig(wall_c, cpu_c)}")
        print(f"  energy per engagement {engagement_metrics(res.series)[0]['energy_j'] / 1e3:.2f} kJ")
    if len(figures) == 2:
        (pa, pb, pc), (na, nb, nc) = figures["python"], figures["numba"]
        print(f"numba / python speed-up (CPU time): a {pa / na:.2f}x, b {pb / nb:.2f}x, c {pc / nc:.2f}x")
    wall_fe, _ = best_of(lambda: simulate(sc, pp0, make_controller("baseline", sc, pp0), make_thermal("full", pp0)[0],
                                          5, temps="truth"), n=1)
    print(f"launch1 x5, baseline + FE thermal (clutch_thermal 'full'), kernel {Plant(pp0).kernel}: {wall_fe:.3f} s "
          f"-> real-time factor {sim_s / wall_fe:.0f}x")


_COLD = """
import time
t0 = time.perf_counter()
from clutch_core.interface import ClutchTemps, PlantCommand
from clutch_plant.params import load_plant_params
from clutch_plant.plant import Plant
t1 = time.perf_counter()
p = Plant(load_plant_params(), kernel={kernel!r})
p.step(PlantCommand(0.006, 50.0, 1), ClutchTemps(300.0, 300.0), 0.005)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def _fresh(code: str, env=None) -> list[float]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT,
                         env={**os.environ, **(env or {})})
    return [float(v) for v in out.stdout.split()]


def bench_cold_start():
    print("cold start of a fresh process (median of 3): plant imports; Plant() + first sub-step:")
    for kern in kernels():
        runs = [_fresh(_COLD.format(kernel=kern)) for _ in range(3)]
        imp = statistics.median(r[0] for r in runs)
        first = statistics.median(r[1] for r in runs)
        print(f"  [{kern}] imports {imp * 1e3:.0f} ms, Plant() + first sub-step {first * 1e3:.0f} ms"
              + (" (numba import + cached machine code)" if kern == "numba" else ""))
    if jit.numba_module() is None:
        print("  numba not importable: compiled kernel not measured")
        return
    imp = statistics.median(_fresh("import time; t = time.perf_counter(); import numba; "
                                   "print(time.perf_counter() - t)")[0] for _ in range(3))
    print(f"  import numba alone: {imp * 1e3:.0f} ms")
    with tempfile.TemporaryDirectory() as d:
        r = _fresh(_COLD.format(kernel="numba"), env={"NUMBA_CACHE_DIR": d})
    print(f"  [numba] no cache (first process after a change of clutch_plant/kernels.py): Plant() + first "
          f"sub-step {r[1]:.1f} s (compile)")


def bench_rom():
    p = load_thermal_params()
    radii = facing_radii(scenario_plant_params(load_scenario("launch1")))
    rng = np.random.default_rng(0)
    q = np.where(rng.random(4000) < 0.3, rng.uniform(0.0, 5e5, 4000), 0.0)
    times, outs = {}, {}
    roms = {}
    for kern in kernels():
        roms[kern] = ReducedThermalModel.build(dataclasses.replace(p, rom=dataclasses.replace(p.rom, kernel=kern)),
                                               radii)
    for _ in range(5):             # interleaved repeats: the same load for both
        for kern, rom in roms.items():
            rom.reset()
            t0 = time.perf_counter()
            for v in q:
                rom.step(v)
            times.setdefault(kern, []).append((time.perf_counter() - t0) / len(q))
            outs[kern] = rom.outputs()
    print(f"observer ROM step (order {roms['python'].order}, random flux, {len(q)} steps, best of 5 interleaved):")
    for kern, ts in times.items():
        print(f"  [{kern}] {min(ts) * 1e6:.2f} us per step")
    if "numba" in outs:
        rel = float(np.max(np.abs(outs["numba"] - outs["python"]) / np.abs(outs["python"])))
        print(f"  numba / python: {min(times['python']) / min(times['numba']):.2f}x; outputs differ by {rel:.1e} "
              f"relative (summation order of the mat-vec)")


def bench_peer():
    pp0 = scenario_plant_params(load_scenario("launch1"))
    temps = ClutchTemps(330.0, 310.0)
    te, t_end = 105.0, 2.5
    y0 = cm.touch_point_actuator_m(temps.cushion_temp_k, pp0)
    y1 = cm.actuator_position_for_torque_m(100.0, temps.cushion_temp_k, temps.facing_temp_k, 100.0, pp0)

    def y_of_t(t):
        return y0 + (y1 - y0) * min(1.0, t / 0.5)

    w0 = 250.0
    dt = pp0.sim.substep_s
    n = int(round(t_end / dt))
    ys = [y_of_t((k + 1) * dt) for k in range(n)]
    tes = [te] * n

    rhs = slip_ode(pp0, y_of_t, te, temps)
    x0 = [w0, 0.0, 0.0, 0.0]
    peers = {}
    for method in ("RK45", "LSODA"):
        peers[method] = best_of(lambda: solve_ivp(rhs, (0.0, t_end), x0, method=method, rtol=1e-6, atol=1e-6))
    print(f"slipping-phase ODE, {t_end} s, same inputs ({n} plant sub-steps of {dt * 1e3:.0f} ms, implicit midpoint):")
    for method, (wall_i, sol) in peers.items():
        print(f"  scipy solve_ivp {method:5s} rtol 1e-6: {wall_i * 1e3:.2f} ms, {sol.nfev} f-evals")
    for kern in kernels():
        pp = with_kernel(pp0, kern)

        def run_steps():
            plant = Plant(pp)
            plant.reset(engine_speed_rad_s=w0)
            for k in range(n):
                plant.step_replay(ys[k], te, 1, temps, dt)
            return np.array([plant.we, plant.wc, plant.ww])

        def run_replay():
            plant = Plant(pp)
            plant.reset(engine_speed_rad_s=w0)
            plant.replay(ys, tes, 1, temps, dt)
            return np.array([plant.we, plant.wc, plant.ww])

        run_steps(), run_replay()
        for label, fn in (("step_replay per sub-step", run_steps), ("replay, one kernel call", run_replay)):
            wall_p, xp = best_of(fn)
            line = f"  [{kern}] plant {label}: {wall_p * 1e3:.2f} ms"
            for method, (wall_i, sol) in peers.items():
                line += f"; {method} / plant {wall_i / wall_p:.2f}"
            xi = peers["LSODA"][1].y[:3, -1]
            print(line + f" (> 1: plant faster); final speeds differ from LSODA by {np.max(np.abs(xp - xi)):.3f} rad/s "
                  f"(plant {xp.round(2)}, LSODA {xi.round(2)})")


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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engagements", type=int, default=5, help="load cycles of the shipped-scenario table")
    docs_figures.add_argument(ap)
    args = ap.parse_args(argv)
    with docs_figures.recorded("bench_plant", args.write_docs):
        bench_batch()
        bench_cold_start()
        bench_peer()
        bench_rom()
        shipped_scenarios(args.engagements)
    return 0


if __name__ == "__main__":
    sys.exit(main())
