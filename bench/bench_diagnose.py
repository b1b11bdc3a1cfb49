"""Benchmark of ``clutch diagnose`` on generated data with hidden effects (seeded sweep).

Default: logs of the *independent* launch simulator (``clutch_analysis/independent.py``, no code
shared with the replay), the figures of issue #13's Checks (:func:`bench_independent`)::

    python bench/bench_diagnose.py --cases 24 -j 2      # null, effect and sensor-fault cases, 100 Hz / 1 kHz
    python bench/bench_diagnose.py --quick              # 3 cases

``--own-generator``: the former sweep on the project's own generator.  For every candidate effect, several seeded magnitudes (drawn in the realistic ranges of
``config/diagnose.yaml`` ``generator.effects``) and noise levels, plus null cases (nominal
model, no effect), the generator writes a data set and the diagnosis runs on it.  Printed:

* detection rate per candidate (the hidden effect named first),
* false-alarm rate on the null cases (any cause named),
* mean held-out gain per channel (RMSE reduction in %, detected cases),
* wall time per data set (generation and diagnosis), and the ratio of diagnosis time to
  the time of one nominal replay of the same data set measured in the same run.

Anchor (real data, not comparable to synthetic single-cause data): Myklebust and
Eriksson cut the clutch torque model error on a heavy truck from 7 % to 3 % of the
maximum engine torque by adding temperature states (IEEE/ASME Trans. Mechatronics
20(1), 2015).

    python bench/bench_diagnose.py --own-generator           # 8 candidates x 2 magnitudes x 2 noise + 4 null
    python bench/bench_diagnose.py --own-generator --quick   # 8 candidates x 1 + 2 null
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clutch_analysis.candidates import BatchReplay, candidate_names  # noqa: E402
from clutch_analysis.diagnose import diagnose, load_settings  # noqa: E402
from clutch_analysis.generator import draw_effect, generate, load_generator_settings  # noqa: E402

from clutch_plant.params import load_plant_params  # noqa: E402
from clutch_thermal.params import load_thermal_params  # noqa: E402

import docs_figures  # noqa: E402  (bench/docs_figures.py)



def timed_diagnosis(data, rs):
    """``diagnose(data)`` and its seconds, with the peer measured in the same run: one nominal
    replay of the same data (thermal basis cached) -> ``(result, t_diagnose_s, t_replay_s)``."""
    t0 = time.perf_counter()
    res = diagnose(data)
    t_diag = time.perf_counter() - t0
    rep = BatchReplay(data, load_plant_params(), load_thermal_params(), rs)
    t0 = time.perf_counter()
    rep.run(rep.theta0[None])
    return res, t_diag, time.perf_counter() - t0

def replay_accuracy() -> int:
    """RMS replay error per channel on noise-free nominal generated data (default recipe)."""
    from clutch_analysis.diagnose import Comparison
    ds, rs, _ = load_settings()
    data, truth = generate(effects={}, seed=0, noise_scale=0.0)
    rep = BatchReplay(data, load_plant_params(), load_thermal_params(), rs)
    comp = Comparison(data, rep, ds)
    r = comp.residuals(rep.run(rep.theta0[None]))[0]
    print(f"noise-free nominal data, default recipe, facing up to {truth['max_facing_temp_k']:.0f} K:")
    for i, c in enumerate(comp.channels):
        m = comp.chan_of == i
        rms = float(np.sqrt(np.mean(r[m] ** 2)) * comp.sigma[c])
        print(f"  {c:22s} replay RMS error {rms:.4g}   (config replay_accuracy {comp.accuracy[c]:.4g})")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a handful of cases (smoke run)")
    ap.add_argument("--own-generator", action="store_true",
                    help="the former sweep on the project's own generator (clutch_analysis.generator) instead of "
                         "the independent simulator")
    ap.add_argument("--seeds", type=int, default=2, help="--own-generator: magnitudes per candidate")
    ap.add_argument("--noise", default="1,2", help="--own-generator: noise scales, comma separated")
    ap.add_argument("--null", type=int, default=2, help="--own-generator: null cases per noise scale")
    add_independent_arguments(ap)
    ap.add_argument("--json", default=None, help="also write the raw results to this file")
    ap.add_argument("--accuracy", action="store_true",
                    help="only measure the replay twin's own error on noise-free nominal data "
                         "(the replay_accuracy of config/diagnose.yaml)")
    docs_figures.add_argument(ap)
    args = ap.parse_args(argv)
    with docs_figures.recorded("bench_diagnose", args.write_docs):
        return _bench(args)


def _bench(args) -> int:
    if args.accuracy:
        return replay_accuracy()
    if not args.own_generator:
        return bench_independent(args)
    noises = [1.0] if args.quick else [float(x) for x in args.noise.split(",")]
    seeds = 1 if args.quick else args.seeds
    n_null = 1 if args.quick else args.null
    st = load_generator_settings()
    _, rs, _ = load_settings()
    cases = []
    for noise in noises:
        for k, name in enumerate(candidate_names("physics")):
            for s in range(seeds):
                cases.append((name, 1000 * s + 17 * k + int(noise * 100), noise))
        for s in range(n_null):
            cases.append(("null", 5000 + s + int(noise * 100), noise))
    rows = []
    for name, seed, noise in cases:
        eff = {} if name == "null" else draw_effect(name, np.random.default_rng(seed), st)
        t0 = time.perf_counter()
        data, truth = generate(effects=eff, seed=seed, noise_scale=noise)
        t_gen = time.perf_counter() - t0
        res, t_diag, t_rep = timed_diagnosis(data, rs)
        j = res.as_json()
        named = [c["name"] for c in j["causes"]]
        row = {"effect": name, "seed": seed, "noise": noise, "values": eff, "verdict": j["verdict"],
               "named": named, "first": named[0] if named else None,
               "gain_pct": {c: g["pct"] for c, g in j["gain"].items()},
               "t_gen_s": t_gen, "t_diag_s": t_diag, "t_replay_s": t_rep, "n_samples": data.n,
               "max_facing_c": truth["max_facing_temp_k"] - 273.15, "confusions": j["confusions"]}
        rows.append(row)
        print(f"{name:20s} noise {noise:3.1f} seed {seed:5d} -> {j['verdict']:15s} first {row['first']!s:20s} "
              f"diag {t_diag:5.1f} s ({t_diag / t_rep:5.1f} x one replay)", flush=True)
    print()
    print("detection rate (hidden effect named first):")
    by = defaultdict(list)
    for r in rows:
        if r["effect"] != "null":
            by[r["effect"]].append(r["first"] == r["effect"])
    for name in candidate_names("physics"):
        hits = by[name]
        print(f"  {name:20s} {sum(hits)}/{len(hits)}")
    nulls = [r for r in rows if r["effect"] == "null"]
    fa = sum(bool(r["named"]) or r["verdict"] != "no_discrepancy" for r in nulls)
    print(f"false alarms on null cases (verdict discrepancy): {fa}/{len(nulls)}")
    gains = defaultdict(list)
    for r in rows:
        if r["effect"] != "null" and r["first"] == r["effect"]:
            for c, g in r["gain_pct"].items():
                gains[c].append(g)
    print("mean held-out RMSE reduction, detected cases:")
    for c, g in gains.items():
        print(f"  {c:22s} {np.mean(g):6.1f} %  (n = {len(g)})")
    td = np.array([r["t_diag_s"] for r in rows])
    tg = np.array([r["t_gen_s"] for r in rows])
    ratio = np.array([r["t_diag_s"] / r["t_replay_s"] for r in rows])
    ns = np.array([r["n_samples"] for r in rows])
    print(f"wall time per data set: diagnosis mean {td.mean():.1f} s, max {td.max():.1f} s "
          f"(= {ratio.mean():.0f} x one nominal replay of the same data); generation mean {tg.mean():.1f} s; "
          f"{ns.mean():.0f} samples (100 Hz) per data set")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float) + "\n")
    return 0


# --------------------------------------------------------------------------- independent simulator

#: words that make a cause name a sensor / estimation cause (the sensor candidates of issue #13
#: item 2 are being written; any name carrying one of these counts as "named as a sensor fault")
SENSOR_WORDS = ("sensor", "bias", "gain", "scale", "offset", "delay", "thermocouple", "estimate")
#: sensor fault of the independent simulator -> the sensor candidates that name it
#: (clutch_analysis.candidates: torque_estimate = bias and gain, thermocouple = offset and lag)
RIGHT_SENSOR = {
    "torque_bias": {"torque_estimate"}, "torque_gain": {"torque_estimate"},
    "speed_scale": {"engine_speed_scale", "clutch_speed_scale"}, "tc_lag": {"thermocouple"},
    "tc_offset": {"thermocouple"}, "channel_delay": {"torque_delay"},
}
PHYSICAL = ("friction_fade", "cushion_softening", "touch_point_drift", "convection", "heat_partition",
            "slip_speed_friction", "pressure_friction", "actuator_lag")


def is_sensor_name(name: str | None) -> bool:
    return bool(name) and name not in PHYSICAL and any(w in name for w in SENSOR_WORDS)


def right_sensor(name: str | None, fault: str) -> bool:
    return name in RIGHT_SENSOR.get(fault, ())


def add_independent_arguments(ap) -> None:
    ap.add_argument("--cases", type=int, default=24, help="number of independent cases (the plan's first N)")
    ap.add_argument("--seed", type=int, default=13, help="base seed of the independent cases")
    ap.add_argument("-j", "--workers", type=int, default=1,
                    help="parallel cases on a Dask LocalCluster (clutch_fleet.tasks.dask_client); 1 = sequential")
    ap.add_argument("--keep", default=None, help="also keep the generated CSV logs in this directory")
    ap.add_argument("--from-json", default=None,
                    help="print the summary of the raw results of an earlier run (its --json file) instead of running")


def case_plan(n: int, seed: int, quick: bool) -> list[dict]:
    """The independent cases: nulls (100 Hz / 1 kHz, fine step, data as it comes), every effect family
    and every sensor fault, sizes small / medium / large, noise x0.5 .. x2, interleaved so that the
    first N cover a mix."""
    from clutch_analysis.independent import FAULTS
    # one family per mechanism first, so that a short plan covers every mechanism
    families = ("fade_saturating", "cushion_onset", "touch_energy", "slip_exponential", "pressure_saturating",
                "convection_speed", "partition_temp", "lag_second_order", "fade_knee_shift", "cushion_quadratic",
                "lag_dead_time", "fade_linear", "convection_const")
    if quick:
        return [dict(kind="null", family=None, rate_hz=100.0, noise_scale=1.0, seed=seed),
                dict(kind="effect", family="fade_saturating", size_class="large", rate_hz=100.0, noise_scale=1.0,
                     seed=seed + 1),
                dict(kind="fault", family="torque_bias", size_class="large", rate_hz=100.0, noise_scale=1.0,
                     seed=seed + 2)]
    noises = (0.5, 1.0, 2.0)
    sizes = ("large", "medium", "small")
    nulls = [dict(kind="null", rate_hz=100.0, noise_scale=1.0), dict(kind="null", rate_hz=1000.0, noise_scale=1.0),
             dict(kind="null", rate_hz=100.0, noise_scale=0.5, step_s=0.0005, condition="fine step 0.5 ms"),
             dict(kind="null", rate_hz=100.0, noise_scale=2.0),
             dict(kind="null", rate_hz=50.0, noise_scale=1.0, jitter=True, condition="50 Hz, jitter"),
             dict(kind="null", rate_hz=100.0, noise_scale=1.0, initial_temp_k=340.0,
                  condition="initial temperature 340 K"),
             dict(kind="null", rate_hz=100.0, noise_scale=1.0, start_mid=True, condition="starts mid-engagement"),
             dict(kind="null", rate_hz=100.0, noise_scale=1.0, thermocouple=False, condition="no thermocouple")]
    effects = [dict(kind="effect", family=f, size_class=sizes[k % 3], rate_hz=(100.0, 1000.0)[k % 2],
                    noise_scale=noises[k % 3]) for k, f in enumerate(families)]
    faults = [dict(kind="fault", family=f, size_class=sizes[(k + 1) % 3], rate_hz=(1000.0, 100.0)[k % 2],
                   noise_scale=noises[(k + 1) % 3]) for k, f in enumerate(FAULTS)]
    plan = []
    # interleave: effect, effect, fault, null, ...
    ie, ifa, inu = iter(effects), iter(faults), iter(nulls)
    pattern = ["null", "effect", "effect", "fault", "effect", "null", "effect", "fault"]
    srcs = {"null": inu, "effect": ie, "fault": ifa}
    exhausted = set()
    while len(exhausted) < 3:
        for p in pattern:
            nxt = next(srcs[p], None)
            if nxt is None:
                exhausted.add(p)
            else:
                plan.append(nxt)
    for k, c in enumerate(plan):
        c.setdefault("family", None)
        c["seed"] = seed + k
    return plan[:n]


def run_case(spec: dict, keep_dir: str | None = None) -> dict:
    """Generate one independent case, write and read it back as a user would, diagnose it."""
    import tempfile
    from clutch_analysis import independent as ind
    from clutch_analysis.measured import read_csv, write_csv
    cond = {k: spec[k] for k in ("step_s", "jitter", "initial_temp_k", "start_mid", "thermocouple") if k in spec}
    case = ind.draw_case(spec["seed"], spec["kind"], spec.get("family"), size_class=spec.get("size_class"),
                         rate_hz=spec["rate_hz"], noise_scale=spec["noise_scale"], **cond)
    t0 = time.perf_counter()
    try:
        data, truth, _ = ind.generate(case)
    except RuntimeError as exc:       # a manoeuvre that does not finish (reported, not scored)
        return {"spec": spec, "error": str(exc), "truth": case.truth()}
    t_gen = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(keep_dir or tmp) / f"independent_{spec['seed']}_{spec['kind']}_{spec.get('family') or 'null'}.csv"
        if path.exists():
            path.unlink()
        write_csv(data, path, comment="independent launch simulator (clutch_analysis/independent.py)")
        data = read_csv(path)
    _, rs, _ = load_settings()
    res, t_diag, t_rep = timed_diagnosis(data, rs)
    j = res.as_json()
    named = [c["name"] for c in j["causes"]]
    return {"spec": spec, "truth": truth, "condition": spec.get("condition", ""), "verdict": j["verdict"],
            "named": named, "first": named[0] if named else None, "causes": j["causes"], "extended": j["extended"],
            "kind": j["kind"], "candidates": j["candidates"], "where": j["where"],
            "detection_limits": j.get("detection_limits"), "n_samples": data.n, "rate_hz": spec["rate_hz"],
            "t_gen_s": t_gen, "t_diag_s": t_diag, "t_replay_s": t_rep,
            "ratio": {c: round(v["ratio_to_budget"], 2) for c, v in j["nominal"].items() if not c.startswith("_")}}


def _interval_hit(row) -> bool | None:
    """True value inside the reported 95 % interval (first cause's own fit, +-1.96 sigma), None when
    the case has no mapped true value or the named cause does not carry that parameter."""
    tp = row["truth"].get("true_params") or {}
    if not tp:
        return None
    for c in row["causes"]:
        for p, v in tp.items():
            if p in c["params"]:
                sd = c["uncertainty"].get(p, float("nan"))
                return bool(abs(c["params"][p] - v) <= 1.96 * sd)
    return False


def above_detection_limit(row) -> bool:
    """An effect above what the data set reveals, by the criterion of the diagnosis's own detection
    limits (``_detection_limits``, basis 'bic'): the verdict is 'discrepancy' and the true
    mechanism's own candidate (its best family member) improves the BIC by at least
    ``min_delta_bic``.  Independent of the ranking that "right cause first" scores."""
    if row.get("verdict") != "discrepancy" or "candidates" not in row:
        return False
    ds, _, _ = load_settings()
    mech = row["truth"]["mechanism"]
    return any(c["name"] == mech and c["delta_bic"] <= -ds.min_delta_bic for c in row["candidates"])


def _pct(k, n):
    return f"{k}/{n} ({100.0 * k / n:.0f} %)" if n else "0/0"


def bench_independent(args) -> int:
    if args.from_json:
        raw = json.loads(Path(args.from_json).read_text())
        rows = raw["rows"] if isinstance(raw, dict) else raw
        print(f"independent launch simulator: {len(rows)} cases read from {args.from_json}")
        if isinstance(raw, dict):
            print(f"  (raw results of `{raw['command']}`; load average at its start {raw['load_start']}, "
                  f"at its end {raw['load_end']})")
        for r in rows:
            _print_row(r)
        summarize([r for r in rows if "error" not in r])
        return 0
    import os
    import shlex
    load_start = f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs"
    plan = case_plan(args.cases, args.seed, args.quick)
    print(f"independent launch simulator: {len(plan)} cases, seed {args.seed}, "
          f"{'Dask LocalCluster with %d workers' % args.workers if args.workers > 1 else 'sequential'}")
    rows = []
    if args.workers > 1:
        from clutch_fleet.tasks import dask_client
        from distributed import as_completed
        with dask_client(workers=args.workers) as client:
            futs = [client.submit(run_case, sp, args.keep, pure=False) for sp in plan]
            for f in as_completed(futs):
                rows.append(f.result())
                _print_row(rows[-1])
    else:
        for sp in plan:
            rows.append(run_case(sp, args.keep))
            _print_row(rows[-1])
    rows.sort(key=lambda r: r["spec"]["seed"])
    for r in [r for r in rows if "error" in r]:
        print(f"seed {r['spec']['seed']}: not generated ({r['error']})")
    summarize([r for r in rows if "error" not in r])
    if args.json:
        raw = {"command": shlex.join([".venv/bin/python", "bench/bench_diagnose.py", *sys.argv[1:]]),
               "load_start": load_start, "load_end": f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs",
               "rows": rows}
        Path(args.json).write_text(json.dumps(raw, indent=1, default=float) + "\n")
    return 0


def _print_row(r) -> None:
    if "error" in r:
        print(f"seed {r['spec']['seed']:4d} not generated: {r['error']}", flush=True)
        return
    t = r["truth"]
    what = t["kind"] if t["kind"] == "null" else f"{t['family']} ({t['mechanism']}, {t.get('size_class') or '-'})"
    print(f"seed {r['spec']['seed']:4d} {what:58s} {r['rate_hz']:5.0f} Hz x{r['spec']['noise_scale']:.1f} "
          f"{r['condition']:26s} -> {r['verdict']:15s} first {r['first']!s:22s} diag {r['t_diag_s']:6.1f} s", flush=True)


def summarize(rows) -> None:
    print()
    eff = [r for r in rows if r["truth"]["kind"] == "effect"]
    flagged = [r for r in eff if r["verdict"] == "discrepancy"]
    right = [r for r in eff if r["first"] == r["truth"]["mechanism"]]
    has_limits = any(r.get("detection_limits") for r in rows)
    print("right cause first (effects):")
    print(f"  over all effects        {_pct(len(right), len(eff))}")
    print(f"  over flagged effects    {_pct(sum(r in right for r in flagged), len(flagged))}  "
          f"(verdict discrepancy; {'Diagnosis reports detection limits' if has_limits else 'Diagnosis reports no detection limit yet: no above-the-limit subset'})")
    above = [r for r in eff if above_detection_limit(r)]
    if all("candidates" in r for r in eff):
        print(f"  above the detection limit {_pct(sum(r in right for r in above), len(above))}  (the true mechanism's "
              f"own fit improves the BIC by >= min_delta_bic: the criterion of the reported limit; issue #13: >= 90 %)")
    for sc in ("large", "medium", "small"):
        sub = [r for r in eff if r["truth"].get("size_class") == sc]
        if sub:
            print(f"  size {sc:7s}            {_pct(sum(r in right for r in sub), len(sub))}, "
                  f"flagged {sum(r['verdict'] == 'discrepancy' for r in sub)}")
    by = defaultdict(list)
    for r in eff:
        by[r["truth"]["mechanism"]].append(r)
    for mech, sub in sorted(by.items()):
        firsts = ", ".join(f"{r['truth']['family']}: {r['first'] or r['verdict']}" for r in sub)
        print(f"  {mech:20s} {sum(r in right for r in sub)}/{len(sub)}   [{firsts}]")
    nulls = [r for r in rows if r["truth"]["kind"] == "null"]
    fa = [r for r in nulls if r["verdict"] != "no_discrepancy"]
    print(f"false alarms on null cases (verdict discrepancy): {_pct(len(fa), len(nulls))}")
    for r in nulls:
        print(f"  {r['rate_hz']:5.0f} Hz x{r['spec']['noise_scale']:.1f} {r['condition'] or 'plain':26s} -> "
              f"{r['verdict']:15s} first {r['first']!s:20s} ratio to budget {r['ratio']}")
    fl = [r for r in rows if r["truth"]["kind"] == "fault"]
    named_s = [r for r in fl if is_sensor_name(r["first"])]
    right_s = [r for r in fl if right_sensor(r["first"], r["truth"]["family"])]
    print(f"sensor faults: flagged {_pct(sum(r['verdict'] == 'discrepancy' for r in fl), len(fl))}, "
          f"named as a sensor fault {_pct(len(named_s), len(fl))}, the right sensor {_pct(len(right_s), len(fl))}, "
          f"named as physics {_pct(sum(r['first'] in PHYSICAL for r in fl), len(fl))}")
    for r in fl:
        print(f"  {r['truth']['family']:14s} size {r['truth']['size']:.4g} -> {r['verdict']:15s} first {r['first']!s}")
    hits = [h for h in (_interval_hit(r) for r in eff) if h is not None]
    print(f"interval coverage (true value inside the first cause's +-1.96 sigma, cases with a mapped true value): "
          f"{_pct(sum(hits), len(hits))}")
    for rate in sorted({r["rate_hz"] for r in rows}):
        sub = [r for r in rows if r["rate_hz"] == rate]
        td = np.array([r["t_diag_s"] for r in sub])
        ratio = np.array([r["t_diag_s"] / r["t_replay_s"] for r in sub])
        print(f"seconds per data set at {rate:5.0f} Hz: diagnosis median {np.median(td):.1f} s, max {td.max():.1f} s "
              f"(median {np.median(ratio):.0f} x one nominal replay of the same data, measured in the same run; "
              f"n = {len(sub)}, {np.mean([r['n_samples'] for r in sub]):.0f} samples)")
    tg = np.array([r["t_gen_s"] for r in rows])
    print(f"generation (independent simulator, RK4) mean {tg.mean():.1f} s per data set")


if __name__ == "__main__":
    sys.exit(main())
