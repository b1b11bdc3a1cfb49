"""HIL-style fault tests on the real node graph (separate processes over DDS).

* plant killed (real-time mode) -> the TCU detects stale measurements within 5 control
  periods, commands the safe state and reports it on ``diagnostics``;
* observer killed, then restarted (lockstep) -> the TCU falls back to conservative
  friction and says so; the restarted observer rejoins and the TCU uses it again;
* 10 % of the command messages dropped (lockstep) -> the manoeuvre completes, no stall.
"""

import numpy as np
import pytest

import ros_graph_runs as G

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SAFE_CODE = 7          # clutch_sim.simulator.MODE_CODES["safe"]


def _diag(data, node):
    return [d for d in data.diagnostics if d[1] == node]


@pytest.fixture(scope="module")
def plant_killed(graph_runs):
    from clutch_analysis.bag import read_bag

    state = {}

    def on_progress(sim_s, ctl):
        if sim_s >= 2.0 and "killed" not in state:
            state["killed"] = sim_s
            ctl.kill("plant_node")

    res, bag = graph_runs("plant_killed", realtime=True, on_progress=on_progress, grace_s=1.0)
    assert "killed" in state, G.log_tail(res)
    return res, read_bag(bag), bag


def test_plant_killed_tcu_detects_stale_data_within_5_periods_and_goes_safe(plant_killed):
    from clutch_analysis.bag import cdr_stamp_ns, raw_messages, stamp_epoch_ns
    from rosbags.typesys import Stores, get_typestore

    res, data, bag = plant_killed
    assert not res["completed"]
    dt_ns = data.control_period_ns
    # the plant's last truth sample ~ last measurement (t_s counts from the run's t0: real-time
    # stamps are ROS time t0 + k dt)
    last_meas_ns = round(data.series["t_s"][-1] * 1e9) + stamp_epoch_ns(data.parameters)
    store = get_typestore(Stores.ROS2_JAZZY)
    safe, meas = [], []
    for topic, typ, _log_t, raw in raw_messages(bag):       # sample times: the header stamps
        if topic == "commands":
            m = store.deserialize_cdr(raw, typ)
            if m.position[list(m.name).index("mode")] == SAFE_CODE:
                safe.append(cdr_stamp_ns(raw))
        elif topic == "measurements":
            meas.append(cdr_stamp_ns(raw))
    # (a real-time run on a loaded machine may also go safe earlier, when the plant stalls for
    # 3 periods: that is the same detection; here we look at the reaction to the kill)
    t_last = meas[-1]
    assert last_meas_ns >= t_last
    errors = [d for d in _diag(data, "tcu_node") if d[2] == 2 and d[0] > t_last]
    assert errors, "no ERROR from tcu_node on diagnostics after the plant died"
    first = errors[0]
    assert "safe state" in first[3] and "measurements stale" in first[3]
    assert int(first[4]["stale_periods"]) <= 5
    assert first[0] - t_last <= 5 * dt_ns
    after = [t for t in safe if t > t_last]
    assert after, "no safe-state command after the plant died"
    assert after[0] - t_last <= 5 * dt_ns


def test_real_time_mode_counts_missed_control_deadlines_and_jitter(plant_killed):
    from clutch_analysis.bag import stamp_epoch_ns

    _, data, _ = plant_killed
    md = data.series["missed_deadlines"]
    assert np.all(np.isfinite(md)) and np.all(np.diff(md) >= 0)
    t = [d for d in data.timing if d[1] == "plant_node"]
    assert t, "no plant timing reports"
    stamp, vals = t[-1][0], t[-1][4]
    # the timing report goes out with the truth sample of the same stamp: the two counts
    # agree there (the plant may miss more deadlines after its last report, before the kill)
    steps = np.round(data.series["t_s"] * 1e9 / data.control_period_ns).astype(int)
    (i,) = np.nonzero(steps == (stamp - stamp_epoch_ns(data.parameters)) // data.control_period_ns)[0]
    assert float(vals["period_jitter_p99_ms"]) >= 0.0 and float(vals["lateness_p99_ms"]) >= 0.0
    assert int(vals["missed_deadlines"]) == int(md[i])


@pytest.fixture(scope="module")
def observer_restarted(graph_runs):
    """Lockstep: the observer is killed at 1.5 s; at 2.5 s simulated time is frozen (plant
    SIGSTOPped) while a new observer process starts, then released once every DDS match the
    new observer needs is in place: it joins on the first command it receives.  (The TCU's
    plant watchdog is raised for the frozen wall time.)"""
    from clutch_analysis.bag import read_bag

    state = {"phase": "running"}
    # the matches a restart needs, each logged when it grows: the observer's estimate writers
    # at the TCU, the TCU's command readers (the observer's among them), and the observer's
    # own view of both (its "observer matched" line)
    tcu_lines = ("observer writers matched", "command readers matched")

    def on_progress(sim_s, ctl):
        if state["phase"] == "running" and sim_s >= 1.5:
            ctl.kill("thermal_node", restart_later=True)
            state.update(phase="dead", killed_at=sim_s)
        elif state["phase"] == "dead" and sim_s >= 2.5:
            ctl.pause("plant_node")
            state["before"] = [ctl.log_count("tcu_node", t) for t in tcu_lines]
            ctl.restart("thermal_node")
            state["phase"] = "restarting"
        elif (state["phase"] == "restarting" and ctl.log_count("thermal_node", "observer matched") >= 2
              and all(ctl.log_count("tcu_node", t) > n for t, n in zip(tcu_lines, state["before"]))):
            ctl.resume("plant_node")          # every match of the new observer is in place
            state["phase"] = "resumed"

    res, bag = graph_runs("observer_restarted", on_progress=on_progress,
                           extra_params={"tcu_node": ["graph.lockstep_watchdog_s:=120"]})
    assert state["phase"] == "resumed" and res["completed"], (state, G.log_tail(res))
    return res, read_bag(bag)


def test_observer_dies_tcu_falls_back_to_conservative_friction_and_says_so(observer_restarted):
    _, data = observer_restarted
    warn = [d for d in _diag(data, "tcu_node") if d[2] == 1]
    assert warn, "tcu_node never reported the lost observer"
    assert "conservative friction" in warn[0][3] and warn[0][4]["observer_fallback"] == "True"
    # it kept controlling (no safe state, a command every period) and the launch locked up
    assert not any(d[2] == 2 for d in _diag(data, "tcu_node"))
    assert np.all(data.series["command_received"])
    from clutch_analysis.metrics import engagement_metrics
    assert np.isfinite(engagement_metrics(data.series)[0]["slip_time_s"])


def test_restarted_observer_rejoins_mid_manoeuvre(observer_restarted):
    _, data = observer_restarted
    joined = [d for d in _diag(data, "thermal_node") if "rejoined" in d[3]]
    assert joined, "no 'observer rejoined' report"
    t_join = joined[0][0]
    n_total = data.series["t_s"].size
    assert 0 < t_join < data.series["t_s"][-1] * 1e9            # mid-manoeuvre
    # the TCU is back on the estimate (OK, not in fallback) after the rejoin
    after = [d for d in _diag(data, "tcu_node") if d[0] > t_join]
    est = data.series["est_interface_mean_k"]
    k_join = int(round(t_join / data.control_period_ns))
    story = (f"rejoined at step {k_join}; TCU after it: "
             + "; ".join(f"{d[4].get('step')}: {d[3][:40]}" for d in after[:6])
             + f"; estimates finite from the join on: {int(np.isfinite(est[k_join:]).sum())}/{est[k_join:].size}")
    assert after and after[-1][2] == 0 and after[-1][4]["observer_fallback"] == "False", story
    assert np.isfinite(est[-1]) and n_total == 845
    assert np.all(np.isfinite(est[k_join:])) and np.isnan(est[k_join - 2])   # the gap, then estimates


def test_ten_percent_of_commands_dropped_the_launch_completes_without_stalling(graph_runs):
    """Every command missing from the bag is accounted for: dropped by the (seeded) fault
    injection, or never computed because the plant had already moved on (superseded); every
    step the plant held the last command is one of those or a command that came late.  The
    accounting is exact, so it holds however slow the machine is (no wall-time bound), and a
    command lost by the graph itself would break it."""
    from clutch_analysis.bag import read_bag
    from clutch_analysis.metrics import engagement_metrics

    res, bag = graph_runs("drops", extra_params={
        "tcu_node": ["graph.drop_command_fraction:=0.1", "graph.lockstep_timeout_s:=0.02"],
        "plant_node": ["graph.lockstep_timeout_s:=0.1"]})   # TCU gives up on the observer first
    assert res["completed"], G.log_tail(res)
    data = read_bag(bag)
    n = 845
    assert data.series["t_s"].size == n
    got = int(np.sum(data.series["command_received"]))
    tcu = _diag(data, "tcu_node")[-1][4]
    plant = [d for d in _diag(data, "plant_node") if "late_commands" in d[4]][-1][4]
    dropped, superseded, late = (int(tcu["commands_dropped"]), int(tcu["commands_superseded"]),
                                 int(plant["late_commands"]))
    assert 0.07 * n < dropped < 0.13 * n              # ~10 % dropped (seeded, binomial n=845)
    assert n - got == dropped + superseded            # nothing else missing from the bag
    md = int(data.series["missed_deadlines"][-1])
    assert md == dropped + superseded + late          # the plant held the last command each time
    assert np.isfinite(engagement_metrics(data.series)[0]["slip_time_s"])
