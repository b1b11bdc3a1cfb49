"""Sweep throughput on Dask (issue #14): cases per second with 1 and 2 workers, scheduler overhead
per case against the case time, memory per worker, and the arithmetic for 10,000 cases on 64 cores.

    .venv/bin/python bench/bench_sweep.py [--cases 8] [--engagements 1]

Cases: launch1 x ``--engagements`` with the mMPC and the lumped thermal model (a mass x grade
table); each run gets a fresh output directory (no case is skipped).  A LocalCluster of N
single-threaded worker processes is started per run; its start-up is timed apart.  Overhead per
case = (wall of the task loop x workers - sum of the in-worker case times) / cases.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import psutil
import yaml
from distributed import Client, LocalCluster

from clutch_fleet.case import run_case
from clutch_fleet.spec import build_cases, load_spec
from clutch_fleet.tasks import run_tasks


def _spec(d: Path, n: int, engagements: int) -> Path:
    rows = [{"plant.vehicle.mass_kg": 1400.0 + 50.0 * i, "scenario.road_grade_rad": 0.02 * (i % 3)} for i in range(n)]
    sec = {"name": "bench", "scenario": "launch1", "controller": "mmpc", "thermal": "lumped", "temps": "estimate",
           "engagements": engagements, "design": "table", "seed": 0, "samples": 0, "map_x": "", "map_y": "",
           "map_panels": "", "factors": {"plant.vehicle.mass_kg": {}, "scenario.road_grade_rad": {}}, "cases": rows}
    p = d / "bench.yaml"
    p.write_text(yaml.safe_dump({"sweep": {"ros__parameters": sec}}))
    return p


def _rss_mb():
    return psutil.Process().memory_info().rss / 2 ** 20


def run(n_workers: int, cases) -> dict:
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           host="127.0.0.1")
    client = Client(cluster)
    startup = time.perf_counter() - t0
    results = []
    try:
        client.run(lambda: __import__("clutch_fleet.case"))      # imports, as a long sweep amortises them
        t1 = time.perf_counter()
        run_tasks(client, run_case, cases, [f"bench-{n_workers}-{c.key}" for c in cases],
                  lambda c, r: results.append(r))
        wall = time.perf_counter() - t1
        mem = client.run(_rss_mb)
    finally:
        client.close()
        cluster.close()
    case_s = sum(r.wall_s for r in results)
    return {"workers": n_workers, "cases": len(results), "startup_s": startup, "wall_s": wall,
            "cases_per_s": len(results) / wall, "mean_case_s": case_s / len(results),
            "overhead_per_case_s": (wall * n_workers - case_s) / len(results),
            "worker_rss_mb": max(mem.values()), "errors": sum(r.error is not None for r in results)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=8)
    ap.add_argument("--engagements", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        cases = build_cases(load_spec(_spec(Path(d), a.cases, a.engagements)))
    res = [run(1, cases), run(2, cases)]
    ratio = res[1]["cases_per_s"] / res[0]["cases_per_s"]
    per_case = res[0]["mean_case_s"] + max(res[0]["overhead_per_case_s"], 0.0)
    total_64 = 10_000 * per_case / 64
    if a.json:
        print(json.dumps({"runs": res, "speedup_2_vs_1": ratio, "hours_10000_on_64": total_64 / 3600}, indent=2))
        return 0
    print(f"cases: launch1 x {a.engagements}, mMPC + lumped thermal, {a.cases} per run")
    print(f"{'workers':>7} {'startup_s':>9} {'wall_s':>7} {'cases/s':>8} {'case_s':>7} {'overhead/case_s':>15} "
          f"{'worker_MB':>9}")
    for r in res:
        print(f"{r['workers']:>7} {r['startup_s']:9.2f} {r['wall_s']:7.2f} {r['cases_per_s']:8.3f} "
              f"{r['mean_case_s']:7.2f} {r['overhead_per_case_s']:15.3f} {r['worker_rss_mb']:9.0f}")
    print(f"speed-up 2 vs 1 worker: {ratio:.2f}x (target >= 1.8x on 2 free cores)")
    print(f"10,000 cases on 64 cores: 10000 x {per_case:.2f} s / 64 = {total_64:.0f} s = {total_64 / 60:.1f} min "
          f"(+ cluster start-up; one case = case time + overhead on 1 worker)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
