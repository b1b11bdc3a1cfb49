"""The mMPC in closed loop with the plant (clutch_sim.simulator), issue #4 targets.

Targets (issue #4): lock-up within 10 % of the scenario's slip time
(``launch.lock_s - launch.clutch_ref_start_s``), engine speed never below idle, all
input constraints respected (stroke, bearing speed, engine torque curves, torque
request rate), bumpless switching between bank members (no input jump larger than the
rate limit), a working fallback and no crash on infeasible or broken measurements.
The lock-up jerk is compared with the baseline controller run on the same plant.
"""

import dataclasses
import math

import numpy as np
import pytest

from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_sim.simulator import simulate
from clutch_tcu.baseline import BaselineController
from clutch_core.interface import ClutchTemps, TcuMeasurement
from clutch_tcu.mmpc import MmpcController
from clutch_tcu.tcu_params import load_tcu_params
from clutch_analysis.metrics import engagement_metrics

SCENARIOS = ["launch1", "launch2", "launch_upshift"]


class Recorder(MmpcController):
    """MmpcController that keeps every command, member and reference it produced."""

    def reset(self):
        super().reset()
        self.log = getattr(self, "log", [])

    def step(self, meas, temps):
        cmd = super().step(meas, temps)
        member = self.last_result.member if self.last_result is not None else None
        self.log.append((meas, cmd, member, self.last_reference))
        return cmd


def _run(name, controller_cls, engagements=1, **kw):
    sc = load_scenario(name)
    pp = scenario_plant_params(sc)
    ctrl = controller_cls(sc, pp, load_tcu_params(), **kw)
    res = simulate(sc, pp, ctrl, LumpedThermalModel(pp, pp.sim.control_period_s), engagements)
    return sc, pp, ctrl, res


@pytest.fixture(scope="module", params=SCENARIOS)
def closed_loop(request):
    name = request.param
    sc, pp, mpc, res = _run(name, Recorder)
    _, _, _, base = _run(name, BaselineController)
    return sc, pp, mpc, res, base


def test_lockup_within_ten_percent_of_the_scenario_slip_time(closed_loop):
    sc, _, _, res, _ = closed_loop
    target = sc.launch.lock_s - sc.launch.clutch_ref_start_s
    slip = engagement_metrics(res.series)[0]["slip_time_s"]
    assert math.isfinite(slip), "never locked"
    assert abs(slip - target) <= 0.10 * target, f"slip {slip:.3f} s vs target {target:.3f} s"


def test_engine_speed_never_below_idle(closed_loop):
    _, pp, _, res, _ = closed_loop
    assert res.series["omega_engine_rad_s"].min() >= pp.engine.idle_speed_rad_s - 1e-9


def test_lockup_jerk_lower_than_baseline(closed_loop):
    _, _, _, res, base = closed_loop
    j_mpc = engagement_metrics(res.series)[0]["lockup_jerk_m_s3"]
    j_base = engagement_metrics(base.series)[0]["lockup_jerk_m_s3"]
    assert j_mpc < j_base, f"mMPC {j_mpc:.2f} m/s^3 vs baseline {j_base:.2f} m/s^3"


def test_input_constraints_never_violated_in_closed_loop(closed_loop):
    _, pp, mpc, res, _ = closed_loop
    s = res.series
    y = s["actuator_pos_cmd_m"]
    te = s["engine_torque_cmd_nm"]
    assert y.min() >= 0.0 and y.max() <= pp.actuator.stroke_m
    dy_max = pp.actuator.rate_max_m_s * pp.sim.control_period_s
    dte_max = mpc.tp.scheduler.engine_torque_rate_nm_s * pp.sim.control_period_s
    # within one engagement (the controller is reset between engagements)
    same = s["engagement"][1:] == s["engagement"][:-1]
    assert np.max(np.abs(np.diff(y))[same]) <= dy_max * (1 + 1e-9)
    # torque curves at the speed the request was computed for (the measured one)
    w = np.array([m.omega_engine_rad_s for m, _, _, _ in mpc.log])
    cmd = np.array([c.engine_torque_cmd_nm for _, c, _, _ in mpc.log])
    lo = np.interp(w, pp.engine.curve_speed_rad_s, pp.engine.curve_drag_torque_nm)
    hi = np.interp(w, pp.engine.curve_speed_rad_s, pp.engine.curve_max_torque_nm)
    assert np.all(cmd >= lo - 1e-9) and np.all(cmd <= hi + 1e-9)
    dte = np.abs(np.diff(te))[same]
    assert dte.max() <= dte_max * (1 + 1e-9)


def test_switching_between_bank_members_is_bumpless(closed_loop):
    _, pp, mpc, _, _ = closed_loop
    members = [m for _, _, m, _ in mpc.log]
    y = np.array([c.actuator_pos_cmd_m for _, c, _, _ in mpc.log])
    switches = [k for k in range(1, len(members)) if members[k] != members[k - 1]]
    assert len(switches) >= 2            # closing -> lockup -> engaged at least
    dy_max = pp.actuator.rate_max_m_s * pp.sim.control_period_s
    for k in switches:
        assert abs(y[k] - y[k - 1]) <= dy_max * (1 + 1e-9), f"jump at switch {members[k-1]}->{members[k]}"


def test_infeasible_and_broken_measurements_do_not_crash():
    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)
    ctrl = MmpcController(sc, pp, load_tcu_params())
    temps = ClutchTemps(300.0, 300.0)
    # stalled engine speed, bearing beyond the stroke, torque outside the curves
    bad = TcuMeasurement(t_s=0.0, omega_engine_rad_s=30.0, omega_clutch_rad_s=400.0,
                         actuator_pos_m=0.05, engine_torque_nm=-900.0, gear=1)
    for k in range(5):
        cmd = ctrl.step(dataclasses.replace(bad, t_s=0.01 * k), temps)
        assert 0.0 <= cmd.actuator_pos_cmd_m <= pp.actuator.stroke_m
        assert math.isfinite(cmd.engine_torque_cmd_nm)
        assert cmd.mode != "safe"
    nan = dataclasses.replace(bad, t_s=0.05, omega_engine_rad_s=float("nan"))
    cmd = ctrl.step(nan, temps)
    assert cmd.mode == "safe" and cmd.actuator_pos_cmd_m == 0.0
    cmd = ctrl.step(dataclasses.replace(bad, t_s=0.06), ClutchTemps(float("nan"), 300.0))
    assert cmd.mode == "safe"


def test_failed_solves_fall_back_to_a_constrained_plan():
    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)
    tp = load_tcu_params()
    tp = dataclasses.replace(tp, osqp=dataclasses.replace(tp.osqp, max_iter=10))
    ctrl = MmpcController(sc, pp, tp)
    res = simulate(dataclasses.replace(sc, cycle_s=1.0), pp, ctrl,
                   LumpedThermalModel(pp, pp.sim.control_period_s), 1)
    assert ctrl.n_fallback > 0
    y = res.series["actuator_pos_cmd_m"]
    assert y.min() >= 0.0 and y.max() <= pp.actuator.stroke_m
    dy_max = pp.actuator.rate_max_m_s * pp.sim.control_period_s
    assert np.max(np.abs(np.diff(y))) <= dy_max * (1 + 1e-9)
    assert res.series["omega_engine_rad_s"].min() > pp.engine.stall_speed_rad_s


def test_conservative_model_and_safe_command():
    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)
    ctrl = MmpcController(sc, pp, load_tcu_params(), temperature_model="conservative")
    res = simulate(sc, pp, ctrl, LumpedThermalModel(pp, pp.sim.control_period_s), 1)
    # it still launches and locks (more clamp load assumed needed: never less torque)
    assert math.isfinite(engagement_metrics(res.series)[0]["slip_time_s"])
    m = TcuMeasurement(0.0, 150.0, 0.0, 0.008, 50.0, 1)
    cmd = ctrl.safe_command(m)
    assert cmd.mode == "safe" and cmd.actuator_pos_cmd_m == 0.0
    assert cmd.engine_torque_cmd_nm < 0.0        # pulls the engine down towards idle
