"""Previous vs current mMPC code, and the two OSQP backends: closed-loop equivalence and cost.

Run: ``git worktree add --detach /tmp/mpc_old <commit> && .venv/bin/python bench/bench_mpc_equivalence.py --old /tmp/mpc_old``

``--old DIR`` is a checkout of the previous code (a ``git worktree`` of the commit before a
change: the whole tree, its own config).  Each closed loop (``clutch_sim.simulator.simulate``
+ lumped thermal model, as ``bench/bench_mpc.py``) runs in its own subprocess: ``old`` with
``DIR`` first on ``sys.path`` (every package and ``config/`` from there), ``python`` and
``codegen`` with this source tree and ``osqp.backend`` set to that value.

1. Equivalence: launch1, launch2 and launch_upshift x ``--engagements`` (default 2):
   max |difference| of the applied inputs (position and engine torque commands), the
   speeds, the clutch torque estimate, the references, modes, gears and OSQP iteration
   counts, for ``python`` vs ``old`` with ``osqp.backend: python`` (the same OSQP library
   calls through the public API: target bit-identical, 0.0) and ``codegen`` vs ``old`` with
   ``osqp.backend: codegen`` (OSQP's generated C code, compiled here, with this tree's C
   vector assembly and discretisation: target within the solver tolerance, eps 1e-5 of the scaled variables, i.e.
   ~1e-7 m of stroke and ~3e-3 N m of torque).
2. Cost, paired (the figure to quote on a shared 2-core machine): one process, one
   closed loop of launch1 x ``--time-engagements`` (default 5) driven by the current
   controller (``osqp.backend`` from config/tcu.yaml), with the old controller (the old
   ``clutch_tcu`` copied as ``clutch_tcu_old``) stepped on the same measurement every
   control period, old and new first alternately; their commands are compared (max
   |difference| printed).  Per-step thread CPU time of ``MmpcController.step``
   (``step_cpu_times_s``) of both: p50 / p99 and the per-step ratio new / old, so
   machine-load changes hit both alike.  ``--repeat`` loops.
3. Cost, separate processes (``--separate N``): old and new runs alternately, p50 / p99
   per run (sensitive to the load of the machine; for a cross-check).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
COMPARED = ("actuator_pos_cmd_m", "engine_torque_cmd_nm", "omega_engine_rad_s",
            "omega_clutch_rad_s", "actuator_pos_m", "engine_torque_nm", "clutch_torque_est_nm",
            "omega_engine_ref_rad_s", "omega_clutch_ref_rad_s", "mode", "gear")


# ---------------------------------------------------------------------- worker (subprocess)
def _worker(which: str, old_dir: str, scenario: str, engagements: int, out: str) -> None:
    # project imports here, after sys.path is set: ``old*`` imports the old tree
    which, _, backend = which.partition(":")       # old:python, old:codegen: that backend
    sys.path.insert(0, old_dir if which == "old" else str(REPO))
    import clutch_tcu
    from clutch_plant.lumped_thermal import LumpedThermalModel
    from clutch_plant.scenario import load_scenario, scenario_plant_params
    from clutch_sim.simulator import simulate
    from clutch_tcu import mmpc
    from clutch_tcu.tcu_params import load_tcu_params

    assert Path(clutch_tcu.__file__).resolve().parent.parent == (
        Path(old_dir).resolve() if which == "old" else REPO), clutch_tcu.__file__
    sc = load_scenario(scenario)
    pp = scenario_plant_params(sc)
    tp = load_tcu_params()
    if which in ("python", "codegen"):
        backend = which
    if backend and hasattr(tp.osqp, "backend"):
        import dataclasses
        tp = dataclasses.replace(tp, osqp=dataclasses.replace(tp.osqp, backend=backend))
    ctrl = mmpc.MmpcController(sc, pp, tp)
    if which == "codegen":
        assert {m.osqp.kind for m in ctrl.bank.members.values()} == {"codegen"}
    iters, oks, cpu, wall = [], [], [], []
    orig = ctrl.bank.step
    orig_reset = ctrl.reset

    def reset():      # the controller's reset() clears its per-step times: keep them
        cpu.extend(ctrl.step_cpu_times_s)
        wall.extend(ctrl.bank.step_times_s)
        orig_reset()

    def step(*a, **k):
        r = orig(*a, **k)
        iters.append(r.iterations)
        oks.append(r.ok)
        return r

    ctrl.bank.step = step
    ctrl.reset = reset
    res = simulate(sc, pp, ctrl, LumpedThermalModel(pp, pp.sim.control_period_s), engagements,
                   temps="truth")
    data = {k: np.asarray(res.series[k], float) for k in COMPARED}
    data["iterations"] = np.asarray(iters, float)
    data["ok"] = np.asarray(oks, float)
    reset()
    data["cpu_s"] = np.asarray(cpu, float)
    data["wall_s"] = np.asarray(wall, float)
    np.savez(out, **data)


def _old_package(old_dir: str, tmp: str) -> str:
    """Copy of the old ``clutch_tcu`` as package ``clutch_tcu_old`` (its imports of its own
    modules renamed; ``tcu_params`` stays the live one: the live config/tcu.yaml)."""
    dst = Path(tmp) / "clutch_tcu_old"
    dst.mkdir()
    (dst / "__init__.py").write_text("")
    names = sorted(p.stem for p in (Path(old_dir) / "clutch_tcu").glob("*.py")
                   if p.stem not in ("__init__", "tcu_params"))
    for c in (Path(old_dir) / "clutch_tcu").glob("*.c"):     # the codegen shim
        shutil.copy(c, dst / c.name)
    for name in names:
        src = (Path(old_dir) / "clutch_tcu" / f"{name}.py").read_text()
        for m in names:
            src = src.replace(f"from clutch_tcu.{m} import", f"from clutch_tcu_old.{m} import")
        (dst / f"{name}.py").write_text(src)
    return tmp


class _Twin:
    """Steps the old and the new controller on the same measurement; returns new's command."""

    def __init__(self, old, new):
        self.old, self.new = old, new
        self.k = 0
        self.max_diff = 0.0
        self.cpu_old, self.cpu_new = [], []     # over all engagements (reset() clears them)

    def reset(self):
        self.cpu_old += self.old.step_cpu_times_s
        self.cpu_new += self.new.step_cpu_times_s
        self.old.reset()
        self.new.reset()

    def step(self, meas, temps):
        if self.k % 2 == 0:
            a = self.old.step(meas, temps)
            b = self.new.step(meas, temps)
        else:
            b = self.new.step(meas, temps)
            a = self.old.step(meas, temps)
        self.k += 1
        for f in ("actuator_pos_cmd_m", "engine_torque_cmd_nm", "clutch_torque_est_nm"):
            self.max_diff = max(self.max_diff, abs(getattr(a, f) - getattr(b, f)))
        if a.mode != b.mode or a.gear_cmd != b.gear_cmd:
            self.max_diff = float("inf")
        self.last_step_time_s = self.new.last_step_time_s
        self.last_reference = self.new.last_reference
        return b


def paired_timing(old_dir: str, engagements: int, tmp: str):
    """Per-step CPU times (old, new) [s] and the max command difference of one paired loop."""
    sys.path.insert(0, _old_package(old_dir, tmp))
    sys.path.insert(0, str(REPO))
    return _paired_again(engagements)


def _paired_again(engagements: int):
    """:func:`paired_timing` once the old package is importable (later loops)."""
    import clutch_tcu_old.mmpc as old_mmpc
    from clutch_tcu.tcu_params import load_tcu_params
    from clutch_plant.lumped_thermal import LumpedThermalModel
    from clutch_plant.scenario import load_scenario, scenario_plant_params
    from clutch_sim.simulator import simulate
    from clutch_tcu import mmpc

    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)
    twin = _Twin(old_mmpc.MmpcController(sc, pp, load_tcu_params()), mmpc.MmpcController(sc, pp, load_tcu_params()))
    simulate(sc, pp, twin, LumpedThermalModel(pp, pp.sim.control_period_s), engagements,
                   temps="truth")
    twin.reset()
    return np.asarray(twin.cpu_old), np.asarray(twin.cpu_new), twin.max_diff


def _run(which, old_dir, scenario, engagements, tmp):
    out = os.path.join(tmp, f"{which}_{scenario}_{engagements}.npz")
    subprocess.run([sys.executable, __file__, "--worker", which, "--old", old_dir,
                    "--scenario", scenario, "--engagements", str(engagements), "--out", out],
                   check=True)
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def _pct(a, p):
    return float(np.percentile(a, p))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", default="/tmp/mpc_old")
    ap.add_argument("--engagements", type=int, default=2)
    ap.add_argument("--scenarios", default="launch1,launch2,launch_upshift")
    ap.add_argument("--time-engagements", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3, help="paired timing loops (0: none)")
    ap.add_argument("--separate", type=int, default=0, help="old/new separate-process timing pairs")
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--worker", choices=("old", "old:python", "old:codegen", "python", "codegen", "new"),
                    help=argparse.SUPPRESS)
    ap.add_argument("--scenario", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        _worker(args.worker, args.old, args.scenario, args.engagements, args.out)
        return 0
    if not (Path(args.old) / "clutch_tcu" / "mmpc.py").exists() or not (Path(args.old) / "config").is_dir():
        print(f"--old {args.old}: not a source tree (clutch_tcu/mmpc.py and config/ expected; "
              "git worktree add --detach DIR <commit>)", file=sys.stderr)
        return 2
    report = {"equivalence": {}, "timing": {}}
    with tempfile.TemporaryDirectory() as tmp:
        print(f"[1] equivalence: old ({args.old}) vs this tree ({REPO}) with osqp.backend python "
              f"and codegen, x {args.engagements} engagements (load {os.getloadavg()[0]:.2f})")
        worst = {"python": 0.0, "codegen": 0.0}
        for scn in [s for s in args.scenarios.split(",") if s]:
            for which in ("python", "codegen"):
                # like with like: the old tree with the same osqp.backend (a tree without
                # the setting runs its own solver path)
                a = _run(f"old:{which}", args.old, scn, args.engagements, tmp)
                b = _run(which, args.old, scn, args.engagements, tmp)
                row = {}
                for k in COMPARED + ("iterations", "ok"):
                    if a[k].shape != b[k].shape:
                        row[k] = {"abs": float("inf"), "rel": float("inf")}
                        continue
                    d = np.abs(a[k] - b[k])
                    d[np.isnan(a[k]) & np.isnan(b[k])] = 0.0
                    scale = np.maximum(np.abs(a[k]), 1e-300)
                    row[k] = {"abs": float(d.max()), "rel": float((d / scale).max())}
                report["equivalence"][f"{scn}/{which}"] = row
                worst[which] = max(worst[which], max(v["abs"] for k, v in row.items() if k != "iterations"))
                print(f"  {scn} {which} vs old: {len(a['cpu_s'])} steps; max |difference|: "
                      + ", ".join(f"{k} {v['abs']:.3g}" for k, v in row.items()))
        for which, w in worst.items():
            print(f"  {which} vs old, worst max |difference| (iterations aside): {w:.3g}"
                  + ("  (bit-identical)" if w == 0.0 else ""))

        if args.repeat > 0:
            n = args.time_engagements
            print(f"\n[2] paired per-step thread CPU time of MmpcController.step, launch1 x {n}, "
                  f"{args.repeat} loops (load {os.getloadavg()[0]:.2f})")
            olds, news, ratios = [], [], []
            for i in range(args.repeat):
                sub = os.path.join(tmp, f"paired{i}")
                os.mkdir(sub)
                if i == 0:
                    co, cn, dmax = paired_timing(args.old, n, sub)
                else:   # same modules, fresh controllers: re-run in this process
                    co, cn, dmax = _paired_again(n)
                olds.append(co)
                news.append(cn)
                ratios.append(cn / co)
                print(f"  loop {i + 1}: old p50 {_pct(co, 50) * 1e3:.4f} p99 {_pct(co, 99) * 1e3:.4f} ms;"
                      f"  new p50 {_pct(cn, 50) * 1e3:.4f} p99 {_pct(cn, 99) * 1e3:.4f} ms;"
                      f"  per-step new/old median {np.median(cn / co):.3f};"
                      f"  max |command difference| {dmax:.3g}  (load {os.getloadavg()[0]:.2f})")
            co, cn, rr = np.concatenate(olds), np.concatenate(news), np.concatenate(ratios)
            t = {"old_p50_ms": _pct(co, 50) * 1e3, "old_p99_ms": _pct(co, 99) * 1e3,
                 "new_p50_ms": _pct(cn, 50) * 1e3, "new_p99_ms": _pct(cn, 99) * 1e3,
                 "ratio_p50": _pct(cn, 50) / _pct(co, 50), "ratio_p99": _pct(cn, 99) / _pct(co, 99),
                 "per_step_ratio_median": float(np.median(rr)), "steps": int(co.size)}
            print(f"  all loops ({co.size} steps): old p50 {t['old_p50_ms']:.4f} ms p99 {t['old_p99_ms']:.4f} ms;"
                  f"  new p50 {t['new_p50_ms']:.4f} ms p99 {t['new_p99_ms']:.4f} ms")
            print(f"  new / old: p50 {t['ratio_p50']:.3f}  p99 {t['ratio_p99']:.3f}  "
                  f"per-step median {t['per_step_ratio_median']:.3f}")
            report["timing"]["paired"] = t

        if args.separate > 0:
            n = args.time_engagements
            print(f"\n[3] separate processes, launch1 x {n}, {args.separate} old/new pairs")
            runs = {"old": [], "new": []}
            for i in range(args.separate):
                for which in (("old", "new") if i % 2 == 0 else ("new", "old")):
                    r = _run(which, args.old, "launch1", n, tmp)
                    c = r["cpu_s"] * 1e3
                    runs[which].append((_pct(c, 50), _pct(c, 99)))
                    print(f"  {which}: p50 {runs[which][-1][0]:.4f} ms  p99 {runs[which][-1][1]:.4f} ms"
                          f"  (load {os.getloadavg()[0]:.2f})")
            med = {w: (float(np.median([r[0] for r in v])), float(np.median([r[1] for r in v])))
                   for w, v in runs.items()}
            print(f"  new / old (median of runs): p50 {med['new'][0] / med['old'][0]:.3f}  "
                  f"p99 {med['new'][1] / med['old'][1]:.3f}")
            report["timing"]["separate"] = {"runs": runs, "median": med}
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
