"""Temperature-aware vs ambient-temperature control model after five launch-1 engagements.

Issue #4: the controller uses the temperature estimate in its model (eq. (3) with the
cushion and facing temperatures).  Over five repeated launches the clutch heats up
(section 5.1); a model that assumes the ambient temperature over-predicts the clamp
load of the softened cushion spring (Figure 4 trend), so its torque estimate drifts and
the clutch-speed tracking degrades, while the temperature-aware model stays as in the
first engagement.  Thermal model: the plant's lumped network (fast; the FE model gives
the same picture, docs/mpc.md).
"""

import numpy as np
import pytest

from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_sim.simulator import simulate
from clutch_tcu.mmpc import MmpcController
from clutch_analysis.metrics import engagement_metrics
from clutch_tcu.tcu_params import load_tcu_params


def _slip_phase_errors(series, sc, e):
    """(clutch-speed tracking rms [rad/s], clutch-torque estimate bias [N m]) while slipping."""
    s = series
    m = s["engagement"] == e
    t_cycle = s["t_s"] - s["t_s"][m][0]
    slipping = m & ~s["locked"] & (t_cycle > sc.launch.clutch_ref_start_s)
    ewc = s["omega_clutch_rad_s"] - s["omega_clutch_ref_rad_s"]
    transmitting = slipping & (np.abs(s["slip_rad_s"]) > 1.0) & (s["clutch_torque_nm"] > 5.0)
    bias = np.mean(s["clutch_torque_est_nm"][transmitting] - s["clutch_torque_nm"][transmitting])
    return float(np.sqrt(np.mean(ewc[slipping] ** 2))), float(bias)


@pytest.fixture(scope="module")
def five_launches():
    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)
    out = {}
    for model in ("estimate", "ambient"):
        ctrl = MmpcController(sc, pp, load_tcu_params(), temperature_model=model)
        # the model is given the true temperatures: what it does with them is under test
        res = simulate(sc, pp, ctrl, LumpedThermalModel(pp, pp.sim.control_period_s), 5, temps="truth")
        out[model] = res
    return sc, pp, out


def test_clutch_heats_up_over_five_launches(five_launches):
    _, _, out = five_launches
    eng = engagement_metrics(out["estimate"].series)
    # paper section 5.1: the heat of each slip phase is not convected away between cycles
    assert eng[4]["cushion_peak_k"] > eng[0]["cushion_peak_k"] + 50.0


def test_temperature_aware_model_keeps_its_torque_estimate_unbiased(five_launches):
    sc, _, out = five_launches
    _, bias_first_est = _slip_phase_errors(out["estimate"].series, sc, 0)
    _, bias_est = _slip_phase_errors(out["estimate"].series, sc, 4)
    _, bias_amb = _slip_phase_errors(out["ambient"].series, sc, 4)
    # the ambient model over-estimates the torque of the hot clutch (softened cushion)
    assert bias_amb > 3.0 * abs(bias_est)
    assert bias_amb > 0.0
    # the temperature-aware estimate is as good in the 5th engagement as in the 1st
    assert abs(bias_est - bias_first_est) < 0.25 * bias_amb


def test_temperature_aware_model_tracks_the_clutch_speed_better_when_hot(five_launches):
    sc, _, out = five_launches
    rms_est, _ = _slip_phase_errors(out["estimate"].series, sc, 4)
    rms_amb, _ = _slip_phase_errors(out["ambient"].series, sc, 4)
    assert rms_est < rms_amb
    # first engagement (cold clutch): both models see nearly the same clutch
    rms_est0, _ = _slip_phase_errors(out["estimate"].series, sc, 0)
    rms_amb0, _ = _slip_phase_errors(out["ambient"].series, sc, 0)
    assert abs(rms_amb - rms_est) > 3.0 * abs(rms_amb0 - rms_est0)


def test_engagement_tracking_metric_shows_the_difference(five_launches):
    """``tracking_rms_rad_s`` (clutch_analysis.metrics): equal when cold, apart when hot."""
    _, _, out = five_launches
    est = [e["tracking_rms_rad_s"] for e in engagement_metrics(out["estimate"].series)]
    amb = [e["tracking_rms_rad_s"] for e in engagement_metrics(out["ambient"].series)]
    assert abs(amb[0] - est[0]) < 0.05 * est[0]
    assert amb[4] > 1.1 * est[4]
    assert abs(est[4] - est[0]) < 0.05 * est[0]
