"""The OSQP MPC formulation (clutch_tcu.qp) against independent solutions.

References: the discrete LQR gain from scipy's DARE solver (finite-horizon MPC with the
DARE terminal weight and no active constraint gives exactly the LQR input, as in
python-control's ``optimal_test.py``); the active-set solver DAQP (exact to its
tolerances) on the condensed form of the same QP.
"""

import numpy as np
import pytest
import scipy.linalg as sl

daqp = pytest.importorskip("daqp")

from clutch_tcu.qp import LinearMpc, OsqpSettings  # noqa: E402

TIGHT = OsqpSettings(eps_abs=1e-10, eps_rel=1e-10, max_iter=200000, polishing=False, rho=0.1,
                     adaptive_rho_interval=25, check_termination=5)
PROD = OsqpSettings(eps_abs=1e-5, eps_rel=1e-5, max_iter=4000, polishing=False, rho=0.1,
                    adaptive_rho_interval=25, check_termination=5)


def _system(seed, nx=4, nu=2):
    rng = np.random.default_rng(seed)
    A = np.eye(nx) + 0.1 * rng.standard_normal((nx, nx))
    A *= 0.97 / max(abs(np.linalg.eigvals(A)))        # stable, like the clutch models
    B = rng.standard_normal((nx, nu))
    return rng, A, B


def _daqp_solve(mpc):
    H, f, C, lo, hi, _, _ = mpc.condensed()
    big = 1e30
    lo = np.where(np.isfinite(lo), lo, -big)
    hi = np.where(np.isfinite(hi), hi, big)
    sense = np.zeros(len(lo), dtype=np.int32)
    x, _, flag, _ = daqp.solve(H, f, C, hi, lo, sense)
    assert flag == 1, f"DAQP exitflag {flag}"
    return x[:mpc.N * mpc.nu].reshape(mpc.N, mpc.nu) * mpc.du


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_unconstrained_mpc_with_dare_terminal_cost_equals_discrete_lqr(seed):
    rng, A, B = _system(seed)
    Q = np.diag(rng.uniform(0.5, 5.0, 4))
    R = np.diag(rng.uniform(0.1, 2.0, 2))
    P = sl.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    # non-trivial scaling must not change the answer
    mpc = LinearMpc(A, B, np.zeros(4), 12, Q, P, R, np.zeros((2, 2)), [], [], [],
                    x_scale=[1.0, 10.0, 0.01, 100.0], u_scale=[0.1, 50.0], settings=TIGHT)
    for _ in range(3):
        x0 = rng.standard_normal(4)
        sol = mpc.solve(x0, np.zeros(4), np.zeros(2), np.zeros(2), -np.inf, np.inf,
                        -np.inf, np.inf)
        assert sol.ok, sol.status
        u_lqr = -K @ x0
        # tolerance: OSQP at eps 1e-10 on O(1) data; 1e-6 relative is far above it
        np.testing.assert_allclose(sol.u0, u_lqr, rtol=1e-6, atol=1e-7)


def _constrained_case(settings, seed=3):
    rng, A, B = _system(seed)
    e = 0.05 * rng.standard_normal(4)
    Q, R, S = np.diag([4.0, 1.0, 1.0, 0.5]), np.diag([0.1, 0.2]), np.diag([0.5, 0.05])
    mpc = LinearMpc(A, B, e, 20, Q, Q, R, S, soft_idx=[0], rho1=[10.0], rho2=[100.0],
                    x_scale=[1.0, 2.0, 0.5, 3.0], u_scale=[0.2, 0.4], settings=settings)
    x0 = np.array([2.0, -1.0, 0.5, 1.0])
    ref = np.tile([3.0, 0.0, 0.0, 0.0], (20, 1))
    args = dict(x0=x0, x_ref=ref, u_ref=np.zeros(2), u_prev=np.array([0.1, -0.1]),
                u_lo=[-0.5, -0.3], u_hi=[0.5, 0.3], du_lo=[-0.1, -0.2], du_hi=[0.1, 0.2],
                soft_lo=[1.5], soft_hi=[2.5])
    return mpc, args


def test_constrained_case_matches_high_accuracy_active_set_solution():
    mpc, args = _constrained_case(TIGHT)
    sol = mpc.solve(**args)
    assert sol.ok, sol.status
    u_ref = _daqp_solve(mpc)
    # constraints really are active in this case (else the test proves nothing new)
    du = np.diff(np.vstack([np.clip(args["u_prev"], args["u_lo"], args["u_hi"]), u_ref]), axis=0)
    active = (np.isclose(np.abs(u_ref), [0.5, 0.3], atol=1e-7).any()
              or np.isclose(np.abs(du), [0.1, 0.2], atol=1e-7).any())
    assert active
    np.testing.assert_allclose(sol.u_plan, u_ref, atol=1e-6)


def test_production_tolerance_applied_input_error_is_small():
    """eps 1e-5 (config/tcu.yaml) vs the exact solution: applied-input error < 1e-3 of range."""
    mpc, args = _constrained_case(PROD)
    sol = mpc.solve(**args)
    assert sol.ok, sol.status
    u_ref = _daqp_solve(mpc)
    err = np.abs(sol.u0 - u_ref[0]) / np.array([1.0, 0.6])     # / input range
    assert err.max() < 1e-3


def test_relinearised_model_gives_same_solution_as_a_fresh_setup():
    mpc, args = _constrained_case(TIGHT)
    mpc.solve(**args)
    _, A2, B2 = _system(7)
    e2 = np.array([0.01, -0.02, 0.0, 0.03])
    mpc.set_model(A2, B2, e2)
    sol = mpc.solve(**args)
    fresh, _ = _constrained_case(TIGHT)
    fresh.set_model(A2, B2, e2)
    ref = fresh.solve(**args)
    assert sol.ok and ref.ok
    np.testing.assert_allclose(sol.u_plan, ref.u_plan, atol=1e-7)
    # and the prediction obeys the new model exactly
    xp, up = sol.x_plan, sol.u_plan
    np.testing.assert_allclose(xp[1:], xp[:-1] @ A2.T + up @ B2.T + e2, atol=1e-7)


def test_infeasible_start_still_gives_a_feasible_plan():
    """State far outside its soft bounds and last input outside the box: QP still solved."""
    roomy = OsqpSettings(eps_abs=1e-5, eps_rel=1e-5, max_iter=50000, polishing=False, rho=0.1,
                         adaptive_rho_interval=25, check_termination=5)
    mpc, args = _constrained_case(roomy)
    args.update(x0=np.array([-50.0, 30.0, -20.0, 40.0]), u_prev=np.array([5.0, -5.0]))
    sol = mpc.solve(**args)
    assert sol.ok, sol.status
    lo, hi = np.array(args["u_lo"]), np.array(args["u_hi"])
    dlo, dhi = np.array(args["du_lo"]), np.array(args["du_hi"])
    up = np.clip(args["u_prev"], lo, hi)
    # the applied input meets the hard rows exactly ...
    assert np.all(sol.u0 >= lo) and np.all(sol.u0 <= hi)
    assert np.all(sol.u0 - up >= dlo - 1e-12) and np.all(sol.u0 - up <= dhi + 1e-12)
    # ... the rest of the plan to the solver tolerance (eps_rel x |z|, |z| ~ 50 here)
    tol = 1e-3
    assert np.all(sol.u_plan >= lo - tol) and np.all(sol.u_plan <= hi + tol)
    du = np.diff(np.vstack([up, sol.u_plan]), axis=0)
    assert np.all(du >= dlo - tol) and np.all(du <= dhi + tol)
    assert np.all(sol.slack >= -tol) and sol.slack.max() > 1.0     # the slack absorbs it


def test_unfinished_solve_is_reported_not_accepted():
    few = OsqpSettings(eps_abs=1e-12, eps_rel=1e-12, max_iter=3, polishing=False, rho=0.1,
                       adaptive_rho_interval=25, check_termination=1)
    mpc, args = _constrained_case(few)
    sol = mpc.solve(**args)
    assert not sol.ok
    assert "max" in sol.status.lower()
