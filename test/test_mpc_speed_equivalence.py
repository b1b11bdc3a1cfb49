"""The mMPC's per-step shortcuts compute what the plain formulas compute, bit for bit.

The controller step was made cheaper (docs/mpc.md, "Timing and peers") without changing its
results; the full old-vs-new closed-loop comparison is ``bench/bench_mpc_equivalence.py``
(needs a copy of the old code).  These tests pin the invariants that comparison relies on,
against the straightforward formulas the old code used (written out here):

* in-place/broadcast writes equal the ``np.tile`` forms (affine term, ``A``/``B`` entries);
* the smoothed reference rates equal ``np.convolve`` of the ``np.concatenate``-padded
  ``np.diff``; the road-load helpers equal :func:`clutch_tcu.mmpc.road_load_nm`'s array
  path; the branch-skipping engaged ramp equals its ``np.where`` form.
"""

import numpy as np
import pytest

from clutch_plant.plant import road_load_force_n, road_load_slope_n_s_m
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_tcu.mmpc import MmpcController, road_load_nm
from clutch_tcu.tcu_params import load_tcu_params


@pytest.fixture(scope="module")
def setup():
    sc = load_scenario("launch_upshift")
    pp = scenario_plant_params(sc)
    return sc, pp, MmpcController(sc, pp, load_tcu_params())


def test_in_place_qp_writes_equal_the_tiled_forms(setup):
    _, _, ctrl = setup
    m = ctrl.bank.members["closing"]
    rng = np.random.default_rng(1)
    A = rng.normal(size=(m.nx, m.nx))
    B = rng.normal(size=(m.nx, m.nu))
    e = rng.normal(size=m.nx)
    m.set_model(A, B, e)
    block = np.hstack([(A * m.dx[None, :]) / m.dx[:, None],
                       (B * m.du[None, :]) / m.dx[:, None]]).ravel()
    assert np.array_equal(m._Acsc.data[m._ab_csc], np.tile(block, m.N))
    r0, r1 = m._row_dyn, m._row_box
    assert np.array_equal(m._l[r0:r1], np.tile(-(e / m.dx), m.N))
    assert np.array_equal(m._u[r0:r1], m._l[r0:r1])


def test_first_input_projection_accepts_every_bound_shape(setup):
    _, _, ctrl = setup
    m = ctrl.bank.members["closing"]
    lo, hi = np.array([0.0, -50.0]), np.array([0.01, 200.0])
    u0, up = np.array([0.02, -80.0]), np.array([0.005, 10.0])
    dlo, dhi = np.array([-1e-3, -20.0]), np.array([1e-3, 20.0])
    a = m.project_first_input(u0, up, lo, hi, dlo, dhi)
    b = m.project_first_input(u0, up, np.tile(lo, (m.N, 1)), np.tile(hi, (m.N, 1)), dlo, dhi)
    ref = np.minimum(np.maximum(u0, np.maximum(lo, up + dlo)), np.minimum(hi, up + dhi))
    assert np.array_equal(a, ref) and np.array_equal(b, ref)


def test_smoothed_rates_equal_convolve_of_the_padded_diff(setup):
    _, _, ctrl = setup
    bank, dt = ctrl.bank, ctrl.dt_s
    rng = np.random.default_rng(2)
    for w in (1, 2, 5, 7):
        for _ in range(20):
            r = 100.0 + np.cumsum(rng.normal(size=bank.N + 1))
            d = np.diff(r) / dt
            if w > 1:
                d = np.convolve(np.concatenate([d, np.repeat(d[-1], w - 1)]), np.ones(w) / w, "valid")
            assert np.array_equal(bank._smoothed_rate(r, dt, w), d)


def test_road_load_helpers_equal_the_array_path(setup):
    _, pp, ctrl = setup
    bank = ctrl.bank
    w = np.linspace(-5.0, 400.0, 997)
    for gear in (0, 1, 2):
        for grade in (0.0, 0.05):
            bank.grade_rad = grade
            T, _ = road_load_nm(w, gear, pp, grade)
            assert np.array_equal(bank._load_torques(w, gear), T)
            for x in [float(v) for v in w[::37]] + [7, 0.0]:   # scalar fast path (float, int)
                assert road_load_nm(x, gear, pp, grade) == _road_load_scalar_reference(x, gear, pp, grade)
    bank.grade_rad = 0.0


def _road_load_scalar_reference(omega, gear, pp, grade):
    """road_load_nm's scalar result as the array code computed it (0-d arrays, then float)."""
    i = pp.gear_ratio(gear)
    if i <= 0.0:
        return 0.0, 0.0
    r = pp.vehicle.tyre_radius_m
    v = float(np.asarray(omega, float) * r / i)
    g = r / i
    return (float(road_load_force_n(v, pp.vehicle, grade) * g),
            float(road_load_slope_n_s_m(v, pp.vehicle, grade) * g * g))


def test_engaged_ramp_equals_its_where_form(setup):
    _, _, ctrl = setup
    tb = ctrl.tp.scheduler.accel_blend_s
    for start in (-1.0, -0.1, 0.0, 0.3 * tb, tb - 0.05, tb, 2.0):
        t_s = start + ctrl._k
        t = np.maximum(t_s, 0.0)
        u = np.minimum(t / tb, 1.0)
        ref = 1.7 * np.where(t < tb, tb * (u ** 3 - 0.5 * u ** 4), t - 0.5 * tb)
        assert np.array_equal(ctrl._ramp(t_s, 1.7), ref)
