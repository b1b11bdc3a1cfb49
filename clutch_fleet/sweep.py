"""``clutch sweep``: a design of experiments over the closed loop, on Dask.

:func:`run_sweep` builds the cases of a spec (:mod:`clutch_fleet.spec`), skips those whose result
file is already in ``DIR/cases/`` (same key: same inputs, base configuration and project version),
runs the others on the cluster (:func:`clutch_fleet.tasks.run_tasks`, each result written as it
finishes), then writes from the result files:

* ``sweep.parquet``: one row per case and engagement (:func:`case_rows`; a failed case is one row
  with its ``error``), in design order - the same spec and seed give the same table on one worker
  or many;
* ``summary.md``: counts, the thermal-protection figures and the cases that failed or stalled;
* ``map_fade.png`` / ``map_critical.png``: launches to the fade onset (250 degC) / to the critical
  temperature (300 degC) over ``map_x`` x ``map_y``, one panel per ``map_panels`` value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from clutch_core.config import ConfigError
from clutch_fleet.case import ENGAGEMENT_FIELDS, CaseResult, run_case
from clutch_fleet.spec import SweepSpec, build_cases
from clutch_fleet.table import ResultStore, cell, write_parquet
from clutch_fleet.tasks import Progress, atomic_write_text, dask_client, run_tasks

__all__ = ["SweepRun", "run_sweep", "case_rows", "prepare_out"]


@dataclass(frozen=True)
class SweepRun:
    out: Path
    total: int                  # cases of the spec
    skipped: int                # already done before this run
    ran: int                    # finished in this run
    failed: tuple               # (key, error) the cluster could not run (not stored: a rerun retries)
    interrupted: bool
    results: tuple[CaseResult, ...]   # the finished cases, design order


def prepare_out(out: Path) -> Path:
    """Check ``--out`` before anything runs (nothing is created here)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: --out: exists and is not a directory")
    return out


def case_rows(results, factor_names) -> list[dict]:
    """The table rows of ``results``: per case and engagement, inputs then outputs."""
    rows = []
    for r in results:
        inputs = dict(r.inputs)
        base = {"case": r.index, "key": r.key}
        base.update({n: cell(inputs.get(n)) for n in factor_names})
        base.update({"scenario": r.scenario, "controller": r.controller, "thermal": r.thermal, "temps": r.temps,
                     "engagements": r.engagements})
        tail = {"launches_to_fade": r.launches_to_fade, "launches_to_critical": r.launches_to_critical,
                "fade_onset_k": r.fade_onset_k, "critical_temp_k": r.critical_temp_k,
                "case_stalled": r.stalled, "error": r.error, "version": r.version}
        engs = r.results or (None,)
        for e in engs:
            row = dict(base)
            row["engagement"] = None if e is None else e.engagement
            row.update({k: (None if e is None else _num(getattr(e, k))) for k in ENGAGEMENT_FIELDS})
            row["stalled"] = None if e is None else e.stalled
            row.update(tail)
            rows.append(row)
    return rows


def _num(v):
    return None if v is None else float(v)


def _failed_result(case, error: str) -> CaseResult:
    return CaseResult(index=case.index, key=case.key, inputs=case.inputs, scenario=case.scenario_name,
                      controller=case.controller, thermal=case.thermal, temps=case.temps,
                      engagements=case.engagements, version=case.version, fade_onset_k=None, critical_temp_k=None,
                      launches_to_fade=None, launches_to_critical=None, stalled=None, error=error, wall_s=0.0,
                      results=())


def run_sweep(spec: SweepSpec, out: Path, *, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True) -> SweepRun:
    """Run the cases of ``spec`` not yet in ``out/cases`` and write the table, summary and maps."""
    out = prepare_out(out)
    cases = build_cases(spec)
    store = ResultStore(out / "cases")
    done = {k: CaseResult.from_json(v) for k, v in store.load([c.key for c in cases]).items()}
    todo = [c for c in cases if c.key not in done]
    skipped = len(done)
    ran, failed, interrupted = 0, (), False
    if not todo:
        out.mkdir(parents=True, exist_ok=True)
    else:
        def on_result(case, res: CaseResult):
            store.save(case.key, res.as_json())
            done[case.key] = res
        with dask_client(scheduler, workers) as client:      # a bad --scheduler: nothing written
            out.mkdir(parents=True, exist_ok=True)
            bar = Progress(len(todo), f"{spec.settings.name}: cases") if progress else None
            tr = run_tasks(client, run_case, todo, [f"case-{c.key}" for c in todo], on_result, bar)
        ran, interrupted = tr.done, tr.interrupted
        by_task = {f"case-{c.key}": c for c in todo}
        failed = tuple((by_task[k].key, err) for k, err in tr.failed)
    lost = {k: err for k, err in failed}
    results = tuple(done[c.key] if c.key in done else _failed_result(c, f"not run: {lost[c.key]}")
                    for c in cases if c.key in done or c.key in lost)
    names = [f.name for f in spec.factors]
    write_parquet(case_rows(results, names), out / "sweep.parquet")
    atomic_write_text(out / "spec.yaml", spec.text)
    figures = write_maps(spec, results, out)
    run = SweepRun(out, len(cases), skipped, ran, failed, interrupted, results)
    atomic_write_text(out / "summary.md", summary_markdown(spec, run, figures))
    return run


def _fmt_launches(v, n) -> str:
    return f"> {n}" if v is None else str(v)


def summary_markdown(spec: SweepSpec, run: SweepRun, figures: list[str]) -> str:
    st = spec.settings
    res = run.results
    ok = [r for r in res if r.error is None]
    err = [r for r in res if r.error is not None]
    stalled = [r for r in ok if r.stalled]
    L = [f"# Sweep `{st.name}`", "",
         f"Spec `{Path(spec.path).name}`: {st.design}, {run.total} cases, scenario {st.scenario}, controller "
         f"{st.controller}, thermal {st.thermal}, temps {st.temps}, {st.engagements} back-to-back launches per case.",
         "",
         f"* finished: {len(res) - len(run.failed)} of {run.total} ({run.skipped} from an earlier run, {run.ran} now)"
         + ("; **interrupted** (rerun the same command to finish)" if run.interrupted else ""),
         f"* failed cases (a row with their error): {len(err)}; engine stalled: {len(stalled)}",
         ""]
    if ok:
        fade = [r.launches_to_fade for r in ok]
        crit = [r.launches_to_critical for r in ok]
        reached = [v for v in fade if v is not None]
        L += ["## Thermal protection", "",
              f"Launches until the interface peak reaches the fade onset "
              f"({ok[0].fade_onset_k - 273.15:.0f} degC, `plant.friction.fade_onset_k`) and the critical point "
              f"({ok[0].critical_temp_k - 273.15:.0f} degC, `plant.friction.critical_temp_k`); "
              f"'> n' = not within the n launches of the case.", "",
              f"* fade onset reached in {len(reached)} of {len(ok)} cases"
              + (f", after {min(reached)} launches at the worst" if reached else ""),
              f"* critical point reached in {sum(v is not None for v in crit)} of {len(ok)} cases", ""]
        if len(res) <= 64:
            names = [f.name for f in spec.factors]
            L += ["| case | " + " | ".join(names) + " | launches to fade | to critical | last interface peak [K] "
                  "| stalled |", "|---" * (len(names) + 5) + "|"]
            for r in ok:
                inp = dict(r.inputs)
                peak = r.results[-1].interface_peak_k if r.results else math.nan
                L.append(f"| {r.index} | " + " | ".join(f"{inp[n]}" for n in names)
                         + f" | {_fmt_launches(r.launches_to_fade, r.engagements)} | "
                           f"{_fmt_launches(r.launches_to_critical, r.engagements)} | {peak:.1f} | "
                           f"{'yes' if r.stalled else 'no'} |")
            L.append("")
    if err:
        L += ["## Failed cases", ""] + [f"* case {r.index} (`{r.key}`): {r.error}" for r in err[:50]] + [""]
    if figures:
        L += ["## Calibration map", ""] + [f"![{f}]({f})" for f in figures] + [""]
    L += ["Table: `sweep.parquet` (one row per case and engagement); per-case results: `cases/<key>.json`.", ""]
    return "\n".join(L)


def _map_axes(spec: SweepSpec):
    names = [f.name for f in spec.factors]
    st = spec.settings
    x = st.map_x or names[0]
    y = st.map_y or next((n for n in names if n != x), "")
    panels = st.map_panels
    return x, y, panels


def write_maps(spec: SweepSpec, results, out: Path) -> list[str]:
    """The calibration maps (PNG, atomically); [] when no case finished."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in results if r.error is None]
    if not ok:
        return []
    x, y, pan = _map_axes(spec)
    names = []
    for attr, label, fname in (("launches_to_fade", "fade onset", "map_fade.png"),
                               ("launches_to_critical", "critical temperature", "map_critical.png")):
        groups: dict = {}
        for r in ok:
            inp = dict(r.inputs)
            groups.setdefault(inp.get(pan) if pan else None, []).append(r)
        keys = sorted(groups, key=lambda k: (str(type(k)), k if isinstance(k, (int, float, str)) else str(k)))
        fig, axes = plt.subplots(1, len(keys), figsize=(4.2 * len(keys) + 0.8, 3.8), squeeze=False)
        n_max = max(r.engagements for r in ok)
        cx, xlabels = _axis_coder(ok, x)
        cy, ylabels = _axis_coder(ok, y) if y else ((lambda v: 0.0), None)
        sc = None
        for ax, k in zip(axes[0], keys):
            # the worst case (fewest launches) of the cases at each (x, y)
            cells: dict = {}
            for r in groups[k]:
                inp = dict(r.inputs)
                pt = (cx(inp.get(x)), cy(inp.get(y)))
                v = getattr(r, attr)
                v = r.engagements + 1 if v is None else v
                cells[pt] = min(cells.get(pt, v), v)
            xs, ys, vs = zip(*[(px, py, v) for (px, py), v in sorted(cells.items())])
            sc = ax.scatter(xs, ys, c=vs, s=900, marker="s", cmap="RdYlGn", vmin=1, vmax=n_max + 1)
            for px, py, v in zip(xs, ys, vs):
                ax.annotate(f"> {v - 1}" if v > n_max else str(v), (px, py), ha="center", va="center", fontsize=9)
            if xlabels:
                ax.set_xticks(range(len(xlabels)), xlabels)
            if ylabels:
                ax.set_yticks(range(len(ylabels)), ylabels)
            ax.set_xlabel(x)
            ax.set_ylabel(y or "-")
            ax.set_title(f"{pan} = {k}" if pan else spec.settings.name, fontsize=9)
            ax.margins(0.25)
        fig.suptitle(f"launches to the {label} ({'worst case per cell' if len(spec.factors) > 3 else 'per case'})",
                     fontsize=10)
        fig.colorbar(sc, ax=list(axes[0]), label="launches")
        tmp = out / f".{fname}.tmp.png"
        fig.savefig(tmp, dpi=90)
        plt.close(fig)
        tmp.replace(out / fname)
        names.append(fname)
    return names


def _axis_coder(results, name):
    """value -> plot coordinate of factor ``name``: numbers as they are, anything else by its rank."""
    vals = [dict(r.inputs).get(name) for r in results]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return float, None
    labels = sorted({str(v) for v in vals})
    return (lambda v: float(labels.index(str(v)))), labels
