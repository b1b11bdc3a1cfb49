"""The array forms of the plant's formulas equal the scalar forms the plant runs on.

* :class:`clutch_plant.clutch_model.ClutchModelArray` (eq. (1)-(3) over numpy arrays of
  states and of parameter sets) against :class:`clutch_plant.clutch_model.ClutchModel`
  built from the perturbed parameters, over a grid of states and with every override set;
* the locked and slipping driveline steps of :mod:`clutch_plant.plant` called on arrays
  against the same functions on floats, and against ``Plant`` itself.
"""

import dataclasses
import itertools

import numpy as np
import pytest

from clutch_plant import clutch_model as cm
from clutch_plant import plant as pl
from clutch_plant.params import load_plant_params
from clutch_core.interface import ClutchTemps, PlantCommand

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
