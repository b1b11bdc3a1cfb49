"""Managed (lifecycle) nodes and QoS by kind, on real node processes driven by a foreign rclpy
node (``test/ros_lifecycle_probe.py``, its own process) through the standard services only.

The three nodes start with ``autostart:=false`` (as ``clutch run`` and the launch file start
them): unconfigured -> configure -> inactive -> activate -> active (the plant steps) ->
deactivate plant, TCU, observer -> inactive, and no measurement for 1.5 s (paused) -> activate
observer, TCU, plant -> the run resumes where it stopped and completes with no fallback step -> shutdown: the TCU
and the observer exit 0.  The pause and resume requests come one node at a time with more than
``graph.lockstep_watchdog_s`` between two (as ``ros2 lifecycle set`` typed by hand): the TCU
sees the paused plant by its ``transition_event`` and takes no safe state, so nothing is
rejected anywhere.  QoS seen from outside: the streams offered volatile reliable with the
burst depth (``graph.qos_depth``, not visible through discovery), ``graph/parameters`` transient-local depth 1; a volatile
subscriber gets live measurements, a volatile publisher on ``commands`` is matched by the plant
and the observer.
"""

import json
import subprocess
import sys

import pytest

import ros_graph_runs as G
from clutch_core.config import load_section
from clutch_ros.graph_params import TcuGraphParams
from clutch_ros.launcher import allocate_domain, node_env

pytestmark = pytest.mark.ros

VOLATILE, TRANSIENT_LOCAL, RELIABLE = 2, 1, 1          # rmw QoS enum values (rclpy.qos)


def test_lifecycle_transitions_through_the_standard_services_pause_and_resume_the_graph(tmp_path):
    lease = allocate_domain()
    env = node_env(lease.domain_id, G.env())
    procs = {}
    logs = []
    # a gap longer than the TCU's lockstep watchdog between two pause / resume requests
    tcu_graph = load_section(G.REPO / "config" / "graph.yaml", "tcu_node", TcuGraphParams, key="graph")
    gap_s = tcu_graph.lockstep_watchdog_s + 1.0
    try:
        out = tmp_path / "probe.json"
        probe = subprocess.Popen([sys.executable, str(G.REPO / "test" / "ros_lifecycle_probe.py"), str(out),
                                  "--gap", str(gap_s)],
                                 env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        for name in ("thermal_node", "tcu_node", "plant_node"):
            log = open(tmp_path / f"{name}.log", "wb")
            logs.append(log)
            procs[name] = subprocess.Popen([sys.executable, "-m", f"clutch_ros.{name}", "--ros-args",
                                            "-p", "autostart:=false", "-p", "engagements:=1"],
                                           env=env, stdout=log, stderr=subprocess.STDOUT, cwd=str(G.REPO))
        assert probe.wait(300) == 0
        text = {n: (tmp_path / f"{n}.log").read_text(errors="replace") for n in procs}
        r = json.loads(out.read_text())
        assert r["errors"] == [], (r, text["plant_node"][-2000:])
        assert procs["plant_node"].wait(60) == 0, text["plant_node"][-2000:]
        for n in ("tcu_node", "thermal_node"):          # the shutdown transition ends the process
            assert procs[n].wait(30) == 0, text[n][-2000:]
        st = dict((tag, s) for tag, s in r["states"])
        assert set(st["start"].values()) == {"unconfigured"}
        assert set(st["configured"].values()) == {"inactive"}
        assert set(st["active"].values()) == {"active"}
        assert set(st["paused"].values()) == {"inactive"}
        assert set(st["resumed"].values()) == {"active"}
        assert all(ok for _, _, ok, _ in r["transitions"]), r["transitions"]
        # paused: nothing stepped; resumed: the run went on to its end, every step once, no fallback
        assert r["measurements_at_pause"] >= 200 and r["measurements_during_pause"] == 0, r
        assert r["measurements"] == 845 and r["stamps_unique_increasing"] and r["first_stamp_ns"] == 0, r
        for n in procs:                                 # the TCU took no safe state: nothing rejected
            assert "finished: 0 input message(s) rejected" in text[n], text[n][-2000:]
        assert "plant paused: lockstep watchdog held" in text["tcu_node"], text["tcu_node"][-2000:]
        assert "stale" not in text["tcu_node"] and "safe state" not in text["tcu_node"], text["tcu_node"][-2000:]
        assert "absent" not in text["plant_node"], text["plant_node"][-2000:]
        # QoS by kind, as offered (the probe's view of the publishers; DDS discovery does not
        # carry the history depth)
        q = r["qos"]
        for topic in ("/measurements", "/commands", "/truth/driveline"):
            assert q[topic] and all(d == VOLATILE and rel == RELIABLE for _, d, rel, _depth in q[topic]), q
        assert [p[:3] for p in q["/graph/parameters"]] == [["plant_node", TRANSIENT_LOCAL, RELIABLE]], q
        assert r["foreign_commands_pub_matched"] >= 2, r            # plant and observer readers
    finally:
        for p in [*procs.values()]:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
        for log in logs:
            log.close()
        lease.release()


def test_three_managed_nodes_live_in_one_process_through_every_transition(monkeypatch):
    """No process-global state: the three node classes built ``Cls(argv, context=ctx)`` in one
    process, each configured, activated, paused, cleaned up, configured again and shut down
    (``trigger_*``, what the change_state service calls); the parameters are declared once and
    read again on the second configure."""
    import rclpy
    from rclpy.context import Context
    from rclpy.lifecycle import TransitionCallbackReturn as R

    from clutch_ros.plant_node import PlantNode
    from clutch_ros.tcu_node import TcuNode
    from clutch_ros.thermal_node import ThermalNode

    lease = allocate_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    for k, v in G.env().items():
        if k in ("HOME", "ROS_LOG_DIR"):
            monkeypatch.setenv(k, v)
    ctx = Context()
    argv = ["composed", "--ros-args", "-p", "engagements:=1"]
    rclpy.init(context=ctx, args=argv)
    nodes = []
    try:
        nodes = [cls(argv, context=ctx) for cls in (ThermalNode, TcuNode, PlantNode)]
        assert [n.get_name() for n in nodes] == ["thermal_node", "tcu_node", "plant_node"]
        for n in nodes:
            assert n.autostart is True                       # graph.yaml's default
            assert n.trigger_configure() == R.SUCCESS and n._state_machine.current_state[1] == "inactive"
        cores = [n.core for n in nodes]
        assert len({id(c) for c in cores}) == 3
        for n in nodes:
            for t in ("activate", "deactivate", "cleanup", "configure", "shutdown"):
                assert getattr(n, f"trigger_{t}")() == R.SUCCESS, (n.get_name(), t)
            assert n._state_machine.current_state[1] == "finalized" and n.shut_down
            assert not list(n.subscriptions) or all(s.topic_name.endswith("parameter_events") for s in n.subscriptions)
        assert all(n.core is not c for n, c in zip(nodes, cores))   # the second configure built a new core
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
        lease.release()


def test_a_transition_id_not_valid_in_the_current_state_is_refused_and_the_node_runs_on(tmp_path):
    # rclpy's change_state callback raises for it ("Transition is not registered"); served
    # from the node's own wait set that ended the node (exit 1) and left the client waiting
    lease = allocate_domain()
    env = node_env(lease.domain_id, G.env())
    log_path = tmp_path / "thermal_node.log"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen([sys.executable, "-m", "clutch_ros.thermal_node"], env=env, stdout=log,
                                stderr=subprocess.STDOUT, cwd=str(G.REPO))      # autostart: active
        try:
            out = tmp_path / "probe.json"
            probe = subprocess.run([sys.executable, str(G.REPO / "test" / "ros_lifecycle_probe.py"), str(out),
                                    "--bad-transition", "thermal_node"], env=env, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.STDOUT, timeout=300)
            assert probe.returncode == 0
            r = json.loads(out.read_text())
            text = log_path.read_text(errors="replace")
            assert r["errors"] == [], (r, text[-2000:])
            assert (r["before"], r["bad_success"], r["after"]) == ("active", False, "active"), r
            assert r["shutdown_success"] and proc.wait(30) == 0, text[-2000:]
            assert "change_state: request refused" in text, text[-2000:]
        finally:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
            lease.release()
