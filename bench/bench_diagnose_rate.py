"""Seconds per diagnosis of a null log at 100 Hz against the same recipe logged at 1 kHz (issue #13 item 6).

The 1 kHz log is decimated to the replay's 100 Hz before the replay (anti-alias FIR,
``clutch_analysis/measured.py`` ``resample_uniform``); the target is a 1 kHz diagnosis costing
at most 1.5 x the 100 Hz one.  Both are measured in the same run (the 100 Hz log is the peer),
with the machine's load average printed; also the verdicts (null physics: ``no_discrepancy``)
and the time to load the CSV files.

    python bench/bench_diagnose_rate.py [--seed 5200] [--repeat 2]

The first diagnosis of a process also builds the thermal basis (cached after): use
``--repeat 2`` and read the best.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clutch_analysis.diagnose import diagnose  # noqa: E402
from clutch_analysis.generator import generate  # noqa: E402
from clutch_analysis.measured import load_measured, write_csv  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=5200)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for rate, period in (("100 Hz", 0.01), ("1 kHz", 0.001)):
            data, _ = generate(seed=args.seed, sample_period_s=period)
            files[rate] = Path(tmp) / f"null_{period}.csv"
            write_csv(data, files[rate])
        best = {}
        for _ in range(args.repeat):
            for rate, f in files.items():
                t0 = time.perf_counter()
                data = load_measured(f)
                t_load = time.perf_counter() - t0
                t0, c0 = time.perf_counter(), time.process_time()
                res = diagnose(data)
                t_diag, cpu = time.perf_counter() - t0, time.process_time() - c0
                best[rate] = min(best.get(rate, float("inf")), t_load + t_diag)
                # CPU seconds as well: on a shared machine the wall time follows the others' load
                print(f"{rate:6s} {data.n:6d} samples: load {t_load:5.2f} s, diagnose {t_diag:6.1f} s wall, "
                      f"{cpu:6.1f} s CPU, verdict {res.verdict}  (load average {os.getloadavg()[0]:.1f})", flush=True)
    print(f"1 kHz / 100 Hz seconds per data set (best of {args.repeat}): "
          f"{best['1 kHz']:.1f} / {best['100 Hz']:.1f} = {best['1 kHz'] / best['100 Hz']:.2f} (target <= 1.5)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
