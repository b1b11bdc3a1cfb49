"""``clutch diagnose DATA [--params FILE] [--thermal-params FILE] [--report DIR] [--json]``.

Reads a measured data set (CSV or rosbag2, :mod:`clutch_analysis.measured`), diagnoses it
against the nominal parameters (:func:`clutch_analysis.diagnose.diagnose`) and prints a
summary (or, with ``--json``, ``{"verdict", "causes", "gain", ...}``).  ``--report DIR``
writes ``report.md``, ``diagnosis.json``, figures and the extended parameter files
(``plant_extended.yaml`` / ``thermal_extended.yaml``: the nominal files with the fitted
values and their 1-sigma uncertainties); an existing ``DIR`` is refused (exit 2), nothing
is overwritten.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from clutch_core.config import ConfigError
from clutch_analysis.diagnose import diagnose
from clutch_analysis.measured import load_measured
from clutch_plant.params import load_plant_params
from clutch_thermal.params import load_thermal_params
from clutch_plant.params import default_plant_path
from clutch_thermal.params import default_path as default_thermal_path
from clutch_analysis.diagnose import unit as channel_unit
from clutch_fleet.fleet import expand_logs, run_fleet
from clutch_analysis.report import correction_curve_figure

__all__ = ["add_parser", "run", "write_report", "extended_yaml"]


def add_parser(subparsers):
    p = subparsers.add_parser(
        "diagnose", help="compare measured data with the simulation, name the cause, extend the model",
        description="Replay measured data through the model, show where it disagrees, rank candidate "
                    "extensions on held-out engagements, write the extended parameter file.")
    p.add_argument("data", nargs="+", metavar="LOG",
                   help="measured data: a .csv file (docs/diagnose.md schema) or a rosbag2; several LOGs or a glob "
                        "diagnose a fleet in parallel on Dask (one row per log in --out)")
    p.add_argument("--params", default=None, help="nominal plant parameters (default config/plant.yaml)")
    p.add_argument("--thermal-params", default=None, help="nominal thermal parameters (default config/thermal.yaml)")
    p.add_argument("--report", default=None, metavar="DIR", help="write the report here (must not exist)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="fleet mode: an existing dask scheduler, e.g. tcp://host:8786 (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="fleet mode: LocalCluster worker processes (default: one per core)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="fleet mode: output directory (default results/fleet): diagnoses.parquet, summary.md, causes.png")
    return p


def _fleet_mode(args) -> bool:
    return (len(args.data) > 1 or any(ch in args.data[0] for ch in "*?[") or args.scheduler is not None
            or args.out is not None or args.workers is not None)


def run(args) -> int:
    if _fleet_mode(args):
        return run_fleet_mode(args)
    args.data = args.data[0]
    report = Path(args.report) if args.report else None
    if report is not None and report.exists():
        raise ConfigError(f"{report}: already exists (refusing to overwrite; choose a new report directory)")
    data = load_measured(args.data)
    plant = load_plant_params(args.params)
    thermal = load_thermal_params(args.thermal_params)
    res = diagnose(data, plant, thermal)
    if report is not None:
        write_report(res, report, plant_path=args.params, thermal_path=args.thermal_params)
    if args.json:
        print(json.dumps(res.as_json(), indent=2, default=_jsonable))
    else:
        print(summary(res))
        if report is not None:
            print(f"report: {report}/report.md")
    return 0


def run_fleet_mode(args) -> int:
    """Several logs (or a glob) in parallel: one row per log, cause histogram, uncertain verdicts."""
    if args.report is not None:
        raise ConfigError("--report: one log only (the fleet mode writes its table to --out)")
    logs = expand_logs(args.data)
    out = Path(args.out) if args.out else Path("results") / "fleet"
    results, interrupted, failed = run_fleet(logs, out, plant_path=args.params, thermal_path=args.thermal_params,
                                             scheduler=args.scheduler, workers=args.workers)
    if args.json:
        print(json.dumps([{k: v for k, v in r.__dict__.items()} for r in results], indent=2, default=_jsonable))
    else:
        for r in results:
            print(f"{r.verdict or 'error':15s} {r.first_cause or '-':20s} "
                  f"{'uncertain ' if r.uncertain else ''}{r.log}" + (f"  ({r.error})" if r.error else ""))
        print(f"wrote {out}/ (diagnoses.parquet, summary.md, causes.png, logs/)")
    if interrupted:
        print("interrupted: the finished logs are kept; rerun the same command to finish")
        return 130
    return 1 if failed else 0


def _jsonable(o):
    try:
        return float(o)
    except (TypeError, ValueError):
        return str(o)


def _fmt(v: float) -> str:
    if v == 0 or not math.isfinite(v):
        return f"{v:g}"
    return f"{v:.4g}"


def summary(res) -> str:
    lines = [f"verdict: {res.verdict}  ({res.data_source})"]
    lines.append("replay vs measurement (RMSE / sensor noise):")
    for c, v in res.nominal.items():
        if c.startswith("_"):
            continue
        lines.append(f"  {c:22s} {_fmt(v['rmse'])} {v['unit']}  noise {_fmt(v['noise_sigma'])}  "
                     f"ratio {v['ratio_to_noise']:.2f}")
    lim = (res.detection or {}).get("candidates", {})
    if res.verdict == "no_discrepancy":
        lines.append("the nominal model explains the data within the sensor noise: no cause named")
        if lim:
            lines.append("detection limits (nothing above these deviations from nominal is in the data):")
            for name, ps in lim.items():
                lines.append(f"  {name:20s} " + ", ".join(f"{p} {_fmt(v) if v is not None else 'not observable'}"
                                                          for p, v in ps.items()))
        return "\n".join(lines)
    lines.append({"physics": "kind: physics (the model is wrong)", "sensor": "kind: sensor (a measured channel is "
                  "wrong, the model is right)", "unexplained": "kind: unexplained (no candidate explains the "
                  "residual; see the where table)"}.get(res.kind, f"kind: {res.kind}"))
    if res.causes:
        lines.append("causes (best first):")
        for c in res.causes:
            ps = ", ".join(f"{p} = {_fmt(x)} +- {_fmt(s)}" for p, x, s in zip(c.params, c.x, c.std))
            lines.append(f"  {c.name:20s} score {c.score:.3f}  dBIC {c.delta_bic:.0f}  whiteness "
                         f"{c.whiteness:.2f}  {ps}")
        if len(res.extended) > len(res.causes[0].params):
            lines.append("extended model (fitted jointly): "
                         + ", ".join(f"{p} = {_fmt(v)} +- {_fmt(sd)}" for p, (v, sd) in res.extended.items()))
    for conf in res.confusions:
        sep = conf.get("separating_measurement") or {}
        lines.append(f"confused: {conf['causes'][0]} / {conf['causes'][1]} explain the same residual; "
                     f"separate them with {sep.get('measurement', '?')} (fitted models differ by "
                     f"{sep.get('sigmas', float('nan')):.1f} sensor sigmas)")
    if res.gain:
        lines.append("held-out RMSE before -> after:")
        for c, g in res.gain.items():
            lines.append(f"  {c:22s} {_fmt(g['heldout_rmse_before'])} -> {_fmt(g['heldout_rmse_after'])} "
                         f"{g['unit']}  ({g['pct']:.1f} %)")
    for n in res.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- extended parameters

def extended_yaml(nominal_text: str, node: str, values: dict[str, tuple[float, float, str]], source: str) -> str:
    """Nominal YAML text with ``values`` (dotted path -> (value, std, unit)) replaced in place.

    Lines are matched by their indentation path under ``/**/node: ros__parameters:`` (or
    ``node:``); the
    comment becomes ``# [unit] fitted by clutch diagnose from SOURCE: +- std (1 sigma), nominal V``.
    """
    lines = nominal_text.splitlines()
    stack: list[tuple[int, str]] = []
    done = set()
    out = []
    for ln in lines:
        stripped = ln.lstrip(" ")
        if not stripped or stripped.startswith("#") or ":" not in stripped:
            out.append(ln)
            continue
        indent = len(ln) - len(stripped)
        key = stripped.split(":", 1)[0].strip()
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path = [k for _, k in stack] + [key]
        rest = stripped.split(":", 1)[1]
        value_part = rest.split("#", 1)[0].strip()
        if value_part == "":
            stack.append((indent, key))
            out.append(ln)
            continue
        name = ".".join(path[2:])
        # the node's section as clutch_core.config.section_key finds it (/**/node, /node or node)
        if path[0] in (f"/**/{node}", f"/{node}", node) and path[1:2] == ["ros__parameters"] and name in values:
            v, sd, unit = values[name]
            v = [round(x, 12) for x in v] if isinstance(v, (list, tuple)) else v
            out.append(f"{' ' * indent}{key}: {v!r}   # [{unit}] fitted by clutch diagnose from {source}: "
                       f"+- {sd:.3g} (1 sigma), nominal {value_part}")
            done.add(name)
        else:
            out.append(ln)
    missing = sorted(set(values) - done)
    if missing:
        raise ConfigError(f"extended parameters: {missing[0]} not found in the nominal file")
    return "\n".join(out) + "\n"


def write_report(res, outdir: Path, *, plant_path=None, thermal_path=None) -> None:
    """report.md, diagnosis.json, figures and the extended parameter files in a new ``outdir``."""

    outdir = Path(outdir)
    if outdir.exists():
        raise ConfigError(f"{outdir}: already exists (refusing to overwrite)")
    outdir.mkdir(parents=True)
    (outdir / "diagnosis.json").write_text(json.dumps(res.as_json(), indent=2, default=_jsonable) + "\n")
    figs = _figures(res, outdir)
    ext_files = []
    if res.extended:
        # plant / thermal parameters and fitted correction-curve tables; sensor corrections are not
        # parameters of a file (they are in diagnosis.json and report.md)
        by_model = res.extended_values()
        for model, vals in by_model.items():
            if not vals:
                continue
            if model == "plant":
                src, node, name = Path(plant_path or default_plant_path()), "plant_node", "plant_extended.yaml"
            else:
                src, node, name = Path(thermal_path or default_thermal_path()), "thermal_node", "thermal_extended.yaml"
            text = extended_yaml(src.read_text(), node, vals, Path(res.data_source).name)
            (outdir / name).write_text(text)
            ext_files.append(name)
    (outdir / "report.md").write_text(_markdown(res, figs, ext_files))


def _markdown(res, figs, ext_files) -> str:
    L = [f"# Diagnosis of `{res.data_source}`", "", f"**Verdict: {res.verdict}**", ""]
    L += ["## Replay vs measurement", "",
          "| channel | RMSE | sensor noise | RMSE / noise | samples |", "|---|---|---|---|---|"]
    for c, v in res.nominal.items():
        if c.startswith("_"):
            continue
        L.append(f"| {c} | {_fmt(v['rmse'])} {v['unit']} | {_fmt(v['noise_sigma'])} | {v['ratio_to_noise']:.2f} | "
                 f"{v['n']} |")
    L += ["", "### Where (nominal residual, physical units)", "",
          "| channel | by | range | n | RMSE | bias | max abs |", "|---|---|---|---|---|---|---|"]
    for w in res.where:
        L.append(f"| {w['channel']} | {w['by']} | {w['range']} | {w['n']} | {_fmt(w['rmse'])} {w['unit']} | "
                 f"{_fmt(w['bias'])} | {_fmt(w['max_abs'])} |")
    lim = (res.detection or {}).get("candidates", {})
    if res.verdict == "no_discrepancy":
        L += ["", "The nominal model explains every channel within its sensor noise: no cause is named."]
    else:
        L += ["", f"**Kind: {res.kind}** (physics: the model is wrong; sensor: a measured channel is; unexplained: "
              "no candidate explains the residual, see the where table)"]
    if lim:
        L += ["", "### Detection limits", "", res.detection.get("meaning", ""), "",
              "| candidate | parameter | size |", "|---|---|---|"]
        units_ = res.detection.get("units", {})
        for name, ps in lim.items():
            for p, v in ps.items():
                L.append(f"| {name} | {p} | {_fmt(v) + ' ' + units_.get(p, '') if v is not None else 'not observable'} |")
    if res.verdict != "no_discrepancy":
        L += ["", "## Candidates (ranked)", "",
              "score = share of the above-noise held-out (leave-one-engagement-out) error removed; "
              "dBIC vs nominal; whiteness = Ljung-Box Q / lags (1 = white).", "",
              "| candidate | score | dBIC | whiteness | supported | fitted |", "|---|---|---|---|---|---|"]
        for c in res.candidates:
            ps = "; ".join(f"{p} = {_fmt(x)} +- {_fmt(s)}" for p, x, s in zip(c.params, c.x, c.std))
            L.append(f"| {c.name} | {c.score:.3f} | {c.delta_bic:.0f} | {c.whiteness:.2f} | "
                     f"{'yes' if c.supported else 'no'} | {ps} |")
        L += ["", "## Causes", ""]
        if res.causes:
            for c in res.causes:
                L.append(f"* **{c.name}** ({c.title}; {c.kind}, shape {c.shape})")
                if c.interval is not None:
                    L.append("  95 % intervals (profile likelihood / engagement jackknife): "
                             + "; ".join(f"{p} in [{_fmt(a_)}, {_fmt(b_)}]" for p, (a_, b_) in zip(c.params, c.interval)))
                if c.curve:
                    L.append(f"  fitted correction ({c.curve['quantity']}, {c.curve['unit']}): "
                             + ", ".join(f"{t:.0f} degC {_fmt(v)} [{_fmt(lo)}, {_fmt(hi)}]" for t, v, lo, hi in
                                         zip(c.curve["temp_c"], c.curve["value"], c.curve["lo"], c.curve["hi"])))
            if res.extended:
                L += ["", "Extended model (the selected causes fitted jointly, 1 sigma): "
                      + "; ".join(f"{p} = {_fmt(v)} +- {_fmt(sd)}" for p, (v, sd) in res.extended.items())]
        else:
            L.append("No candidate explains the discrepancy on held-out engagements.")
        for conf in res.confusions:
            sep = conf.get("separating_measurement") or {}
            L += ["", f"**Confusion:** `{conf['causes'][0]}` and `{conf['causes'][1]}` explain the same residual "
                      f"(scores {conf['scores'][0]:.3f} / {conf['scores'][1]:.3f}, correlation of their corrections "
                      f"{conf['correlation']:.3f}).  Separating measurement: {sep.get('measurement', 'none found')} "
                      f"(the two fitted models differ by {sep.get('sigmas', float('nan')):.1f} sensor sigmas RMS, "
                      f"{_fmt(sep.get('max_difference', float('nan')))} {sep.get('unit', '')} at most)."]
        if res.gain:
            L += ["", "## Gain (held-out RMSE)", "", "| channel | before | after | abs | % |", "|---|---|---|---|---|"]
            for c, g in res.gain.items():
                L.append(f"| {c} | {_fmt(g['heldout_rmse_before'])} {g['unit']} | {_fmt(g['heldout_rmse_after'])} | "
                         f"{_fmt(g['abs'])} | {g['pct']:.1f} |")
        if ext_files:
            L += ["", "Extended parameter files: " + ", ".join(f"`{f}`" for f in ext_files)]
    if figs:
        L += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs]
    for n in res.notes:
        L += ["", f"Note: {n}"]
    return "\n".join(L) + "\n"


def _figures(res, outdir: Path) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    comp = res.comparison
    rep = comp.replay
    t = rep.t_grid
    names = []
    chans = comp.channels
    fig, axes = plt.subplots(len(chans), 1, figsize=(11, 2.4 * len(chans)), sharex=True, squeeze=False)
    for ax, c in zip(axes[:, 0], chans):
        ax.plot(t, comp.y[c], lw=0.6, color="0.4", label="measured")
        ax.plot(t, res.sims["nominal"][c], lw=0.9, color="tab:red", label="nominal model")
        if "extended" in res.sims:
            ax.plot(t, res.sims["extended"][c], lw=0.9, color="tab:blue", ls="--", label="extended model")
        for a, b in rep.windows:
            ax.axvspan(t[a], t[min(b, t.size - 1)], color="0.92", lw=0)
        ax.set_ylabel(f"{c}\n[{_unit_of(c)}]", fontsize=8)
    axes[0, 0].legend(loc="upper left", fontsize=8)
    axes[-1, 0].set_xlabel("t [s] (grey: replay windows)")
    fig.tight_layout()
    fig.savefig(outdir / "measured_vs_simulated.png", dpi=90)
    plt.close(fig)
    names.append("measured_vs_simulated.png")
    # residual vs facing temperature
    fig, ax = plt.subplots(figsize=(7, 4))
    temp = res.sims["nominal"]["facing_temp_k"] - 273.15
    r_nom = comp.residuals({k: v[None] for k, v in res.sims["nominal"].items()})[0]
    for i, c in enumerate(chans):
        sel = comp.chan_of == i
        ax.plot(temp[comp.t_idx[sel]], r_nom[sel], ".", ms=1.5, label=c)
    ax.axhspan(-1, 1, color="0.85", lw=0)
    ax.set_xlabel("simulated facing temperature [degC]")
    ax.set_ylabel("nominal residual / sensor noise [-]")
    ax.legend(fontsize=7, markerscale=6)
    fig.tight_layout()
    fig.savefig(outdir / "residual_vs_temperature.png", dpi=90)
    plt.close(fig)
    names.append("residual_vs_temperature.png")
    if correction_curve_figure([(c.name, c.curve) for c in res.causes], outdir / "correction_curves.png"):
        names.append("correction_curves.png")
    return names


def _unit_of(c: str) -> str:
    return channel_unit(c)
