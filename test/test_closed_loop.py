"""The one closed-loop stepper (clutch_sim.loop): simulate, the lockstep protocol and the defaults."""

import dataclasses

import numpy as np
import pytest

from clutch_core.config import load_section
from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.params import facing_radii
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_sim import cores
from clutch_sim.factory import make_thermal
from clutch_sim.loop import ClosedLoop, ThermalCadence, periods_per_thermal_step
from clutch_sim.simulator import DEFAULT_TEMPS, SimResult, simulate
from clutch_tcu.baseline import BaselineController
from clutch_tcu.controllers import DEFAULT_CONTROLLER
from clutch_tcu.mmpc import MmpcController
from clutch_tcu.tcu_params import load_tcu_params
from clutch_thermal import make_model


@pytest.fixture(scope="module")
def launch1():
    sc = load_scenario("launch1")
    return sc, scenario_plant_params(sc)


def test_simulate_with_the_estimate_is_the_inprocess_lockstep_step_for_step(launch1):
    """clutch simulate (default temps: the observer's estimate) = run_inprocess (= the sim-time graph)."""
    from clutch_ros.graph_params import TcuGraphParams
    from clutch_core.config import config_dir

    sc, pp = launch1
    g = load_section(config_dir() / "graph.yaml", "tcu_node", TcuGraphParams, key="graph")
    recs = cores.run_inprocess(sc, pp, MmpcController(sc, pp, load_tcu_params()), make_thermal("full", pp)[0],
                               make_model("rom", facing_radii(pp)), g, 1)
    res = simulate(sc, pp, MmpcController(sc, pp, load_tcu_params()), make_thermal("full", pp)[0], 1,
                   temps="estimate")
    s = res.series
    assert res.temps == "estimate" and len(recs) == s["t_s"].size == 845
    ours = {
        "actuator_pos_cmd_m": [r.cmd.actuator_pos_cmd_m for r in recs],
        "engine_torque_cmd_nm": [r.cmd.engine_torque_cmd_nm for r in recs],
        "clutch_torque_est_nm": [r.cmd.clutch_torque_est_nm for r in recs],
        "omega_engine_rad_s": [r.sample.out.omega_engine_rad_s for r in recs],
        "omega_clutch_rad_s": [r.sample.out.omega_clutch_rad_s for r in recs],
        "clutch_torque_nm": [r.sample.out.clutch_torque_nm for r in recs],
        "heat_power_w": [r.sample.heat_power_w for r in recs],
        "interface_mean_k": [r.sample.thermal.interface_mean_k for r in recs],
        "cushion_mean_k": [r.sample.thermal.cushion_mean_k for r in recs],
        "t_s": [r.sample.out.t_s for r in recs],
    }
    for k, v in ours.items():
        assert np.array_equal(np.asarray(v), s[k]), k


def test_the_estimate_is_the_one_default_of_the_api_and_the_cli(launch1):
    sc, pp = launch1
    sc = dataclasses.replace(sc, cycle_s=2.0)
    tc = pp.sim.control_period_s
    res = simulate(sc, pp, BaselineController(sc, pp, load_tcu_params()), LumpedThermalModel(pp, tc), 2)
    assert isinstance(res, SimResult) and res.temps == "estimate" and len(res.energy) == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.temps = "estimate"
    assert DEFAULT_TEMPS == "estimate"
    with pytest.raises(ValueError, match="temps"):
        simulate(sc, pp, BaselineController(sc, pp, load_tcu_params()), LumpedThermalModel(pp, tc), 1, temps="both")


def test_one_cadence_check_for_the_truth_model_and_the_observer(launch1):
    sc, pp = launch1
    tc = pp.sim.control_period_s
    assert periods_per_thermal_step(3 * tc, tc) == 3
    for bad in (0.5 * tc, 1.5 * tc):
        with pytest.raises(ValueError, match="not a multiple of the control period"):
            ClosedLoop(sc, pp, LumpedThermalModel(pp, bad), 1)
    c = ThermalCadence(3 * tc, tc)
    assert [c.add(1.0) for _ in range(6)] == [None, None, 3.0, None, None, 3.0]


def test_a_thermal_step_of_several_periods_gets_the_energy_of_its_periods(launch1):
    """Thermal dt = 2 control periods: the model is fed the mean flux over both (energy conserved)."""
    sc, pp = launch1
    sc = dataclasses.replace(sc, cycle_s=1.5)
    tc = pp.sim.control_period_s
    fed = []

    class Spy(LumpedThermalModel):
        def step(self, q):
            fed.append(q)
            return super().step(q)

    res = simulate(sc, pp, BaselineController(sc, pp, load_tcu_params()), Spy(pp, 2 * tc), 1, temps="truth")
    q = res.series["heat_flux_w_m2"]
    assert len(fed) == q.size // 2
    np.testing.assert_allclose(fed, 0.5 * (q[0::2] + q[1::2])[:len(fed)], rtol=1e-12, atol=1e-9)


def test_the_load_cycle_count_and_the_controller_have_one_default_each():
    from clutch_core.config import config_dir
    from clutch_plant.scenario import shipped_scenarios
    from clutch_ros.graph_params import TcuGraphParams

    for name in shipped_scenarios():
        assert load_scenario(name).load_cycles == 5          # paper section 5
    g = load_section(config_dir() / "graph.yaml", "tcu_node", TcuGraphParams, key="graph")
    assert g.controller == DEFAULT_CONTROLLER
