"""``clutch diagnose``: what the simulation gets wrong on measured data, why, and the fix.

Method (``docs/diagnose.md`` is the user documentation):

1. *Replay* (:class:`clutch_analysis.candidates.BatchReplay`): the measured bearing
   position and engine torque drive the plant, the thermal model runs from the simulated
   heat; every measured output channel is compared with its simulation.
2. *Where and how large*: residual RMS per channel against the channel's sensor noise
   (estimated from the data), split by phase (open / slipping / locked) and by facing
   temperature range.  When every channel agrees within ``noise_ratio_threshold`` times
   its noise the verdict is ``no_discrepancy`` and no cause is named.
3. *Cause*: every candidate extension (:data:`clutch_analysis.candidates.CANDIDATES`) is
   fitted with bounds; candidates are ranked by the share of the excess (above-noise)
   error they remove on *held-out* engagements (leave-one-engagement-out), gated by the
   BIC improvement and by residual whiteness (Ljung-Box), not by the fit error.
   Greedy forward selection adds a second cause when it explains a further share (pool
   ranked by matching pursuit on the current residual; a joint fit starts from the best
   of the plain starts and a Sobol design of the joint box, :func:`clutch_analysis.diagnose_rank.design_start`).
4. *Confusion*: two candidates whose held-out scores tie and whose fitted corrections
   correlate explain the same residual; the unmeasured channel on which their fitted
   models differ most (in sensor sigmas) is the measurement that separates them.
5. *Extension and gain*: the selected causes are fitted jointly; the extended parameter
   file carries the fitted values and 1-sigma uncertainties; held-out RMSE per channel
   before / after, absolute and in %.

The stages live in their own modules: settings (:mod:`clutch_analysis.diagnose_settings`),
comparison and residuals (:mod:`clutch_analysis.diagnose_compare`), statistics
(:mod:`clutch_analysis.diagnose_stats`), fitting and held-out residuals
(:mod:`clutch_analysis.diagnose_fit`), ranking, ties and confusion
(:mod:`clutch_analysis.diagnose_rank`); this module runs them (:func:`diagnose`) and holds the
result (:class:`Diagnosis`).  The names of the stage modules listed in ``__all__`` are
re-exported here.
"""

from __future__ import annotations

import dataclasses as _dc

import numpy as np

from clutch_core.config import ConfigError
from clutch_analysis.candidates import CANDIDATES, PARAM_PATHS, BatchReplay
from clutch_analysis.diagnose_compare import Comparison, unit, where_table
from clutch_analysis.diagnose_fit import BatchResidual, FitResult, fit_bounded, leave_one_group_out, run_jobs
from clutch_analysis.diagnose_rank import (CandidateResult, correction_correlation, design_start, rank, score,
                                           separating_measurement, tie)
from clutch_analysis.diagnose_settings import DiagnoseSettings, load_settings
from clutch_analysis.diagnose_stats import information_criteria, ljung_box, noise_sigma, rms
from clutch_plant.params import load_plant_params
from clutch_thermal.params import load_thermal_params

__all__ = [
    "noise_sigma", "ljung_box", "information_criteria", "FitResult", "fit_bounded", "BatchResidual",
    "leave_one_group_out", "rms", "run_jobs", "DiagnoseSettings", "load_settings", "Comparison", "unit",
    "CandidateResult", "Diagnosis", "diagnose",
]


@_dc.dataclass
class Diagnosis:
    verdict: str
    causes: list[CandidateResult]
    candidates: list[CandidateResult]
    confusions: list[dict]
    gain: dict
    noise: dict
    nominal: dict
    where: list[dict]
    extended: dict            # short param -> (value, std)
    comparison: Comparison
    sims: dict                # 'nominal' / 'extended' -> dict of channel arrays (n_grid,)
    data_source: str
    notes: list[str]
    timing: dict

    def as_json(self) -> dict:
        units = {k: v[2] for k, v in PARAM_PATHS.items()}
        return {"verdict": self.verdict,
                "causes": [c.as_json(units) for c in self.causes],
                # the selected causes fitted jointly (the values of the extended parameter files);
                # "causes" holds each cause's own single fit
                "extended": {p: {"value": v, "uncertainty": sd, "unit": units[p]}
                             for p, (v, sd) in self.extended.items()},
                "gain": self.gain,
                "confusions": self.confusions,
                "noise": self.noise,
                "nominal": self.nominal,
                "candidates": [c.as_json(units) for c in self.candidates],
                "data": self.data_source,
                "timing": {k: (round(v, 3) if isinstance(v, float) else v) for k, v in self.timing.items()},
                "notes": self.notes}


def diagnose(data, plant=None, thermal=None, *, config_path=None, candidates=None) -> Diagnosis:
    """Diagnose measured ``data`` (:class:`clutch_analysis.measured.MeasuredData`) against the
    nominal ``plant`` / ``thermal`` parameters (default ``config/plant.yaml``,
    ``config/thermal.yaml``)."""
    import time

    t_start = time.perf_counter()
    ds, rs, bounds = load_settings(config_path)
    plant = plant or load_plant_params()
    thermal = thermal or load_thermal_params()
    cands = list(candidates or CANDIDATES)
    try:
        replay = BatchReplay(data, plant, thermal, rs)
    except ValueError as exc:
        raise ConfigError(f"{data.source}: cannot replay ({exc})") from None
    if not replay.windows:
        raise ConfigError(f"{data.source}: no engagement found (the clutch never slips with the bearing beyond "
                          f"{rs.window_min_pos_m:g} m)")
    comp = Comparison(data, replay, ds)
    names = replay.names
    theta0 = replay.theta0
    ncall = [0]

    def run_rows(Theta):
        ncall[0] += 1
        return comp.residuals(replay.run(Theta))

    sim_nom = replay.run(theta0[None])
    r_nom = comp.residuals(sim_nom)[0]
    ms_nom = comp.per_channel_ms(r_nom)
    m = comp.m
    rss_nom = float(r_nom @ r_nom)
    aic_nom, bic_nom = information_criteria(rss_nom, m, 0)
    w_nom = comp.whiteness(r_nom, ds.lb_lags)
    ratio = np.sqrt(ms_nom)
    # the verdict's budget: sensor noise and the replay twin's own accuracy, in quadrature
    budget = np.array([np.hypot(comp.sigma[c], comp.accuracy[c]) / comp.sigma[c] for c in comp.channels])
    ratio_budget = ratio / budget
    nominal = {c: {"unit": unit(c), "rmse": float(np.sqrt(ms_nom[i]) * comp.sigma[c]),
                   "noise_sigma": float(comp.sigma[c]), "ratio_to_noise": float(ratio[i]),
                   "replay_accuracy": comp.accuracy[c], "ratio_to_budget": float(ratio_budget[i]),
                   "n": int(np.sum(comp.chan_of == i))}
               for i, c in enumerate(comp.channels)}
    nominal["_whiteness"] = float(w_nom)
    nominal["_bic"] = float(bic_nom)
    noise = {c: float(comp.sigma[c]) for c in comp.channels}
    where = where_table(comp, r_nom, sim_nom, ds)
    notes = list(data.notes)
    timing = {"replay_windows": len(replay.windows)}
    discrepancy = bool(np.any(ratio_budget > ds.noise_ratio_threshold))
    sims = {"nominal": {k: v[0] for k, v in sim_nom.items()}}
    if not discrepancy:
        timing["wall_s"] = time.perf_counter() - t_start
        timing["model_calls"] = ncall[0]
        return Diagnosis("no_discrepancy", [], [], [], {}, noise, nominal, where, {}, comp, sims, data.source,
                         notes, timing)

    col = {n_: i for i, n_ in enumerate(names)}

    def make_job(params: list[str], x0: np.ndarray, ref_ms: np.ndarray):
        idx = [col[p] for p in params]
        lo = np.array([getattr(bounds, p).lo for p in params])
        hi = np.array([getattr(bounds, p).hi for p in params])
        sc = np.array([getattr(bounds, p).scale for p in params])

        def job(evaluate):
            def resid(X):
                Th = np.repeat(theta0[None], X.shape[0], axis=0)
                Th[:, idx] = X
                return evaluate(Th)
            fit = fit_bounded(resid, x0, lo, hi, sc, rel_step=ds.rel_step, max_nfev=ds.max_nfev, xtol=ds.xtol,
                              stop_sigma=ds.stop_sigma)
            if score(ref_ms, comp.per_channel_ms(fit.r)) < ds.min_score:
                # cannot pass on held-out data what it misses on the fitted data: skip the folds
                return fit, fit.r
            r_ho, _ = leave_one_group_out(resid, fit, comp.group, lo, hi, sc, steps=ds.loeo_steps,
                                          rel_step=ds.rel_step)
            return fit, r_ho
        return job

    def evaluate_fit(name, title, params, fit, r_ho, ref_ms, ref_bic):
        ms_fit = comp.per_channel_ms(fit.r)
        ms_ho = comp.per_channel_ms(r_ho)
        aic, bic = information_criteria(fit.rss, m, len(params))
        std = fit.std * np.sqrt(comp.inflation(fit.r, ds.lb_lags))
        return CandidateResult(
            name=name, title=title, params=list(params), x=fit.x, std=std, rss=fit.rss, m=m, ms_fit=ms_fit,
            ms_heldout=ms_ho, score=score(ref_ms, ms_ho), aic=aic, bic=bic, delta_bic=bic - ref_bic,
            whiteness=comp.whiteness(fit.r, ds.lb_lags), fit_success=fit.success,
            correction=fit.r - r_nom, r_heldout=r_ho)

    timing["nominal_s"] = time.perf_counter() - t_start
    # ---- stage 1: every candidate alone
    jobs = [make_job(list(c.params), theta0[[col[p] for p in c.params]], ms_nom) for c in cands]
    res1 = run_jobs(run_rows, jobs)
    results = [evaluate_fit(c.name, c.title, c.params, f, rh, ms_nom, bic_nom) for c, (f, rh) in zip(cands, res1)]
    for c in results:
        c.supported = (c.score >= ds.min_score and c.delta_bic <= -ds.min_delta_bic and c.whiteness < w_nom)
    order = rank(results, comp, ds)
    supported = [c for c in order if c.supported]
    timing["stage1_s"] = time.perf_counter() - t_start

    # ---- confusion among the supported
    selected: list[CandidateResult] = []
    stage2: list[dict] = []
    confusions: list[dict] = []
    alternates: list[CandidateResult] = []
    joint_fit = None
    joint_ms_ho = None
    if supported:
        best = supported[0]
        selected.append(best)
        cur_params = list(best.params)
        cur_x = best.x.copy()
        cur_std = best.std.copy()
        cur_ms = best.ms_heldout
        cur_fit = best.ms_fit
        cur_bic = best.bic
        cur_r = r_nom + best.correction
        for o in supported[1:]:
            if tie(best, o, comp, ds) and correction_correlation(best, o) >= ds.confusion_corr:
                alternates.append(o)
                confusions.append({"causes": [best.name, o.name], "correlation": round(correction_correlation(best, o), 3),
                                   "scores": [round(best.score, 4), round(o.score, 4)]})
        # ---- stage 2: greedy forward selection of further causes
        while len(selected) < ds.max_causes:
            n_ch = cur_ms.size
            within = [np.all(np.sqrt(e) <= ds.noise_ratio_threshold)
                      or np.sum(e) - n_ch <= n_ch * (ds.noise_ratio_threshold ** 2 - 1.0) for e in (cur_ms, cur_fit)]
            if any(within) or (len(selected) == 1 and best.score >= ds.complete_score):
                break            # the extended model already explains the data (within noise / almost all)
            # a further cause need not explain much alone (the first one dominates the
            # residual), but it must have improved on the nominal model by itself.  The pool is
            # ranked by what each candidate's own fitted correction u would remove from the
            # *current* residual r, (r.u)^2 / u.u (one matching-pursuit step, Mallat & Zhang,
            # IEEE TSP 41, 1993), not by its score against the nominal model: effects alike to
            # the first cause score high alone but explain little of what it leaves
            def _pursuit(c_):
                u = c_.correction
                uu = float(u @ u)
                return float(cur_r @ u) ** 2 / uu if uu > 0.0 else 0.0
            pool = [c for c in sorted(results, key=lambda c_: -_pursuit(c_))
                    if c not in selected and c not in alternates and c.delta_bic <= -ds.min_delta_bic and c.score > 0.0
                    and not set(c.params) & set(cur_params)][:ds.max_pool]
            if not pool:
                break
            # one start per candidate: the lowest-RSS row of a batch that holds the two plain
            # starts - the current model with the candidate at its own single fit and at nominal -
            # and a Sobol design of the joint box (joint_design_points = 0: the plain starts alone).
            # A single fit biased by the first cause (e.g. at a bound) is a poor joint start; the
            # fit from the chosen row converges (fit_bounded), so a second start only costs calls
            jobs = []
            for c in pool:
                params = cur_params + list(c.params)
                starts = [np.concatenate([cur_x, c.x]), np.concatenate([cur_x, theta0[[col[p_] for p_ in c.params]]])]
                x0 = design_start(run_rows, theta0, [col[p_] for p_ in params], params, cur_x, bounds, starts,
                                   ds.joint_design_points)
                jobs.append(make_job(params, x0, cur_ms))
            res2 = run_jobs(run_rows, jobs)
            best2 = None
            for c, (f, rh) in zip(pool, res2):
                params = cur_params + list(c.params)
                jr = evaluate_fit("+".join([s_.name for s_ in selected] + [c.name]), "", params, f, rh, cur_ms,
                                  cur_bic)
                new = slice(len(cur_params), len(params))
                x_nom = theta0[[col[p_] for p_ in c.params]]
                signif = float(np.max(np.abs(jr.x[new] - x_nom) / np.maximum(jr.std[new], 1e-300)))
                stage2.append({"causes": jr.name, "extra_score": round(jr.score, 4),
                               "delta_bic": round(jr.delta_bic, 1), "significance_sigmas": round(signif, 1),
                               "params": {p_: float(v) for p_, v in zip(params, jr.x)}})
                if (jr.score >= ds.min_extra_score and jr.delta_bic <= -ds.min_delta_bic
                        and signif >= ds.min_significance):
                    if best2 is None or jr.score > best2[1].score:
                        best2 = (c, jr, f)
            if best2 is None:
                break
            c, jr, f = best2
            selected.append(c)
            cur_params = jr.params
            cur_x, cur_std, cur_ms, cur_bic, cur_fit = jr.x, jr.std, jr.ms_heldout, jr.bic, jr.ms_fit
            cur_r = r_nom + jr.correction
            joint_fit = jr
        joint_ms_ho = cur_ms
        extended = {p: (float(v), float(sd)) for p, v, sd in zip(cur_params, cur_x, cur_std)}
    else:
        extended = {}

    timing["stage2_s"] = time.perf_counter() - t_start
    # ---- gain and the separating measurements
    gain = {}
    if extended:
        Th = theta0.copy()
        for p, (v, _) in extended.items():
            Th[col[p]] = v
        Ths = [Th]
        for conf in confusions:
            other = next(c for c in results if c.name == conf["causes"][1])
            T2 = theta0.copy()
            for p, v in zip(other.params, other.x):
                T2[col[p]] = v
            T1 = theta0.copy()
            for p, v in zip(best.params, best.x):
                T1[col[p]] = v
            Ths += [T1, T2]
        sim_ext = replay.run(np.array(Ths), want_virtual=True)
        sims["extended"] = {k: v[0] for k, v in sim_ext.items()}
        for i, c in enumerate(comp.channels):
            before = float(np.sqrt(ms_nom[i]) * comp.sigma[c])
            after = float(np.sqrt(joint_ms_ho[i]) * comp.sigma[c])
            gain[c] = {"unit": unit(c), "heldout_rmse_before": before, "heldout_rmse_after": after,
                       "abs": before - after, "pct": 100.0 * (before - after) / before if before > 0 else 0.0,
                       "noise_sigma": float(comp.sigma[c])}
        for k, conf in enumerate(confusions):
            s1 = {key: v[1 + 2 * k] for key, v in sim_ext.items()}
            s2 = {key: v[2 + 2 * k] for key, v in sim_ext.items()}
            conf["separating_measurement"] = separating_measurement(s1, s2, data, ds, rs)
    causes = selected + [a_ for a_ in alternates if a_ not in selected]
    timing["wall_s"] = time.perf_counter() - t_start
    timing["model_calls"] = ncall[0]
    notes += [f"second-cause trial {t_['causes']}: extra score {t_['extra_score']}, dBIC {t_['delta_bic']}, "
              f"{t_['significance_sigmas']} sigma from nominal" for t_ in stage2]
    if not selected:
        notes.append("the replay disagrees with the measurement beyond the noise, but no candidate extension "
                     "explains it on held-out engagements (unexplained discrepancy)")
    final = joint_fit if joint_fit is not None else (selected[0] if selected else None)
    if final is not None and not final.fit_success:
        notes.append(f"the fit of {final.name} stopped at max_nfev = {ds.max_nfev} model calls before converging: "
                     "its values may not be the optimum")
    return Diagnosis("discrepancy", causes, order, confusions, gain, noise, nominal, where, extended, comp, sims,
                     data.source, notes, timing)
