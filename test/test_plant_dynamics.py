"""Plant dynamics: energy balance, slip/lock-up hybrid, stall, replay, manoeuvre shapes."""

import dataclasses
import math

import numpy as np
import pytest

from clutch_plant import clutch_model as cm
from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.params import load_plant_params
from clutch_plant.plant import Plant
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_sim.simulator import simulate
from clutch_tcu.controllers import make_controller
from clutch_core.interface import ClutchTemps, PlantCommand
from clutch_analysis.metrics import engagement_metrics

SHIPPED = ["launch1", "launch2", "launch_upshift"]
COLD = ClutchTemps(298.0, 298.0)


def _run(name, n=1):
    sc = load_scenario(name)
    pp = scenario_plant_params(sc)
    res = simulate(sc, pp, make_controller("baseline", sc, pp), LumpedThermalModel(pp, 0.01), n)
    return sc, pp, res


@pytest.fixture(scope="module")
def runs():
    return {name: _run(name, 2) for name in SHIPPED}


@pytest.fixture(scope="module")
def params():
    return load_plant_params()


# ---------------------------------------------------------------- energy balance
@pytest.mark.parametrize("name", SHIPPED)
def test_discrete_energy_accounts_close_over_each_manoeuvre(runs, name):
    """The integrator's own accounts: work in = stored + dissipated, to round-off."""
    _, _, res = runs[name]
    for en in res.energy:
        assert abs(en["residual_j"]) <= 1e-9 * en["engine_work_j"]


@pytest.mark.parametrize("name", SHIPPED)
def test_energy_balance_from_the_time_series_within_half_percent(runs, name):
    """engine work = driveline KE change + friction heat + road/drag losses, from the
    sampled series and an independent road-load formula (issue #2: within 0.5 %)."""
    _, pp, res = runs[name]
    s = res.series
    m = s["engagement"] == 0
    t = s["t_s"][m]
    dt = pp.sim.control_period_s
    # trapezoid with the cycle start (engine at idle, torque 0, vehicle at rest)
    te = np.concatenate([[0.0], s["engine_torque_nm"][m]])
    we = np.concatenate([[pp.engine.idle_speed_rad_s], s["omega_engine_rad_s"][m]])
    v = np.concatenate([[0.0], s["vehicle_speed_m_s"][m]])
    q = s["heat_power_w"][m]
    p_eng = te * we
    work = float(np.sum(0.5 * (p_eng[1:] + p_eng[:-1])) * dt)
    heat = float(np.sum(q) * dt)        # heat_power_w is the mean over each period
    veh = pp.vehicle
    f_road = (veh.mass_kg * veh.gravity_m_s2 * veh.rolling_coeff * np.tanh(v / veh.rolling_speed_eps_m_s)
              + 0.5 * veh.air_density_kg_m3 * veh.drag_area_m2 * v * np.abs(v))
    p_road = f_road * v
    road = float(np.sum(0.5 * (p_road[1:] + p_road[:-1])) * dt)
    je = pp.engine.inertia_kg_m2
    j1 = pp.driveline.disc_inertia_kg_m2 + pp.driveline.gearbox_input_inertia_kg_m2
    j2 = veh.mass_kg * veh.tyre_radius_m ** 2 + veh.wheel_inertia_kg_m2
    wc_end = s["omega_clutch_rad_s"][m][-1]
    ke = (0.5 * je * (we[-1] ** 2 - we[0] ** 2) + 0.5 * j1 * wc_end ** 2
          + 0.5 * j2 * (v[-1] / veh.tyre_radius_m) ** 2)
    sync = res.energy[0]["sync_heat_j"] + res.energy[0]["shift_loss_j"]
    rhs = ke + heat + road + sync
    assert len(t) > 100
    assert abs(work - rhs) <= 0.005 * work, (work, ke, heat, road, sync)


# ---------------------------------------------------------------- hybrid slip / lock-up
@pytest.mark.parametrize("name,slip_phases", [("launch1", 1), ("launch2", 1), ("launch_upshift", 2)])
def test_lockup_once_per_slip_phase_without_chattering(runs, name, slip_phases):
    _, _, res = runs[name]
    s = res.series
    for e in (0, 1):
        lk = s["locked"][s["engagement"] == e]
        locks = int(np.sum(lk[1:] & ~lk[:-1]))
        unlocks = int(np.sum(~lk[1:] & lk[:-1]))
        assert locks == slip_phases
        assert unlocks == slip_phases - 1          # only the up-shift opens a locked clutch
        assert engagement_metrics(res.series)[e]["lockups"] == slip_phases


@pytest.mark.parametrize("name", SHIPPED)
def test_locked_clutch_torque_stays_inside_static_capacity(runs, name):
    _, _, res = runs[name]
    s = res.series
    lk = s["locked"]
    assert np.all(np.abs(s["clutch_torque_nm"][lk]) <= s["clutch_capacity_nm"][lk] + 1e-9)
    # and while locked the two speeds are one
    assert np.all(s["omega_engine_rad_s"][lk] == s["omega_clutch_rad_s"][lk])


@pytest.mark.parametrize("name", SHIPPED)
def test_engine_never_falls_below_stall_speed(runs, name):
    _, pp, res = runs[name]
    for e in engagement_metrics(res.series):
        assert e["min_engine_speed_rad_s"] > pp.engine.stall_speed_rad_s


def test_stall_is_detected_when_the_clutch_is_slammed_shut_at_idle(params):
    plant = Plant(params)
    closed = cm.closed_actuator_m(298.0, params)
    for _ in range(400):
        plant.step(PlantCommand(closed, 0.0, 1), COLD, params.sim.substep_s)
    assert plant.stalled
    assert plant.we < params.engine.stall_speed_rad_s
    assert plant.output().engine_torque_nm == 0.0


def _launch_and_lock(params):
    """Close the clutch gradually at a held engine speed until the plant locks."""
    plant = Plant(params)
    dt = params.sim.substep_s
    y = cm.actuator_position_for_torque_m(90.0, 298.0, 298.0, 100.0, params)
    for _ in range(4000):
        te = 90.0 + 2.0 * (250.0 - plant.we)
        plant.step(PlantCommand(y, te, 1), COLD, dt)
        if plant.locked:
            break
    assert plant.locked
    return plant


def test_locked_acceleration_matches_the_rigid_driveline(params):
    plant = _launch_and_lock(params)
    closed = cm.closed_actuator_m(298.0, params)
    dt = params.sim.substep_s
    te = 60.0
    for _ in range(600):                          # let torque lag and shuffle settle (3 s)
        plant.step(PlantCommand(closed, te, 1), COLD, dt)
    v0, ww0 = plant.output().vehicle_speed_m_s, plant.ww
    n = 200
    for _ in range(n):
        plant.step(PlantCommand(closed, te, 1), COLD, dt)
    a_sim = (plant.output().vehicle_speed_m_s - v0) / (n * dt)
    veh, d = params.vehicle, params.driveline
    i = params.gear_ratio(1)
    r = veh.tyre_radius_m
    j1 = d.disc_inertia_kg_m2 + d.gearbox_input_inertia_kg_m2
    j2 = veh.mass_kg * r ** 2 + veh.wheel_inertia_kg_m2
    wm = 0.5 * (ww0 + plant.ww)
    vm = wm * r
    f = veh.mass_kg * veh.gravity_m_s2 * veh.rolling_coeff * math.tanh(vm / veh.rolling_speed_eps_m_s) \
        + 0.5 * veh.air_density_kg_m3 * veh.drag_area_m2 * vm * vm
    a_rigid = r * (te * i - f * r) / (j2 + (params.engine.inertia_kg_m2 + j1) * i * i)
    assert plant.locked
    assert a_sim == pytest.approx(a_rigid, rel=0.02)


def test_break_away_when_the_needed_torque_leaves_the_static_capacity(params):
    plant = _launch_and_lock(params)
    dt = params.sim.substep_s
    # open the clutch to a small capacity and ask for full engine torque: it must slip forward
    y_small = cm.actuator_position_for_torque_m(20.0, 298.0, 298.0, 0.0, params)
    for _ in range(100):
        plant.step(PlantCommand(y_small, 200.0, 1), COLD, dt)
    assert not plant.locked
    assert plant.we - plant.wc > 1.0
    out = plant.output()
    assert out.clutch_torque_nm == pytest.approx(out.clutch_capacity_nm, rel=1e-6)


def test_open_clutch_transmits_nothing_and_engine_idles(params):
    plant = Plant(params)
    for _ in range(200):
        out = plant.step(PlantCommand(0.0, 0.0, 1), COLD, params.sim.substep_s)
    assert out.clutch_torque_nm == 0.0
    assert out.vehicle_speed_m_s == 0.0
    assert out.omega_engine_rad_s == pytest.approx(params.engine.idle_speed_rad_s)


def test_a_gear_leaves_only_below_the_configured_open_capacity(params):
    """driveline.shift_open_capacity_nm (config/plant.yaml) is the gear logic's 'clutch open'."""
    cm_nom = cm.model_for(params)
    y = cm.touch_point_actuator_m(COLD.cushion_temp_k, params) + 2e-4     # just past the kiss point
    cap = cm_nom.static_capacity(y, COLD.cushion_temp_k, COLD.facing_temp_k)
    assert 0.0 < cap < 50.0
    for limit, leaves in ((0.5 * cap, False), (2.0 * cap, True)):
        p2 = dataclasses.replace(params, driveline=dataclasses.replace(params.driveline,
                                                                       shift_open_capacity_nm=limit))
        plant = Plant(p2)
        plant.step_replay(y, 0.0, 1, COLD, p2.sim.substep_s)
        out = plant.step_replay(y, 0.0, 0, COLD, p2.sim.substep_s)
        assert (out.gear == 0) is leaves


# ---------------------------------------------------------------- replay hook
def test_replay_uses_measured_position_and_torque_directly(params):
    plant = Plant(params)
    out = plant.step_replay(0.0071, 55.0, 1, COLD, params.sim.substep_s)
    assert out.actuator_pos_m == 0.0071
    assert out.engine_torque_nm == 55.0


def test_replay_bearing_lag_is_first_order(params):
    lag = 0.05
    p2 = dataclasses.replace(params, actuator=dataclasses.replace(params.actuator, tob_lag_s=lag))
    plant = Plant(p2)
    dt = p2.sim.substep_s
    n = int(round(lag / dt))
    for _ in range(n):
        out = plant.step_replay(0.008, 0.0, 1, COLD, dt)
    # after one time constant a first-order lag has covered 1 - 1/e of the step
    assert out.actuator_pos_m / 0.008 == pytest.approx(1.0 - math.exp(-1.0), rel=1e-9)


def test_actuator_servo_respects_rate_and_stroke_limits(params):
    plant = Plant(params)
    dt = params.sim.substep_s
    out = plant.step(PlantCommand(1.0, 0.0, 1), COLD, dt)
    assert out.actuator_pos_m == pytest.approx(params.actuator.rate_max_m_s * dt)
    for _ in range(400):
        out = plant.step(PlantCommand(1.0, 0.0, 1), COLD, dt)
    assert out.actuator_pos_m == pytest.approx(params.actuator.stroke_m, rel=1e-6)


# ---------------------------------------------------------------- load cycles and manoeuvres
@pytest.mark.parametrize("name", SHIPPED)
def test_each_cycle_starts_from_rest_and_heat_carries_over(runs, name):
    _, pp, res = runs[name]
    s = res.series
    first = [np.nonzero(s["engagement"] == e)[0][0] for e in (0, 1)]
    for i in first:
        assert s["vehicle_speed_m_s"][i] < 0.05
    t_amb = pp.lumped_thermal.initial_k
    assert s["interface_mean_k"][first[1]] > t_amb + 5.0
    assert engagement_metrics(res.series)[1]["interface_peak_k"] > engagement_metrics(res.series)[0]["interface_peak_k"]


def test_slip_times_match_the_paper_manoeuvres(runs):
    # paper sections 5.1 and 5.2: slipping phases of 3.45 s and 2.70 s
    assert engagement_metrics(runs["launch1"][2].series)[0]["slip_time_s"] == pytest.approx(3.45, abs=0.1)
    assert engagement_metrics(runs["launch2"][2].series)[0]["slip_time_s"] == pytest.approx(2.70, abs=0.1)
    assert engagement_metrics(runs["launch_upshift"][2].series)[0]["slip_time_s"] < 3.45


def test_heat_ordering_of_the_three_manoeuvres(runs):
    e1 = engagement_metrics(runs["launch1"][2].series)[0]
    e2 = engagement_metrics(runs["launch2"][2].series)[0]
    e3 = engagement_metrics(runs["launch_upshift"][2].series)[0]
    # calibration target for the FE (30-35 K per engagement): ~35 kJ, 30-40 kJ
    assert 30e3 <= e1["energy_j"] <= 40e3
    assert 1e5 <= e1["peak_heat_flux_w_m2"] <= 1e6
    # paper 3.2: more heat and a higher power peak in launch 2 (lead, 02:14: ~34-36 kJ so
    # that the FE rise stays <= 40 K)
    assert e1["energy_j"] < e2["energy_j"] <= 36e3
    assert e2["peak_power_w"] > e1["peak_power_w"]
    # paper 3.3/5.3: less heat in manoeuvre 3, the up-shift's share small
    assert e3["energy_j"] < e1["energy_j"]
    assert 0.0 < e3["shift_energy_j"] < 0.1 * e3["launch_energy_j"]


def test_series_heat_integral_matches_the_plant_account(runs):
    _, _, res = runs["launch1"]
    assert engagement_metrics(res.series)[0]["energy_j"] == pytest.approx(res.energy[0]["clutch_heat_j"], rel=0.005)


def test_flux_per_contact_pair_is_power_over_n_times_area(runs, params):
    s = runs["launch2"][2].series
    a = params.clutch.area_m2
    np.testing.assert_allclose(s["heat_flux_w_m2"], s["heat_power_w"] / (2 * a), rtol=1e-12)


def test_no_chattering_when_the_engine_torque_crosses_the_static_capacity(params):
    """Locked, partly closed clutch; engine torque ramps through the static capacity and back
    down below the kinetic one: exactly one break-away, then one lock-up, no toggling."""
    plant = _launch_and_lock(params)
    dt = params.sim.substep_s
    y = cm.actuator_position_for_torque_m(80.0, 298.0, 298.0, 0.0, params)
    closed = cm.closed_actuator_m(298.0, params)
    states = []
    for k in range(1200):                              # 6 s: up 0 -> 3 s, down 3 -> 6 s
        frac = k / 600 if k < 600 else (1200 - k) / 600
        te = 40.0 + 120.0 * frac
        plant.step(PlantCommand(y if k < 1100 else closed, te, 1), COLD, dt)
        states.append(plant.locked)
    s = np.array(states)
    unlocks = int(np.sum(s[:-1] & ~s[1:]))
    locks = int(np.sum(~s[:-1] & s[1:]))
    assert unlocks == 1 and locks == 1, (unlocks, locks)
    assert s[-1]
