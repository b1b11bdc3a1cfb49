"""``clutch sweep SPEC.yaml [--out DIR] [--scheduler ADDRESS] [--workers N] [--json]``.

Runs the design of experiments of a sweep spec (:mod:`clutch_fleet.spec`) on Dask distributed
(:func:`clutch_fleet.sweep.run_sweep`): a LocalCluster of ``--workers`` single-threaded processes
(default: one per core) or the ``dask scheduler`` at ``--scheduler``.  Writes ``DIR/cases/<key>.json``
as cases finish, then ``DIR/sweep.parquet``, ``summary.md`` and the calibration maps; a rerun
skips the cases already done.  A bad spec is one line naming the file and the field, exit 2,
nothing written.  Ctrl-C keeps what finished (exit 130).
"""

from __future__ import annotations

import json
from pathlib import Path

from clutch_fleet.spec import load_spec
from clutch_fleet.sweep import prepare_out, run_sweep

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser("sweep", help="design of experiments over the closed loop, on Dask",
                              description="Run every case of SPEC (full factorial, Latin hypercube or a table over "
                                          "scenario and config/ fields) through the closed loop of clutch simulate.")
    p.add_argument("spec", metavar="SPEC", help="sweep spec YAML (e.g. config/sweeps/demo.yaml)")
    p.add_argument("--out", default=None, help="output directory (default results/sweeps/<name>)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing dask scheduler, e.g. tcp://host:8786 (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--json", action="store_true", help="print the run summary as JSON")
    return p


def run(args) -> int:
    spec = load_spec(args.spec)
    out = prepare_out(Path(args.out) if args.out else Path("results") / "sweeps" / spec.settings.name)
    res = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers)
    errors = sum(r.error is not None for r in res.results)
    if args.json:
        print(json.dumps({"out": str(res.out), "cases": res.total, "skipped": res.skipped, "ran": res.ran,
                          "failed_cases": errors, "not_run": [k for k, _ in res.failed],
                          "interrupted": res.interrupted}, indent=2))
    else:
        print(f"{spec.settings.name}: {res.total} cases, {res.skipped} already done, {res.ran} run now, "
              f"{errors} with an error")
        print(f"wrote {res.out}/ (sweep.parquet, summary.md, map_fade.png, map_critical.png, cases/)")
    if res.interrupted:
        print("interrupted: the finished cases are kept; rerun the same command to finish")
        return 130
    return 1 if res.failed else 0
