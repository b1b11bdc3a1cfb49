"""The fence around OSQP's private API (clutch_tcu.osqp_adapter.OsqpAdapter).

What the MPC relies on, pinned against the installed osqp: the extension object behind
``osqp.OSQP`` is there with the methods the fast path calls, and driving it directly
gives the public API's results bit for bit (vector updates with infinite bounds, matrix
updates, warm starts, status, iterations).  An osqp upgrade that changes any of it fails
here; the closed-loop form of the second point is
test_mpc_speed_equivalence.py::test_direct_osqp_calls_equal_the_public_api_in_closed_loop.
"""

from __future__ import annotations

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from clutch_tcu.osqp_adapter import EXTENSION_METHODS, OsqpAdapter

SETTINGS = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=400, polishing=False, rho=0.1,
                adaptive_rho_interval=25, check_termination=5, warm_starting=True, verbose=False)


def _problem(rng, n=8, m=12):
    M = rng.normal(size=(n, n))
    P = sp.triu(sp.csc_matrix(M @ M.T + n * np.eye(n)), format="csc")
    A = sp.csc_matrix(rng.normal(size=(m, n)) * (rng.random((m, n)) < 0.6) + np.eye(m, n))
    l = -rng.random(m) - 0.5
    u = rng.random(m) + 0.5
    l[:3] = -np.inf                      # one-sided rows: clamped to -OSQP_INFTY
    u[3:5] = np.inf
    return P, rng.normal(size=n), A, l, u


def test_the_installed_osqp_has_the_extension_object_the_fast_path_uses():
    s = osqp.OSQP()
    P, q, A, l, u = _problem(np.random.default_rng(0))
    s.setup(P, q, A, l, u, **SETTINGS)
    ext = getattr(s, "_solver", None)
    assert ext is not None, f"osqp {osqp.__version__}: no OSQP._solver (clutch_tcu/osqp_adapter.py)"
    missing = [name for name in EXTENSION_METHODS if not hasattr(ext, name)]
    assert missing == [], f"osqp {osqp.__version__}: OSQP._solver lacks {missing}"
    assert OsqpAdapter(P, q, A, l, u, SETTINGS).fast
    assert np.isfinite(osqp.constant("OSQP_INFTY"))


def test_the_fast_path_equals_the_public_api_bit_for_bit():
    rng = np.random.default_rng(3)
    P, q, A, l, u = _problem(rng)
    fast = OsqpAdapter(P, q, A, l, u, SETTINGS)
    public = OsqpAdapter(P, q, A, l, u, SETTINGS, fast=False)
    assert fast.fast and not public.fast
    x_prev = y_prev = None
    for step in range(6):
        q2 = q + 0.3 * rng.normal(size=q.size)
        l2, u2 = l - 0.1 * rng.random(l.size), u + 0.1 * rng.random(u.size)
        Ax = A.data * (1.0 + 0.05 * rng.normal(size=A.data.size)) if step % 2 else None
        got = []
        for a in (fast, public):
            a.update_vectors(q2, l2, u2)
            if Ax is not None:
                a.update_constraint_matrix(Ax)
            if x_prev is not None:
                a.warm_start(x_prev, y_prev)
            info, x, y = a.solve()
            got.append((info.status_val, info.status, info.iter, x, y))
        (sa, ta, ia, xa, ya), (sb, tb, ib, xb, yb) = got
        assert (sa, ta, ia) == (sb, tb, ib)
        assert sa == osqp.SolverStatus.OSQP_SOLVED
        assert np.array_equal(xa, xb) and np.array_equal(ya, yb)
        x_prev, y_prev = xa, ya


def test_solve_returns_fresh_arrays():
    P, q, A, l, u = _problem(np.random.default_rng(5))
    a = OsqpAdapter(P, q, A, l, u, SETTINGS)
    _, x1, _ = a.solve()
    keep = x1.copy()
    a.update_vectors(q + 1.0, l, u)
    _, x2, _ = a.solve()
    assert np.array_equal(x1, keep) and not np.array_equal(x1, x2)


@pytest.mark.parametrize("fast", [True, False])
def test_the_solution_is_the_qp_minimiser(fast):
    # min 1/2 x'Px + q'x, s.t. l <= x <= u (box only): a clipped unconstrained minimum
    P = sp.triu(sp.diags([2.0, 4.0]), format="csc")
    a = OsqpAdapter(P, np.array([-2.0, 8.0]), sp.eye(2, format="csc"), np.array([-np.inf, -1.0]),
                    np.array([0.5, np.inf]), dict(SETTINGS, eps_abs=1e-9, eps_rel=1e-9, max_iter=10000,
                                                 polishing=True), fast=fast)
    info, x, _ = a.solve()
    assert info.status_val == osqp.SolverStatus.OSQP_SOLVED
    np.testing.assert_allclose(x, [0.5, -1.0], atol=1e-7)
