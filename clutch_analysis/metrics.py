"""Per-engagement metrics from plain time series (simulator output or a ROS bag).

Input: a mapping of equal-length 1-D arrays (SI units)::

    t_s, omega_engine_rad_s, omega_clutch_rad_s, clutch_torque_nm, heat_power_w,
    heat_flux_w_m2, vehicle_accel_m_s2, locked (bool), engagement (int index)
    optional: interface_mean_k (or interface_*_k), cushion_mean_k (or cushion_*_k)

Per engagement (samples with that ``engagement`` index):

* ``slip_time_s``: from the first sample dissipating heat (heat_power_w > 1 W) to the
  first lock-up (``locked`` true); NaN if it never locks.
* ``energy_j``: integral of heat_power_w dt (trapezoid), both contact pairs, eq. (4);
  ``launch_energy_j`` up to the first lock-up, ``shift_energy_j`` after it.
* ``peak_power_w``, ``peak_heat_flux_w_m2``, ``min_engine_speed_rad_s``.
* ``lockup_jerk_m_s3``: max |d a / dt| of the vehicle acceleration in
  [t_lock - 0.1 s, t_lock + 0.5 s] around *every* lock-up of the engagement (the launch
  and, for an up-shift, the re-engagement in the new gear; finite differences of the samples).
* ``lockups``: number of unlocked -> locked transitions (1 per engagement per slip phase;
  more means chattering).
* ``tracking_rms_rad_s`` (when the series has ``omega_engine_ref_rad_s`` and
  ``omega_clutch_ref_rad_s``): RMS over the engagement of the engine and clutch speed
  errors, ``sqrt(mean((we - we_ref)^2 + (wc - wc_ref)^2) / 2)`` (samples with finite
  references); ``mpc_solve_p99_ms`` (when it has ``mpc_step_time_s``): 99th percentile of
  the controller's per-step time (update + solve + overhead) [ms]; NaN otherwise.
* ``interface_peak_k``, ``cushion_peak_k``: highest temperature over the engagement (hottest
  of the inner/mean/outer radii present), when temperatures are present.
* ``interface_rise_k``: at the mean radius (theta_cm of eq. (1); ``interface_mean_k``, else
  the hottest radius), peak over the first slip phase (slip start to first lock-up, or to
  the end when it never locks) minus the value at the start of that slip.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["engagement_metrics", "run_summary", "clean_number", "REQUIRED_KEYS"]

REQUIRED_KEYS = ("t_s", "omega_engine_rad_s", "omega_clutch_rad_s", "clutch_torque_nm",
                 "heat_power_w", "heat_flux_w_m2", "vehicle_accel_m_s2", "locked", "engagement")


def _trapz(y, x):
    if len(x) < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def _temp(series, side):
    for key in (f"{side}_mean_k", f"{side}_inner_k", f"{side}_outer_k"):
        if key in series:
            keys = [k for k in (f"{side}_inner_k", f"{side}_mean_k", f"{side}_outer_k") if k in series]
            return np.max(np.vstack([np.asarray(series[k], dtype=float) for k in keys]), axis=0)
    return None


def engagement_metrics(series) -> list[dict]:
    """List of per-engagement metric dicts (see module docstring)."""
    missing = [k for k in REQUIRED_KEYS if k not in series]
    if missing:
        raise KeyError(f"series lacks {', '.join(missing)}")
    t = np.asarray(series["t_s"], dtype=float)
    eng = np.asarray(series["engagement"]).astype(int)
    we = np.asarray(series["omega_engine_rad_s"], dtype=float)
    q = np.asarray(series["heat_power_w"], dtype=float)
    flux = np.asarray(series["heat_flux_w_m2"], dtype=float)
    acc = np.asarray(series["vehicle_accel_m_s2"], dtype=float)
    locked = np.asarray(series["locked"]).astype(bool)
    t_if = _temp(series, "interface")
    t_cs = _temp(series, "cushion")
    out = []
    for e in sorted(set(eng.tolist())):
        m = eng == e
        tt, qq, ll, aa = t[m], q[m], locked[m], acc[m]
        d = {"engagement": int(e), "t_start_s": float(tt[0]), "t_end_s": float(tt[-1])}
        hot = np.nonzero(qq > 1.0)[0]
        lock_idx = np.nonzero(ll)[0]
        i_lock = int(lock_idx[0]) if lock_idx.size else None
        if i_lock is not None and hot.size and hot[0] < i_lock:
            d["slip_time_s"] = float(tt[i_lock] - tt[hot[0]])
        else:
            d["slip_time_s"] = math.nan
        d["energy_j"] = _trapz(qq, tt)
        if i_lock is not None:
            d["launch_energy_j"] = _trapz(qq[: i_lock + 1], tt[: i_lock + 1])
            d["shift_energy_j"] = d["energy_j"] - d["launch_energy_j"]
        else:
            d["launch_energy_j"] = d["energy_j"]
            d["shift_energy_j"] = 0.0
        d["peak_power_w"] = float(np.max(qq))
        d["peak_heat_flux_w_m2"] = float(np.max(flux[m]))
        d["min_engine_speed_rad_s"] = float(np.min(we[m]))
        if i_lock is not None and len(tt) > 2:
            jerk = np.diff(aa) / np.diff(tt)
            tj = 0.5 * (tt[1:] + tt[:-1])
            starts = np.nonzero(ll[1:] & ~ll[:-1])[0] + 1       # every unlocked -> locked sample
            w = np.zeros(tj.size, bool)
            for i in sorted({i_lock, *starts.tolist()}):
                w |= (tj >= tt[i] - 0.1) & (tj <= tt[i] + 0.5)
            d["lockup_jerk_m_s3"] = float(np.max(np.abs(jerk[w]))) if np.any(w) else math.nan
        else:
            d["lockup_jerk_m_s3"] = math.nan
        d["lockups"] = int(np.sum(ll[1:] & ~ll[:-1]) + (1 if ll[0] else 0))
        if t_if is not None:
            d["interface_peak_k"] = float(np.max(t_if[m]))
            tm = (np.asarray(series["interface_mean_k"], dtype=float) if "interface_mean_k" in series
                  else t_if)[m]
            i0 = int(hot[0]) if hot.size else 0
            i1 = i_lock if (i_lock is not None and i_lock > i0) else len(tm) - 1
            d["interface_rise_k"] = float(np.max(tm[i0:i1 + 1]) - tm[i0])
        if t_cs is not None:
            d["cushion_peak_k"] = float(np.max(t_cs[m]))
        d.update(_mpc_metrics(series, m))
        out.append(d)
    return out


def _mpc_metrics(series, m) -> dict:
    """``tracking_rms_rad_s`` and ``mpc_solve_p99_ms`` of the samples ``m`` (issue #4)."""
    d = {"tracking_rms_rad_s": math.nan, "mpc_solve_p99_ms": math.nan}
    if "omega_engine_ref_rad_s" in series and "omega_clutch_ref_rad_s" in series:
        we = np.asarray(series["omega_engine_rad_s"], dtype=float)[m]
        wc = np.asarray(series["omega_clutch_rad_s"], dtype=float)[m]
        wer = np.asarray(series["omega_engine_ref_rad_s"], dtype=float)[m]
        wcr = np.asarray(series["omega_clutch_ref_rad_s"], dtype=float)[m]
        ok = np.isfinite(wer) & np.isfinite(wcr)
        if np.any(ok):
            err2 = (we[ok] - wer[ok]) ** 2 + (wc[ok] - wcr[ok]) ** 2
            d["tracking_rms_rad_s"] = float(np.sqrt(np.mean(err2) / 2.0))
    if "mpc_step_time_s" in series:
        st = np.asarray(series["mpc_step_time_s"], dtype=float)[m]
        st = st[np.isfinite(st)]
        if st.size:
            d["mpc_solve_p99_ms"] = float(np.percentile(st, 99) * 1e3)
    return d


def clean_number(v):
    """A JSON-ready scalar: numpy scalars as Python numbers, NaN/inf as ``None``."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (np.floating,)):
        return clean_number(float(v))
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


def run_summary(scenario_name: str, outcome) -> dict:
    """The summary of one closed-loop run (:class:`clutch_sim.run.RunOutcome`): what
    ``clutch simulate`` writes to ``summary.json`` and what a sweep case keeps, per engagement
    the :func:`engagement_metrics` and the energy-balance residual."""
    result, wall_s = outcome.result, outcome.wall_s
    s = result.series
    sim_t = float(s["t_s"][-1]) if len(s["t_s"]) else 0.0
    metrics = engagement_metrics(s)
    engs = [{k: clean_number(v) for k, v in e.items()} for e in metrics]
    for e, en in zip(engs, result.energy):
        e["energy_balance_residual_j"] = clean_number(float(en["residual_j"]))
    return {
        "scenario": scenario_name,
        "controller": outcome.controller,
        "thermal": outcome.thermal,
        "temps": result.temps,
        "n_engagements": len(engs),
        "engagements": engs,
        "total_energy_j": float(sum(e["energy_j"] for e in metrics)),
        "final_interface_k": clean_number(float(s["interface_mean_k"][-1])) if len(s["t_s"]) else None,
        "max_interface_k": clean_number(float(np.max(s["interface_mean_k"]))) if len(s["t_s"]) else None,
        "simulated_s": sim_t,
        "wall_s": wall_s,
        "real_time_factor": sim_t / wall_s if wall_s > 0 else None,
    }
