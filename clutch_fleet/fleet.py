"""Fleet diagnosis: many measured logs diagnosed in parallel on Dask (``clutch diagnose LOG...``).

Each log (a CSV file or a rosbag2) is one task, :func:`diagnose_log`, on a worker: the same
:func:`clutch_analysis.measured.load_measured` and :func:`clutch_analysis.diagnose.diagnose` as the
single-log ``clutch diagnose``.  A log that cannot be read or replayed is a row with its error.
Results go to ``DIR/logs/<key>.json`` as they finish (key: hash of the log's bytes, the parameter
files and the project's version; a rerun skips the logs already done), then ``DIR/diagnoses.parquet``
(one row per log), ``summary.md`` (cause histogram, uncertain verdicts) and ``causes.png``.

*Uncertain*: two causes explain the same residual (a confusion), a discrepancy that no candidate
explains, or a fit that stopped before converging.
"""

from __future__ import annotations

import glob
import hashlib
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

from clutch_analysis.diagnose import diagnose
from clutch_analysis.measured import load_measured
from clutch_core.config import ConfigError
from clutch_fleet.case import project_version
from clutch_fleet.table import ResultStore, cell, write_parquet
from clutch_fleet.tasks import Progress, atomic_write_text, dask_client, run_tasks
from clutch_plant.params import default_plant_path, load_plant_params
from clutch_thermal.params import default_path as default_thermal_path
from clutch_thermal.params import load_thermal_params

__all__ = ["LogTask", "LogResult", "expand_logs", "diagnose_log", "run_fleet"]

_LOADERS = {"plant": load_plant_params, "thermal": load_thermal_params}


@dataclass(frozen=True)
class LogTask:
    index: int
    key: str
    path: str                   # absolute path (workers on other machines need the same path)
    plant_path: str
    thermal_path: str


@dataclass(frozen=True)
class LogResult:
    index: int
    key: str
    log: str
    verdict: str | None              # no_discrepancy | discrepancy
    first_cause: str | None
    causes: tuple[str, ...]
    fitted: tuple[tuple[str, float, float], ...]    # (parameter, value, 1-sigma) of the extended model
    heldout_gain_pct: float | None   # mean over channels of the held-out RMSE reduction
    uncertain: bool
    uncertain_reason: str | None
    error: str | None
    wall_s: float


def expand_logs(args) -> list[Path]:
    """Files, bag directories or glob patterns -> sorted unique paths (ConfigError if one matches nothing)."""
    out = []
    for a in args:
        hits = sorted(glob.glob(a)) if any(ch in a for ch in "*?[") else [a]
        if not hits or not all(Path(h).exists() for h in hits):
            raise ConfigError(f"{a}: no such log (file, bag directory or glob)")
        out += [Path(h).resolve() for h in hits]
    return sorted(set(out))


def _digest_path(p: Path, h) -> None:
    files = [p] if p.is_file() else sorted(f for f in p.rglob("*") if f.is_file())
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())


def _key(path: Path, plant: Path, thermal: Path, version: str) -> str:
    h = hashlib.sha256(version.encode())
    for p in (path, plant, thermal):
        _digest_path(p, h)
    return h.hexdigest()[:20]


def diagnose_log(task: LogTask) -> LogResult:
    """Diagnose one log (on a worker); bad data is the row's error."""
    t0 = time.perf_counter()
    base = dict(index=task.index, key=task.key, log=task.path)
    try:
        from_files = (_LOADERS["plant"](task.plant_path), _LOADERS["thermal"](task.thermal_path))
        res = diagnose(load_measured(task.path), *from_files)
    except Exception as exc:  # noqa: BLE001 - a bad log is a row with its error
        return LogResult(**base, verdict=None, first_cause=None, causes=(), fitted=(), heldout_gain_pct=None,
                         uncertain=False, uncertain_reason=None,
                         error=f"{exc.__class__.__name__}: {' '.join(str(exc).split())}",
                         wall_s=time.perf_counter() - t0)
    reasons = []
    if res.confusions:
        reasons.append("confused: " + ", ".join("/".join(c["causes"]) for c in res.confusions))
    if res.verdict == "discrepancy" and not res.causes:
        reasons.append("unexplained discrepancy")
    if any("before converging" in n for n in res.notes):
        reasons.append("fit not converged")
    gains = [g["pct"] for g in res.gain.values()]
    return LogResult(**base, verdict=res.verdict, first_cause=res.causes[0].name if res.causes else None,
                     causes=tuple(c.name for c in res.causes),
                     fitted=tuple((p, float(v), float(sd)) for p, (v, sd) in res.extended.items()),
                     heldout_gain_pct=float(sum(gains) / len(gains)) if gains else None,
                     uncertain=bool(reasons), uncertain_reason="; ".join(reasons) or None, error=None,
                     wall_s=time.perf_counter() - t0)


def run_fleet(logs, out: Path, *, plant_path=None, thermal_path=None, scheduler=None, workers=None,
              progress=True):
    """Diagnose ``logs`` (paths) on the cluster; write the table, summary and histogram into ``out``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: --out: exists and is not a directory")
    plant = Path(plant_path).resolve() if plant_path else default_plant_path()
    thermal = Path(thermal_path).resolve() if thermal_path else default_thermal_path()
    _LOADERS["plant"](str(plant))
    _LOADERS["thermal"](str(thermal))          # bad parameter files fail here, before anything is written
    version = project_version()
    tasks = [LogTask(i, _key(p, plant, thermal, version), str(p), str(plant), str(thermal))
             for i, p in enumerate(logs)]
    store = ResultStore(out / "logs")
    done = {k: LogResult(**_from_json(v)) for k, v in store.load([t.key for t in tasks]).items()}
    todo = [t for t in tasks if t.key not in done]
    interrupted, failed = False, ()
    if not todo:
        out.mkdir(parents=True, exist_ok=True)
    else:
        def on_result(task, res):
            store.save(task.key, asdict(res))
            done[task.key] = res
        with dask_client(scheduler, workers) as client:      # a bad --scheduler: nothing written
            out.mkdir(parents=True, exist_ok=True)
            tr = run_tasks(client, diagnose_log, todo, [f"log-{t.key}" for t in todo], on_result,
                           Progress(len(todo), "logs") if progress else None)
        interrupted, failed = tr.interrupted, tr.failed
    results = [done[t.key] for t in tasks if t.key in done]
    rows = [{"log": r.log, "key": r.key, "verdict": r.verdict, "first_cause": r.first_cause,
             "causes": cell(list(r.causes)), "fitted": cell({p: [v, sd] for p, v, sd in r.fitted}),
             "heldout_gain_pct": r.heldout_gain_pct, "uncertain": r.uncertain,
             "uncertain_reason": r.uncertain_reason, "error": r.error} for r in results]
    write_parquet(rows, out / "diagnoses.parquet")
    hist = Counter(r.first_cause or r.verdict or "error" for r in results)
    figs = _histogram(hist, out)
    atomic_write_text(out / "summary.md", _summary(results, hist, len(tasks), len(tasks) - len(todo), interrupted,
                                                   failed, figs))
    return results, interrupted, failed


def _from_json(d):
    d = dict(d)
    d["causes"] = tuple(d["causes"])
    d["fitted"] = tuple(tuple(x) for x in d["fitted"])
    return d


def _summary(results, hist, total, skipped, interrupted, failed, figs) -> str:
    L = ["# Fleet diagnosis", "",
         f"* logs: {total}; diagnosed {len(results)} ({skipped} from an earlier run)"
         + ("; **interrupted** (rerun to finish)" if interrupted else ""),
         f"* could not run: {len(failed)}; bad logs (a row with their error): "
         f"{sum(r.error is not None for r in results)}", "",
         "## First cause", "", "| first cause / verdict | logs |", "|---|---|"]
    L += [f"| {k} | {v} |" for k, v in sorted(hist.items(), key=lambda kv: (-kv[1], kv[0]))]
    unc = [r for r in results if r.uncertain]
    L += ["", "## Uncertain verdicts", ""]
    L += [f"* `{r.log}`: {r.verdict}, {r.first_cause}: {r.uncertain_reason}" for r in unc] or ["none"]
    bad = [r for r in results if r.error]
    if bad:
        L += ["", "## Logs with an error", ""] + [f"* `{r.log}`: {r.error}" for r in bad]
    L += [""] + [f"![{f}]({f})" for f in figs] + ["", "Table: `diagnoses.parquet` (one row per log).", ""]
    return "\n".join(L)


def _histogram(hist: Counter, out: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not hist:
        return []
    items = sorted(hist.items(), key=lambda kv: (-kv[1], kv[0]))
    fig, ax = plt.subplots(figsize=(7, 0.4 * len(items) + 1.5))
    ax.barh([k for k, _ in items][::-1], [v for _, v in items][::-1], color="tab:blue")
    ax.set_xlabel("logs")
    ax.set_title("first cause per log")
    fig.tight_layout()
    tmp = out / ".causes.tmp.png"
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(out / "causes.png")
    return ["causes.png"]
