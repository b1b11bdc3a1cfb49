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
   of the plain starts and a Sobol design of the joint box, :func:`_design_start`).
4. *Confusion*: two candidates whose held-out scores tie and whose fitted corrections
   correlate explain the same residual; the unmeasured channel on which their fitted
   models differ most (in sensor sigmas) is the measurement that separates them.
5. *Extension and gain*: the selected causes are fitted jointly; the extended parameter
   file carries the fitted values and 1-sigma uncertainties; held-out RMSE per channel
   before / after, absolute and in %.

Statistical core (pure numpy/scipy):

Everything works on *normalized* residuals ``r = (y_sim - y_meas) / sigma`` where
``sigma`` is the sensor-noise standard deviation of the channel estimated from the data
itself (:func:`noise_sigma`), so a model that is right leaves ``r`` ~ N(0, 1), white.

* :func:`noise_sigma` - robust noise level from second differences: for white noise
  of standard deviation s on a signal that is smooth at the sampling rate,
  ``x[i+1] - 2 x[i] + x[i-1]`` has standard deviation ``sqrt(6) s``; the median absolute
  deviation (times 1.4826, the normal consistency constant) makes it robust to the few
  kinks of lock-up.
* :func:`fit_bounded` - bounded nonlinear least squares: a batched trust-region
  Levenberg-Marquardt method that evaluates a ladder of trust radii and the central-difference
  stencil of every trial point in one model call (Moré, "The Levenberg-Marquardt algorithm:
  implementation and theory", 1978; several trial points per iteration evaluated at once:
  Byrd, Schnabel & Shultz, "Parallel quasi-Newton methods for unconstrained optimization",
  Math. Programming 42, 1988); parameter covariance ``s^2 (J^T J)^-1`` with
  ``s^2 = RSS / (m - p)`` (Seber & Wild, *Nonlinear Regression*, 1989, sec. 2.1).
* :func:`leave_one_group_out` - held-out residuals, one group (engagement) left out at a
  time: every fold starts from the all-data fit and takes projected Gauss-Newton steps on
  the remaining groups (all folds batched in one model call per step).  One step is the
  classical one-step approximation of leave-one-out refits (Cook & Weisberg, *Residuals
  and Influence in Regression*, 1982, sec. 5.4); more steps converge to the exact refit.
* :func:`information_criteria` - Gaussian AIC and BIC with the variance estimated,
  ``m ln(RSS/m) + 2p`` and ``m ln(RSS/m) + p ln m`` (Burnham & Anderson, 2002, sec. 2.2).
* :func:`ljung_box` - residual whiteness, ``Q = m (m+2) sum_k rho_k^2 / (m-k)``, chi-square
  with ``lags`` degrees of freedom under whiteness (Ljung & Box, Biometrika 65, 1978).
"""

from __future__ import annotations

import dataclasses as _dc
import threading
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import stats

from clutch_core.config import ConfigError, load_section, param
from clutch_analysis.candidates import CandidateBounds, ReplaySettings
from clutch_analysis.measured import default_config_path
from clutch_analysis.candidates import PARAM_PATHS
from clutch_analysis.candidates import CANDIDATES, PARAM_PATHS, BatchReplay
from clutch_plant.params import load_plant_params
from clutch_thermal.params import load_thermal_params
from clutch_core.units import KELVIN_OFFSET, c_to_k

__all__ = [
    "noise_sigma", "ljung_box", "information_criteria", "FitResult", "fit_bounded",
    "leave_one_group_out", "rms", "run_jobs", "DiagnoseSettings", "load_settings", "Comparison",
    "CandidateResult", "Diagnosis", "diagnose",
]

#: batched model: X (B, p) -> normalized residual vectors (B, m)
BatchResidual = Callable[[np.ndarray], np.ndarray]


def rms(x: np.ndarray, axis=None) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=axis))


def noise_sigma(x: np.ndarray, floor: float = 0.0) -> float:
    """Sensor-noise standard deviation of a sampled signal (robust, second differences)."""
    x = np.asarray(x, dtype=float)
    if x.size < 5:
        return float(floor)
    d2 = x[2:] - 2.0 * x[1:-1] + x[:-2]
    mad = np.median(np.abs(d2 - np.median(d2)))
    return float(max(1.4826 * mad / np.sqrt(6.0), floor))


def ljung_box(r: np.ndarray, lags: int) -> tuple[float, float]:
    """Ljung-Box statistic ``Q`` and its p-value (chi-square, ``lags`` dof) of series ``r``."""
    r = np.asarray(r, dtype=float)
    m = r.size
    lags = int(min(lags, m - 2))
    if lags < 1:
        return 0.0, 1.0
    x = r - r.mean()
    den = float(np.dot(x, x))
    if den <= 0.0:
        return 0.0, 1.0
    ks = np.arange(1, lags + 1)
    rho = np.array([np.dot(x[:-k], x[k:]) / den for k in ks])
    q = float(m * (m + 2.0) * np.sum(rho ** 2 / (m - ks)))
    return q, float(stats.chi2.sf(q, lags))


def information_criteria(rss: float, m: int, p: int) -> tuple[float, float]:
    """(AIC, BIC) of a Gaussian model with ``p`` fitted parameters on ``m`` residuals."""
    rss = max(float(rss), 1e-300)
    ll = m * np.log(rss / m)
    return float(ll + 2.0 * p), float(ll + p * np.log(m))


@dataclass
class FitResult:
    """Bounded least-squares fit: ``x`` [model units], ``std`` 1-sigma, ``cov`` (p, p)."""

    x: np.ndarray
    std: np.ndarray
    cov: np.ndarray
    rss: float
    m: int
    r: np.ndarray          # residual vector at x (m,)
    jac: np.ndarray        # (m, p) at x
    nfev: int
    success: bool
    message: str


def _stencil(x: np.ndarray, lo: np.ndarray, hi: np.ndarray, h: np.ndarray,
             central_ok: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Difference rows around ``x``: ``[x, x + s_i e_i (p), x - h_i e_i (interior i)]``.

    ``s_i = +h_i``, or ``-h_i`` where ``x + h_i`` would leave the box; with ``central_ok`` a
    coordinate whose ``x - h_i`` also stays inside gets the central difference (else all are
    forward/one-sided: ``p + 1`` rows).  Returns the rows, ``s`` and the mask of central
    coordinates.
    """
    p = x.size
    s = np.where(x + h > hi, -h, h)
    central = (x + h <= hi) & (x - h >= lo) & central_ok
    X = [x[None]]
    E = np.eye(p)
    X.append(x[None] + E * s[:, None])
    X.append(x[None] - (E * h[:, None])[central])
    return np.concatenate(X), s, central


def _jacobian(R: np.ndarray, s: np.ndarray, central: np.ndarray) -> np.ndarray:
    """``J`` (m, p) from the residuals of :func:`_stencil` rows."""
    p = s.size
    J = ((R[1:1 + p] - R[0][None]) / s[:, None]).T
    ci = np.flatnonzero(central)
    if ci.size:
        J[:, ci] = ((R[1 + ci] - R[1 + p:1 + p + ci.size]) / (2.0 * s[ci])[:, None]).T
    return J


def _lm_step(S: np.ndarray, b: np.ndarray, Vt: np.ndarray, radius: float) -> np.ndarray:
    """Levenberg-Marquardt step ``v = -(A^T A + lam I)^-1 A^T r`` with the smallest ``lam >= 0``
    for which ``|v| <= radius`` (Moré 1978), from the thin SVD ``A = U diag(S) Vt``, ``b = U^T r``."""
    def step(lam):
        return -(Vt.T @ (S * b / (S ** 2 + lam)))

    v = step(0.0)
    if np.linalg.norm(v) <= radius:
        return v
    # |v(lam)| falls monotonically with lam and |v(lam)| <= |A^T r| / lam: bisection in log lam
    lam_hi = float(np.linalg.norm(S * b)) / radius
    lam_lo = lam_hi * 1e-16
    for _ in range(64):
        mid = np.sqrt(lam_lo * lam_hi)
        if np.linalg.norm(step(mid)) > radius:
            lam_lo = mid
        else:
            lam_hi = mid
        if lam_hi <= lam_lo * (1.0 + 1e-6):
            break
    return step(lam_hi)


def fit_bounded(resid: BatchResidual, x0, lo, hi, scale, *, rel_step: float = 1e-3,
                max_nfev: int = 30, rows: np.ndarray | None = None, xtol: float = 1e-6,
                stop_sigma: float = 0.1, n_radii: int = 4, radius_factor: float = 4.0) -> FitResult:
    """Minimize ``||resid(x)[rows]||^2`` over ``lo <= x <= hi``.

    ``resid`` is batched (see :data:`BatchResidual`); ``scale`` is the typical size of each
    parameter (the difference step is ``rel_step * scale``, the trust region is a ball in
    ``x / scale``).  ``rows`` selects the residual entries that are fitted (default all).

    Batched trust-region Levenberg-Marquardt.  A batch row costs little next to a model call
    (the replay: 1 row 0.7 s, 24 rows 1.0 s), so every call evaluates, for a ladder of
    ``n_radii`` trust radii ``Delta * radius_factor^k`` (k = -1, 0, 1, ...), the
    Levenberg-Marquardt step of that radius (Moré 1978) *together with the difference
    stencil around each trial point*: the best trial that lowers the RSS is accepted and
    its Jacobian is already known, so one call is one iteration (scipy's trust-region
    methods pay one call per trial and another for the Jacobian).  The next ladder is
    centred on the accepted step length; when no trial is lower the ladder moves below the
    smallest radius tried.  The Jacobian uses central differences wherever the box allows
    (one-sided at a bound): forward differences of ``rel_step`` = 1 % misread the direction
    of a narrow curved valley (two interacting effects) by ~0.5 degree, enough to cut the
    accepted steps.  A parameter at a bound whose gradient points out of the box is held.

    Stops when the Gauss-Newton model predicts a further RSS reduction below
    ``stop_sigma^2 s^2`` (``s^2 = RSS / (m - p)``: the optimum lies within ``stop_sigma``
    standard errors of ``x``), when an accepted step gains less than that, when the step
    is below ``xtol (xtol + |x / scale|)``, or after ``max_nfev`` model calls (``nfev`` of
    the result counts calls; ``success`` is False only then).
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    D = np.asarray(scale, float)
    x = np.clip(np.asarray(x0, float), lo, hi)
    h = rel_step * D
    p = x.size
    calls = [0]

    def sel(R):
        return R if rows is None else R[..., rows]

    def evaluate(points):
        """Residual and Jacobian at every point, one model call."""
        blocks = [_stencil(pt, lo, hi, h) for pt in points]
        R = sel(resid(np.concatenate([b[0] for b in blocks])))
        calls[0] += 1
        out, off = [], 0
        for Xs, s, central in blocks:
            Rs = R[off:off + len(Xs)]
            off += len(Xs)
            out.append((Rs[0], _jacobian(Rs, s, central)))
        return out

    (r, J), = evaluate([x])
    rss = float(r @ r)
    m = r.size
    dof = max(m - p, 1)
    radius = 1.0
    success, message = False, "the maximum number of model calls is reached"
    while calls[0] < max_nfev:
        A = J * D[None, :]
        g = A.T @ r
        free = ~(((x <= lo) & (g > 0.0)) | ((x >= hi) & (g < 0.0)))
        if not free.any():
            success, message = True, "every parameter is held at a bound"
            break
        U, S, Vt = np.linalg.svd(A[:, free], full_matrices=False)
        keep = S > S[0] * 1e-12
        U, S, Vt = U[:, keep], S[keep], Vt[keep]
        b = U.T @ r
        if float(b @ b) <= stop_sigma ** 2 * rss / dof:
            success, message = True, "the Gauss-Newton model predicts no further reduction"
            break
        u_norm = float(np.linalg.norm(x / D))
        radii = radius * radius_factor ** (np.arange(n_radii) - 1.0)
        trials: list[np.ndarray] = []
        for rad in radii:
            v = np.zeros(p)
            v[free] = _lm_step(S, b, Vt, float(rad))
            xt = np.clip(x + v * D, lo, hi)
            if not np.array_equal(xt, x) and not any(np.array_equal(xt, t) for t in trials):
                trials.append(xt)
        if not trials:
            success, message = True, "the step vanishes at the bounds"
            break
        res = evaluate(trials)
        rs_ = np.array([float(rr @ rr) for rr, _ in res])
        k = int(np.argmin(rs_))
        if rs_[k] < rss:
            step = float(np.linalg.norm((trials[k] - x) / D))
            gain = rss - rs_[k]
            x = trials[k]
            r, J = res[k]
            rss = float(rs_[k])
            radius = max(step, 1e-12)
            if gain <= stop_sigma ** 2 * rss / dof:
                success, message = True, "the RSS gain of a step is below the tolerance"
                break
            if step <= xtol * (xtol + u_norm):
                success, message = True, "the step is below xtol"
                break
        else:
            radius = radii[0] / radius_factor ** (n_radii - 1)      # the next ladder ends below radii[0]
            if radii[0] / radius_factor <= xtol * (xtol + u_norm):
                success, message = True, "no lower RSS within xtol"
                break
    m, p = J.shape
    s2 = rss / max(m - p, 1)
    cov = s2 * np.linalg.pinv(J.T @ J)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return FitResult(x=x, std=std, cov=cov, rss=rss, m=m, r=r, jac=J, nfev=calls[0], success=success,
                     message=message)


def leave_one_group_out(resid: BatchResidual, fit: FitResult, groups: np.ndarray, lo, hi, scale, *,
                        steps: int = 1, rel_step: float = 1e-3, rows: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Held-out residuals: for every group g, refit without g's rows, predict g's rows.

    ``groups`` gives the group of every residual entry (after ``rows`` selection).
    Returns ``(r_heldout (m,), x_folds (G, p))``: entry i of ``r_heldout`` is the residual
    of row i predicted by the fit that did not see row i's group.
    """
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    h = rel_step * np.asarray(scale, float)
    gids = np.unique(groups)
    G, p = gids.size, fit.x.size
    X = np.repeat(fit.x[None, :], G, axis=0)

    def sel(R):
        return R if rows is None else R[..., rows]

    R0, J = fit.r[None, :].repeat(G, axis=0), np.repeat(fit.jac[None], G, axis=0)
    for it in range(steps):
        if it > 0:
            blocks = [_stencil(X[g], lo, hi, h, central_ok=False) for g in range(G)]
            R = sel(resid(np.concatenate([b[0] for b in blocks]))).reshape(G, p + 1, -1)
            R0 = R[:, 0]
            J = np.stack([_jacobian(R[g], s, c) for g, (_, s, c) in enumerate(blocks)])
        for g, gid in enumerate(gids):
            keep = groups != gid
            Jg, rg = J[g][keep], R0[g][keep]
            # Levenberg-Marquardt-damped Gauss-Newton step in scaled coordinates
            D = np.asarray(scale, float)
            A = Jg * D[None, :]
            lam = 1e-6 * np.trace(A.T @ A) / p
            du = -np.linalg.lstsq(A.T @ A + lam * np.eye(p), A.T @ rg, rcond=None)[0]
            X[g] = np.clip(X[g] + du * D, lo, hi)
    Rf = sel(resid(X))
    r_ho = np.empty_like(fit.r)
    for g, gid in enumerate(gids):
        m = groups == gid
        # safeguard: a step that fits the kept groups worse than the all-data optimum came
        # from a Jacobian that does not describe the (strongly nonlinear) model there; the
        # fold then keeps the all-data parameters
        if np.sum(Rf[g][~m] ** 2) > np.sum(fit.r[~m] ** 2):
            X[g] = fit.x
            r_ho[m] = fit.r[m]
        else:
            r_ho[m] = Rf[g][m]
    return r_ho, X


# =========================================================================== diagnosis



@_dc.dataclass(frozen=True)
class SigmaFloor:
    omega_rad_s: float = param("rad/s", "noise floor of speed channels", 0.0, lo_open=True)
    torque_nm: float = param("N m", "noise floor of torque channels", 0.0, lo_open=True)
    speed_m_s: float = param("m/s", "noise floor of the vehicle speed", 0.0, lo_open=True)
    temp_k: float = param("K", "noise floor of thermocouples", 0.0, lo_open=True)


#: channel -> field of :class:`SigmaFloor` / :class:`ReplayAccuracy` (thermocouples: ``temp_k``)
_CHANNEL_KIND = {"omega_engine_rad_s": "omega_rad_s", "omega_clutch_rad_s": "omega_rad_s",
                 "clutch_torque_nm": "torque_nm", "vehicle_speed_m_s": "speed_m_s"}


@_dc.dataclass(frozen=True)
class ReplayAccuracy:
    """RMS error of the replay twin itself on noise-free nominal data (``bench/bench_diagnose.py
    --accuracy``): the verdict compares a channel's replay RMSE with the combined budget
    ``sqrt(sigma_noise^2 + accuracy^2)``, so the twin's own discretisation error is not
    reported as a discrepancy when the sensor noise is small."""

    omega_rad_s: float = param("rad/s", "replay accuracy of speed channels", 0.0)
    torque_nm: float = param("N m", "replay accuracy of torque channels", 0.0)
    speed_m_s: float = param("m/s", "replay accuracy of the vehicle speed", 0.0)
    temp_k: float = param("K", "replay accuracy of thermocouples", 0.0)


@_dc.dataclass(frozen=True)
class SensorSigma:
    torque_nm: float = param("N m", "bench torque sensor noise (separating measurement)", 0.0, lo_open=True)
    temp_k: float = param("K", "thermocouple noise (separating measurement)", 0.0, lo_open=True)
    speed_m_s: float = param("m/s", "vehicle speed noise (separating measurement)", 0.0, lo_open=True)


@_dc.dataclass(frozen=True)
class DiagnoseSettings:
    noise_ratio_threshold: float = param("-", "replay RMSE / sensor noise above which a channel disagrees", 1.0)
    min_score: float = param("-", "smallest held-out share of the excess error a cause must explain", 0.0, 1.0)
    min_delta_bic: float = param("-", "smallest BIC improvement of a cause", 0.0)
    min_extra_score: float = param("-", "smallest further share a second cause must explain", 0.0, 1.0)
    min_significance: float = param("-", "a further cause's parameter must differ from nominal by this many "
                                    "sigmas", 0.0)
    tie_rel: float = param("-", "two causes tie when their held-out mean square errors (noise included) differ "
                           "by less than this fraction", 0.0, 10.0)
    tie_t: float = param("-", "... or when the Diebold-Mariano |t| of their per-engagement held-out losses is "
                         "below this", 0.0)
    confusion_corr: float = param("-", "correlation of fitted corrections above which tied causes are confused",
                                  0.0, 1.0)
    separation_ratio: float = param("-", "RMS prediction difference in sensor sigmas that separates two causes",
                                    0.0, lo_open=True)
    max_causes: int = param("-", "most causes in the extended model", 1, 4)
    complete_score: float = param("-", "no further cause is sought when the first explains this share", 0.0, 1.0)
    max_pool: int = param("-", "further-cause trials per round (the remaining candidates that best explain "
                          "the current residual)", 1, 20)
    joint_design_points: int = param("-", "space-filling sample of the joint box evaluated with the two plain "
                                     "starts of a joint fit, the best row starts it (0 = the plain starts alone)",
                                     0, 4096)
    max_nfev: int = param("-", "model calls (batches) per fit", 2, 200)
    xtol: float = param("-", "least-squares step tolerance (relative)", 1e-12, 0.1)
    stop_sigma: float = param("-", "a fit stops when the Gauss-Newton model puts the optimum within this many "
                              "standard errors", 1e-6, 1.0)
    loeo_steps: int = param("-", "Gauss-Newton steps per left-out fold", 1, 10)
    rel_step: float = param("-", "finite-difference step / parameter scale", 1e-6, 0.5)
    lb_lags: int = param("-", "Ljung-Box lags", 1, 200)
    temp_bins_c: tuple[float, ...] = param("degC", "facing-temperature range edges of the residual table",
                                           -50.0, 600.0)
    sigma_floor: SigmaFloor
    replay_accuracy: ReplayAccuracy
    sensor_sigma: SensorSigma


def load_settings(path=None):
    """(DiagnoseSettings, ReplaySettings, CandidateBounds) from config/diagnose.yaml."""
    p = path or default_config_path()
    return (load_section(p, "diagnose_node", DiagnoseSettings, key="diagnosis"),
            load_section(p, "diagnose_node", ReplaySettings, key="replay"),
            load_section(p, "diagnose_node", CandidateBounds, key="candidates"))


def run_jobs(run_fn: Callable[[np.ndarray], np.ndarray], jobs: list[Callable]) -> list:
    """Run ``jobs`` (each ``job(evaluate) -> result``) concurrently, batching their model calls.

    Every job runs in its own thread; ``evaluate(Theta)`` blocks until all live jobs are
    waiting, then one ``run_fn`` call on the stacked rows answers them all.  This lets
    each candidate run an ordinary sequential fit (:func:`fit_bounded`) while the replay
    is paid once per round for all candidates.
    """
    cond = threading.Condition()
    pending: dict[int, np.ndarray] = {}
    results: dict[int, object] = {}
    alive = set(range(len(jobs)))
    outputs: list = [None] * len(jobs)
    errors: list = [None] * len(jobs)

    def make_eval(k):
        def evaluate(Theta):
            with cond:
                pending[k] = np.atleast_2d(Theta)
                cond.notify_all()
                while k not in results:
                    cond.wait()
                res = results.pop(k)
            if isinstance(res, BaseException):
                raise res
            return res
        return evaluate

    def worker(k):
        try:
            outputs[k] = jobs[k](make_eval(k))
        except BaseException as exc:  # re-raised in the caller's thread
            errors[k] = exc
        finally:
            with cond:
                alive.discard(k)
                cond.notify_all()

    threads = [threading.Thread(target=worker, args=(k,), daemon=True) for k in range(len(jobs))]
    for t in threads:
        t.start()
    with cond:
        while alive:
            while alive and len(pending) < len(alive):
                cond.wait()
            if not alive:
                break
            keys = list(pending)
            blocks = [pending.pop(k) for k in keys]
            cond.release()
            try:
                try:
                    R = run_fn(np.concatenate(blocks))
                    err = None
                except BaseException as exc:
                    err = exc
            finally:
                cond.acquire()
            off = 0
            for k, blk in zip(keys, blocks):
                results[k] = err if err is not None else R[off:off + len(blk)]
                off += len(blk)
            cond.notify_all()
    for t in threads:
        t.join()
    for e in errors:
        if e is not None:
            raise e
    return outputs


_UNITS = {"omega_engine_rad_s": "rad/s", "omega_clutch_rad_s": "rad/s", "clutch_torque_nm": "N m",
          "vehicle_speed_m_s": "m/s"}
_MECH = ("omega_engine_rad_s", "omega_clutch_rad_s", "clutch_torque_nm", "vehicle_speed_m_s")


def _unit(ch: str) -> str:
    return _UNITS.get(ch, "K")


class Comparison:
    """Measured channels on the replay grid, their noise and the residual layout.

    ``residuals(sim) -> (B, m)``: normalized residuals of every compared entry, channel
    after channel; ``chan_of`` (m,) channel index, ``group`` (m,) engagement, ``t_idx``
    (m,) grid index of each entry.
    """

    def __init__(self, data, replay, ds: DiagnoseSettings):
        self.replay = replay
        tg = replay.t_grid
        mech_mask = replay.compared_mask()
        self.channels = [c for c in data.output_channels()]
        self.sigma = {}
        self.accuracy = {}
        self.y = {}
        self.idx = {}
        for c in self.channels:
            kind = _CHANNEL_KIND.get(c, "temp_k")       # thermocouples: any other channel
            self.sigma[c] = noise_sigma(data.channels[c], getattr(ds.sigma_floor, kind))
            self.accuracy[c] = float(getattr(ds.replay_accuracy, kind))
            self.y[c] = np.interp(tg, data.t_s, data.channels[c])
            if c in _MECH:
                self.idx[c] = np.flatnonzero(mech_mask)
            else:
                self.idx[c] = replay.thermo_idx
        self.chan_of = np.concatenate([np.full(self.idx[c].size, i) for i, c in enumerate(self.channels)])
        self.t_idx = np.concatenate([self.idx[c] for c in self.channels])
        self.group = replay.engagement[self.t_idx]
        self.m = self.t_idx.size

    def residuals(self, sim: dict[str, np.ndarray]) -> np.ndarray:
        parts = [(sim[c][:, self.idx[c]] - self.y[c][None, self.idx[c]]) / self.sigma[c] for c in self.channels]
        R = np.concatenate(parts, axis=1)
        return np.where(np.isfinite(R), R, 0.0)

    def per_channel_ms(self, r: np.ndarray) -> np.ndarray:
        """Mean square of normalized residual per channel (n_ch,)."""
        return np.array([np.mean(r[self.chan_of == i] ** 2) for i in range(len(self.channels))])

    def inflation(self, r: np.ndarray, lags: int) -> float:
        """Variance inflation of correlated residuals: 1 + 2 sum_k rho_k (integrated
        autocorrelation time, positive lags up to ``lags``), averaged over channels (>= 1).
        Parameter standard errors from ``s^2 (J^T J)^-1`` assume white residuals; with
        correlated residuals the effective number of samples is ``m / inflation``."""
        taus, ws = [], []
        for i in range(len(self.channels)):
            x = r[self.chan_of == i]
            x = x - x.mean()
            den = float(x @ x)
            if x.size < lags + 2 or den <= 0:
                continue
            rho = np.array([x[:-k] @ x[k:] / den for k in range(1, lags + 1)])
            taus.append(1.0 + 2.0 * float(np.sum(np.clip(rho, 0.0, None))))
            ws.append(x.size)
        return max(1.0, float(np.average(taus, weights=ws))) if taus else 1.0

    def whiteness(self, r: np.ndarray, lags: int) -> float:
        """Sum of Ljung-Box Q over channels / sum of their lags (about 1 when white)."""
        q, n = 0.0, 0
        for i in range(len(self.channels)):
            ri = r[self.chan_of == i]
            qi, _ = ljung_box(ri, lags)
            q += qi
            n += min(lags, max(ri.size - 2, 1))
        return q / max(n, 1)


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

    def as_json(self, units: dict[str, str]) -> dict:
        return {"name": self.name, "score": round(float(self.score), 4),
                "params": {p: float(v) for p, v in zip(self.params, self.x)},
                "uncertainty": {p: float(v) for p, v in zip(self.params, self.std)},
                "units": {p: units[p] for p in self.params},
                "delta_bic": round(float(self.delta_bic), 2), "whiteness": round(float(self.whiteness), 3),
                "supported": bool(self.supported)}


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


def _phase_labels(replay) -> np.ndarray:
    slip = np.abs(replay.we_meas - replay.wc_meas) > replay.s.slip_rad_s
    open_ = replay.y_meas < replay.s.window_min_pos_m
    lab = np.where(open_, 0, np.where(slip, 1, 2))
    return lab


_PHASES = ("open", "slipping", "locked")


def _where_table(comp: Comparison, r_nom: np.ndarray, sim_nom: dict, ds: DiagnoseSettings) -> list[dict]:
    """Residual (physical units) per channel x phase and per channel x facing-temperature range."""
    rows = []
    phase = _phase_labels(comp.replay)
    temp = sim_nom["facing_temp_k"][0]
    edges = [-np.inf] + [c_to_k(t) for t in ds.temp_bins_c] + [np.inf]
    for i, c in enumerate(comp.channels):
        sel = comp.chan_of == i
        ri = r_nom[sel] * comp.sigma[c]
        ti = comp.t_idx[sel]
        for pk, pname in enumerate(_PHASES):
            m = phase[ti] == pk
            if m.sum() >= 5:
                rows.append({"channel": c, "unit": _unit(c), "by": "phase", "range": pname, "n": int(m.sum()),
                             "rmse": float(rms(ri[m])), "bias": float(np.mean(ri[m])),
                             "max_abs": float(np.max(np.abs(ri[m])))})
        for lo, hi in zip(edges[:-1], edges[1:]):
            m = (temp[ti] >= lo) & (temp[ti] < hi)
            if m.sum() >= 5:
                lab = (f"< {hi - KELVIN_OFFSET:.0f} degC" if not np.isfinite(lo) else
                       f">= {lo - KELVIN_OFFSET:.0f} degC" if not np.isfinite(hi) else
                       f"{lo - KELVIN_OFFSET:.0f}-{hi - KELVIN_OFFSET:.0f} degC")
                rows.append({"channel": c, "unit": _unit(c), "by": "facing_temp", "range": lab, "n": int(m.sum()),
                             "rmse": float(rms(ri[m])), "bias": float(np.mean(ri[m])),
                             "max_abs": float(np.max(np.abs(ri[m])))})
    return rows


def _score(ms_nom: np.ndarray, ms_c: np.ndarray) -> float:
    excess = float(np.sum(ms_nom) - ms_nom.size)
    if excess <= 1e-12:
        return 0.0
    return float((np.sum(ms_nom) - np.sum(ms_c)) / excess)


def _design_start(run_rows, theta0, idx, params, cur_x, bounds, starts, n_points: int) -> np.ndarray:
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

    lo = np.array([getattr(bounds, p).lo for p in params], float)
    hi = np.array([getattr(bounds, p).hi for p in params], float)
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
    nominal = {c: {"unit": _unit(c), "rmse": float(np.sqrt(ms_nom[i]) * comp.sigma[c]),
                   "noise_sigma": float(comp.sigma[c]), "ratio_to_noise": float(ratio[i]),
                   "replay_accuracy": comp.accuracy[c], "ratio_to_budget": float(ratio_budget[i]),
                   "n": int(np.sum(comp.chan_of == i))}
               for i, c in enumerate(comp.channels)}
    nominal["_whiteness"] = float(w_nom)
    nominal["_bic"] = float(bic_nom)
    noise = {c: float(comp.sigma[c]) for c in comp.channels}
    where = _where_table(comp, r_nom, sim_nom, ds)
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
            if _score(ref_ms, comp.per_channel_ms(fit.r)) < ds.min_score:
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
            ms_heldout=ms_ho, score=_score(ref_ms, ms_ho), aic=aic, bic=bic, delta_bic=bic - ref_bic,
            whiteness=comp.whiteness(fit.r, ds.lb_lags), fit_success=fit.success,
            correction=fit.r - r_nom, r_heldout=r_ho)

    timing["nominal_s"] = time.perf_counter() - t_start
    # ---- stage 1: every candidate alone
    jobs = [make_job(list(c.params), theta0[[col[p] for p in c.params]], ms_nom) for c in cands]
    res1 = run_jobs(run_rows, jobs)
    results = [evaluate_fit(c.name, c.title, c.params, f, rh, ms_nom, bic_nom) for c, (f, rh) in zip(cands, res1)]
    for c in results:
        c.supported = (c.score >= ds.min_score and c.delta_bic <= -ds.min_delta_bic and c.whiteness < w_nom)
    order = sorted(results, key=lambda c: -c.score)
    # within a tie, the better BIC first, then the whiter residual
    gids = np.unique(comp.group)

    def tie(a_, b_):
        """Equally good on held-out data: the held-out mean square errors (noise included)
        are within ``tie_rel`` of each other, or their difference is not significant across
        engagements (Diebold-Mariano statistic of the per-engagement loss differences,
        |t| < ``tie_t``; Diebold & Mariano, J. Bus. Econ. Stat. 13, 1995)."""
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

    changed = True
    while changed:
        changed = False
        for i in range(len(order) - 1):
            a_, b_ = order[i], order[i + 1]
            if tie(a_, b_) and (b_.bic, b_.whiteness) < (a_.bic, a_.whiteness):
                order[i], order[i + 1] = b_, a_
                changed = True
    supported = [c for c in order if c.supported]
    timing["stage1_s"] = time.perf_counter() - t_start

    # ---- confusion among the supported
    def corr(a_, b_):
        u, v = a_.correction, b_.correction
        den = np.linalg.norm(u) * np.linalg.norm(v)
        return float(u @ v / den) if den > 0 else 0.0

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
            if tie(best, o) and corr(best, o) >= ds.confusion_corr:
                alternates.append(o)
                confusions.append({"causes": [best.name, o.name], "correlation": round(corr(best, o), 3),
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
                x0 = _design_start(run_rows, theta0, [col[p_] for p_ in params], params, cur_x, bounds, starts,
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
            gain[c] = {"unit": _unit(c), "heldout_rmse_before": before, "heldout_rmse_after": after,
                       "abs": before - after, "pct": 100.0 * (before - after) / before if before > 0 else 0.0,
                       "noise_sigma": float(comp.sigma[c])}
        for k, conf in enumerate(confusions):
            s1 = {key: v[1 + 2 * k] for key, v in sim_ext.items()}
            s2 = {key: v[2 + 2 * k] for key, v in sim_ext.items()}
            conf["separating_measurement"] = _separating(s1, s2, data, ds, rs)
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


def _separating(s1: dict, s2: dict, data, ds: DiagnoseSettings, rs) -> dict:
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
                    "max_difference": float(np.max(np.abs(a[m] - b[m]))), "unit": _unit(key)}
    if best is not None and best["channel"] == "tc_virtual_k":
        best["measurement"] += f" at r = {vr * 1000:.1f} mm, {vz * 1000:.1f} mm below the friction surface"
    if best is not None and best["sigmas"] < ds.separation_ratio:
        best["note"] = (f"no listed sensor separates them by {ds.separation_ratio:g} sigmas on this data; "
                        "a longer or hotter test would")
    return best or {}
