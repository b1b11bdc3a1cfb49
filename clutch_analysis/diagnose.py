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
   BIC improvement and by residual whiteness (Ljung-Box), not by the fit error.  A spline
   member of a mechanism competes against that mechanism's linear law (in the single and in the
   joint fits); the families over the cushion temperature enter the ranking across mechanisms
   with their linear law, so a free cushion curve cannot take a friction fade by flexibility.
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
import itertools

import numpy as np

from clutch_core.config import ConfigError
from clutch_analysis.alignment import prepare_data
from clutch_analysis.candidates import (CANDIDATES, CURVE_FAMILIES, CURVE_QUANTITY, PARAM_PATHS, SPLINE_FAMILIES,
                                       BatchReplay, bound_for, correction_curve, spline_members)
from clutch_analysis.diagnose_compare import Comparison, fit_initial_temperature, unit, where_table
from clutch_analysis.diagnose_fit import (BatchResidual, FitResult, fit_bounded, leave_one_group_out,
                                          profile_intervals, run_jobs)
from clutch_analysis.measured import load_input_settings
from clutch_analysis.diagnose_rank import (CandidateResult, correction_correlation, design_start, rank, score,
                                           separating_measurement, tie)
from clutch_analysis.diagnose_settings import DiagnoseSettings, load_curve_settings, load_settings
from clutch_analysis.diagnose_stats import (information_criteria, jackknife_std, ljung_box,
                                            noise_sigma, rms, t_quantile)
from clutch_core.units import c_to_k, k_to_c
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
    kind: str = ""            # 'physics' | 'sensor' (first cause) | 'unexplained' | '' (no discrepancy)
    detection: dict = _dc.field(default_factory=dict)     # detection limits (see docs/diagnose.md)
    extended_interval: dict = _dc.field(default_factory=dict)   # short param -> (lo, hi) 95 %
    curve_tables: dict = _dc.field(default_factory=dict)  # plant hook field -> fitted table (extended file)

    def extended_values(self) -> dict:
        """What the extended parameter files get: model ('plant' / 'thermal') -> dotted path ->
        (value, 1-sigma, unit); fitted correction curves as their tables (the knots in degC, the
        sigma of the values the largest of the band); sensor corrections are not parameters of a file."""
        out: dict[str, dict] = {"plant": {}, "thermal": {}}
        for p, (v, sd) in self.extended.items():
            model, path, unit_ = PARAM_PATHS[p]
            if model in out:
                out[model][path] = (v, sd, unit_)
        for path, (vals, sd, unit_) in self.curve_tables.items():
            out["plant"][path] = (vals, sd, unit_)
        return out

    def as_json(self) -> dict:
        units = {k: v[2] for k, v in PARAM_PATHS.items()}
        return {"verdict": self.verdict,
                # what is wrong: the model ('physics'), a measured channel ('sensor'), no candidate
                # explains the residual ('unexplained': see "where"), or nothing ('')
                "kind": self.kind,
                "causes": [c.as_json(units) for c in self.causes],
                # the selected causes fitted jointly (the values of the extended parameter files);
                # "causes" holds each cause's own single fit
                "extended": {p: {"value": v, "uncertainty": sd, "unit": units[p],
                                 **({"interval_95": list(self.extended_interval[p])}
                                    if p in self.extended_interval else {})}
                             for p, (v, sd) in self.extended.items()},
                "gain": self.gain,
                "confusions": self.confusions,
                "noise": self.noise,
                "nominal": self.nominal,
                "candidates": [c.as_json(units) for c in self.candidates],
                "detection_limits": self.detection,
                "where": self.where,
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
    curve_settings = load_curve_settings(config_path)
    plant = plant or load_plant_params()
    thermal = thermal or load_thermal_params()
    data, data_input = prepare_data(data, plant, config_path)     # data as it comes (issue #13 item 6)
    cands = [c for c in (candidates or CANDIDATES) if not (c.needs == "thermocouple" and not data.thermocouples)]
    try:
        replay = BatchReplay(data, plant, thermal, rs)
    except ValueError as exc:
        raise ConfigError(f"{data.source}: cannot replay ({exc})") from None
    if not replay.windows:
        raise ConfigError(f"{data.source}: no engagement found (the clutch never slips with the bearing beyond "
                          f"{rs.window_min_pos_m:g} m)")
    comp = Comparison(data, replay, ds)
    data_input["initial_temperature"] = fit_initial_temperature(replay, comp, load_input_settings(config_path))
    names = replay.names
    theta0 = replay.theta0
    ncall = [0]

    def run_rows(Theta):
        ncall[0] += 1
        return comp.residuals(replay.run(Theta))

    sim_nom = replay.run(theta0[None])
    r_nom = comp.residuals(sim_nom)[0]
    ms_nom = comp.per_channel_ms(r_nom)
    comp.add_step_error(replay.step_error(theta0, sim_nom))     # time-step error in the budget (issue #13 item 5)
    comp.add_step_error(replay.thermal_error(theta0, sim_nom), "thermal_error")   # and the temperatures' error
    input_err = replay.input_error(theta0, sim_nom)             # a log slower than the replay: its inputs
    if input_err is not None:
        comp.add_step_error(input_err, "input_error")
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
                   "replay_accuracy": comp.accuracy[c], "replay_step_error": comp.step_error[c],
                   "replay_thermal_error": comp.thermal_error[c],
                   "replay_input_error": comp.input_error[c],
                   "ratio_to_budget": float(ratio_budget[i]),
                   "n": int(np.sum(comp.chan_of == i))}
               for i, c in enumerate(comp.channels)}
    nominal["_whiteness"] = float(w_nom)
    nominal["_bic"] = float(bic_nom)
    nominal["_data_input"] = data_input
    noise = {c: float(comp.sigma[c]) for c in comp.channels}
    where = where_table(comp, r_nom, sim_nom, ds)
    notes = list(data.notes) + data_input["initial_temperature"]["notes"]
    timing = {"replay_windows": len(replay.windows)}
    discrepancy = bool(np.any(ratio_budget > ds.noise_ratio_threshold))
    sims = {"nominal": {k: v[0] for k, v in sim_nom.items()}}
    col = {n_: i for i, n_ in enumerate(names)}
    cand_of = {c.name: c for c in cands}

    # ---- detection limits: the smallest size of each candidate's parameters this data set reveals
    limit_ms = (ds.noise_ratio_threshold * budget) ** 2
    detection = _detection_limits(run_rows, cands, col, theta0, r_nom, ms_nom, limit_ms, m, comp, bounds, ds,
                                  discrepancy)
    if not discrepancy:
        timing["wall_s"] = time.perf_counter() - t_start
        timing["model_calls"] = ncall[0]
        return Diagnosis("no_discrepancy", [], [], [], {}, noise, nominal, where, {}, comp, sims, data.source,
                         notes, timing, kind="", detection=detection)

    # ---- the spline members of the families (knots over the data's replayed temperature range)
    # (an explicit candidate list is fitted as given: no members are added)
    t_hot = {"facing": float(np.nanmax(sim_nom["facing_temp_k"][0])),
             "cushion": float(np.nanmax(sim_nom["cushion_temp_k"][0]))}
    members = spline_members(curve_settings.segments)
    for name, (fam, _) in SPLINE_FAMILIES.items():
        lo_k = c_to_k(getattr(curve_settings, f"{fam}_lo_c"))
        hi_k = t_hot[CURVE_FAMILIES[fam][2]]
        if name in cand_of and hi_k - lo_k >= curve_settings.min_span_k:
            replay.set_curve_range(fam, lo_k, hi_k, curve_settings.segments)
            if candidates is None:
                cands += [mc for mc in members if mc.name == name]

    def box(params):
        bs = [bound_for(bounds, p) for p in params]
        return (np.array([b.lo for b in bs]), np.array([b.hi for b in bs]), np.array([b.scale for b in bs]))

    def resid_for(params, evaluate):
        idx = [col[p] for p in params]

        def resid(X):
            Th = np.repeat(theta0[None], X.shape[0], axis=0)
            Th[:, idx] = X
            return evaluate(Th)
        return resid

    def make_job(params: list[str], x0: np.ndarray, ref_ms: np.ndarray):
        lo, hi, sc = box(params)

        def job(evaluate):
            resid = resid_for(params, evaluate)
            fit = fit_bounded(resid, x0, lo, hi, sc, rel_step=ds.rel_step, max_nfev=ds.max_nfev, xtol=ds.xtol,
                              stop_sigma=ds.stop_sigma)
            if score(ref_ms, comp.per_channel_ms(fit.r)) < ds.min_score:
                # cannot pass on held-out data what it misses on the fitted data: skip the folds
                return fit, fit.r, None
            r_ho, x_folds = leave_one_group_out(resid, fit, comp.group, lo, hi, sc, steps=ds.loeo_steps,
                                                rel_step=ds.rel_step)
            return fit, r_ho, x_folds
        return job

    def evaluate_fit(name, title, params, fit, r_ho, ref_ms, ref_bic, x_folds=None, kind="physics", shape="linear"):
        ms_fit = comp.per_channel_ms(fit.r)
        ms_ho = comp.per_channel_ms(r_ho)
        aic, bic = information_criteria(fit.rss, m, len(params))
        std = fit.std * np.sqrt(comp.inflation(fit.r, ds.lb_lags))
        return CandidateResult(
            name=name, title=title, params=list(params), x=fit.x, std=std, rss=fit.rss, m=m, ms_fit=ms_fit,
            ms_heldout=ms_ho, score=score(ref_ms, ms_ho), aic=aic, bic=bic, delta_bic=bic - ref_bic,
            whiteness=comp.whiteness(fit.r, ds.lb_lags), fit_success=fit.success,
            correction=fit.r - r_nom, r_heldout=r_ho, kind=kind, shape=shape, x_folds=x_folds, fit=fit)

    timing["nominal_s"] = time.perf_counter() - t_start
    # ---- stage 1: every candidate alone (every member of a family)
    jobs = [make_job(list(c.params), theta0[[col[p] for p in c.params]], ms_nom) for c in cands]
    res1 = run_jobs(run_rows, jobs)
    every = [evaluate_fit(c.name, c.title, c.params, f, rh, ms_nom, bic_nom, xf, c.kind, c.shape)
             for c, (f, rh, xf) in zip(cands, res1)]
    for c in every:
        c.supported = (c.score >= ds.min_score and c.delta_bic <= -ds.min_delta_bic and c.whiteness < w_nom)
    # a family is represented by its member with the lowest held-out error; a more flexible member
    # (a spline) replaces the plant's own law only when its held-out mean-square error (noise
    # included) is lower by more than tie_rel (the Diebold-Mariano half of the tie rule is not used
    # here: over a few engagements of very unequal loss it calls a ten-fold difference a tie)
    # A member's extra freedom must not let one mechanism take another's residual (a cushion
    # spline over 25..hot degC can mimic a friction fade): the spline member competes against its
    # own mechanism's law; across mechanisms see rank_rep below.
    CUSHION_TEMP_FAMILIES = {f_ for f_, v_ in CURVE_FAMILIES.items() if v_[2] == "cushion"}
    results = []
    linear_of: dict[str, CandidateResult] = {}
    for name in dict.fromkeys(c.name for c in every):
        fam = [c for c in every if c.name == name]
        pick = fam[0]
        linear_of[name] = fam[0]
        for o in fam[1:]:
            if (1.0 + ds.tie_rel) * float(np.sum(o.ms_heldout)) < float(np.sum(pick.ms_heldout)):
                pick = o
        if len(fam) > 1:
            pick.members = [{"shape": o.shape, "params": list(o.params), "score": round(float(o.score), 4),
                             "heldout_ms": round(float(np.sum(o.ms_heldout)), 4),
                             "delta_bic": round(float(o.delta_bic), 2)} for o in fam]
        pick.detection_limit = detection["candidates"].get(name)
        results.append(pick)
    pick_of = {c.name: c for c in results}
    # the families over the cushion temperature (cushion, touch point) enter the ranking with their
    # linear law: the cushion temperature is a lagged, smoothed image of the facing temperature,
    # so a free curve over it can mimic a friction fade by its freedom alone
    rank_rep = [linear_of[c.name] if SPLINE_FAMILIES.get(c.name, ("", 0))[0] in CUSHION_TEMP_FAMILIES else c
                for c in results]
    order = [pick_of[c.name] for c in rank(rank_rep, comp, ds)]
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
                    if c.name not in {s_.name for s_ in selected} and c not in alternates and c.delta_bic <= -ds.min_delta_bic and c.score > 0.0
                    and not set(c.params) & set(cur_params)][:ds.max_pool]
            if not pool:
                break
            # one start per candidate: the lowest-RSS row of a batch that holds the two plain
            # starts - the current model with the candidate at its own single fit and at nominal -
            # and a Sobol design of the joint box (joint_design_points = 0: the plain starts alone).
            # A single fit biased by the first cause (e.g. at a bound) is a poor joint start; the
            # fit from the chosen row converges (fit_bounded), so a second start only costs calls
            # Every cause whose chosen member is a spline is also tried with its own linear law (the
            # joint fit is a new fit: the spline picked alone may have absorbed part of the new
            # cause's effect); the spline is kept only when its joint held-out error is lower by
            # more than tie_rel, the rule of the single fits
            variants = []          # (pool candidate, members of the causes, members' params, start x)
            for c in pool:
                opts = [[s_] if linear_of[s_.name] is s_ else [linear_of[s_.name], s_] for s_ in selected]
                opts.append([c] if linear_of[c.name] is c else [linear_of[c.name], c])
                for combo in itertools.product(*opts):
                    cur_members = list(combo[:-1])
                    same = all(a_ is b_ for a_, b_ in zip(cur_members, selected))
                    p_cur = cur_params if same else [p_ for s_ in cur_members for p_ in s_.params]
                    x_cur = cur_x if same else np.concatenate([s_.x for s_ in cur_members])
                    variants.append((c, list(combo), p_cur, x_cur))
            jobs = []
            for c, combo, p_cur, x_cur in variants:
                cm = combo[-1]
                params = p_cur + list(cm.params)
                starts = [np.concatenate([x_cur, cm.x]), np.concatenate([x_cur, theta0[[col[p_] for p_ in cm.params]]])]
                x0 = design_start(run_rows, theta0, [col[p_] for p_ in params], params, x_cur, bounds, starts,
                                   ds.joint_design_points)
                jobs.append(make_job(params, x0, cur_ms))
            res2 = run_jobs(run_rows, jobs)
            per_c: dict[str, tuple] = {}
            for (c, combo, p_cur, x_cur), (f, rh, xf) in zip(variants, res2):
                params = p_cur + list(combo[-1].params)
                jr = evaluate_fit("+".join([s_.name for s_ in combo]), "", params, f, rh, cur_ms, cur_bic, xf)
                n_spl = sum(1 for s_ in combo if s_.shape != "linear")
                prev = per_c.get(c.name)
                e_new, e_prev = float(np.sum(jr.ms_heldout)), (float(np.sum(prev[1].ms_heldout)) if prev else 0.0)
                if (prev is None or (n_spl > prev[3] and (1.0 + ds.tie_rel) * e_new < e_prev)
                        or (n_spl < prev[3] and not (1.0 + ds.tie_rel) * e_prev < e_new)
                        or (n_spl == prev[3] and e_new < e_prev)):
                    per_c[c.name] = (combo, jr, f, n_spl, len(p_cur))
            best2 = None
            for c in pool:
                combo, jr, f, _, n_cur = per_c[c.name]
                params = jr.params
                new = slice(n_cur, len(params))
                x_nom = theta0[[col[p_] for p_ in combo[-1].params]]
                signif = float(np.max(np.abs(jr.x[new] - x_nom) / np.maximum(jr.std[new], 1e-300)))
                stage2.append({"causes": jr.name, "extra_score": round(jr.score, 4),
                               "delta_bic": round(jr.delta_bic, 1), "significance_sigmas": round(signif, 1),
                               "params": {p_: float(v) for p_, v in zip(params, jr.x)}})
                if (jr.score >= ds.min_extra_score and jr.delta_bic <= -ds.min_delta_bic
                        and signif >= ds.min_significance):
                    if best2 is None or jr.score > best2[1].score:
                        best2 = (combo, jr, f)
            if best2 is None:
                break
            combo, jr, f = best2
            selected[:] = list(combo)
            cur_params = jr.params
            cur_x, cur_std, cur_ms, cur_bic, cur_fit = jr.x, jr.std, jr.ms_heldout, jr.bic, jr.ms_fit
            cur_r = r_nom + jr.correction
            joint_fit = jr
        joint_ms_ho = cur_ms
        extended = {p: (float(v), float(sd)) for p, v, sd in zip(cur_params, cur_x, cur_std)}
    else:
        extended = {}

    timing["stage2_s"] = time.perf_counter() - t_start
    # ---- intervals that cover: the profile likelihood of every cause (the selected, the confused
    # alternates and the joint fit), widened to the engagement jackknife's t interval where that is wider (the between-engagement
    # scatter the local Jacobian misses); all profiles in one batched model call
    level = ds.interval_level
    targets = (selected + [a_ for a_ in alternates if a_ not in selected]
               + ([joint_fit] if joint_fit is not None else []))

    def prof_job(c):
        lo, hi, sc = box(c.params)
        infl = comp.inflation(c.fit.r, ds.lb_lags)

        def job(evaluate):
            return profile_intervals(resid_for(c.params, evaluate), c.fit, lo, hi, sc, inflation=infl, level=level)
        return job
    if targets:
        from scipy.stats import norm
        prof = run_jobs(run_rows, [prof_job(c) for c in targets])
        n_groups = int(np.unique(comp.group).size)
        tq = t_quantile(level, n_groups - 1)
        z = float(norm.ppf(0.5 + 0.5 * level))
        # the replay twin's own error (replay_accuracy, the verdict budget) is systematic: a residual
        # e of that RMS per channel moves parameter k by at most |e| sqrt((J^T J)^-1_kk) (Cauchy-Schwarz
        # on dx = (J^T J)^-1 J^T e); the interval is widened by that bound
        e_sys = float(np.sqrt(sum(np.sum(comp.chan_of == i) * (comp.accuracy[ch] / comp.sigma[ch]) ** 2
                                  for i, ch in enumerate(comp.channels))))
        for c, iv in zip(targets, prof):
            lo, hi, _ = box(c.params)
            if c.x_folds is not None:
                sd_jk = jackknife_std(c.x_folds)
                iv = np.column_stack([np.minimum(iv[:, 0], c.x - tq * sd_jk), np.maximum(iv[:, 1], c.x + tq * sd_jk)])
            d_sys = e_sys * np.sqrt(np.clip(np.diag(np.linalg.pinv(c.fit.jac.T @ c.fit.jac)), 0.0, None))
            iv = np.column_stack([iv[:, 0] - d_sys, iv[:, 1] + d_sys])
            c.interval = np.column_stack([np.maximum(iv[:, 0], lo), np.minimum(iv[:, 1], hi)])
            c.std = np.maximum(c.std, (c.interval[:, 1] - c.interval[:, 0]) / (2.0 * z))
        final_c = joint_fit if joint_fit is not None else best
        extended = {p: (float(v), float(sd)) for p, v, sd in zip(final_c.params, final_c.x, final_c.std)}
        extended_interval = {p: (float(a_), float(b_)) for p, (a_, b_) in zip(final_c.params, final_c.interval)}
    else:
        extended_interval = {}
    # ---- the fitted corrections of the mechanisms with a law over temperature, with their band
    curve_tables = {}
    for c in targets:
        if c.name in SPLINE_FAMILIES:
            c.curve = _curve_with_band(replay, c, box(c.params)[2], level)
    if selected and selected[0].shape.startswith("spline"):
        c = selected[0]
        fam = SPLINE_FAMILIES[c.name][0]
        kf, vf = CURVE_FAMILIES[fam][0], CURVE_FAMILIES[fam][1]
        sec = {"fade": "friction", "load": "cushion", "touch": "clutch"}[fam]
        jcur = joint_fit if joint_fit is not None else c
        xs = dict(zip(jcur.params, jcur.x))
        spl = [p_ for p_ in c.params if PARAM_PATHS[p_][0] == "curve"]
        kn, vals = replay.member_curve(spl[0].rsplit("_", 1)[0], np.array([xs[p_] for p_ in spl]))
        band = max((0.5 * (h_ - l_) for l_, h_ in zip(c.curve["lo"], c.curve["hi"])), default=0.0) if c.curve else 0.0
        curve_tables[f"{sec}.{kf[:-2]}_c"] = ([round(float(k_to_c(t)), 3) for t in kn], 0.0, "degC")
        curve_tables[f"{sec}.{vf}"] = ([float(v) for v in vals], float(band / 1.96), PARAM_PATHS[spl[0]][2])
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
    kind = selected[0].kind if selected else "unexplained"
    if kind == "sensor":
        notes.append(f"the model is right and a measured channel is off: {selected[0].title}")
    return Diagnosis("discrepancy", causes, order, confusions, gain, noise, nominal, where, extended, comp, sims,
                     data.source, notes, timing, kind=kind, detection=detection, extended_interval=extended_interval,
                     curve_tables=curve_tables)


#: effect sizes (times the parameter's scale) of the detection-limit ladder
_DETECTION_SIZES = np.geomspace(0.005, 20.0, 13)


def _detection_limits(run_rows, cands, col, theta0, r_nom, ms_nom, limit_ms, m, comp, bounds, ds,
                      discrepancy: bool) -> dict:
    """The smallest deviation from nominal of every candidate parameter that this data set reveals.

    One batched call: the replay at nominal plus a geometric ladder of sizes of each parameter
    (0.005 to 20 x its scale, within its bounds, on the side of nominal with more room); the effect
    alone is the difference of the residuals (the data's noise cancels), and the limit is the
    log-log interpolated size where it first crosses the criterion (no linearisation: an effect like
    the bearing lag does nothing below the sub-step).  Without a discrepancy the limit is where the
    verdict would turn: a channel's observed mean square plus the effect's ``|dr_c|^2 / n_c`` reaches
    ``(threshold x budget)^2`` (the cross term with the noise vanishes in expectation; the linear
    form of this is :func:`clutch_analysis.diagnose_stats.detection_size`); with one it is the size at
    which a candidate's fit would improve the BIC by ``min_delta_bic`` (``|dr|^2 = (min_delta_bic +
    ln m) RSS_nom / m``, the expected RSS drop of an effect orthogonal to what is already there).  Parameters are the candidates' own (one at a time, the others nominal); a
    size beyond the parameter's fit range is reported as None (not observable in this data set)."""
    shorts = list(dict.fromkeys(p for c in cands for p in c.params))
    rss_nom = float(r_nom @ r_nom)
    base = np.minimum(ms_nom, limit_ms)
    n_c = np.array([max(int(np.sum(comp.chan_of == c)), 1) for c in range(ms_nom.size)])
    rows, where = [], []
    for p in shorts:
        b = bound_for(bounds, p)
        x0 = theta0[col[p]]
        # effect sizes along the side of nominal with more room
        sgn = 1.0 if b.hi - x0 >= x0 - b.lo else -1.0
        room = (b.hi - x0) if sgn > 0 else (x0 - b.lo)
        for d in b.scale * _DETECTION_SIZES:
            if d <= room:
                th = theta0.copy()
                th[col[p]] = x0 + sgn * d
                rows.append(th)
                where.append((p, float(d)))
    R = run_rows(np.array(rows))
    size = {p: None for p in shorts}
    stat = {}
    for k, (p, d) in enumerate(where):
        dr = R[k] - r_nom                      # the effect alone: the data's noise cancels
        if not discrepancy:
            dms = np.bincount(comp.chan_of, weights=dr * dr, minlength=ms_nom.size) / n_c
            room = np.maximum(limit_ms - base, 1e-12)
            q = float(np.max(dms / room))      # >= 1: the verdict turns
        else:
            q = float(dr @ dr) / ((ds.min_delta_bic + np.log(m)) * rss_nom / m)
        stat.setdefault(p, []).append((d, q))
    for p, pts in stat.items():
        prev = None
        for d, q in pts:
            if q >= 1.0:
                if prev is None or prev[1] <= 0.0:
                    size[p] = d
                else:
                    # log-log interpolation of the crossing (q ~ d^2 for a linear effect)
                    (d0, q0) = prev
                    w = np.log(1.0 / q0) / np.log(q / q0)
                    size[p] = float(np.exp(np.log(d0) + w * (np.log(d) - np.log(d0))))
                break
            prev = (d, q)
    return {"basis": "bic" if discrepancy else "verdict",
            "meaning": ("smallest deviation from nominal whose fit would improve the BIC by min_delta_bic"
                        if discrepancy else "smallest deviation from nominal that would have made the verdict "
                        "'discrepancy' (nothing above these sizes is in the data)"),
            "candidates": {c.name: {p: size[p] for p in c.params} for c in cands},
            "units": {p: PARAM_PATHS[p][2] for p in shorts}}


def _curve_with_band(replay, c: CandidateResult, scale, level: float) -> dict | None:
    """The fitted correction of candidate ``c`` over its temperature (:func:`correction_curve`) on the
    member's knots (or 13 points of the family's range), with the ``level`` band from the
    uncertainty: the curve's derivative in the parameters (differences of 1e-3 scale) and the
    covariance with the local correlations and the final standard errors."""
    from scipy.stats import norm

    fam = SPLINE_FAMILIES[c.name][0]
    if fam not in replay.curve_knots:
        return None
    kn = replay.curve_knots[fam]
    grid = np.unique(np.concatenate([np.linspace(kn[0], kn[-1], 13), kn]).round(6))
    v0 = correction_curve(replay, c.name, c.params, c.x, grid)
    Jc = np.empty((grid.size, c.x.size))
    for k in range(c.x.size):
        h = 1e-3 * float(scale[k])
        x1 = c.x.copy()
        x1[k] += h
        Jc[:, k] = (correction_curve(replay, c.name, c.params, x1, grid) - v0) / h
    cov = np.asarray(c.fit.cov, float) if c.fit is not None else np.diag(c.std ** 2)
    d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = cov / np.outer(d, d)
    cov = corr * np.outer(c.std, c.std)
    band = float(norm.ppf(0.5 + 0.5 * level)) * np.sqrt(np.clip(np.einsum("ij,jk,ik->i", Jc, cov, Jc), 0.0, None))
    quantity, unit_ = CURVE_QUANTITY[fam]
    return {"quantity": quantity, "unit": unit_, "over": CURVE_FAMILIES[fam][2] + "_temp",
            "temp_c": [round(float(k_to_c(t)), 2) for t in grid], "value": [float(v) for v in v0],
            "lo": [float(v - b) for v, b in zip(v0, band)], "hi": [float(v + b) for v, b in zip(v0, band)],
            "level": level}
