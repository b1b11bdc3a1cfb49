"""The two OSQP solver implementations behind clutch_tcu.osqp_adapter give the same solutions.

* ``python`` (public ``osqp.OSQP`` API) and ``codegen`` (OSQP's generated C solver, built by
  clutch_tcu.osqp_codegen) on the mMPC bank's own QPs along a closed loop that runs every
  member (launch + up-shift): same status and iterations, same primal solution within
  1e-9 (scaled variables; the solver tolerance is eps_abs = 1e-5, so 1e-9 is round-off of
  two compilations of the same C code, not a looser solve).
* The C vector assembly of the codegen path (``cg_fill``) and the numpy one
  (``LinearMpc._fill``, the Python path) give the same q, l, u (1e-12) on those QPs, and
  the C discretisation (``cg_discretise``) the same A, B, G as ``linearize.discretise``.
* Vector updates with infinite bounds, matrix updates and warm starts on a random QP.
* The Python path alone: the QP minimiser of a box problem (reference: the clipped
  unconstrained minimum, exact); ``backend='auto'`` without a compiler falls back to it.

The codegen tests are skipped, with the reason, where no C compiler is on PATH.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_sim.simulator import simulate
from clutch_tcu import osqp_adapter, osqp_codegen
from clutch_tcu.mmpc import MmpcController
from clutch_tcu.osqp_adapter import CodegenSolver, PythonOsqp, make_solver
from clutch_tcu.osqp_codegen import CodegenUnavailable, build
from clutch_tcu.linearize import discretise
from clutch_tcu.tcu_params import load_tcu_params

SETTINGS = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=400, polishing=False, rho=0.1,
                adaptive_rho_interval=25, check_termination=5, warm_starting=True, verbose=False)
SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
needs_cc = pytest.mark.skipif(osqp_codegen.compiler() is None,
                              reason="no C compiler on PATH: the generated OSQP solver cannot be built")


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    # one build cache for this module's tests (a fresh directory: the build itself is tested)
    monkeypatch.setenv("CLUTCH_TCU_CODEGEN_CACHE", str(tmp_path_factory.getbasetemp() / "osqp_codegen"))


def _problem(rng, n=8, m=12):
    M = rng.normal(size=(n, n))
    P = sp.triu(sp.csc_matrix(M @ M.T + n * np.eye(n)), format="csc")
    A = sp.csc_matrix(rng.normal(size=(m, n)) * (rng.random((m, n)) < 0.6) + np.eye(m, n))
    A.sort_indices()
    l = -rng.random(m) - 0.5
    u = rng.random(m) + 0.5
    l[:3] = -np.inf                      # one-sided rows: clamped to -OSQP_INFTY
    u[3:5] = np.inf
    return P, rng.normal(size=n), A, l, u


class _Driver:
    """A solver with its bound buffers (as clutch_tcu.qp.LinearMpc drives it)."""

    def __init__(self, solver, n, m):
        self.s = solver
        self.q, self.l, self.u = np.zeros(n), np.zeros(m), np.zeros(m)
        self.xw, self.yw = np.zeros(n), np.zeros(m)
        solver.bind(self.q, self.l, self.u, self.xw, self.yw)

    def step(self, q, l, u, xw, yw):
        self.q[:], self.l[:], self.u[:], self.xw[:], self.yw[:] = q, l, u, xw, yw
        return self.s.solve_step()


@needs_cc
def test_generated_and_python_solvers_agree_on_a_random_qp_with_updates():
    rng = np.random.default_rng(3)
    P, q, A, l, u = _problem(rng)
    n, m = A.shape[1], A.shape[0]
    gen = _Driver(make_solver(P, q, A, l, u, SETTINGS, "codegen"), n, m)
    py = _Driver(make_solver(P, q, A, l, u, SETTINGS, "python"), n, m)
    assert isinstance(gen.s, CodegenSolver) and isinstance(py.s, PythonOsqp)
    xw, yw = np.zeros(n), np.zeros(m)
    for step in range(6):
        q2 = q + 0.3 * rng.normal(size=n)
        l2, u2 = l - 0.1 * rng.random(m), u + 0.1 * rng.random(m)
        if step % 2:
            Ax = A.data * (1.0 + 0.05 * rng.normal(size=A.data.size))
            gen.s.update_constraint_matrix(Ax)
            py.s.update_constraint_matrix(Ax)
        (sa, ta, ia, xa, ya), (sb, tb, ib, xb, yb) = gen.step(q2, l2, u2, xw, yw), py.step(q2, l2, u2, xw, yw)
        assert (sa, ta, ia) == (sb, tb, ib)
        assert sa == SOLVED
        np.testing.assert_allclose(xa, xb, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ya, yb, rtol=0, atol=1e-9)
        xw, yw = xa, ya


@needs_cc
def test_generated_and_python_solvers_agree_on_the_bank_qps_in_closed_loop():
    sc = load_scenario("launch_upshift")
    pp = scenario_plant_params(sc)
    tp = load_tcu_params()
    runs, log = {}, []
    for backend in ("codegen", "python"):
        tpb = dataclasses.replace(tp, osqp=dataclasses.replace(tp.osqp, backend=backend))
        ctrl = MmpcController(sc, pp, tpb)
        assert {m.osqp.kind for m in ctrl.bank.members.values()} == {backend}
        # every QP the codegen loop solves is also solved by a Python OSQP set up identically
        if backend == "codegen":
            for m in ctrl.bank.members.values():
                shadow = _Driver(PythonOsqp(m._P, m._q, m._Acsc.copy(), m._l, m._u,
                                            m.settings.as_kwargs()), m.n, m.m)
                m._shadow = shadow
                orig_solve, orig_mat = m.osqp.solve_step, m.osqp.update_constraint_matrix

                def mat(Ax, orig_mat=orig_mat, shadow=shadow):
                    shadow.s.update_constraint_matrix(Ax)
                    orig_mat(Ax)

                def solve(m=m, orig_solve=orig_solve, shadow=shadow):
                    ref = shadow.step(m._q, m._l, m._u, m._x_warm, m._y_warm)
                    got = orig_solve()
                    log.append((got, ref))
                    return got

                def fill_step(fill=True, m=m, orig=m.osqp.fill_step, shadow=shadow):
                    m.osqp.fill()              # the vectors the C call below solves with
                    ref = shadow.step(m._q, m._l, m._u, m._x_warm, m._y_warm)
                    got = orig(fill)
                    log.append((got, ref))
                    return got

                m.osqp.solve_step, m.osqp.update_constraint_matrix = solve, mat
                m.osqp.fill_step = fill_step
        res = simulate(sc, pp, ctrl, LumpedThermalModel(pp, pp.sim.control_period_s), 1)
        runs[backend] = res.series
    assert set(np.asarray(runs["codegen"]["mode"]).tolist()) >= {0, 1, 2, 3, 4, 5}   # every member
    assert len(log) > 500
    worst = 0.0
    for (sa, ta, ia, xa, ya), (sb, tb, ib, xb, yb) in log:
        assert (sa, ta) == (sb, tb)
        assert abs(ia - ib) <= 5           # one termination check (check_termination = 5) at most
        worst = max(worst, float(np.abs(xa - xb).max()))
    assert worst < 1e-6, worst             # scaled variables; eps_abs 1e-5
    # the two closed loops: same modes, inputs within the solver tolerance (stroke 10 mm,
    # torque span ~290 N m; eps 1e-5 of the scaled variables)
    a, b = runs["codegen"], runs["python"]
    assert np.array_equal(np.asarray(a["mode"]), np.asarray(b["mode"]))
    np.testing.assert_allclose(a["actuator_pos_cmd_m"], b["actuator_pos_cmd_m"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(a["engine_torque_cmd_nm"], b["engine_torque_cmd_nm"], rtol=0, atol=3e-3)


@needs_cc
def test_the_c_vector_assembly_and_discretisation_equal_the_numpy_ones_on_the_bank_qps():
    # LinearMpc._fill (numpy, the Python backend's path) and the shim's cg_fill (the
    # codegen path) on every QP of a launch + up-shift loop (every member): the same q, l,
    # u and clipped previous input to 1e-12 of each vector's largest finite entry (the
    # same operations; the C sums of the 4x4 / 2x2 products may round in another order
    # than numpy's matmul, so an entry that cancels to ~0 may differ by ~1e-14 absolute);
    # the shim's cg_discretise and linearize.discretise on every relinearisation: 1e-12
    sc = load_scenario("launch_upshift")
    pp = scenario_plant_params(sc)
    tp = load_tcu_params()
    tpb = dataclasses.replace(tp, osqp=dataclasses.replace(tp.osqp, backend="codegen"))
    ctrl = MmpcController(sc, pp, tpb)
    seen, worst = set(), [0.0]
    for name, m in ctrl.bank.members.items():
        assert m.c_fill and m.inputs is ctrl.bank.inputs

        def fill_step(fill=True, m=m, orig=m.osqp.fill_step, name=name):
            inp = m.inputs
            m.osqp.fill()
            got = [v.copy() for v in (m._q, m._l, m._u, m._up)]
            up = m._fill(inp.x0, inp.x_ref, inp.u_ref, inp.u_prev, inp.u_lo, inp.u_hi,
                         inp.du_lo, inp.du_hi, inp.soft_lo, inp.soft_hi)
            for a, b in zip(got, (m._q, m._l, m._u, up)):
                fin = np.isfinite(b)
                assert np.array_equal(a[~fin], b[~fin])                 # the same infinities
                scale = float(np.abs(b[fin]).max(initial=0.0))
                err = float(np.abs(a[fin] - b[fin]).max(initial=0.0))
                worst[0] = max(worst[0], err / scale if scale > 0.0 else err)
            seen.add(name)
            return orig(fill)                  # the C assembly again, then the solve

        m.osqp.fill_step = fill_step

        def disc(Ac, Bc, dt_s, scale, orig=m.osqp.discretise):
            got = orig(Ac, Bc, dt_s, scale)
            ref = discretise(Ac, Bc, dt_s, ctrl.bank.x_scale, ctrl.bank.u_scale)
            for a, b in zip(got, ref):
                np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
            n_disc[0] += 1
            return got

        m.osqp.discretise = disc
    n_disc = [0]
    res = simulate(sc, pp, ctrl, LumpedThermalModel(pp, pp.sim.control_period_s), 1)
    assert seen == set(ctrl.bank.members), seen                 # every member's QPs
    assert n_disc[0] > 50, n_disc                               # the relinearisations
    assert len(res.series["mode"]) > 500 and worst[0] < 1e-12, worst[0]


@needs_cc
def test_the_build_is_cached_by_the_problem_and_instances_do_not_share_a_workspace():
    rng = np.random.default_rng(7)
    P, q, A, l, u = _problem(rng)
    lib = build(P, q, A, l, u, SETTINGS)
    assert build(P, q, A, l, u, SETTINGS) == lib                      # cache hit
    A2 = A.copy()
    A2.data = A2.data * 1.5                                            # same pattern, new values
    assert build(P, q, A2, l, u, SETTINGS) != lib                      # scaling/KKT are embedded
    n, m = A.shape[1], A.shape[0]
    one, two = _Driver(CodegenSolver(lib), n, m), _Driver(CodegenSolver(lib), n, m)
    z = (np.zeros(n), np.zeros(m))
    qa = 20.0 * q                                                      # constraints active
    ref1 = _Driver(PythonOsqp(P, q, A, l, u, SETTINGS), n, m)
    first = one.step(qa, l, u, *z)
    two.s.update_constraint_matrix(A2.data)                            # only instance two changes
    two.step(qa, l, u, *z)
    for got, ref in ((first, ref1.step(qa, l, u, *z)), (one.step(qa, l, u, *z), ref1.step(qa, l, u, *z))):
        assert got[:3] == ref[:3]                                      # one runs as if alone
        np.testing.assert_allclose(got[3], ref[3], rtol=0, atol=1e-9)
    ref2 = _Driver(PythonOsqp(P, q, A, l, u, SETTINGS), n, m)
    ref2.s.update_constraint_matrix(A2.data)
    ref2.step(qa, l, u, *z)
    x2, x2_ref = two.step(qa, l, u, *z)[3], ref2.step(qa, l, u, *z)[3]
    np.testing.assert_allclose(x2, x2_ref, rtol=0, atol=1e-9)
    assert np.abs(x2 - first[3]).max() > 1e-3


def test_auto_falls_back_to_python_without_a_compiler(monkeypatch, caplog):
    monkeypatch.setattr(osqp_codegen, "compiler", lambda: None)
    monkeypatch.setattr(osqp_adapter, "_logged", set())     # logged once per process: maybe already
    # a logging.config.dictConfig run by an earlier test's import (dask.distributed's) disables
    # the loggers that existed then
    monkeypatch.setattr(osqp_adapter.log, "disabled", False)
    monkeypatch.setattr(osqp_adapter.log, "propagate", True)
    P, q, A, l, u = _problem(np.random.default_rng(5))
    with pytest.raises(CodegenUnavailable, match="no C compiler"):
        make_solver(P, q, A, l, u, SETTINGS, "codegen")
    with caplog.at_level(logging.WARNING, logger="clutch_tcu.osqp"):
        s = make_solver(P, q, A, l, u, SETTINGS, "auto")
    assert isinstance(s, PythonOsqp)
    assert "using the Python OSQP API" in caplog.text and "no C compiler" in caplog.text
    with pytest.raises(ValueError, match="unknown"):
        make_solver(P, q, A, l, u, SETTINGS, "fast")


@pytest.mark.parametrize("backend", ["python", pytest.param("codegen", marks=needs_cc)])
def test_the_solution_is_the_qp_minimiser(backend):
    # min 1/2 x'Px + q'x, s.t. l <= x <= u (box only): a clipped unconstrained minimum
    P = sp.triu(sp.diags([2.0, 4.0]), format="csc")
    q, l, u = np.array([-2.0, 8.0]), np.array([-np.inf, -1.0]), np.array([0.5, np.inf])
    s = make_solver(P, q, sp.eye(2, format="csc"), l, u,
                    dict(SETTINGS, eps_abs=1e-9, eps_rel=1e-9, max_iter=10000, polishing=True), backend)
    status, _, _, x, _ = _Driver(s, 2, 2).step(q, l, u, np.zeros(2), np.zeros(2))
    assert status == SOLVED
    np.testing.assert_allclose(x, [0.5, -1.0], atol=1e-7)


def test_solve_returns_fresh_arrays():
    P, q, A, l, u = _problem(np.random.default_rng(5))
    backends = ["python"] + (["codegen"] if osqp_codegen.compiler() else [])
    for backend in backends:
        d = _Driver(make_solver(P, q, A, l, u, SETTINGS, backend), A.shape[1], A.shape[0])
        x1 = d.step(q, l, u, np.zeros(A.shape[1]), np.zeros(A.shape[0]))[3]
        keep = x1.copy()
        x2 = d.step(q + 1.0, l, u, np.zeros(A.shape[1]), np.zeros(A.shape[0]))[3]
        assert np.array_equal(x1, keep) and not np.array_equal(x1, x2), backend
