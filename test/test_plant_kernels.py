"""The array forms of the plant's formulas equal the scalar forms the plant runs on.

* :class:`clutch_plant.clutch_model.ClutchModelArray` (eq. (1)-(3) over numpy arrays of
  states and of parameter sets) against :class:`clutch_plant.clutch_model.ClutchModel`
  built from the perturbed parameters, over a grid of states and with every override set;
* the locked and slipping driveline steps of :mod:`clutch_plant.plant` called on arrays
  against the same functions on floats, and against ``Plant`` itself;
* the compiled sub-step kernel (``sim.kernel: numba``, :mod:`clutch_core.jit`) against the same
  source run as plain Python: every eq. (1)-(3) function and the whole sub-step over random
  states covering the input ranges, and the launch1 x 5 closed loop (lumped / truth, and the
  ``clutch simulate`` defaults: FE model, observer estimate).  Tolerance ``REL`` = 1e-12
  relative (the same IEEE operations in the same order, so equal in practice; the margin is for
  a libm whose tanh / exp differ in the last bit between the interpreter and numba's calls);
* the pure path without numba: ``auto`` falls back, ``numba`` is an error.
"""

import dataclasses
import itertools
import math

import numpy as np
import pytest

from clutch_core import jit
from clutch_core.config import ConfigError
from clutch_plant import clutch_model as cm
from clutch_plant import kernels as K
from clutch_plant import plant as pl
from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.params import default_plant_path, load_plant_params
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_core.interface import ClutchTemps, PlantCommand
from clutch_sim.factory import make_controller, make_thermal
from clutch_sim.simulator import simulate

REL = 1e-12


@pytest.fixture(scope="module")
def params():
    return load_plant_params()


def _grid():
    """States: bearing from open to past closed, cold to destroyed facing, slip of both signs."""
    ys = np.linspace(0.0, 0.0099, 12)
    tcs = np.array([280.0, 293.15, 350.0, 450.0, 550.0])
    tcm = np.array([280.0, 373.15, 420.0, 523.15, 560.0, 640.0])
    slip = np.array([-80.0, -0.3, 0.0, 0.05, 0.3, 2.0, 5.0, 50.0, 300.0])
    return [np.array(a, float) for a in zip(*itertools.product(ys, tcs, tcm, slip))]


#: parameter sets (rows) of every override: nominal first
SETS = [
    {},
    {"fade_per_k": 0.003, "touch_offset_m": 1e-4, "touch_drift_m_per_k": 2e-6, "softening_per_k": 0.002,
     "beta": 0.2, "mu_delta": 0.15, "v_star_m_s": 1.1},
    {"alpha": -0.05, "p0_pa": 5e5, "fade_onset_k": 480.0, "fade_per_k": 0.02, "mu_floor": 0.08,
     "touch_offset_m": -2e-4, "touch_drift_m_per_k": -3e-6, "closed_force_n": 3800.0, "softening_per_k": 0.004},
]


def _perturbed(params, ov):
    by_sec: dict[str, dict] = {}
    for name, v in ov.items():
        by_sec.setdefault(cm.ARRAY_OVERRIDES[name], {})[name] = v
    return dataclasses.replace(params, **{sec: dataclasses.replace(getattr(params, sec), **kw)
                                          for sec, kw in by_sec.items()})


def _close(a, b, scale):
    """Equal to ``REL`` relative, or to ``REL`` times the quantity's scale where it vanishes."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    np.testing.assert_allclose(a, b, rtol=REL, atol=REL * scale)


def test_array_clutch_model_equals_the_scalar_model_for_every_parameter_set(params):
    y, tcs, tcm, slip = _grid()
    n = y.size
    names = sorted({k for ov in SETS for k in ov})
    # one call for all sets: every override an array (B, 1) against states (1, n)
    cols = {k: np.array([[ov.get(k, getattr(getattr(params, cm.ARRAY_OVERRIDES[k]), k))] for ov in SETS])
            for k in names}
    arr = cm.ClutchModelArray(params, cols)
    cap, slope, stat = arr.capacity_slope_static(y, tcs, tcm, slip)
    kin = arr.capacity(y, tcs, tcm, slip)
    stat2 = arr.static_capacity(y, tcs, tcm)
    force = arr.force(y, tcs)
    mu = arr.mu(0.1 * slip, 2e5 + 0 * y, tcm)
    assert cap.shape == (len(SETS), n)
    for b, ov in enumerate(SETS):
        ref = cm.ClutchModel(_perturbed(params, ov))
        cs = [ref.capacity_and_slope(*s) for s in zip(y, tcs, tcm, slip)]
        c_ref = np.array([c for c, _ in cs])
        s_ref = np.array([s for _, s in cs])
        st_ref = np.array([ref.static_capacity(*s) for s in zip(y, tcs, tcm)])
        scale = float(np.max(c_ref))
        assert scale > 200.0 and np.max(s_ref) > 1.0        # the grid reaches closed and slipping states
        _close(cap[b], c_ref, scale)
        _close(kin[b], [ref.capacity(*s) for s in zip(y, tcs, tcm, slip)], scale)
        _close(slope[b], s_ref, float(np.max(s_ref)))
        _close(stat[b], st_ref, scale)
        _close(stat2[b], st_ref, scale)
        _close(force[b], [ref.force(*s) for s in zip(y, tcs)], ref.f_closed)
        _close(mu[b], [ref.mu(0.1 * s, 2e5, t) for s, t in zip(slip, tcm)], 1.0)
        _close(arr.f_theta(tcm)[b] if np.ndim(arr.fade_per_k) else arr.f_theta(tcm),
               [ref.f_theta(t) for t in tcm], 1.0)


def test_array_clutch_model_with_scalar_parameters_is_the_nominal_model(params):
    y, tcs, tcm, slip = _grid()
    arr = cm.ClutchModelArray(params)
    ref = cm.model_for(params)
    cap, slope = arr.capacity_and_slope(y, tcs, tcm, slip)
    c_ref = np.array([ref.capacity_and_slope(*s)[0] for s in zip(y, tcs, tcm, slip)])
    _close(cap, c_ref, float(np.max(c_ref)))
    # prep / fast (the replay's split) is the same computation
    cap2, slope2, _ = arr.fast(y, arr.prep(tcs, tcm), np.abs(slip))
    np.testing.assert_array_equal(cap2, cap)
    np.testing.assert_array_equal(slope2, slope)


def test_array_clutch_model_refuses_a_parameter_it_cannot_take_as_an_array(params):
    with pytest.raises(TypeError, match="lever_ratio"):
        cm.ClutchModelArray(params, {"lever_ratio": np.array([3.0])})


def _step_inputs(params, geared=True):
    p = pl.Plant(params)
    rng = np.random.default_rng(1)
    n = 64
    te = rng.uniform(-40.0, 250.0, n)
    tr = rng.uniform(0.0, 120.0, n)
    we0 = rng.uniform(80.0, 400.0, n)
    wc0 = rng.uniform(-5.0, 300.0, n)
    ww0 = rng.uniform(0.0, 30.0, n)
    theta = rng.uniform(-0.02, 0.05, n)
    t0 = rng.uniform(-200.0, 400.0, n)
    kf = rng.uniform(0.0, 50.0, n)
    i = p.ratios[1] if geared else 0.0
    return p, i, te, tr, we0, wc0, ww0, theta, t0, kf


@pytest.mark.parametrize("geared", [True, False])
def test_step_kernels_on_arrays_equal_the_kernels_on_floats(params, geared):
    p, i, te, tr, we0, wc0, ww0, theta, t0, kf = _step_inputs(params, geared)
    dt = params.sim.substep_s
    consts = (p.je, p.j1, p.j2, p.k, p.c)
    lk = pl.locked_step(te, tr, i, dt, *consts, we0, ww0, theta)
    sl = pl.slip_step(te, tr, i, dt, *consts, we0, wc0, ww0, theta, t0, kf)
    for j in range(te.size):
        lk1 = pl.locked_step(float(te[j]), float(tr[j]), i, dt, *consts, float(we0[j]), float(ww0[j]),
                             float(theta[j]))
        sl1 = pl.slip_step(float(te[j]), float(tr[j]), i, dt, *consts, float(we0[j]), float(wc0[j]),
                           float(ww0[j]), float(theta[j]), float(t0[j]), float(kf[j]))
        # the same arithmetic on numpy float64 and on Python floats: identical
        assert [float(np.broadcast_to(a, te.shape)[j]) for a in lk] == list(lk1)
        assert [float(np.broadcast_to(a, te.shape)[j]) for a in sl] == list(sl1)


def test_step_kernels_are_the_plants_steps(params):
    """The plant's sub-step (slipping launch, lock-up, locked driving) is the kernels' arithmetic."""
    p = pl.Plant(params)
    temps = ClutchTemps(320.0, 310.0)
    dt = params.sim.substep_s
    y_closed = cm.closed_actuator_m(310.0, params)
    consts = (p.je, p.j1, p.j2, p.k, p.c)
    seen = set()
    for n in range(1200):
        y_cmd = min(y_closed, 0.002 + 1e-5 * n)
        we0, wc0, ww0, th0, locked0 = p.we, p.wc, p.ww, p.theta, p.locked
        i = p.ratios[p.gear]
        cmd = PlantCommand(y_cmd, 60.0, 1)
        out = p.step(cmd, temps, dt)
        te, y = p.te, p.y          # the engine torque and bearing position of this sub-step
        tr = pl.road_load_force_n(ww0 * p.r, p.vehicle, p.grade_rad) * p.r
        if locked0 and p.locked:
            tf, w1, ww1, xm = pl.locked_step(te, tr, i, dt, *consts, we0, ww0, th0)
            assert (out.clutch_torque_nm, p.we, p.wc, p.ww, p.theta) == (tf, w1, w1, ww1, th0 + dt * xm)
            seen.add("locked")
        elif not locked0 and not p.locked and (we0 - wc0) * (p.we - p.wc) > 0.0:
            cap, slope = p.clutch.capacity_and_slope(y, temps.cushion_temp_k, temps.facing_temp_k, we0 - wc0)
            sgn = 1.0 if we0 - wc0 > 0.0 else -1.0
            tf, we1, wc1, ww1, xm = pl.slip_step(te, tr, i, dt, *consts, we0, wc0, ww0, th0, sgn * cap, slope)
            assert (out.clutch_torque_nm, p.we, p.wc, p.ww, p.theta) == (tf, we1, wc1, ww1, th0 + dt * xm)
            seen.add("slipping")
    assert seen == {"locked", "slipping"}


# ------------------------------------------------------------------ compiled kernels (numba)
needs_numba = pytest.mark.skipif(jit.numba_module() is None, reason="numba not importable")


def _with_kernel(pp, kernel):
    return dataclasses.replace(pp, sim=dataclasses.replace(pp.sim, kernel=kernel))


def _random_inputs(params, rng, n):
    """Bearing from before the open end to past the stroke, 250-700 K (below, across and above the
    f(theta) table and the fade onset), slip of both signs up to 500 rad/s with exact zeros."""
    stroke = params.actuator.stroke_m
    y = rng.uniform(-0.001, stroke + 0.001, n)
    tcs = rng.uniform(250.0, 700.0, n)
    tcm = rng.uniform(250.0, 700.0, n)
    tcm[::7] = np.asarray(params.friction.f_table_temp_k)[rng.integers(0, 8, tcm[::7].size)]     # on the knots
    slip = rng.uniform(-500.0, 500.0, n) * rng.choice([1.0, 1e-3, 0.0], n, p=[0.7, 0.2, 0.1])
    return y, tcs, tcm, slip


@needs_numba
@pytest.mark.parametrize("set_index", range(len(SETS)))
def test_compiled_clutch_functions_equal_the_plain_python_ones(params, set_index):
    pp = _perturbed(params, SETS[set_index])
    cp = K.clutch_params(pp)
    ts, fs = tuple(pp.friction.f_table_temp_k), tuple(pp.friction.f_table_value)
    cpa, tsa, fsa = np.array(cp), np.array(ts), np.array(fs)
    rng = np.random.default_rng(10 + set_index)
    y, tcs, tcm, slip = _random_inputs(pp, rng, 400)
    torque = rng.uniform(-50.0, 600.0, y.size)
    pressure = rng.uniform(0.0, 1e6, y.size)
    calls = {
        "f_theta": (K.f_theta, lambda j: (tcm[j],), True),
        "mu_inf": (K.mu_inf, lambda j: (pressure[j], tcm[j]), True),
        "mu": (K.mu, lambda j: (0.1 * slip[j], pressure[j], tcm[j]), True),
        "kiss": (K.kiss, lambda j: (tcs[j],), False),
        "deflection": (K.deflection, lambda j: (y[j], tcs[j]), False),
        "softening": (K.softening, lambda j: (tcs[j],), False),
        "cushion_force": (K.cushion_force, lambda j: (y[j] / 4.0 - 0.0014, tcs[j]), False),
        "force": (K.force, lambda j: (y[j], tcs[j]), False),
        "capacity": (K.capacity, lambda j: (y[j], tcs[j], tcm[j], slip[j]), True),
        "static_capacity": (K.static_capacity, lambda j: (y[j], tcs[j], tcm[j]), True),
        "capacity_and_slope": (K.capacity_and_slope, lambda j: (y[j], tcs[j], tcm[j], slip[j]), True),
        "position_for_torque": (K.position_for_torque, lambda j: (torque[j], tcs[j], tcm[j], slip[j]), True),
    }
    for name, (fn, args, tables) in calls.items():
        nb = jit.compiled(fn)
        head_py, head_nb = ((cp, ts, fs), (cpa, tsa, fsa)) if tables else ((cp,), (cpa,))
        ref = np.array([fn(*head_py, *args(j)) for j in range(y.size)], float)
        got = np.array([nb(*head_nb, *args(j)) for j in range(y.size)], float)
        scale = float(np.max(np.abs(ref))) or 1.0
        np.testing.assert_allclose(got, ref, rtol=REL, atol=REL * scale, err_msg=name)
        if name != "kiss" or cp[K.C_KISS_DRIFT] != 0.0:
            assert np.ptp(ref) > 0.0, name             # the inputs reach more than one value
    # the plant's own entry point for the force (the grid reaches open, partly and fully closed)
    forces = np.array([K.force(cp, v, t) for v, t in zip(y, tcs)])
    assert np.any(forces == 0.0) and np.any(forces > 0.99 * pp.cushion.closed_force_n * 0.5)


def _random_state(rng, params, plant):
    s = [0.0] * K.N_S
    s[K.S_WE] = rng.uniform(0.0, 700.0)
    s[K.S_WC] = rng.uniform(-50.0, 700.0)
    s[K.S_WW] = rng.uniform(0.0, 60.0)
    s[K.S_THETA] = rng.uniform(-0.05, 0.05)
    s[K.S_Y] = rng.uniform(0.0, params.actuator.stroke_m)
    s[K.S_TE] = rng.uniform(-40.0, 250.0)
    gear = int(rng.integers(0, params.n_gears + 1))
    s[K.S_GEAR] = float(gear)
    s[K.S_TARGET_GEAR] = float(gear if rng.random() < 0.7 else rng.integers(0, params.n_gears + 1))
    s[K.S_SYNCING] = float(rng.random() < 0.2)
    s[K.S_LOCKED] = float(rng.random() < 0.4)
    if s[K.S_LOCKED]:
        s[K.S_WC] = s[K.S_WE]
    elif rng.random() < 0.1:
        s[K.S_WC] = s[K.S_WE] - rng.uniform(-0.05, 0.05)          # about to cross zero slip
    s[K.S_STALLED] = float(rng.random() < 0.05)
    for j in range(K.S_ENGINE_WORK, K.S_SHIFT_LOSS + 1):
        s[j] = rng.uniform(0.0, 1e5)
    return s


@needs_numba
def test_compiled_substep_equals_the_plain_python_one_over_random_states(params):
    """One sub-step from random states: locked and slipping, lock-up and break-away, in gear, in
    neutral and synchronising, stalled; under a command and under a replayed measurement."""
    pure = pl.Plant(params, kernel="python")
    comp = pl.Plant(params, kernel="numba")
    rng = np.random.default_rng(3)
    dt = params.sim.substep_s
    a_act, a_eng, a_tob = pure._alphas(dt)
    seen = set()
    for trial in range(3000):
        s0 = _random_state(rng, params, pure)
        y_cmd = rng.uniform(-0.002, params.actuator.stroke_m + 0.002)
        req = rng.uniform(-60.0, 300.0)
        gear_req = int(rng.integers(0, params.n_gears + 1))
        tcs, tcm = rng.uniform(280.0, 650.0, 2)
        if trial % 2 == 0:
            s_py = list(s0)
            K.command_steps(pure._pp, pure._cp, pure._ts, pure._fs, pure._ratios, pure._cw, pure._cmax,
                            pure._cdrag, s_py, y_cmd, req, gear_req, tcs, tcm, dt, a_act, a_eng, 1)
            s_nb = np.array(s0)
            comp._command_steps(comp._pp, comp._cp, comp._ts, comp._fs, comp._ratios, comp._cw, comp._cmax,
                                comp._cdrag, s_nb, y_cmd, req, gear_req, tcs, tcm, dt, a_act, a_eng, 1)
        else:
            s_py = list(s0)
            K.one_replay_step(pure._pp, pure._cp, pure._ts, pure._fs, pure._ratios, s_py, y_cmd, req, gear_req,
                              tcs, tcm, dt, a_tob)
            s_nb = np.array(s0)
            comp._replay_step(comp._pp, comp._cp, comp._ts, comp._fs, comp._ratios, s_nb, y_cmd, req, gear_req,
                              tcs, tcm, dt, a_tob)
        ref = np.array(s_py, float)
        scale = np.maximum(np.abs(ref), 1.0)
        assert np.all(np.abs(s_nb - ref) <= REL * scale), (trial, np.flatnonzero(np.abs(s_nb - ref) > REL * scale))
        seen.add(("locked" if ref[K.S_LOCKED] else "slipping") + ("-sync" if ref[K.S_SYNCING] else "")
                 + ("-lockup" if ref[K.S_LOCKED] and not s0[K.S_LOCKED] else "")
                 + ("-breakaway" if s0[K.S_LOCKED] and not ref[K.S_LOCKED] else ""))
    assert {"locked", "slipping", "slipping-sync", "locked-lockup", "slipping-breakaway"} <= seen, seen


def _series(kernel, thermal, temps):
    sc = load_scenario("launch1")
    pp = _with_kernel(scenario_plant_params(sc), kernel)
    model = LumpedThermalModel(pp, pp.sim.control_period_s) if thermal == "lumped" else make_thermal(thermal, pp)[0]
    res = simulate(sc, pp, make_controller("baseline", sc, pp), model, 5, temps=temps)
    return res.series, res.energy


@needs_numba
@pytest.mark.parametrize("thermal,temps", [("lumped", "truth"), ("full", "estimate")])
def test_launch1_closed_loop_is_the_same_with_the_compiled_kernel(thermal, temps):
    """``clutch simulate launch1 -n 5`` (its defaults: FE model, the observer's estimate) and the
    lumped / truth loop: every series and energy account of the compiled run equals the reference's."""
    ref, e_ref = _series("python", thermal, temps)
    got, e_got = _series("numba", thermal, temps)
    assert ref["t_s"][-1] == pytest.approx(42.25)
    for key, r in ref.items():
        g = got[key]
        if r.dtype.kind in "biu":
            np.testing.assert_array_equal(g, r, err_msg=key)
        else:
            finite = np.isfinite(r)
            scale = float(np.max(np.abs(r[finite]))) if finite.any() else 1.0
            np.testing.assert_allclose(g, r, rtol=REL, atol=REL * scale, equal_nan=True, err_msg=key)
    for a, b in zip(e_got, e_ref):
        for key in b:
            assert a[key] == pytest.approx(b[key], rel=REL, abs=REL * abs(b["engine_work_j"])), key
    assert int(np.sum(ref["locked"])) > 100 and float(np.max(ref["slip_rad_s"])) > 100.0   # lock-up and slip seen


def test_the_kernels_are_the_functions_the_plant_and_the_model_export():
    """One home: the plant's public step functions and the model's formulas are the kernels."""
    assert pl.slip_step is K.slip_step and pl.locked_step is K.locked_step
    assert pl.slip_step_geared is K.slip_step_geared
    p = load_plant_params()
    m = cm.model_for(p)
    assert m.capacity_and_slope(0.007, 320.0, 400.0, 30.0) == K.capacity_and_slope(
        K.clutch_params(p), tuple(p.friction.f_table_temp_k), tuple(p.friction.f_table_value), 0.007, 320.0, 400.0,
        30.0)


def test_the_pure_path_runs_when_numba_cannot_be_imported(params, monkeypatch):
    monkeypatch.setattr(jit, "_NUMBA", [None])
    assert jit.resolve("auto") == "python"
    assert pl.Plant(params, kernel="auto").kernel == "python"
    assert LumpedThermalModel(params, 0.01, kernel="auto").kernel == "python"
    with pytest.raises(ValueError, match="numba cannot be imported"):
        pl.Plant(params, kernel="numba")
    p = pl.Plant(_with_kernel(params, "auto"))
    out = p.step_n(PlantCommand(0.0075, 80.0, 1), ClutchTemps(300.0, 300.0), params.sim.substep_s, 40)
    assert out.clutch_torque_nm > 0.0 and math.isfinite(out.omega_engine_rad_s)


def test_step_n_is_n_single_steps_and_replay_is_step_replay(params):
    a, b = pl.Plant(params, kernel="python"), pl.Plant(params, kernel="python")
    temps, dt = ClutchTemps(320.0, 330.0), params.sim.substep_s
    for k in range(300):
        cmd = PlantCommand(0.002 + 2.5e-5 * k, 90.0, 1)
        out_a = a.step_n(cmd, temps, dt, 2)
        for _ in range(2):
            out_b = b.step(cmd, temps, dt)
        assert out_a == out_b
    ys, tes = [0.006 + 1e-5 * k for k in range(200)], [100.0] * 200
    out_a = a.replay(ys, tes, 1, temps, dt)
    for y, t in zip(ys, tes):
        out_b = b.step_replay(y, t, 1, temps, dt)
    assert out_a == out_b and a.energy() == b.energy()


def test_a_kernel_choice_outside_the_list_is_a_config_error(tmp_path):
    text = default_plant_path().read_text().replace("kernel: python", "kernel: fortran")
    bad = tmp_path / "plant.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=r"plant\.yaml: sim\.kernel: must be one of auto, python, numba"):
        load_plant_params(bad)
