"""Mechanics of the ROS layer that need no DDS traffic: message mapping, parameter
declaration from the dataclass schemas, the pure per-period cores, the launcher's
domain allocation and the bag recorder's stamps.
"""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from clutch_core.config import ConfigError
from clutch_plant.params import facing_radii
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_core.interface import ClutchTemps, TcuMeasurement, ThermalState
from clutch_core import topics
from clutch_sim import cores, loop
from clutch_tcu.supervisor import TcuCore
from clutch_tcu.tcu_params import conservative_temps, load_tcu_params
from clutch_ros.graph_params import NODE_GRAPH_PARAMS, PlantGraphParams, TcuGraphParams
from clutch_ros.launcher import allocate_domain, node_env
from clutch_ros.params import Block, Layers, check_files, load_block, params_files, section_matches

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GRAPH_YAML = os.path.join(REPO, "config", "graph.yaml")


def _graph(node):
    from clutch_core.config import load_section
    return load_section(GRAPH_YAML, node, NODE_GRAPH_PARAMS[node], key="graph")


# -- pure modules stay pure ------------------------------------------------------------------

@pytest.mark.parametrize("module", ["clutch_sim.cores", "clutch_core.topics", "clutch_ros.launcher",
                                    "clutch_ros.graph_params", "clutch_analysis.bag",
                                    "clutch_cli.analyze"])
def test_pure_ros_layer_modules_do_not_import_rclpy(module):
    code = (f"import importlib, sys; importlib.import_module({module!r}); "
            "print(any(m == 'rclpy' or m.startswith('rclpy.') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# -- messages ------------------------------------------------------------------------------

def test_measurement_and_command_messages_round_trip_exactly():
    from clutch_core.interface import TcuCommand
    from clutch_ros import msgs as M

    meas = TcuMeasurement(t_s=1.23, omega_engine_rad_s=212.345678901234, omega_clutch_rad_s=-0.1,
                          actuator_pos_m=0.0061234, engine_torque_nm=87.5, gear=2)
    ns = 1_230_000_000
    back = M.measurement_from_msg(M.measurement_msg(meas, ns))
    assert back == meas     # float64 fields carried bit for bit, t from the integer stamp
    cmd = TcuCommand(0.0071, 55.5, 1, 123.4, "launch")
    st, y, te, g, t_est, slip = M.command_from_msg(M.command_msg(cmd, 12.5, ns))
    assert (st, y, te, g, t_est, slip) == (ns, 0.0071, 55.5, 1, 123.4, 12.5)


def test_temperatures_are_celsius_on_the_wire_and_kelvin_in_the_dataclasses():
    from clutch_ros import msgs as M

    state = ThermalState(400.0, 390.0, 380.0, 350.0, 345.0, 340.0)
    out = dict(M.thermal_msgs(state, 10, "observer"))
    assert len(out) == 6
    m = out["observer/interface_temp_mean"]
    assert m.temperature == pytest.approx(390.0 - 273.15, abs=1e-12)   # sensor_msgs/Temperature: degC
    assert M.temperature_k(m) == pytest.approx(390.0, abs=1e-12)
    assert set(dict(M.thermal_msgs(state, 10, "truth"))) == set(M.topics.temp_topics("truth"))
    # the per-step estimate (JointState rows, kelvin): both mean-radius values in one message
    ns, t_if, t_cu = M.estimate_from_cdr(M.estimate_msg(state, 10, raw=True))
    assert (ns, t_if, t_cu) == (10, 390.0, 345.0)
    e = M.estimate_msg(state, 10)
    assert list(e.name) == ["interface_mean_k", "cushion_mean_k"] and list(e.position) == [390.0, 345.0]


def _fields_equal(a, b) -> bool:
    """Message objects equal field by field, NaN equal to NaN (rosidl __eq__ is not)."""
    import math

    def tree(m):
        if hasattr(m, "get_fields_and_field_types"):
            return {f: tree(getattr(m, f)) for f in m.get_fields_and_field_types()}
        if isinstance(m, (str, bytes, int, float)):
            return m
        return [tree(v) for v in m]          # sequences (list, array.array)
    da, db = tree(a), tree(b)

    def same(x, y):
        if isinstance(x, dict):
            return isinstance(y, dict) and x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
        if isinstance(x, (list, tuple)):
            return len(x) == len(y) and all(same(u, v) for u, v in zip(x, y))
        if isinstance(x, float) and math.isnan(x):
            return isinstance(y, float) and math.isnan(y)
        return x == y and type(x) is type(y)
    return same(da, db)


def test_direct_cdr_encoding_and_decoding_agree_with_rclpy():
    """The per-step messages published as CDR bytes (clutch_ros.cdr) decode to exactly
    the message objects the builders make, and have rmw_fastrtps' length (only the padding
    may differ: rmw leaves it uninitialised, cdr writes zeros); the raw-subscription decoders
    give the same values as the message-object readers."""
    import dataclasses
    import math
    import random

    from rclpy.serialization import deserialize_message, serialize_message

    from clutch_core.interface import PlantOutput, TcuCommand
    from clutch_ros import msgs as M
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState, Temperature

    rng = random.Random(5)

    def val():
        return rng.choice([math.nan, rng.uniform(-1e4, 1e4), 0.0, -0.0, 1e-300])

    cases = []
    for i in range(50):
        ns = rng.randrange(0, 10**12)
        meas = TcuMeasurement(ns * 1e-9, val(), val(), val(), val(), rng.randrange(0, 6))
        cases.append((JointState, lambda raw, m=meas, ns=ns: M.measurement_msg(m, ns, raw=raw)))
        cmd = TcuCommand(val(), val(), rng.randrange(0, 6), val(), "launch")
        cases.append((JointState, lambda raw, c=cmd, ns=ns: M.command_msg(c, 12.25, ns, refs=(1.5, math.nan),
                                                                           mode_code=3, raw=raw)))
        out = PlantOutput(*[val() for _ in PlantOutput.__dataclass_fields__])
        cases.append((JointState, lambda raw, o=out, ns=ns: M.truth_driveline_msg(o, ns, raw=raw)))
        cases.append((Clock, lambda raw, ns=ns: M.clock(ns, raw=raw)))
        state = ThermalState(*[rng.uniform(250.0, 700.0) for _ in range(6)])
        for j in range(6):
            cases.append((Temperature, lambda raw, s=state, ns=ns, j=j:
                          M.thermal_msgs(s, ns, "truth", raw=raw)[j][1]))
        cases.append((JointState, lambda raw, s=state, ns=ns: M.estimate_msg(s, ns, raw=raw)))
    for typ, make in cases:
        obj, raw = make(False), make(True)
        assert isinstance(raw, bytes)
        assert len(raw) == len(serialize_message(obj))
        assert _fields_equal(deserialize_message(raw, typ), obj)
        if typ is JointState and obj.name[0] == "engine" and len(obj.name) == 4:
            ns = M.stamp_ns(obj.header.stamp)
            got_ns, got = M.measurement_from_cdr(raw)
            ref = dataclasses.astuple(M.measurement_from_msg(obj))
            assert got_ns == ns and all(a == b or (a != a and b != b)
                                        for a, b in zip(dataclasses.astuple(got), ref, strict=True))
        elif typ is JointState and obj.name[0] == "actuator":
            got, ref = M.command_from_cdr(raw), M.command_from_msg(obj)
            assert _fields_equal(obj, obj) and len(got) == len(ref)
            assert all(a == b or (a != a and b != b) for a, b in zip(got, ref))
        elif typ is JointState and obj.name[0] == "interface_mean_k":
            assert M.estimate_from_cdr(raw) == (M.stamp_ns(obj.header.stamp), obj.position[0], obj.position[1])
    # and the check can fail: one flipped value byte is seen
    raw = bytearray(M.clock(10**9 + 7, raw=True))
    raw[-1] ^= 1
    assert not _fields_equal(deserialize_message(bytes(raw), Clock), M.clock(10**9 + 7))


def test_raw_stamp_is_read_from_the_serialized_header():
    from rclpy.serialization import serialize_message

    from clutch_ros import msgs as M
    from clutch_ros.recorder import raw_stamp_ns

    for ns in (0, 10_000_000, 42_425_000_000, 2**31 * 1_000_000_000 - 1):
        for msg in (M.clock(ns), M.temperature_msg(300.0, ns, "x"),
                    M.diagnostics_msg(ns, "n", "ok", "m", {})):
            assert raw_stamp_ns(serialize_message(msg)) == ns



def test_step_clock_maps_ros_time_stamps_to_steps_and_is_the_identity_in_lockstep():
    """validate.StepClock (docs/ros.md "Time"): lockstep stamps are k*dt (t0 = 0, nothing
    learnt); real time learns t0 from the first stamp only, and k*dt <-> t0 + k*dt both ways,
    exact in integer ns at ROS-time magnitudes (1.8e18 ns)."""
    from clutch_ros import cdr
    from clutch_ros.validate import StepClock

    dt, t0 = 10_000_000, 1_797_502_006_005_716_979
    lock = StepClock(realtime=False)
    lock.learn(t0)
    assert lock.known and lock.epoch_ns == 0 and lock.step_ns(42 * dt) == 42 * dt == lock.stamp_ns(42 * dt)
    rt = StepClock(realtime=True)
    assert not rt.known and rt.stamp_ns(3 * dt) == 3 * dt       # before t0: k*dt
    rt.learn(t0)
    rt.learn(t0 + 5 * dt)                                       # a later message: t0 stays
    assert rt.epoch_ns == t0
    for k in (0, 1, 844, 10**6):
        assert rt.step_ns(rt.stamp_ns(k * dt)) == k * dt and rt.stamp_ns(k * dt) == t0 + k * dt
        # and on the wire (JointState header: int32 sec + uint32 nanosec) the stamp is exact
        table = cdr.StringTable(("a",))
        assert cdr.parse_joint_state(cdr.joint_state(table, rt.stamp_ns(k * dt), [0.0], [0.0], [0.0]))[0] == \
            t0 + k * dt


# -- parameters ----------------------------------------------------------------------------

def test_params_files_are_taken_from_the_ros_args_only():
    argv = ["prog", "--params-file", "not_ros.yaml", "--ros-args", "-p", "a:=1", "--params-file", "a.yaml",
            "--params-file", "b.yaml", "--", "--params-file", "c.yaml"]
    assert [str(p) for p in params_files(argv)] == ["a.yaml", "b.yaml"]


@pytest.mark.parametrize("field, value, where", [
    ("qos_depth", 0, "graph.qos_depth: 0 out of range"),                 # out of range
    ("lockstep_timeout_s", "fast", "graph.lockstep_timeout_s: expected a number"),   # wrong type
    ("controller", "pid", "graph.controller: unknown controller"),        # cross-field check
])
def test_a_bad_value_of_a_params_file_is_one_line_naming_that_file(tmp_path, field, value, where):
    import yaml

    bad = tmp_path / "graph.yaml"
    bad.write_text(yaml.safe_dump({"/**/tcu_node": {"ros__parameters": {"graph": {field: value}}}}))
    with pytest.raises(ConfigError) as ei:
        load_block(["x", "--ros-args", "--params-file", str(bad)], "tcu_node", Block("graph", TcuGraphParams))
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(f"{bad}: ") and where in msg


def test_check_files_names_a_missing_or_non_yaml_file(tmp_path):
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError, match=f"{missing}: file not found"):
        check_files(["x", "--ros-args", "--params-file", str(missing)])
    odd = tmp_path / "odd.yaml"
    odd.write_text("- a list\n")
    with pytest.raises(ConfigError, match="expected a mapping of node names"):
        check_files(["x", "--ros-args", "--params-file", str(odd)])


@pytest.mark.parametrize("key, fqn, hit", [
    ("/**", "/car1/plant_node", True), ("/**/plant_node", "/plant_node", True),
    ("/**/plant_node", "/a/b/plant_node", True), ("/**/plant_node", "/tcu_node", False),
    ("plant_node", "/plant_node", True), ("plant_node", "/car1/plant_node", False),
    ("/car1/plant_node", "/car1/plant_node", True), ("/*/plant_node", "/car1/plant_node", True),
    ("/*/plant_node", "/plant_node", False),
])
def test_section_names_match_the_node_as_rcl_matches_them(key, fqn, hit):
    assert section_matches(key, fqn) is hit


def test_layers_later_files_and_p_override_single_keys_and_name_their_source(tmp_path):
    """A second params file that sets one key, flat dotted keys as launch_ros writes them,
    and -p: each overrides its key only; an error names the layer that set the bad value."""
    one = tmp_path / "one.yaml"
    one.write_text("/**:\n  ros__parameters:\n    graph.cpu_index: -1\n    graph.realtime: true\n")
    argv = ["--ros-args", "--params-file", str(one), "-p", "graph.qos_depth:=10"]
    g = load_block(argv, "plant_node", Block("graph", PlantGraphParams))
    assert g == dataclasses.replace(_graph("plant_node"), cpu_index=-1, realtime=True, qos_depth=10)
    with pytest.raises(ConfigError, match=r"^-p: graph.qos_depth: 0 out of range"):
        load_block(argv + ["-p", "graph.qos_depth:=0"], "plant_node", Block("graph", PlantGraphParams))
    layers = Layers.of([GRAPH_YAML, one], "/car1/plant_node", {"graph.qos_depth": 3})
    assert layers.source_of("graph.realtime") == str(one) and layers.source_of("graph.qos_depth") == "-p"
    assert layers.source_of("graph.finish_timeout_s") == GRAPH_YAML      # /**/plant_node of the shipped file


def _node_params(argv, name="tcu_node"):
    """The TCU's parameters declared as the node declares them (run parameters, TcuParams, graph)."""
    import rclpy

    from clutch_ros.node_common import declare_node_params, declare_run_params
    from clutch_ros.tcu_node import BLOCKS

    rclpy.init(args=argv)
    node = rclpy.create_node(name)
    try:
        params, run = declare_run_params(node, name, argv)
        _, _, (_, g) = declare_node_params(params, run, name, BLOCKS)
        return node, (g,)
    except Exception:
        node.destroy_node()
        rclpy.try_shutdown()
        raise


def test_node_declares_every_schema_leaf_with_its_shipped_default_unit_range_and_read_only():
    import rclpy
    from rclpy.parameter import Parameter

    node, (g,) = _node_params(["--ros-args"])           # no params file: the shipped defaults
    try:
        assert g == _graph("tcu_node")
        d = node.describe_parameter("graph.stale_measurement_periods")
        assert d.read_only and d.description.startswith("[periods] ") and "control periods" in d.description
        assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (1, 5)
        d = node.describe_parameter("model.conservative_facing_temp_k")
        assert d.description.startswith("[K] ") and d.floating_point_range[0].to_value == 900.0
        assert node.get_parameter("graph.controller").type_ == Parameter.Type.STRING
        assert node.get_parameter("graph.lockstep_timeout_s").type_ == Parameter.Type.DOUBLE
        res = node.set_parameters([Parameter("graph.qos_depth", value=5)])[0]
        assert not res.successful and "read-only" in res.reason
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_node_refuses_an_out_of_range_override_and_an_unknown_key_but_accepts_use_sim_time(tmp_path):
    import rclpy

    with pytest.raises(ConfigError, match=r"^-p: graph.stale_measurement_periods: 9 out of range"):
        _node_params(["--ros-args", "-p", "graph.stale_measurement_periods:=9"])
    odd = tmp_path / "odd.yaml"
    odd.write_text("/**/tcu_node:\n  ros__parameters:\n    grpah: {qos_depth: 3}\n")
    with pytest.raises(ConfigError, match=f"^{odd}: grpah.qos_depth: unknown key"):
        _node_params(["--ros-args", "--params-file", str(odd)])
    node, (g,) = _node_params(["--ros-args", "-r", "__ns:=/car1", "-p", "use_sim_time:=true",
                               "-p", "graph.qos_depth:=7"])
    try:
        assert g.qos_depth == 7 and node.get_parameter("use_sim_time").value is True
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


@pytest.mark.parametrize("ns, expected, endpoints, matched, missing", [
    ("/", ["tcu_node", "thermal_node"], [("/", "tcu_node"), ("/", "thermal_node")], 2, []),
    # a foreign reader (ros2 topic hz) is no peer: the observer is still missing
    ("/", ["tcu_node", "thermal_node"], [("/", "tcu_node"), ("/", "_ros2cli_123")], 2, ["/thermal_node"]),
    # every peer discovered, one endpoint not DDS-matched yet
    ("/", ["tcu_node"], [("/", "tcu_node"), ("/", "_ros2cli_123")], 1, ["1/2 matched"]),
    # peers are named relative to the node's own namespace (or absolute)
    ("/car1", ["tcu_node"], [("/", "tcu_node")], 1, ["/car1/tcu_node"]),
    ("/car1", ["tcu_node", "/other/rec"], [("/car1", "tcu_node"), ("/other", "rec")], 2, []),
])
def test_the_start_gate_waits_for_the_named_peers_matched_not_for_a_count(ns, expected, endpoints, matched, missing):
    from clutch_ros.node_common import missing_peers
    assert missing_peers(expected, ns, endpoints, matched) == missing


def test_clutch_run_adds_its_recorder_to_the_plants_named_measurement_readers():
    from clutch_ros.graph_run import RECORDER_NODE, node_commands

    sc = load_scenario("launch1")
    args = node_commands("launch1", sc, 1, realtime=False, controller=None)["plant_node"]
    g = load_block(["--ros-args", *args], "plant_node", Block("graph", PlantGraphParams))
    assert g.measurement_readers == (*_graph("plant_node").measurement_readers, RECORDER_NODE)


def test_load_block_reads_the_params_files_then_the_p_overrides_like_the_node():
    from clutch_ros.graph_params import PlantGraphParams
    from clutch_ros.params import load_block

    block = Block("graph", PlantGraphParams)
    argv = ["--ros-args", "--params-file", GRAPH_YAML]
    assert load_block(argv, "plant_node", block) == _graph("plant_node")
    g = load_block(argv + ["-p", "graph.cpu_index:=1", "-p", "graph.realtime:=true", "-p", "scenario:=launch1",
                           "-p", "graph.cpu_index:=-1"], "plant_node", block)
    assert g == dataclasses.replace(_graph("plant_node"), cpu_index=-1, realtime=True)    # the last -p wins
    with pytest.raises(ConfigError, match=r"graph.cpu_index: 2000 out of range"):
        load_block(argv + ["-p", "graph.cpu_index:=2000"], "plant_node", block)


def test_clutch_runs_recorder_follows_the_plants_cpu_index_with_the_param_override():
    from clutch_ros.graph_run import _recorder_cpu_index, node_commands

    sc = load_scenario("launch1")

    def cpu(extra):
        return _recorder_cpu_index(node_commands("launch1", sc, 1, realtime=False, controller=None,
                                                 extra={"plant_node": extra})["plant_node"])
    assert cpu([]) == _graph("plant_node").cpu_index
    assert cpu(["graph.cpu_index:=1"]) == 1
    assert cpu(["graph.cpu_index:=many"]) == -1         # refused by the plant itself: no pinning here


# -- cores ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def launch1():
    sc = load_scenario("launch1")
    return sc, scenario_plant_params(sc)


def test_inprocess_lockstep_reproduces_the_batch_simulator_with_a_perfect_observer(launch1):
    """With the truth model as 'observer' input the protocol is the simulator's loop exactly.

    The only difference left is the TCU's clock (exact k*dt stamps instead of the plant's
    accumulated float time): reference: clutch_sim.simulator.simulate, tolerance 1e-9 rel.
    """
    from clutch_plant.lumped_thermal import LumpedThermalModel
    from clutch_sim.simulator import simulate
    from clutch_tcu.baseline import BaselineController

    sc, pp = launch1
    sc = dataclasses.replace(sc, cycle_s=4.0)
    tc = pp.sim.control_period_s
    ref = simulate(sc, pp, BaselineController(sc, pp, load_tcu_params()), LumpedThermalModel(pp, tc), 2, temps="truth")
    plant = loop.ClosedLoop(sc, pp, LumpedThermalModel(pp, tc), 2)
    ctrl = BaselineController(sc, pp, load_tcu_params())
    tcu = TcuCore(ctrl, sc, pp, _graph("tcu_node"), 2, conservative_temps(load_tcu_params()))
    rows = []
    while not plant.done:
        k = plant.k
        cmd = tcu.step(k, plant.measure(), plant.temps)     # truth temperatures, as simulate()
        from clutch_core.interface import PlantCommand
        plant.advance(PlantCommand(cmd.actuator_pos_cmd_m, cmd.engine_torque_cmd_nm, cmd.gear_cmd))
        s = plant.complete()
        rows.append((s.out.omega_engine_rad_s, s.out.clutch_torque_nm, s.heat_power_w, s.thermal.interface_mean_k,
                     s.engagement))
    got = np.array(rows)
    assert got.shape[0] == ref.series["t_s"].size == 800
    np.testing.assert_allclose(got[:, 0], ref.series["omega_engine_rad_s"], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got[:, 1], ref.series["clutch_torque_nm"], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(got[:, 2], ref.series["heat_power_w"], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(got[:, 3], ref.series["interface_mean_k"], rtol=1e-12, atol=1e-9)
    assert np.array_equal(got[:, 4].astype(int), ref.series["engagement"])


def test_observer_bridges_lost_commands_with_the_last_torque_and_slip_held(launch1):
    from clutch_thermal import make_model

    _, pp = launch1
    a = loop.ThermalObserver(make_model("rom", facing_radii(pp)), pp)
    b = loop.ThermalObserver(make_model("rom", facing_radii(pp)), pp)
    seq = [(100.0 + 10 * k, 50.0 - k) for k in range(20)]
    for k, (t, w) in enumerate(seq):
        a.on_command(k, t, w)
    # b loses commands 5..7: they are bridged with command 4 held
    for k, (t, w) in enumerate(seq):
        if 5 <= k <= 7:
            continue
        b.on_command(k, t, w)
    held = [(seq[4] if 5 <= k <= 7 else seq[k]) for k in range(20)]
    c = loop.ThermalObserver(make_model("rom", facing_radii(pp)), pp)
    for k, (t, w) in enumerate(held):
        c.on_command(k, t, w)
    assert b.n_gap_steps == 3
    assert b.state == c.state
    assert b.state != a.state          # the bridge is an approximation, not the lost data
    assert b.on_command(3, 1.0, 1.0) is None      # old/duplicate commands are ignored
    q = a.heat_flux_w_m2(-120.0, 40.0)
    assert q == pytest.approx(120.0 * 40.0 / (pp.clutch.n_pairs * pp.clutch.area_m2), rel=1e-12)


def test_tcu_core_falls_back_to_conservative_friction_and_has_a_safe_state(launch1):
    from clutch_tcu.mmpc import MmpcController

    sc, pp = launch1
    g = _graph("tcu_node")
    ctrl = MmpcController(sc, pp, load_tcu_params())
    tcu = TcuCore(ctrl, sc, pp, g, 1, conservative_temps(load_tcu_params()))
    meas = TcuMeasurement(0.0, 84.0, 0.0, 0.0, 10.0, 1)
    tcu.step(0, meas, ClutchTemps(300.0, 300.0))
    assert not tcu.fallback and ctrl.temperature_model == "estimate"
    tcu.step(1, dataclasses.replace(meas, t_s=0.01), None)
    assert tcu.fallback and ctrl.temperature_model == "conservative"
    assert "conservative friction" in tcu.status().message and tcu.status().level == "warn"
    tcu.step(2, dataclasses.replace(meas, t_s=0.02), ClutchTemps(300.0, 300.0))
    assert not tcu.fallback and ctrl.temperature_model == "estimate"
    cmd = tcu.safe_command(meas, 1)
    assert cmd.mode == "safe" and cmd.actuator_pos_cmd_m == 0.0
    st = tcu.status(3)
    assert st.level == "error" and "3 control periods" in st.message


def test_command_drop_injection_is_seeded_and_near_the_fraction(launch1):
    sc, pp = launch1
    g = dataclasses.replace(_graph("tcu_node"), drop_command_fraction=0.1, drop_seed=7)
    runs = []
    for _ in range(2):
        t = TcuCore(object(), sc, pp, g, 1, conservative_temps(load_tcu_params()))
        runs.append([t.drop_this_command() for _ in range(5000)])
    assert runs[0] == runs[1]
    assert 0.08 < np.mean(runs[0]) < 0.12     # binomial(5000, 0.1): 4.2 sigma band


# -- launcher ------------------------------------------------------------------------------

def test_parallel_runs_get_different_private_domains_and_localhost_discovery():
    a = allocate_domain()
    b = allocate_domain()
    try:
        assert a.domain_id != b.domain_id
        assert 101 <= a.domain_id <= 232 and 101 <= b.domain_id <= 232
        env = node_env(a.domain_id, {"PATH": "/bin"})
        assert env["ROS_DOMAIN_ID"] == str(a.domain_id)
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        assert env["ROS_LOG_DIR"]
    finally:
        a.release()
        b.release()
    c = allocate_domain()
    c.release()


def test_stamps_are_exact_integer_multiples_of_the_control_period(launch1):
    _, pp = launch1
    dt_ns = cores.period_ns(pp.sim.control_period_s)
    assert dt_ns == 10_000_000
    assert all((k * dt_ns) * 1e-9 == pytest.approx(k * 0.01, abs=1e-12) for k in range(0, 10000, 997))
    assert topics.TOPIC_TYPES[topics.CLOCK] == "rosgraph_msgs/msg/Clock"
    assert all(t == topics.CLOCK or not t.startswith("/") for t in topics.TOPIC_TYPES)


# -- scheduling of the DDS timer threads ----------------------------------------------------

@pytest.mark.skipif(not (hasattr(os, "SCHED_BATCH") and os.path.isdir("/proc/self/task")), reason="Linux only")
def test_batch_dds_threads_sets_sched_batch_on_the_named_threads_only():
    import ctypes
    import threading

    from clutch_ros.node_common import batch_dds_threads

    libc = ctypes.CDLL(None)
    ready, done = threading.Event(), threading.Event()
    tids = {}

    def worker(name: bytes):
        libc.prctl(15, ctypes.c_char_p(name), 0, 0, 0)        # PR_SET_NAME: the thread's comm
        tids[name] = threading.get_native_id()
        if len(tids) == 2:
            ready.set()
        done.wait(10.0)

    threads = [threading.Thread(target=worker, args=(n,)) for n in (b"dds.ev.test", b"other.thread")]
    for t in threads:
        t.start()
    try:
        assert ready.wait(10.0)
        assert batch_dds_threads(("dds.ev.test",)) == 1
        assert os.sched_getscheduler(tids[b"dds.ev.test"]) == os.SCHED_BATCH
        assert os.sched_getscheduler(tids[b"other.thread"]) == os.SCHED_OTHER
        assert os.sched_getscheduler(threading.get_native_id()) == os.SCHED_OTHER
    finally:
        done.set()
        for t in threads:
            t.join()


def test_steptrace_critical_path_pairs_the_events_of_one_step(tmp_path):
    """CLUTCH_NODE_TRACE files -> segments: an event of step k is paired with the other
    event of step k (or k+1), wall from monotonic stamps, CPU from the thread clock."""
    import json

    from clutch_ros.steptrace import critical_path

    plant, tcu = [], []
    for k in range(300):
        t0 = k * 1_000_000                                   # a step every 1 ms
        plant += [("p_adv", k, t0, 0), ("p_meas", k, t0 + 20_000, k * 300_000)]
        tcu += [("t_meas", k, t0 + 100_000, 0), ("t_c0", k, t0 + 110_000, k * 700_000),
                ("t_c1", k, t0 + 610_000, k * 700_000 + 480_000)]
        plant.append(("p_cmd", k, t0 + 700_000, 0))
    (tmp_path / "plant_node.json").write_text(json.dumps(plant))
    (tmp_path / "tcu_node.json").write_text(json.dumps(tcu))
    seg = {label: p50 for label, p50, _, _ in critical_path(tmp_path)}
    assert seg["step period (measurement k -> k+1)"] == pytest.approx(1000.0)
    assert seg["hop: plant mechanics done -> TCU has measurement"] == pytest.approx(100.0)
    assert seg["TCU: controller step"] == pytest.approx(500.0)
    assert seg["hop: controller done -> plant has command"] == pytest.approx(90.0)
    assert seg["CPU TCU: controller step"] == pytest.approx(480.0)
    assert seg["CPU TCU thread per step"] == pytest.approx(700.0)
    assert "observer: command k -> estimate k+1 out" not in seg      # no observer file


def test_pin_process_pins_every_thread_to_one_allowed_cpu_and_can_be_undone():
    """graph.cpu_index: index into the CPUs the process may use (modulo their number); every
    thread, existing and later, gets the mask; set_process_affinity restores it; -1 is a no-op.
    Runs in a child process so the test session keeps its CPUs."""
    import subprocess
    import sys
    code = r"""
import os, threading, json
from clutch_ros.node_common import pin_process, set_process_affinity
allowed = sorted(os.sched_getaffinity(0))
ev = threading.Event(); t = threading.Thread(target=ev.wait, args=(10,)); t.start()
out = {"allowed": allowed, "noop": pin_process(-1), "mask_after_noop": sorted(os.sched_getaffinity(0))}
cpu = pin_process(len(allowed) + 1)           # modulo the allowed count
out["cpu"] = cpu
out["threads"] = [sorted(os.sched_getaffinity(int(tid))) for tid in os.listdir("/proc/self/task")]
later = []
t2 = threading.Thread(target=lambda: later.append(sorted(os.sched_getaffinity(0)))); t2.start(); t2.join()
out["later"] = later[0]
set_process_affinity(set(allowed))
out["restored"] = [sorted(os.sched_getaffinity(int(tid))) for tid in os.listdir("/proc/self/task")]
ev.set(); t.join()
print(json.dumps(out))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    import json
    out = json.loads(r.stdout.strip().splitlines()[-1])
    allowed = out["allowed"]
    assert out["noop"] is None and out["mask_after_noop"] == allowed
    if len(allowed) < 2:
        assert out["cpu"] is None                 # one CPU: nothing to split
        return
    assert out["cpu"] == allowed[(len(allowed) + 1) % len(allowed)]
    assert len(out["threads"]) >= 2 and all(m == [out["cpu"]] for m in out["threads"])
    assert out["later"] == [out["cpu"]]           # threads started afterwards inherit it
    assert all(m == allowed for m in out["restored"])


def test_launch_file_compiles_and_names_only_shipped_config_files():
    """launch_ros is not on PyPI, so the launch file cannot run here: at least it must parse,
    and every config file it names must exist (and be installed: setup.py globs config/*)."""
    import ast
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    src = (root / "launch" / "clutch_graph.launch.py").read_text()
    tree = ast.parse(src)
    names = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
             and n.value.endswith((".yaml", ".xml"))}
    assert {"plant.yaml", "tcu.yaml", "thermal.yaml", "graph.yaml", "fastdds_profiles.xml"} <= names
    assert all((root / "config" / n).is_file() for n in names), names
    setup = (root / "setup.py").read_text()
    assert 'glob("config/*.yaml")' in setup and 'glob("config/*.xml")' in setup


def test_diagnostics_encoded_directly_decode_as_rclpys_and_have_zero_padding():
    """``msgs.diagnostics_cdr`` (what the nodes publish) decodes to the same DiagnosticArray as
    the message object, has its length, and differs from rclpy's serialization only in
    padding bytes, which are zero here (rmw leaves its buffer's old bytes there, so two runs
    with the same diagnostics gave different bag bytes)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message, serialize_message

    from clutch_ros import msgs as M
    for level, values in (("ok", {"step": 12, "x": 1.5}), ("warn", {}), ("error", {"flag": True, "k" * 5: "v" * 7})):
        obj = M.diagnostics_msg(120_000_000, "thermal_node", level, "estimating", values)
        raw = M.diagnostics_cdr(120_000_000, "thermal_node", level, "estimating", values)
        assert deserialize_message(raw, DiagnosticArray) == obj
        ref = serialize_message(obj)
        assert len(ref) == len(raw)
        assert all(raw[i] == 0 for i in range(len(raw)) if raw[i] != ref[i])
