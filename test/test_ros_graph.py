"""The node graph over DDS (real processes): closed loop, determinism, agreement with
``clutch simulate``, signals, bad parameters and ``ros2 run``-style start-up.

Each graph run has its own ROS_DOMAIN_ID (``clutch_ros.launcher``).  Runs are one
engagement of launch1 (845 control periods): the point here is the mechanics; the
five-engagement runs are the shipped bags (``bags/``) and ``bench/bench_graph.py``.
"""

import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import ros_graph_runs as G
from clutch_tcu.tcu_params import load_tcu_params
from clutch_sim.factory import make_thermal
from clutch_plant.params import facing_radii

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def run1(graph_runs):
    res, bag = graph_runs("closed_loop_a")
    assert res["completed"], G.log_tail(res)
    return res, bag


@pytest.fixture(scope="module")
def series1(run1):
    from clutch_analysis.bag import read_bag
    return read_bag(run1[1])


@pytest.fixture(scope="module")
def scenario():
    from clutch_plant.scenario import load_scenario, scenario_plant_params
    sc = load_scenario("launch1")
    return sc, scenario_plant_params(sc)


def test_every_control_period_is_recorded_on_every_topic(run1, series1):
    from clutch_core import topics as T

    n = 845
    c = series1.counts
    for t in (T.MEASUREMENTS, T.COMMANDS, T.TRUTH_DRIVELINE, T.TRUTH_CLUTCH_STATE):
        assert c[t] == n, t
    assert c[T.CLOCK] == len(range(0, n, 10)) + 1               # t_0, t_10 .. t_840 and t_n (clock_every_steps)
    assert c[T.OBSERVER_ESTIMATE] == n + 1                      # estimate 0 .. n
    for t in T.temp_topics("truth"):                             # t_10 .. t_840 and t_n (radial_every_steps)
        assert c[t] == n // 10 + 1, t
    for t in T.temp_topics("observer"):                          # t_0, t_10 .. t_840 and t_n
        assert c[t] == len(range(0, n, 10)) + 1, t
    assert c[T.PARAMETERS] == 1
    assert np.all(np.diff(series1.series["t_s"]) > 0)
    assert np.all(series1.series["command_received"])
    assert np.nanmax(series1.series["missed_deadlines"]) == 0


def test_closed_loop_through_the_graph_meets_the_mmpc_criteria(series1, scenario):
    """Issue #4 targets through the graph (as test_mpc_controller.py in-process): lock-up
    within 10 % of the scenario's slip time, engine never below idle, bearing command within
    the stroke and its rate limit, lock-up jerk below the baseline controller's."""
    from clutch_sim.simulator import simulate
    from clutch_tcu.baseline import BaselineController
    from clutch_analysis.metrics import engagement_metrics

    sc, pp = scenario
    s = series1.series
    m = engagement_metrics(s)[0]
    target = sc.launch.lock_s - sc.launch.clutch_ref_start_s
    assert math.isfinite(m["slip_time_s"]) and abs(m["slip_time_s"] - target) <= 0.10 * target
    assert m["lockups"] == 1
    assert s["omega_engine_rad_s"].min() >= pp.engine.idle_speed_rad_s - 1e-9
    y = s["actuator_pos_cmd_m"]
    assert y.min() >= 0.0 and y.max() <= pp.actuator.stroke_m
    assert np.max(np.abs(np.diff(y))) <= pp.actuator.rate_max_m_s * pp.sim.control_period_s * (1 + 1e-9)
    base = simulate(sc, pp, BaselineController(sc, pp, load_tcu_params()), make_thermal("full", pp)[0], 1)
    assert m["lockup_jerk_m_s3"] < engagement_metrics(base.series)[0]["lockup_jerk_m_s3"]


def test_graph_run_reproduces_the_inprocess_lockstep_bit_for_bit(series1, scenario):
    """The DDS graph is the lockstep protocol of clutch_sim.cores.run_inprocess: same
    floats (float64 on the wire); temperatures pass degC on the wire (1e-9 K)."""
    from clutch_thermal import make_model
    from clutch_tcu.mmpc import MmpcController
    from clutch_sim import cores
    from clutch_core.config import load_section
    from clutch_ros.graph_params import TcuGraphParams

    sc, pp = scenario
    g = load_section(G.REPO / "config" / "graph.yaml", "tcu_node", TcuGraphParams, key="graph")
    recs = cores.run_inprocess(sc, pp, MmpcController(sc, pp, load_tcu_params()), make_thermal("full", pp)[0],
                               make_model("rom", facing_radii(pp)), g, 1)
    s = series1.series
    assert len(recs) == s["t_s"].size
    ours = {
        "omega_engine_rad_s": [r.sample.out.omega_engine_rad_s for r in recs],
        "clutch_torque_nm": [r.sample.out.clutch_torque_nm for r in recs],
        "heat_power_w": [r.sample.heat_power_w for r in recs],
        "actuator_pos_cmd_m": [r.cmd.actuator_pos_cmd_m for r in recs],
        "engine_torque_cmd_nm": [r.cmd.engine_torque_cmd_nm for r in recs],
        "clutch_torque_est_nm": [r.cmd.clutch_torque_est_nm for r in recs],
    }
    for k, v in ours.items():
        assert np.array_equal(np.asarray(v), s[k]), k
    np.testing.assert_allclose([r.sample.thermal.interface_mean_k for r in recs], s["interface_mean_k"], atol=1e-9, rtol=0)
    est_next = [r.estimate.interface_mean_k for r in recs[1:]]           # estimate k+1 = the one command k+1 used
    np.testing.assert_allclose(est_next, s["est_interface_mean_k"][:-1], atol=1e-9, rtol=0)


def test_graph_run_agrees_with_clutch_simulate_within_tolerances(series1, scenario):
    """Same manoeuvre, same controller, same FE truth; differences come only from the TCU
    seeing the observer's temperature instead of the truth (and exact k*dt clock stamps).
    Tolerances: speeds 1 rad/s (0.3 % of the 293 rad/s plateau), clutch torque 5 N m
    (2.5 % of the ~200 N m slip torque), interface temperature 0.5 K (2 % of the ~33 K rise),
    energy 1 %, slip time 2 control periods."""
    from clutch_sim.simulator import simulate
    from clutch_tcu.mmpc import MmpcController

    sc, pp = scenario
    ref = simulate(sc, pp, MmpcController(sc, pp, load_tcu_params()), make_thermal("full", pp)[0], 1)
    s, r = series1.series, ref.series
    assert s["t_s"].size == r["t_s"].size
    np.testing.assert_allclose(s["t_s"], r["t_s"], atol=1e-9)
    for key, tol in (("omega_engine_rad_s", 1.0), ("omega_clutch_rad_s", 1.0), ("clutch_torque_nm", 5.0),
                     ("interface_mean_k", 0.5), ("cushion_mean_k", 0.5)):
        err = np.max(np.abs(s[key] - r[key]))
        assert err <= tol, f"{key}: max |graph - simulate| = {err:.3g} > {tol}"
    from clutch_analysis.metrics import engagement_metrics
    mg, ms = engagement_metrics(s)[0], engagement_metrics(ref.series)[0]
    assert abs(mg["energy_j"] - ms["energy_j"]) <= 0.01 * ms["energy_j"]
    assert abs(mg["slip_time_s"] - ms["slip_time_s"]) <= 2 * pp.sim.control_period_s + 1e-9


def test_two_sim_time_runs_give_identical_message_data(run1, graph_runs):
    res2, bag2 = graph_runs("closed_loop_b")
    assert res2["completed"], G.log_tail(res2)
    a, b = G.raw_by_topic(run1[1]), G.raw_by_topic(bag2)
    assert set(a) == set(b)
    for topic in sorted(a):
        if topic == "timing":          # wall-clock figures: the one topic meant to differ
            continue
        if topic == "diagnostics":     # three publishers: their interleaving is the transport's
            assert sorted(a[topic]) == sorted(b[topic]), "diagnostics differ between two sim-time runs"
            continue
        assert a[topic] == b[topic], f"{topic}: messages differ between two sim-time runs"
    assert a["timing"] != b["timing"]  # (proves the comparison compares something that can differ)


@pytest.fixture(scope="module")
def realtime_stamped(graph_runs):
    """A real-time run with a foreign subscriber (``ros_stamp_probe.py``, its own process)
    noting receive time minus header stamp on ``measurements`` and ``commands``."""
    import json

    state = {}

    def on_progress(sim_s, ctl):  # noqa: ARG001
        if "proc" not in state:         # before the first step: the probe matches meanwhile
            state["proc"] = subprocess.Popen([sys.executable, str(G.REPO / "test" / "ros_stamp_probe.py"), "60"],
                                             env=G.env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                             text=True)

    res, bag = graph_runs("realtime_stamps", realtime=True, on_progress=on_progress)
    out = state["proc"].communicate(timeout=90)[0]
    assert res["completed"], G.log_tail(res) + out
    line = [ln for ln in out.splitlines() if ln.startswith("{")]
    assert line, out
    return res, bag, json.loads(line[-1])


def test_realtime_stamps_are_ros_time_within_50ms_of_receipt(realtime_stamped):
    """Real time stamps from the plant's node clock (ROS time): measurement ``k`` at its step's
    deadline ``t0 + k dt``, command ``k`` with measurement ``k``'s stamp.  At a foreign subscriber
    (``time.time_ns()`` on arrival) and in the bag (log time = the recorder's receive time) every
    one arrived after its stamp, the bulk within 50 ms of it; no ``/clock``."""
    from clutch_analysis.bag import cdr_stamp_ns, raw_messages, read_bag, stamp_epoch_ns

    res, bag, probe = realtime_stamped
    assert res["messages"].get("/clock", 0) == 0
    t0 = stamp_epoch_ns(read_bag(bag).parameters)
    assert abs(t0 * 1e-9 - time.time()) < 3600.0           # ROS (system) time, not k*dt from zero
    lag = {"measurements": [], "commands": []}
    stamps = {"measurements": [], "commands": []}
    for topic, _typ, log_ns, raw in raw_messages(bag):
        if topic in lag:
            stamps[topic].append(cdr_stamp_ns(raw))
            lag[topic].append((log_ns - stamps[topic][-1]) * 1e-6)
    dt_ns = 10_000_000
    for topic in lag:
        st = np.array(stamps[topic])
        assert st.size == 845 and np.all(np.diff(st) == dt_ns) and st[0] == t0, topic   # t0 + k dt, k = 0..844
        for where, d in (("bag", np.array(lag[topic])), ("probe", np.array(probe[topic]))):
            print(f"{topic} receive - stamp at the {where} [ms]: min {d.min():.2f} p50 {np.median(d):.2f} "
                  f"p99 {np.percentile(d, 99):.2f} max {d.max():.2f} (n {d.size})")
            assert d.size >= 500, (topic, where)
            assert d.min() >= -1.0, (topic, where)         # never before its stamp (same host clock)
            # within 50 ms: the stamp is the step's nominal deadline, so a plant that is late
            # (a loaded machine: its lateness is in `timing`) adds its lateness to the tail
            assert np.median(d) < 50.0 and np.mean(d < 50.0) >= 0.9, (topic, where)


def test_realtime_bag_analysis_counts_time_from_the_runs_t0(realtime_stamped):
    """``clutch analyze`` on a real-time bag (stamps ~1.8e9 s): the series and the figures
    count from t0 and are the nominal ones (docs/ros.md: slip 3.47 s)."""
    from clutch_analysis.bag import analyze_bag, read_bag

    _, bag, _ = realtime_stamped
    s = read_bag(bag).series
    assert s["t_s"][0] == pytest.approx(0.01, abs=1e-9) and s["t_s"][-1] == pytest.approx(8.45, abs=1e-9)
    rep = analyze_bag(bag)
    e = rep["engagements"][0]
    print("real-time launch1 (ROS-time stamps):", e)
    assert rep["simulated_s"] == pytest.approx(8.45, abs=1e-9) and rep["steps"] == 845
    assert abs(e["slip_time_s"] - 3.47) <= 0.03, e
    assert e["tracking_rms_rad_s"] < 0.6, e
    assert e["observer_error_max_k"] < 1.0, e
    assert all(0.0 <= f["t_s"] <= 9.0 for f in rep["faults"]), rep["faults"]


def _start_clutch_run(bag, *extra):
    return subprocess.Popen([sys.executable, "-m", "clutch_cli.main", "run", "launch1", "-n", "1", "--bag", str(bag),
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=G.env(),
                            cwd=str(G.REPO))


@pytest.mark.parametrize("sig, extra", [(signal.SIGINT, ()), (signal.SIGTERM, ("--ros2-run",))],
                         ids=["sigint", "sigterm-ros2-run-executables"])
def test_signal_during_clutch_run_leaves_a_bag_with_every_message_up_to_the_stop(sig, extra, tmp_path):
    from clutch_analysis.bag import read_bag
    from clutch_core import topics as T

    bag = tmp_path / "bag"
    p = _start_clutch_run(bag, *extra)
    lines = []
    deadline = time.monotonic() + 240
    for line in p.stderr:                      # non-tty progress: a line past 0/25/50/75/100 %
        lines.append(line)
        m = re.search(r"\(\s*(\d+) %", line)
        if m and 25 <= int(m.group(1)) < 75:   # the first line past 25 % (a fast run prints 26 %)
            break
        assert time.monotonic() < deadline, "".join(lines)
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    err = "".join(lines) + err
    assert p.returncode == 128 + int(sig), err
    assert f"stopped by {signal.Signals(sig).name}" in err
    data = read_bag(bag)                       # opens: metadata.yaml and MCAP summary written
    c = data.counts
    n_meas = c[T.MEASUREMENTS]
    assert 0 < n_meas < 845
    s = data.series
    # contiguous: every truth sample 1..n, every command 0..n-1 in the bag, nothing after
    assert np.array_equal(np.round(s["t_s"] / 0.01).astype(int), np.arange(1, s["t_s"].size + 1))
    assert np.all(s["command_received"]), (c, s["t_s"][:3], np.nonzero(s["command_received"])[0][:5])
    assert c[T.COMMANDS] >= s["t_s"].size and c[T.COMMANDS] <= n_meas
    # measurement k+1 goes out just before truth sample k+1: the stop can fall between them
    assert n_meas - c[T.TRUTH_DRIVELINE] in (1, 2)


def test_existing_bag_directory_is_refused_with_one_line_and_left_alone(tmp_path):
    d = tmp_path
    (d / "bag").mkdir()
    (d / "bag" / "keep.txt").write_text("mine")
    r = G.clutch("run", "launch1", "--bag", str(d / "bag"), timeout=120)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "exists already" in r.stderr and str(d / "bag") in r.stderr
    assert os.listdir(d / "bag") == ["keep.txt"]


def _bad_graph_yaml(tmp, node, field, value):
    import yaml

    from clutch_core.config import read_yaml
    doc = read_yaml(G.REPO / "config" / "graph.yaml")
    doc[f"/**/{node}"]["ros__parameters"]["graph"][field] = value
    p = tmp / "graph.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.mark.parametrize("case", ["out_of_range", "wrong_type", "missing_file"])
def test_bad_parameters_make_a_node_refuse_to_start_with_one_line(case, tmp_path):
    d = tmp_path
    if case == "out_of_range":
        f, field = _bad_graph_yaml(d, "plant_node", "qos_depth", 0), "graph.qos_depth"
    elif case == "wrong_type":
        f, field = _bad_graph_yaml(d, "plant_node", "lockstep_timeout_s", "soon"), "graph.lockstep_timeout_s"
    else:
        f, field = d / "no_such.yaml", "file not found"
    cmd = [sys.executable, "-m", "clutch_ros.plant_node", "--ros-args",
           "--params-file", str(G.REPO / "config" / "plant.yaml"), "--params-file", str(f),
           "-p", "scenario:=launch1", "-p", "engagements:=1"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=G.env())
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(f) in lines[0] and field in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_clutch_run_reports_a_node_refusing_its_parameters_with_one_line(tmp_path):
    d = tmp_path
    r = G.clutch("run", "launch1", "-n", "1", "--bag", str(d / "bag"), "--no-progress",
                 "--param", "tcu_node:graph.stale_measurement_periods:=9", timeout=180)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "graph.stale_measurement_periods" in lines[0] and "tcu_node" in lines[0], r.stderr


def test_ros2_run_style_lookup_finds_the_package_and_runs_the_installed_node():
    """With AMENT_PREFIX_PATH=<venv>, ament_index finds clutch_tcu and the executables that
    `ros2 run clutch_tcu <node>` starts (<prefix>/lib/clutch_tcu/<node>, installed by
    `pip install .` through data_files) run the node: here it refuses an unknown scenario."""
    env = G.env()
    env["AMENT_PREFIX_PATH"] = sys.prefix
    code = "from ament_index_python.packages import get_package_prefix as g; print(g('clutch_tcu'))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    prefix = Path(r.stdout.strip())
    assert prefix.resolve() == Path(sys.prefix).resolve()
    for exe in ("plant_node", "tcu_node", "thermal_node"):
        path = prefix / "lib" / "clutch_tcu" / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{path} missing: run pip install . (scripts/test.sh does)"
    r = subprocess.run([str(prefix / "lib" / "clutch_tcu" / "thermal_node"), "--ros-args",
                        "--params-file", str(G.REPO / "config" / "thermal.yaml"),
                        "--params-file", str(G.REPO / "config" / "graph.yaml"),
                        "-p", "scenario:=no_such_manoeuvre", "-p", "engagements:=1"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no_such_manoeuvre: unknown scenario" in lines[0], r.stderr
