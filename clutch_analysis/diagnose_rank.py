"""Ranking stage of ``clutch diagnose``: candidate results, held-out scores, ties and confusion.

A candidate's *score* is the share of the nominal model's excess (above-noise) held-out
error it removes (:func:`score`); two candidates *tie* when their held-out errors are not
significantly different (:func:`tie`); tied candidates whose fitted corrections correlate
(:func:`correction_correlation`) are confused, and :func:`separating_measurement` names the
unmeasured channel that would tell them apart.  :func:`design_start` picks the start of a
joint (two-cause) fit.
"""

from __future__ import annotations

import dataclasses as _dc

import numpy as np

from clutch_analysis.candidates import bound_for
from clutch_analysis.diagnose_compare import Comparison, unit
from clutch_analysis.diagnose_settings import DiagnoseSettings

__all__ = ["CandidateResult", "score", "tie", "rank", "correction_correlation", "design_start",
           "separating_measurement"]


@_dc.dataclass
class CandidateResult:
    name: str
    title: str
    params: list[str]
    x: np.ndarray
    std: np.ndarray
    rss: float
    m: int
    ms_fit: np.ndarray        # per channel mean square (normalized), all data
    ms_heldout: np.ndarray    # per channel, held-out
    score: float
    aic: float
    bic: float
    delta_bic: float
    whiteness: float
    supported: bool = False
    fit_success: bool = True
    correction: np.ndarray | None = None   # fitted minus nominal normalized prediction (m,)
    r_heldout: np.ndarray | None = None    # held-out normalized residuals (m,)
    kind: str = "physics"                  # 'physics' | 'sensor'
    shape: str = "linear"                  # family member: 'linear' | 'spline<n>'
    x_folds: np.ndarray | None = None      # leave-one-engagement-out fits (G, p)
    fit: object | None = None              # the FitResult (not serialized)
    interval: np.ndarray | None = None     # (p, 2) 95 % interval (profile likelihood and engagement jackknife)
    curve: dict | None = None              # fitted correction curve with its 95 % band
    members: list | None = None            # every member of the family tried (shape, held-out error)
    detection_limit: dict | None = None    # param -> smallest size this data set reveals

    def as_json(self, units: dict[str, str]) -> dict:
        out = {"name": self.name, "score": round(float(self.score), 4),
               "params": {p: float(v) for p, v in zip(self.params, self.x)},
               "uncertainty": {p: float(v) for p, v in zip(self.params, self.std)},
               "units": {p: units[p] for p in self.params},
               "delta_bic": round(float(self.delta_bic), 2), "whiteness": round(float(self.whiteness), 3),
               "supported": bool(self.supported), "kind": self.kind, "shape": self.shape}
        if self.interval is not None:
            out["interval_95"] = {p: [float(a), float(b)] for p, (a, b) in zip(self.params, self.interval)}
        if self.curve is not None:
            out["curve"] = self.curve
        if self.members:
            out["members"] = self.members
        if self.detection_limit is not None:
            out["detection_limit"] = self.detection_limit
        return out


def score(ms_nom: np.ndarray, ms_c: np.ndarray) -> float:
    excess = float(np.sum(ms_nom) - ms_nom.size)
    if excess <= 1e-12:
        return 0.0
    return float((np.sum(ms_nom) - np.sum(ms_c)) / excess)


def tie(a_: CandidateResult, b_: CandidateResult, comp: Comparison, ds: DiagnoseSettings) -> bool:
    """Equally good on held-out data: the held-out mean square errors (noise included)
    are within ``tie_rel`` of each other, or their difference is not significant across
    engagements (Diebold-Mariano statistic of the per-engagement loss differences,
    |t| < ``tie_t``; Diebold & Mariano, J. Bus. Econ. Stat. 13, 1995)."""
    gids = np.unique(comp.group)
    ea, eb = float(np.sum(a_.ms_heldout)), float(np.sum(b_.ms_heldout))
    if max(ea, eb) <= (1.0 + ds.tie_rel) * min(ea, eb):
        return True
    if a_.r_heldout is None or b_.r_heldout is None or gids.size < 3:
        return False
    d = np.array([np.mean(a_.r_heldout[comp.group == g] ** 2 - b_.r_heldout[comp.group == g] ** 2)
                  for g in gids])
    sd = float(np.std(d, ddof=1))
    if sd <= 0.0:
        return False
    return abs(float(np.mean(d)) / (sd / np.sqrt(d.size))) < ds.tie_t


def rank(results: list[CandidateResult], comp: Comparison, ds: DiagnoseSettings) -> list[CandidateResult]:
    """Candidates by held-out score, best first; within a tie the better BIC first, then the
    whiter residual."""
    order = sorted(results, key=lambda c: -c.score)
    changed = True
    while changed:
        changed = False
        for i in range(len(order) - 1):
            a_, b_ = order[i], order[i + 1]
            if tie(a_, b_, comp, ds) and (b_.bic, b_.whiteness) < (a_.bic, a_.whiteness):
                order[i], order[i + 1] = b_, a_
                changed = True
    return order


def correction_correlation(a_: CandidateResult, b_: CandidateResult) -> float:
    """Correlation (cosine) of two candidates' fitted corrections of the normalized prediction."""
    u, v = a_.correction, b_.correction
    den = np.linalg.norm(u) * np.linalg.norm(v)
    return float(u @ v / den) if den > 0 else 0.0


def design_start(run_rows, theta0, idx, params, cur_x, bounds, starts, n_points: int) -> np.ndarray:
    """Start of a joint fit (stage 2): the lowest-RSS row of ``starts`` and a space-filling sample.

    Two interacting effects can each do almost nothing alone and explain the data together;
    the first cause's single fit then over-attributes (its value is too large), and neither
    "first cause as fitted + second at its single fit" nor "+ second at nominal" (``starts``)
    need lie in the joint optimum's basin.  So the joint box is also sampled with a scrambled
    Sobol design (fixed seed, deterministic): the current causes' parameters over their
    nominal-to-fitted span widened by 25 % each side, the new cause's over its bounds; the
    sample and ``starts`` are evaluated in one batch and the row with the smallest RSS is
    returned.  Multi-start with a space-filling design: Gyorgy & Kocsis 2011; Sobol
    sequences: scipy.stats.qmc.
    """
    from scipy.stats import qmc

    lo = np.array([bound_for(bounds, p).lo for p in params], float)
    hi = np.array([bound_for(bounds, p).hi for p in params], float)
    X = np.clip(np.array(starts, float), lo, hi)
    if n_points > 0:
        k = len(cur_x)
        nom = theta0[idx]
        a = np.minimum(nom[:k], cur_x)
        b = np.maximum(nom[:k], cur_x)
        pad = 0.25 * (b - a)
        box_lo = np.concatenate([np.maximum(a - pad, lo[:k]), lo[k:]])
        box_hi = np.concatenate([np.minimum(b + pad, hi[:k]), hi[k:]])
        m = 1 << max(1, int(np.ceil(np.log2(n_points))))
        u = qmc.Sobol(d=len(params), scramble=True, seed=12345).random(m)[:n_points]
        X = np.vstack([X, box_lo + u * (box_hi - box_lo)])
    Th = np.repeat(theta0[None], X.shape[0], axis=0)
    Th[:, idx] = X
    R = run_rows(Th)
    return X[int(np.argmin(np.einsum("ij,ij->i", R, R)))].copy()


def separating_measurement(s1: dict, s2: dict, data, ds: DiagnoseSettings, rs) -> dict:
    """The unmeasured channel on which two fitted models differ most, in sensor sigmas."""
    ss = ds.sensor_sigma
    options = []
    if "clutch_torque_nm" not in data.channels:
        options.append(("clutch_torque_nm", "a bench torque sensor (transmitted clutch torque)", ss.torque_nm))
    vr, vz = rs.virtual_probe_r_m, rs.virtual_probe_z_m
    if not any(abs(r - vr) < 0.005 and abs(z - vz) < 0.002 for r, z in data.thermocouples.values()):
        options.append(("tc_virtual_k", "a pressure-plate thermocouple", ss.temp_k))
    if "vehicle_speed_m_s" not in data.channels:
        options.append(("vehicle_speed_m_s", "a vehicle speed signal", ss.speed_m_s))
    best = None
    for key, label, sig in options:
        a, b = s1[key], s2[key]
        m = np.isfinite(a) & np.isfinite(b)
        if not m.any():
            continue
        d = float(np.sqrt(np.mean((a[m] - b[m]) ** 2)) / sig)
        if best is None or d > best["sigmas"]:
            best = {"channel": key, "measurement": label, "sigmas": round(d, 2),
                    "max_difference": float(np.max(np.abs(a[m] - b[m]))), "unit": unit(key)}
    if best is not None and best["channel"] == "tc_virtual_k":
        best["measurement"] += f" at r = {vr * 1000:.1f} mm, {vz * 1000:.1f} mm below the friction surface"
    if best is not None and best["sigmas"] < ds.separation_ratio:
        best["note"] = (f"no listed sensor separates them by {ds.separation_ratio:g} sigmas on this data; "
                        "a longer or hotter test would")
    return best or {}
