"""Clutch torque model, eq. (1)-(3) of the paper, against hand-computed values.

Hand computations use the shipped config/plant.yaml: R_i = 0.0775 m, R_e = 0.115 m,
F_closed = 4500 N, alpha = -0.110, beta = 0.110, p0 = 0.33 MPa, mu_delta = 0.09,
v* = 0.5 m/s, f(150 degC) = 0.410 (Figure 2 table), n = 2.
"""

import dataclasses
import math

import pytest

from clutch_plant import clutch_model as cm
from clutch_plant.params import load_plant_params

C = 273.15


@pytest.fixture(scope="module")
def params():
    return load_plant_params()


def closed_y(params):
    return cm.closed_actuator_m(293.15, params)


def test_mean_radius_is_the_uniform_pressure_formula(params):
    # R_m = 2/3 (0.115^3 - 0.0775^3) / (0.115^2 - 0.0775^2) = 2/3 * 0.001055390625 / 0.00721875
    assert cm.mean_radius_m(params) == pytest.approx(0.0974675325, rel=1e-9)
    # A = pi (0.115^2 - 0.0775^2) = pi * 0.00721875
    assert cm.facing_area_m2(params) == pytest.approx(0.0226783720, rel=1e-8)


def test_eq1_plateau_coefficient_by_hand(params):
    # p = 4500 N / 0.022678372 m^2 = 198426.94 Pa; p/p0 = 0.601294
    # mu_inf = -0.110 + 0.110 * 0.601294 + 0.410 = 0.366142
    p = 4500.0 / cm.facing_area_m2(params)
    assert p == pytest.approx(198426.94, rel=1e-7)
    assert cm.static_friction_coefficient(p, 150.0 + C, params) == pytest.approx(0.3661423, abs=1e-7)


def test_eq2_coefficient_by_hand(params):
    # v_s = R_m * 10 rad/s = 0.9746753 m/s; tanh(v_s / 0.5) = 0.9602688
    # mu = 0.3661423 + 0.09 (0.9602688 - 1) = 0.3625665
    p = 4500.0 / cm.facing_area_m2(params)
    mu = cm.friction_coefficient(0.9746753246753247, p, 150.0 + C, params)
    assert mu == pytest.approx(0.3625665, abs=1e-7)


def test_eq3_transmitted_torque_by_hand(params):
    # closed clutch at the softening reference temperature: F_fc = 4500 N
    # T_fc = n mu R_m F = 2 * 0.3625665 * 0.0974675 * 4500 = 318.0462 N m
    y = closed_y(params)
    t = cm.clutch_torque_capacity_nm(y, 293.15, 150.0 + C, 10.0, params)
    assert t == pytest.approx(318.0462, abs=1e-3)


def test_eq2_limits_zero_and_infinite_sliding_speed(params):
    p, temp = 2.0e5, 400.0
    mu_inf = cm.static_friction_coefficient(p, temp, params)
    # v_s -> 0: tanh -> 0, mu -> mu_inf - mu_delta
    assert cm.friction_coefficient(1e-9, p, temp, params) == pytest.approx(mu_inf - 0.09, abs=1e-9)
    assert cm.friction_coefficient(0.0, p, temp, params) == pytest.approx(mu_inf - 0.09, abs=1e-12)
    # v_s -> inf: tanh -> 1, mu -> mu_inf (eq. (1))
    assert cm.friction_coefficient(1e3, p, temp, params) == pytest.approx(mu_inf, abs=1e-12)
    # monotone in between, and even in the sign of the slip
    v = [0.0, 0.1, 0.3, 0.5, 1.0, 2.0]
    mus = [cm.friction_coefficient(x, p, temp, params) for x in v]
    assert all(b > a for a, b in zip(mus, mus[1:]))
    assert cm.friction_coefficient(-0.3, p, temp, params) == cm.friction_coefficient(0.3, p, temp, params)


def test_eq1_is_linear_in_pressure_with_slope_beta_over_p0(params):
    temp = 400.0
    m1 = cm.static_friction_coefficient(1.0e5, temp, params)
    m2 = cm.static_friction_coefficient(3.0e5, temp, params)
    assert (m2 - m1) / 2.0e5 == pytest.approx(0.110 / 0.33e6, rel=1e-9)


def test_f_table_domain_limits_and_interpolation(params):
    # below the table (100 degC) the 100 degC value is held; above 350 degC the last value
    assert cm.f_theta(20.0 + C, params) == pytest.approx(0.400)
    assert cm.f_theta(100.0 + C, params) == pytest.approx(0.400)
    assert cm.f_theta(500.0 + C, params) == pytest.approx(0.210)
    # linear between knots: 262.5 degC is halfway between 0.390 (250) and 0.355 (275)
    assert cm.f_theta(262.5 + C, params) == pytest.approx(0.3725, abs=1e-12)


def test_friction_declines_sharply_above_250c_and_is_smooth_below(params):
    f = [cm.f_theta(t + C, params) for t in (100, 150, 200, 250, 300, 350)]
    smooth = max(f[:4]) - min(f[:4])
    drop = f[3] - f[5]
    assert smooth < 0.03
    assert drop > 0.15


def test_fade_hook_is_off_nominally_and_acts_above_onset(params):
    hot = 300.0 + C
    base = cm.f_theta(hot, params)
    faded = dataclasses.replace(params, friction=dataclasses.replace(params.friction, fade_per_k=1e-3))
    assert cm.f_theta(hot, faded) == pytest.approx(base - 1e-3 * (hot - params.friction.fade_onset_k))
    assert cm.f_theta(200.0 + C, faded) == cm.f_theta(200.0 + C, params)


def test_cushion_open_and_closed_ends(params):
    d_closed = params.cushion.closed_deflection_m
    assert cm.cushion_force_n(0.0, 293.15, params) == 0.0
    assert cm.cushion_force_n(d_closed, 293.15, params) == pytest.approx(4500.0)
    # g(0.5) = 0.15*0.5 + 0.35*0.25 + 0.5*0.125 = 0.225
    assert cm.cushion_force_n(0.5 * d_closed, 293.15, params) == pytest.approx(1012.5)
    # beyond closed the plate does not move further: same load
    assert cm.cushion_force_n(2 * d_closed, 293.15, params) == pytest.approx(4500.0)
    # clutch open below the kiss point: no force, no torque
    y_kiss = cm.touch_point_actuator_m(293.15, params)
    assert cm.clamp_force_n(0.999 * y_kiss, 293.15, params) == 0.0
    assert cm.clutch_torque_capacity_nm(0.5 * y_kiss, 293.15, 400.0, 50.0, params) == 0.0


def test_cushion_softens_with_temperature(params):
    d = 0.7 * params.cushion.closed_deflection_m
    f20 = cm.cushion_force_n(d, 293.15, params)
    f200 = cm.cushion_force_n(d, 473.15, params)
    # 1 - 0.0008 * 180 K = 0.856
    assert f200 / f20 == pytest.approx(0.856, rel=1e-9)


def test_pressure_plate_position_follows_the_lever_and_stops_closed(params):
    lever = params.clutch.lever_ratio
    assert cm.pressure_plate_position_m(0.004, 300.0, params) == pytest.approx(0.004 / lever)
    stop = cm.kiss_point_m(300.0, params) + params.cushion.closed_deflection_m
    assert cm.pressure_plate_position_m(params.actuator.stroke_m, 300.0, params) == pytest.approx(stop)


def test_kiss_point_drift_hook(params):
    p2 = dataclasses.replace(params, clutch=dataclasses.replace(params.clutch, touch_drift_m_per_k=1e-6))
    ref = params.clutch.touch_ref_temp_k
    assert cm.kiss_point_m(ref + 100.0, p2) - cm.kiss_point_m(ref, p2) == pytest.approx(1e-4)
    assert cm.kiss_point_m(ref + 100.0, params) == cm.kiss_point_m(ref, params)


@pytest.mark.parametrize("torque", [5.0, 50.0, 150.0, 280.0, 400.0])
@pytest.mark.parametrize("slip", [0.5, 20.0, 200.0])
def test_inverse_gives_back_the_requested_torque(params, torque, slip):
    tcs, tcm = 330.0, 380.0
    y = cm.actuator_position_for_torque_m(torque, tcs, tcm, slip, params)
    y_closed = cm.closed_actuator_m(tcs, params)
    t_max = cm.clutch_torque_capacity_nm(y_closed, tcs, tcm, slip, params)
    if torque <= t_max:
        assert cm.clutch_torque_capacity_nm(y, tcs, tcm, slip, params) == pytest.approx(torque, rel=1e-7)
    else:   # more than the closed clutch transmits: the inverse saturates at closed
        assert y == pytest.approx(y_closed, abs=1e-12)


def test_static_capacity_is_at_least_kinetic(params):
    for y in (0.0065, 0.0075, 0.0085, 0.0092):
        st = cm.static_torque_capacity_nm(y, 300.0, 400.0, params)
        for slip in (0.0, 1.0, 10.0, 300.0):
            assert st >= cm.clutch_torque_capacity_nm(y, 300.0, 400.0, slip, params) - 1e-12


def test_capacity_slope_matches_finite_difference(params):
    m = cm.model_for(params)
    y, tcs, tcm, s = 0.008, 320.0, 360.0, 3.0
    cap, slope = m.capacity_and_slope(y, tcs, tcm, s)
    h = 1e-5
    fd = (m.capacity(y, tcs, tcm, s + h) - m.capacity(y, tcs, tcm, s - h)) / (2 * h)
    assert cap == pytest.approx(m.capacity(y, tcs, tcm, s))
    assert slope == pytest.approx(fd, rel=1e-6)


def test_mu_floor_keeps_friction_positive(params):
    # light touch on a destroyed facing: eq. (1)-(2) would give 0.21 - 0.11 - 0.09 = 0.01 < floor
    mu = cm.friction_coefficient(0.0, 0.0, 400.0 + C, params)
    assert mu == pytest.approx(params.friction.mu_floor)
    assert math.isfinite(mu)
