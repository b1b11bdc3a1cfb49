"""Fitting of ``clutch diagnose``: bounded least squares, held-out residuals, batched jobs.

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
* :func:`run_jobs` - many sequential fits run concurrently, their model calls stacked into
  one batched call.
* :func:`profile_intervals` - profile-likelihood intervals: for each parameter a grid of values
  around the fit, the other parameters at their conditional optimum (one Gauss-Newton step from
  the fit), all grid points in one model call; the interval is where
  ``(RSS(x_k) - RSS_min) / s^2 <= chi2_1(level)`` with ``s^2`` the residual variance inflated by the
  residuals' autocorrelation time (Venzon & Moolgavkar, Appl. Stat. 37, 1988; Seber & Wild sec. 5.4).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["BatchResidual", "FitResult", "fit_bounded", "leave_one_group_out", "run_jobs", "profile_intervals"]

#: batched model: X (B, p) -> normalized residual vectors (B, m)
BatchResidual = Callable[[np.ndarray], np.ndarray]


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


#: profile grid offsets in local standard errors
_PROFILE_OFFSETS = np.concatenate([-np.array([32, 24, 16, 12, 8, 6, 4, 3, 2.5, 2, 1.5, 1, 0.5, 0.25]), [0.0],
                                   np.array([0.25, 0.5, 1, 1.5, 2, 2.5, 3, 4, 6, 8, 12, 16, 24, 32])])


def profile_intervals(resid: BatchResidual, fit: FitResult, lo, hi, scale, *, inflation: float = 1.0,
                      level: float = 0.95) -> np.ndarray:
    """Profile-likelihood intervals (p, 2) of the parameters of ``fit`` at ``level``.

    For parameter k the grid is ``x_k +- (0.25 .. 32)`` inflated local standard errors (denser near
    the fit, so a profile much wider than the local curvature says is still found), clipped to the
    bounds; at each grid value the other parameters take the
    Gauss-Newton conditional optimum from the fit's Jacobian.  The interval ends where the
    profiled RSS rises by ``chi2_1(level) s^2`` (linear interpolation between grid points); a
    profile that stays below that up to a bound ends at the bound.
    """
    from scipy import stats as _st

    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    D = np.asarray(scale, float)
    x, J, r = fit.x, fit.jac, fit.r
    p = x.size
    m = r.size
    s2 = fit.rss / max(m - p, 1) * max(float(inflation), 1.0)
    crit = float(_st.chi2.ppf(level, 1)) * s2
    rows, grids = [], []
    for k in range(p):
        sig = float(fit.std[k]) * np.sqrt(max(inflation, 1.0))
        if not np.isfinite(sig) or sig <= 0.0:
            sig = 0.01 * D[k]
        g = np.unique(np.clip(x[k] + sig * _PROFILE_OFFSETS, lo[k], hi[k]))
        grids.append(g)
        others = [i for i in range(p) if i != k]
        for v in g:
            xx = x.copy()
            xx[k] = v
            if others:
                Jo = J[:, others]
                rr = r + J[:, k] * (v - x[k])
                du = -np.linalg.lstsq(Jo, rr, rcond=None)[0]
                xx[others] = np.clip(x[others] + du, lo[others], hi[others])
            rows.append(xx)
    R = resid(np.array(rows))
    rss = np.einsum("ij,ij->i", R, R)
    out = np.empty((p, 2))
    off = 0
    for k, g in enumerate(grids):
        q = rss[off:off + g.size] - fit.rss
        off += g.size
        i0 = int(np.argmin(np.abs(g - x[k])))
        ends = []
        for direction in (-1, 1):
            i = i0
            end = g[0] if direction < 0 else g[-1]
            while 0 <= i + direction < g.size:
                j = i + direction
                if q[j] > crit:
                    # interpolate the crossing between g[i] (inside) and g[j]
                    a = max(q[i], 0.0)
                    w = (crit - a) / (q[j] - a) if q[j] > a else 1.0
                    end = g[i] + w * (g[j] - g[i])
                    break
                i = j
            ends.append(end)
        out[k] = (min(ends[0], x[k]), max(ends[1], x[k]))
    return out
