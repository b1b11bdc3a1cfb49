"""Statistical core of the diagnosis on problems whose answer is known in closed form."""

import numpy as np
import pytest

from clutch_analysis.diagnose import (fit_bounded, information_criteria, leave_one_group_out, ljung_box,
                                      noise_sigma)


def test_noise_sigma_recovers_white_noise_on_a_smooth_signal_with_kinks():
    rng = np.random.default_rng(1)
    t = np.arange(20000) * 0.01
    smooth = 100 * np.minimum(t / 50.0, 1.0) + 5 * np.sin(0.3 * t)   # a kink at t = 50 s
    x = smooth + rng.normal(0, 0.2, t.size)
    # MAD estimator: relative standard error about 1.7/sqrt(n) ~ 1.2 %; 5 % tolerance
    assert noise_sigma(x) == pytest.approx(0.2, rel=0.05)


def _expo(X, t):
    """y = a exp(-t / tau), batched over rows of X = [a, tau]."""
    return X[:, :1] * np.exp(-t[None, :] / X[:, 1:2])


def test_bounded_fit_uncertainty_covers_the_truth_at_the_nominal_rate():
    t = np.linspace(0, 5, 200)
    truth = np.array([2.0, 1.3])
    sigma = 0.05
    inside = 0
    n_rep = 60
    for seed in range(n_rep):
        y = _expo(truth[None], t)[0] + np.random.default_rng(seed).normal(0, sigma, t.size)
        fit = fit_bounded(lambda X: (_expo(X, t) - y[None]) / sigma, [1.0, 1.0], [0.1, 0.1], [10, 10], [1, 1])
        inside += int(np.all(np.abs(fit.x - truth) < 2.0 * fit.std))
    # two parameters each within 2 sigma: about 0.955^2 ~ 0.91 of the fits (binomial sd ~0.04)
    assert 0.78 <= inside / n_rep <= 1.0


def test_bounded_fit_stops_at_the_bound_when_the_truth_is_outside():
    t = np.linspace(0, 5, 100)
    y = _expo(np.array([[2.0, 1.3]]), t)[0]
    fit = fit_bounded(lambda X: _expo(X, t) - y[None], [1.0, 0.5], [0.1, 0.1], [10, 1.0], [1, 1])
    assert fit.x[1] == pytest.approx(1.0, abs=1e-6)


def test_bounded_fit_walks_a_curved_valley_in_few_model_calls():
    # Rosenbrock's valley as least squares, r = (10 (y - x^2), 1 - x), from the classic start
    # (-1.2, 1): every model call holds the trust-radius ladder with the difference stencils,
    # so the walk round the parabola takes 17 calls (scipy's dogbox with forward differences,
    # one call per trial and one per Jacobian: 38); optimum (1, 1) exactly
    calls = []

    def resid(X):
        calls.append(len(X))
        return np.column_stack([10.0 * (X[:, 1] - X[:, 0] ** 2), 1.0 - X[:, 0]])

    fit = fit_bounded(resid, [-1.2, 1.0], [-5.0, -5.0], [5.0, 5.0], [1.0, 1.0], max_nfev=40)
    assert fit.success
    np.testing.assert_allclose(fit.x, [1.0, 1.0], atol=1e-6)
    assert fit.nfev == len(calls) <= 20


def test_one_gauss_newton_step_equals_exact_refit_for_a_linear_model():
    rng = np.random.default_rng(3)
    m = 120
    A = np.column_stack([np.ones(m), np.linspace(0, 1, m), np.sin(np.linspace(0, 7, m))])
    y = A @ np.array([1.0, -2.0, 0.5]) + rng.normal(0, 0.1, m)
    groups = np.repeat(np.arange(6), m // 6)
    resid = lambda X: X @ A.T - y[None]  # noqa: E731
    lo, hi = np.full(3, -10.0), np.full(3, 10.0)
    fit = fit_bounded(resid, np.zeros(3), lo, hi, np.ones(3))
    r_ho, _ = leave_one_group_out(resid, fit, groups, lo, hi, np.ones(3), steps=1)
    for g in range(6):
        keep = groups != g
        x_g = np.linalg.lstsq(A[keep], y[keep], rcond=None)[0]
        np.testing.assert_allclose(r_ho[~keep], A[~keep] @ x_g - y[~keep], atol=1e-5)


def test_ljung_box_accepts_white_noise_and_rejects_ar1():
    rejections = sum(ljung_box(np.random.default_rng(s).normal(size=1000), 20)[1] < 0.05 for s in range(100))
    # 5 % nominal size, binomial sd ~2.2 %
    assert 0 <= rejections <= 12
    e = np.random.default_rng(7).normal(size=1000)
    ar = np.zeros_like(e)
    for i in range(1, e.size):
        ar[i] = 0.5 * ar[i - 1] + e[i]
    assert ljung_box(ar, 20)[1] < 1e-6


def test_information_criteria_match_the_gaussian_formulas():
    # Burnham & Anderson (2002) eq. 2.13 and Schwarz (1978): m ln(RSS/m) + 2p, + p ln m
    aic, bic = information_criteria(50.0, 100, 2)
    assert aic == pytest.approx(100 * np.log(0.5) + 4, rel=1e-12)
    assert bic == pytest.approx(100 * np.log(0.5) + 2 * np.log(100), rel=1e-12)


# ---------------------------------------------------------------- detection limits, intervals

def test_detection_size_is_where_the_channel_mean_square_crosses_its_limit():
    from clutch_analysis.diagnose_stats import detection_size
    rng = np.random.default_rng(4)
    n = 4000
    chan = np.repeat([0, 1], n // 2)
    j = np.concatenate([np.full(n // 2, 0.5), np.zeros(n // 2)])   # the effect shows on channel 0 only
    base = np.array([1.0, 1.0])
    limit = np.array([1.69, 1.69])                                   # 1.3^2: the verdict threshold
    d = detection_size(j, chan, base, limit)
    # closed form: 1 + d^2 0.25 = 1.69
    assert d == pytest.approx(np.sqrt(0.69 / 0.25), rel=1e-12)
    # on noise: an effect of 2 d crosses the limit, 0.3 d does not (n = 2000 per channel: the mean
    # square of unit noise is 1 +- 0.03)
    for k, expect in ((2.0, True), (0.3, False)):
        r = rng.normal(size=n) + k * d * j
        ms0 = np.mean(r[chan == 0] ** 2)
        assert bool(ms0 > 1.69) is expect
    assert detection_size(np.zeros(n), chan, base, limit) == np.inf


def test_profile_interval_of_a_linear_model_is_the_exact_chi2_interval():
    from clutch_analysis.diagnose_fit import profile_intervals
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 1.0, 300)
    A = np.column_stack([np.ones_like(t), t])
    y = A @ np.array([1.0, -2.0]) + rng.normal(0, 0.1, t.size)

    def resid(X):
        return (X @ A.T - y[None]) / 0.1
    fit = fit_bounded(resid, [0.0, 0.0], [-10, -10], [10, 10], [1, 1])
    iv = profile_intervals(resid, fit, [-10, -10], [10, 10], [1, 1], level=0.95)
    # linear model: profile = the Wald interval x +- sqrt(chi2_1(0.95)) s sqrt(diag (J^T J)^-1)
    half = np.sqrt(3.841458820694124) * fit.std
    np.testing.assert_allclose(iv[:, 0], fit.x - half, rtol=0, atol=0.02 * half.max())
    np.testing.assert_allclose(iv[:, 1], fit.x + half, rtol=0, atol=0.02 * half.max())


def test_profile_interval_is_asymmetric_where_the_model_is_nonlinear():
    from clutch_analysis.diagnose_fit import profile_intervals
    t = np.linspace(0, 5, 40)
    y = _expo(np.array([[2.0, 1.3]]), t)[0] + np.random.default_rng(0).normal(0, 0.3, t.size)

    def resid(X):
        return (_expo(X, t) - y[None]) / 0.3
    fit = fit_bounded(resid, [1.0, 1.0], [0.1, 0.1], [10, 10], [1, 1])
    iv = profile_intervals(resid, fit, [0.1, 0.1], [10, 10], [1, 1])
    up, down = iv[1, 1] - fit.x[1], fit.x[1] - iv[1, 0]
    assert up > 1.05 * down          # a decay time is better bounded from below than from above
    assert iv[1, 0] < fit.x[1] < iv[1, 1]


def test_jackknife_std_of_group_means_is_the_standard_error():
    from clutch_analysis.diagnose_stats import jackknife_std
    rng = np.random.default_rng(7)
    g = rng.normal(3.0, 2.0, 12)
    # delete-one means: the jackknife reproduces the classical s / sqrt(G) exactly for the mean
    folds = np.array([(g.sum() - gi) / (g.size - 1) for gi in g])[:, None]
    assert jackknife_std(folds)[0] == pytest.approx(np.std(g, ddof=1) / np.sqrt(g.size), rel=1e-12)
