"""Benchmark of the mMPC (issues #4, #15): per-step time over launch 1 x 5 and a peer QP solver.

Run: ``.venv/bin/python bench/bench_mpc.py [--engagements 5] [--scenario launch1] [--load] [--write-docs]``

``--load`` starts one CPU-bound process for the whole run: a Python busy loop
(``python -c "while True: pass"``, one core at 100 %), the "second CPU-bound process" of
issue #15; it is stopped at the end.  The load average is printed at the start of every
part (other work on the machine shows there too).

1. Closed loop (plant + lumped thermal model), the controller's own per-step time
   (references + linearisation + QP update + solve + Python overhead) over all
   engagements, once per OSQP backend (``codegen``: the generated C solver of each bank
   member, if a C compiler exists; ``python``: the Python OSQP API): p50 / p99 / max wall
   clock, and thread CPU time (what the step costs, without the time the OS gave to other
   processes); iterations, fallbacks.
2. The same run again recording every QP the bank solved.  On that QP sequence, in this run:
   * OSQP replay, each backend: matrix update (when the model changed) + vector update +
     warm start + solve, one solver per bank member, warm start as in the controller;
   * DAQP (active set, dense, on the condensed QP: states eliminated): the Python call
     (and setup + solve as reported by DAQP);
   * CasADi ``conic`` with qpOASES on the condensed QP, if ``casadi`` imports.
   Wall clock and thread CPU time; ratios OSQP / peer, same QPs, same machine, same run.
3. Applied-input accuracy: first input of the production OSQP solve (eps from
   config/tcu.yaml) vs the exact active-set solution (DAQP) of the same QP, relative to
   the input ranges (stroke, engine torque span).

Targets (issue #15, with a second CPU-bound process running): controller step p99 <= 0.5 ms
and p50 below the DAQP call's p50 on the same QPs.  Both are judged on thread CPU time (on
a shared 2-core machine the wall clock's tail is the scheduler's, not the controller's);
the wall figures are printed beside them.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import time

import numpy as np

from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_sim.simulator import simulate
from clutch_tcu import osqp_codegen
from clutch_tcu import qp as qpmod
from clutch_tcu.mmpc import MmpcController
from clutch_tcu.osqp_adapter import make_solver
from clutch_tcu.tcu_params import load_tcu_params
from clutch_analysis.metrics import engagement_metrics
import docs_figures  # noqa: E402  (bench/docs_figures.py)


def _pct(a, p):
    return float(np.percentile(np.asarray(a), p)) if len(a) else float("nan")


class _AllEngagements(MmpcController):
    """MmpcController whose per-step times cover every engagement (``reset()``, called at
    the start of each load cycle, clears the controller's own lists)."""

    def __init__(self, *args, **kw):
        self.all_step_times_s, self.all_cpu_times_s, self.all_iters, self.all_fallbacks = [], [], [], 0
        self._reset_once = False
        super().__init__(*args, **kw)

    def collect(self):
        """Move this engagement's figures into the ``all_*`` lists."""
        if self._reset_once:                           # the controller's lists exist after reset()
            self.all_step_times_s += self.bank.step_times_s
            self.all_cpu_times_s += self.step_cpu_times_s
            self.all_iters += self.bank.iters
            self.all_fallbacks += self.bank.n_fallback

    def reset(self):
        self.collect()
        super().reset()
        self._reset_once = True


def _params(backend):
    tp = load_tcu_params()
    return dataclasses.replace(tp, osqp=dataclasses.replace(tp.osqp, backend=backend))


def closed_loop(sc, pp, n, backend="auto"):
    """Closed loop of ``n`` engagements; ``ctrl.all_*`` hold the figures of all of them."""
    ctrl = _AllEngagements(sc, pp, _params(backend))
    res = simulate(sc, pp, ctrl, LumpedThermalModel(pp, pp.sim.control_period_s), n)
    ctrl.collect()
    return ctrl, res


def record_qps(sc, pp, n):
    """Re-run the closed loop recording (member, P, A data, q, l, u, condensed QP)."""
    recs = []
    orig = qpmod.LinearMpc.solve

    def solve(self, *a, **k):
        sol = orig(self, *a, **k)
        H, f, C, lo, hi, _, _ = self.condensed()
        recs.append(dict(mpc=self, Ax=self._Acsc.data.copy(), q=self._q.copy(), l=self._l.copy(),
                         u=self._u.copy(), H=H, f=f, C=C, lo=lo, hi=hi, u0=sol.u0.copy(),
                         z=sol.u_plan.copy(), ok=sol.ok))
        return sol

    qpmod.LinearMpc.solve = solve
    try:
        ctrl, res = closed_loop(sc, pp, n)
    finally:
        qpmod.LinearMpc.solve = orig
    return ctrl, res, recs


def replay_osqp(recs, settings, backend):
    """Update + warm start + solve of every recorded QP through ``backend``'s solver (one per
    member, set up from its first recorded QP): wall and thread CPU times [s], iterations."""
    solvers = {}
    wall, cpu, iters = [], [], []
    last = None
    kw = settings.as_kwargs()
    for r in recs:
        m = r["mpc"]
        d = solvers.get(id(m))
        if d is None:
            P, _, A, _, _ = m.qp_data()
            A.data = r["Ax"].copy()
            s = make_solver(P, r["q"], A, r["l"], r["u"], kw, backend)
            bufs = [np.zeros(m.n), np.zeros(m.m), np.zeros(m.m), np.zeros(m.n), np.zeros(m.m)]
            s.bind(*bufs)
            d = solvers[id(m)] = [s, bufs, r["Ax"]]
        s, (q, l, u, xw, yw), ax = d
        q[:], l[:], u[:] = r["q"], r["l"], r["u"]
        if last is not None:                   # the controller's shifted warm start
            np.take(last[0], m._zshift, out=xw)
            np.take(last[1], m._yshift, out=yw)
        t0, c0 = time.perf_counter(), time.thread_time()
        if not np.array_equal(ax, r["Ax"]):
            s.update_constraint_matrix(r["Ax"])
            d[2] = r["Ax"]
        _, _, it, x, y = s.solve_step()
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - t0)
        iters.append(it)
        last = (x, y)
    return np.array(wall), np.array(cpu), np.array(iters)


def replay_daqp(recs):
    import daqp
    big = 1e30
    t_call, t_cpu, t_inner, u0 = [], [], [], []
    for r in recs:
        lo = np.where(np.isfinite(r["lo"]), r["lo"], -big)
        hi = np.where(np.isfinite(r["hi"]), r["hi"], big)
        sense = np.zeros(len(lo), dtype=np.int32)
        t0, c0 = time.perf_counter(), time.thread_time()
        x, _, flag, info = daqp.solve(r["H"], r["f"], r["C"], hi, lo, sense)
        t_cpu.append(time.thread_time() - c0)
        t_call.append(time.perf_counter() - t0)
        t_inner.append(info["setup_time"] + info["solve_time"])
        m = r["mpc"]
        u0.append(x[:m.nu] * m.du if flag == 1 else np.full(m.nu, np.nan))
    return np.array(t_call), np.array(t_cpu), np.array(t_inner), np.array(u0)


def replay_casadi(recs):
    try:
        import casadi as ca
    except ImportError:
        return None
    solvers = {}
    times = []
    for r in recs:
        H, C = r["H"], r["C"]
        key = (H.shape, C.shape)
        S = solvers.get(key)
        if S is None:
            S = ca.conic("S", "qpoases", {"h": ca.DM(H).sparsity(), "a": ca.DM(C).sparsity()},
                         {"printLevel": "none", "error_on_fail": False})
            solvers[key] = S
        lo = np.where(np.isfinite(r["lo"]), r["lo"], -1e20)
        hi = np.where(np.isfinite(r["hi"]), r["hi"], 1e20)
        t0 = time.perf_counter()
        S(h=H, g=r["f"], a=C, lba=lo, uba=hi)
        times.append(time.perf_counter() - t0)
    return np.array(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="launch1")
    ap.add_argument("--engagements", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3, help="closed-loop repetitions per backend (timing spread)")
    ap.add_argument("--load", action="store_true",
                    help="run one CPU-bound process (a Python busy loop) beside the bench")
    docs_figures.add_argument(ap)
    args = ap.parse_args(argv)
    hog = None
    if args.load:
        hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        with docs_figures.recorded("bench_mpc", args.write_docs):
            return _bench(args, hog)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()


def _load_avg() -> str:
    return f"load average {os.getloadavg()[0]:.2f}"


def _bench(args, hog) -> int:
    sc = load_scenario(args.scenario)
    pp = scenario_plant_params(sc)
    print(f"machine: {os.cpu_count()} CPUs, {_load_avg()}; second CPU-bound process: "
          + (f"a Python busy loop (while True: pass), pid {hog.pid}" if hog else "none (no --load)"))
    backends = (["codegen"] if osqp_codegen.compiler() else []) + ["python"]
    if "codegen" not in backends:
        print("    codegen: no C compiler on PATH (skipped)")
    ms = 1e3
    med = {}
    for backend in backends:
        runs = []
        for _ in range(max(1, args.repeat)):
            ctrl, res = closed_loop(sc, pp, args.engagements, backend)
            runs.append((np.array(ctrl.all_step_times_s) * ms, os.getloadavg()[0],
                         np.array(ctrl.all_cpu_times_s) * ms))
        assert {m.osqp.kind for m in ctrl.bank.members.values()} == {backend}
        bank = ctrl.bank
        print(f"\n[1] closed loop {args.scenario} x {args.engagements}, osqp.backend {backend}: horizon "
              f"N = {ctrl.N}, dt = {ctrl.dt_s * 1e3:.0f} ms, {len(runs[0][0])} steps, {len(runs)} runs")
        for i, (st, load, cpu) in enumerate(runs):
            print(f"    run {i + 1} per-step: thread CPU p50 {_pct(cpu, 50):.3f} ms  p99 {_pct(cpu, 99):.3f} ms;"
                  f"  wall p50 {_pct(st, 50):.3f} ms  p99 {_pct(st, 99):.3f} ms  max {st.max():.3f} ms"
                  f"  (load {load:.2f})")
        k = int(np.argsort([_pct(r[2], 99) for r in runs])[len(runs) // 2])     # median run (CPU p99)
        st, cpu = runs[k][0], runs[k][2]
        med[backend] = (_pct(cpu, 50), _pct(cpu, 99), _pct(st, 50), _pct(st, 99))
        print(f"    median run: thread CPU p50 {med[backend][0]:.3f} ms  p99 {med[backend][1]:.3f} ms;"
              f"  wall p50 {med[backend][2]:.3f} ms  p99 {med[backend][3]:.3f} ms")
        it = np.array(ctrl.all_iters)
        print(f"    OSQP iterations p50 {_pct(it, 50):.0f} p99 {_pct(it, 99):.0f} max {it.max()}; "
              f"fallbacks {ctrl.all_fallbacks}; matrix updates "
              + ", ".join(f"{k} {m.n_matrix_updates}" for k, m in bank.members.items()))
        for e in engagement_metrics(res.series):
            print(f"    engagement {e['engagement']}: slip {e['slip_time_s']:.2f} s, "
                  f"jerk {e['lockup_jerk_m_s3']:.2f} m/s^3, tracking rms "
                  f"{e.get('tracking_rms_rad_s', float('nan')):.2f} rad/s")

    _, _, recs = record_qps(sc, pp, args.engagements)
    settings = recs[0]["mpc"].settings
    print(f"\n[2] same QP sequence ({len(recs)} QPs, {recs[0]['H'].shape[0]} condensed variables, "
          f"{recs[0]['mpc'].n} sparse variables; {_load_avg()})")
    rows = {}
    for backend in backends:
        w, c, _ = replay_osqp(recs, settings, backend)
        rows[f"OSQP {backend}"] = (w, c)
    t_daqp, c_daqp, t_daqp_in, u_daqp = replay_daqp(recs)
    rows["DAQP call (dense)"] = (t_daqp, c_daqp)
    t_cas = replay_casadi(recs)
    for name, (w, c) in rows.items():
        print(f"    {name + ' ':24s} thread CPU p50 {_pct(c, 50) * ms:.3f} ms  p99 {_pct(c, 99) * ms:.3f} ms;"
              f"  wall p50 {_pct(w, 50) * ms:.3f} ms  p99 {_pct(w, 99) * ms:.3f} ms")
    print(f"    (DAQP setup+solve as DAQP reports it: p50 {_pct(t_daqp_in, 50) * ms:.3f}, "
          f"p99 {_pct(t_daqp_in, 99) * ms:.3f} ms)")
    if t_cas is not None:
        print(f"    CasADi qpOASES call      wall p50 {_pct(t_cas, 50) * ms:.3f} ms  p99 {_pct(t_cas, 99) * ms:.3f} ms")
    else:
        print("    CasADi: not installed (skipped)")
    for backend in backends:
        c = rows[f"OSQP {backend}"][1]
        print(f"    ratio OSQP {backend} / DAQP call (thread CPU): p50 {_pct(c, 50) / _pct(c_daqp, 50):.2f}  "
              f"p99 {_pct(c, 99) / _pct(c_daqp, 99):.2f}")

    rng = np.array([pp.actuator.stroke_m,
                    max(pp.engine.curve_max_torque_nm) - min(pp.engine.curve_drag_torque_nm)])
    u_osqp = np.array([r["u0"] for r in recs])
    ok = np.array([r["ok"] for r in recs]) & np.all(np.isfinite(u_daqp), axis=1)
    err = np.abs(u_osqp[ok] - u_daqp[ok]) / rng
    print(f"\n[3] applied input vs exact (DAQP) solution, {ok.sum()} solved QPs, relative to "
          f"stroke {rng[0] * 1e3:.0f} mm / torque span {rng[1]:.0f} N m:")
    print(f"    position: p99 {_pct(err[:, 0], 99):.2e}  max {err[:, 0].max():.2e};  "
          f"torque: p99 {_pct(err[:, 1], 99):.2e}  max {err[:, 1].max():.2e}")
    print(f"    OSQP eps_abs {settings.eps_abs:g}, eps_rel {settings.eps_rel:g}")

    daqp50 = _pct(c_daqp, 50) * ms
    print(f"\n[4] targets (issue #15), thread CPU time, median run; second CPU-bound process: "
          f"{'yes' if hog else 'NO (run with --load)'}; {_load_avg()}")
    for backend, (c50, c99, w50, w99) in med.items():
        print(f"    {backend}: controller step p99 {c99:.3f} ms (target <= 0.5: "
              f"{'met' if c99 <= 0.5 else 'not met'}); p50 {c50:.3f} ms vs DAQP call p50 {daqp50:.3f} ms "
              f"(ratio {c50 / daqp50:.2f}, target < 1: {'met' if c50 < daqp50 else 'not met'}); "
              f"wall p50 {w50:.3f} / p99 {w99:.3f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
