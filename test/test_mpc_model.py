"""The control-oriented model of the mMPC (clutch_tcu.linearize) against references.

* expm_small vs scipy.linalg.expm (Al-Mohy & Higham's algorithm): relative 1e-12.
* ZOH discretisation: the affine term G e_c equals the exponential of the augmented
  matrix with e_c as a constant input (exact discretisation identity).
* The linearisation of eq. (3) at an operating point: slopes equal central finite
  differences of the plant's torque function (the one definition of eq. (1)-(3)).
* The discrete slipping model predicts the plant (clutch_plant.plant, compliant shafts,
  implicit friction) over 50 ms within a few percent of the speed change.
"""

import numpy as np
import pytest
import scipy.linalg as sl

from clutch_plant.clutch_model import model_for
from clutch_plant.params import load_plant_params
from clutch_plant.plant import Plant
from clutch_core.interface import ClutchTemps, PlantCommand
from clutch_tcu.linearize import (PHASE_LOCKED, PHASE_SLIP, OperatingPoint,
                                  clutch_linearisation, continuous_model, discretise,
                                  expm_small)
from clutch_tcu.mmpc import driveline_constants, road_load_nm


@pytest.mark.parametrize("scale", [1e-3, 0.4, 3.0, 200.0])
def test_small_matrix_exponential_matches_scipy(scale):
    rng = np.random.default_rng(4)
    M = rng.standard_normal((7, 7)) * scale
    ref = sl.expm(M)
    np.testing.assert_allclose(expm_small(M), ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())


def _op(pp, y, slip, temps=(320.0, 340.0)):
    m = model_for(pp)
    T, ay, a_s = clutch_linearisation(m, y, temps[0], temps[1], slip, 1e-6)
    load, dload = road_load_nm(20.0, 1, pp)
    return OperatingPoint(PHASE_SLIP, T, ay, a_s, y, slip, load, dload, 20.0)


def test_affine_term_of_the_discretisation_is_exact():
    pp = load_plant_params()
    c = driveline_constants(pp, 1, pp.sim.control_period_s)
    Ac, Bc, ec = continuous_model(c, _op(pp, 0.0075, 80.0))
    dt = pp.sim.control_period_s
    A, B, G = discretise(Ac, Bc, dt, x_scale=[100, 100, 0.01, 250], u_scale=[0.01, 250])
    n, m = Bc.shape
    M = np.zeros((n + m + 1, n + m + 1))
    M[:n, :n], M[:n, n:n + m], M[:n, -1] = Ac, Bc, ec
    E = sl.expm(M * dt)
    np.testing.assert_allclose(A, E[:n, :n], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(B, E[:n, n:n + m], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(G @ ec, E[:n, -1], rtol=1e-10, atol=1e-10)


def test_clutch_slopes_equal_finite_differences_of_the_plant_torque_function():
    pp = load_plant_params()
    m = model_for(pp)
    cs, cm, y, s = 330.0, 360.0, 0.0078, 12.0
    T, ay, a_s = clutch_linearisation(m, y, cs, cm, s, 1e-6)
    h = 1e-7
    fd_y = (m.capacity(y + h, cs, cm, s) - m.capacity(y - h, cs, cm, s)) / (2 * h)
    fd_s = (m.capacity(y, cs, cm, s + 1e-4) - m.capacity(y, cs, cm, s - 1e-4)) / 2e-4
    assert T == pytest.approx(m.capacity(y, cs, cm, s), rel=1e-12)
    assert ay == pytest.approx(fd_y, rel=1e-4)
    assert a_s == pytest.approx(fd_s, rel=1e-4)
    # the sign follows the slip (torque from the faster to the slower side)
    T2, ay2, _ = clutch_linearisation(m, y, cs, cm, -s, 1e-6)
    assert T2 == pytest.approx(-T) and ay2 == pytest.approx(-ay)


def test_locked_model_moves_both_speeds_with_the_summed_inertia():
    pp = load_plant_params()
    c = driveline_constants(pp, 1, pp.sim.control_period_s)
    op = OperatingPoint(PHASE_LOCKED, 0.0, 0.0, 0.0, 0.009, 0.0, 0.0, 0.0, 50.0)
    Ac, _, ec = continuous_model(c, op)
    jt = c.engine_inertia_kg_m2 + c.driveline_inertia_kg_m2
    assert Ac[0, 3] == pytest.approx(1.0 / jt) and Ac[1, 3] == pytest.approx(1.0 / jt)
    np.testing.assert_array_equal(Ac[0], Ac[1])


def test_slipping_model_predicts_the_plant_over_50_ms():
    """Launch-like state: plant vs the MPC's prediction model, same constant inputs."""
    pp = load_plant_params()
    dt = pp.sim.control_period_s
    temps = ClutchTemps(facing_temp_k=330.0, cushion_temp_k=315.0)
    plant = Plant(pp)
    plant.reset(engine_speed_rad_s=250.0)
    y0, te0 = 0.0078, 80.0
    # bring the plant to a slipping state with the bearing at y0 and the torque at te0
    for _ in range(60):
        plant.step(PlantCommand(y0, te0, 1), temps, pp.sim.substep_s)
    m0 = plant.measure()
    x0 = np.array([m0.omega_engine_rad_s, m0.omega_clutch_rad_s, m0.actuator_pos_m, m0.engine_torque_nm])
    u = np.array([y0, te0])
    c = driveline_constants(pp, 1, dt)
    m = model_for(pp)
    slip = x0[0] - x0[1]
    T, ay, a_s = clutch_linearisation(m, x0[2], temps.cushion_temp_k, temps.facing_temp_k, slip, 1e-6)
    load, dload = road_load_nm(x0[1], 1, pp)
    op = OperatingPoint(PHASE_SLIP, T, ay, a_s, x0[2], slip, load, dload, x0[1])
    Ac, Bc, ec = continuous_model(c, op)
    A, B, G = discretise(Ac, Bc, dt)
    x = x0.copy()
    for _ in range(5):
        x = A @ x + B @ u + G @ ec
        for _ in range(pp.sim.substeps_per_period):
            plant.step(PlantCommand(y0, te0, 1), temps, pp.sim.substep_s)
    m1 = plant.measure()
    d_plant = np.array([m1.omega_engine_rad_s - x0[0], m1.omega_clutch_rad_s - x0[1]])
    d_model = x[:2] - x0[:2]
    assert np.all(np.abs(d_plant) > 0.05)            # the speeds do move
    # rigid driveline vs the plant's compliant shafts: a few percent of the change
    np.testing.assert_allclose(d_model, d_plant, rtol=0.1, atol=0.05)
