"""Statistics of ``clutch diagnose``: noise level, information criteria, residual whiteness.

Everything works on *normalized* residuals ``r = (y_sim - y_meas) / sigma`` where
``sigma`` is the sensor-noise standard deviation of the channel estimated from the data
itself (:func:`noise_sigma`), so a model that is right leaves ``r`` ~ N(0, 1), white.

* :func:`noise_sigma` - robust noise level from second differences: for white noise
  of standard deviation s on a signal that is smooth at the sampling rate,
  ``x[i+1] - 2 x[i] + x[i-1]`` has standard deviation ``sqrt(6) s``; the median absolute
  deviation (times 1.4826, the normal consistency constant) makes it robust to the few
  kinks of lock-up.
* :func:`information_criteria` - Gaussian AIC and BIC with the variance estimated,
  ``m ln(RSS/m) + 2p`` and ``m ln(RSS/m) + p ln m`` (Burnham & Anderson, 2002, sec. 2.2).
* :func:`ljung_box` - residual whiteness, ``Q = m (m+2) sum_k rho_k^2 / (m-k)``, chi-square
  with ``lags`` degrees of freedom under whiteness (Ljung & Box, Biometrika 65, 1978).
* :func:`detection_size` - the smallest size of an effect a data set reveals: an effect of size
  ``d`` along the residual's derivative ``j`` (at nominal) adds ``d^2 sum(j_c^2) / n_c`` to the mean
  square of channel c (the cross term with the noise vanishes in expectation), so the channel's
  mean square crosses ``limit_c`` at ``d_c = sqrt((limit_c - base_c) n_c / sum(j_c^2))``; the
  smallest over the channels is the detection limit (the linearised power of the verdict test).
* :func:`jackknife_std` - delete-one-group jackknife standard error,
  ``sqrt((G - 1) / G sum_g (x_g - mean x)^2)`` (Efron & Stein, Ann. Stat. 9, 1981; with engagements
  as the groups it carries the between-engagement scatter that the local Jacobian misses).
"""

from __future__ import annotations

import numpy as np
from scipy import stats

__all__ = ["rms", "noise_sigma", "ljung_box", "information_criteria", "detection_size", "jackknife_std",
           "t_quantile"]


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


def detection_size(j: np.ndarray, chan_of: np.ndarray, base_ms: np.ndarray, limit_ms: np.ndarray) -> float:
    """Smallest |d| at which ``base_ms_c + d^2 sum(j_c^2) / n_c`` exceeds ``limit_ms_c`` for some channel
    (``j`` (m,) the derivative of the normalized residual along the effect; inf if no channel sees it)."""
    best = np.inf
    for c in range(base_ms.size):
        sel = chan_of == c
        n = int(np.sum(sel))
        s = float(np.sum(j[sel] ** 2))
        if n == 0 or s <= 0.0:
            continue
        room = max(float(limit_ms[c] - base_ms[c]), 0.0)
        best = min(best, float(np.sqrt(room * n / s)))
    return best


def jackknife_std(x_folds: np.ndarray) -> np.ndarray:
    """Delete-one-group jackknife standard error of the rows ``x_folds`` (G, p)."""
    x = np.asarray(x_folds, float)
    g = x.shape[0]
    if g < 2:
        return np.zeros(x.shape[1:])
    return np.sqrt((g - 1.0) / g * np.sum((x - x.mean(axis=0)) ** 2, axis=0))


def t_quantile(level: float, dof: int) -> float:
    """Two-sided Student-t quantile (``level`` = 0.95 -> t_{0.975, dof})."""
    return float(stats.t.ppf(0.5 + 0.5 * level, max(int(dof), 1)))
