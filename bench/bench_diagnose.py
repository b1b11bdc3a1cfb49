"""Benchmark of ``clutch diagnose`` on generated data with hidden effects (seeded sweep).

For every candidate effect, several seeded magnitudes (drawn in the realistic ranges of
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

    python bench/bench_diagnose.py                 # 8 candidates x 2 magnitudes x 2 noise + 4 null
    python bench/bench_diagnose.py --quick         # 8 candidates x 1 + 2 null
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

import docs_figures  # noqa: E402  (bench/docs_figures.py)


def replay_accuracy() -> int:
    """RMS replay error per channel on noise-free nominal generated data (default recipe)."""
    from clutch_analysis.diagnose import Comparison
    from clutch_plant.params import load_plant_params
    from clutch_thermal.params import load_thermal_params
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
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=2, help="magnitudes per candidate")
    ap.add_argument("--noise", default="1,2", help="noise scales, comma separated")
    ap.add_argument("--null", type=int, default=2, help="null cases per noise scale")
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
    noises = [1.0] if args.quick else [float(x) for x in args.noise.split(",")]
    seeds = 1 if args.quick else args.seeds
    n_null = 1 if args.quick else args.null
    st = load_generator_settings()
    _, rs, _ = load_settings()
    cases = []
    for noise in noises:
        for k, name in enumerate(candidate_names()):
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
        t0 = time.perf_counter()
        res = diagnose(data)
        t_diag = time.perf_counter() - t0
        # peer measured in the same run: one nominal replay of the same data (thermal basis cached)
        from clutch_plant.params import load_plant_params
        from clutch_thermal.params import load_thermal_params
        rep = BatchReplay(data, load_plant_params(), load_thermal_params(), rs)
        t0 = time.perf_counter()
        rep.run(rep.theta0[None])
        t_rep = time.perf_counter() - t0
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
    for name in candidate_names():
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


if __name__ == "__main__":
    sys.exit(main())
