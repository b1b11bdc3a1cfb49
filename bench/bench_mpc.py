"""Benchmark of the mMPC (issue #4): per-step time over launch 1 x 5 and peer QP solvers.

Run: ``.venv/bin/python bench/bench_mpc.py [--engagements 5] [--scenario launch1]``

1. Closed loop (plant + lumped thermal model), the controller's own per-step time
   (reference sampling + linearisation + OSQP update + solve + Python overhead) over all
   engagements (earlier versions of this bench counted the last engagement only):
   p50 / p99 / max wall clock, and thread CPU time (what the step costs, without the
   time the OS gave to other processes on a shared machine); iterations, fallbacks.
2. The same run again (deterministic: fixed ``adaptive_rho_interval``) recording every
   QP the bank solved.  On that QP sequence, in this run:
   * OSQP replay: ``update()`` + ``solve()`` only (one solver per bank member, warm start
     as in the controller);
   * DAQP (active set, dense, on the condensed QP: states eliminated): solve time
     (setup + solve as reported by DAQP, and the Python call);
   * CasADi ``conic`` with qpOASES on the condensed QP, if ``casadi`` imports.
   Ratios are OSQP / peer, same QPs, same machine, same run.
3. Applied-input accuracy: first input of the production OSQP solve (eps from
   config/tcu.yaml) vs the exact active-set solution (DAQP) of the same QP, relative to
   the input ranges (stroke, engine torque span).

Targets (issue #4): p99 <= 1 ms with a horizon >= 20 at 10 ms; within 3x of the
fastest peer.  Timings are wall-clock on a shared machine: the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_sim.simulator import simulate
from clutch_tcu import qp as qpmod
from clutch_tcu.mmpc import MmpcController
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


def closed_loop(sc, pp, n):
    """Closed loop of ``n`` engagements; ``ctrl.all_*`` hold the figures of all of them."""
    ctrl = _AllEngagements(sc, pp, load_tcu_params())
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


def replay_osqp(recs, settings):
    import osqp
    solvers = {}
    times, iters = [], []
    last = None
    for r in recs:
        key = id(r["mpc"])
        s = solvers.get(key)
        if s is None:
            m = r["mpc"]
            P, _, A, _, _ = m.qp_data()
            A.data = r["Ax"].copy()
            s = osqp.OSQP()
            s.setup(P, r["q"], A, r["l"], r["u"], **settings.as_kwargs())
            solvers[key] = s
            last_ax = r["Ax"]
            s._last_ax = last_ax
        m = r["mpc"]
        t0 = time.perf_counter()
        if not np.array_equal(s._last_ax, r["Ax"]):
            s.update(Ax=r["Ax"])
            s._last_ax = r["Ax"]
        s.update(q=r["q"], l=r["l"], u=r["u"])
        if last is not None:                   # the controller's shifted warm start
            s.warm_start(x=last[0][m._zshift], y=last[1][m._yshift])
        out = s.solve(raise_error=False)
        times.append(time.perf_counter() - t0)
        iters.append(out.info.iter)
        last = (out.x.copy(), out.y.copy())
    return np.array(times), np.array(iters)


def replay_daqp(recs):
    import daqp
    big = 1e30
    t_call, t_inner, u0 = [], [], []
    for r in recs:
        lo = np.where(np.isfinite(r["lo"]), r["lo"], -big)
        hi = np.where(np.isfinite(r["hi"]), r["hi"], big)
        sense = np.zeros(len(lo), dtype=np.int32)
        t0 = time.perf_counter()
        x, _, flag, info = daqp.solve(r["H"], r["f"], r["C"], hi, lo, sense)
        t_call.append(time.perf_counter() - t0)
        t_inner.append(info["setup_time"] + info["solve_time"])
        m = r["mpc"]
        u0.append(x[:m.nu] * m.du if flag == 1 else np.full(m.nu, np.nan))
    return np.array(t_call), np.array(t_inner), np.array(u0)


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
    ap.add_argument("--repeat", type=int, default=3, help="closed-loop repetitions (timing spread)")
    docs_figures.add_argument(ap)
    args = ap.parse_args(argv)
    with docs_figures.recorded("bench_mpc", args.write_docs):
        return _bench(args)


def _bench(args) -> int:
    sc = load_scenario(args.scenario)
    pp = scenario_plant_params(sc)
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")

    runs = []
    for _ in range(max(1, args.repeat)):
        ctrl, res = closed_loop(sc, pp, args.engagements)
        runs.append((np.array(ctrl.all_step_times_s) * 1e3, os.getloadavg()[0],
                     np.array(ctrl.all_cpu_times_s) * 1e3))
    bank = ctrl.bank
    print(f"\n[1] closed loop {args.scenario} x {args.engagements}: horizon N = {ctrl.N}, "
          f"dt = {ctrl.dt_s * 1e3:.0f} ms, {len(runs[0][0])} steps, {len(runs)} runs")
    for i, (st, load, cpu) in enumerate(runs):
        print(f"    run {i + 1} per-step (refs + linearise + update + solve + overhead): "
              f"wall p50 {_pct(st, 50):.3f} ms  p99 {_pct(st, 99):.3f} ms  max {st.max():.3f} ms; "
              f"thread CPU p50 {_pct(cpu, 50):.3f} ms  p99 {_pct(cpu, 99):.3f} ms  (load {load:.2f})")
    st = runs[int(np.argsort([_pct(r[0], 99) for r in runs])[len(runs) // 2])][0]   # median run
    print(f"    median run: p50 {_pct(st, 50):.3f} ms  p99 {_pct(st, 99):.3f} ms")
    it = np.array(ctrl.all_iters)
    print(f"    OSQP iterations p50 {_pct(it, 50):.0f} p99 {_pct(it, 99):.0f} max {it.max()}; "
          f"fallbacks {ctrl.all_fallbacks}; matrix updates "
          + ", ".join(f"{k} {m.n_matrix_updates}" for k, m in bank.members.items()))
    for e in engagement_metrics(res.series):
        print(f"    engagement {e['engagement']}: slip {e['slip_time_s']:.2f} s, "
              f"jerk {e['lockup_jerk_m_s3']:.2f} m/s^3, tracking rms {e.get('tracking_rms_rad_s', float('nan')):.2f} rad/s")

    _, _, recs = record_qps(sc, pp, args.engagements)
    settings = bank.members["closing"].settings
    t_osqp, it_osqp = replay_osqp(recs, settings)
    t_daqp, t_daqp_in, u_daqp = replay_daqp(recs)
    t_cas = replay_casadi(recs)
    ms = 1e3
    print(f"\n[2] same QP sequence ({len(recs)} QPs, {recs[0]['H'].shape[0]} condensed variables, "
          f"{recs[0]['mpc'].n} sparse variables)")
    print(f"    OSQP update+solve      p50 {_pct(t_osqp, 50) * ms:.3f} ms  p99 {_pct(t_osqp, 99) * ms:.3f} ms")
    print(f"    DAQP call (dense)      p50 {_pct(t_daqp, 50) * ms:.3f} ms  p99 {_pct(t_daqp, 99) * ms:.3f} ms"
          f"   (DAQP setup+solve p50 {_pct(t_daqp_in, 50) * ms:.3f}, p99 {_pct(t_daqp_in, 99) * ms:.3f} ms)")
    peers = {"DAQP": t_daqp}
    if t_cas is not None:
        print(f"    CasADi qpOASES call    p50 {_pct(t_cas, 50) * ms:.3f} ms  p99 {_pct(t_cas, 99) * ms:.3f} ms")
        peers["CasADi/qpOASES"] = t_cas
    else:
        print("    CasADi: not installed (skipped)")
    for name, t in peers.items():
        print(f"    ratio OSQP/{name}: p50 {_pct(t_osqp, 50) / _pct(t, 50):.2f}  "
              f"p99 {_pct(t_osqp, 99) / _pct(t, 99):.2f}")
    fastest = min(peers, key=lambda k: _pct(peers[k], 99))
    print(f"    fastest peer (p99): {fastest}; closed-loop p99 / peer p99 = "
          f"{_pct(st, 99) / (_pct(peers[fastest], 99) * ms):.2f}")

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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
