"""Parameters, start gate and determinism on real node processes over DDS (issue #12).

* the parameter services of all three nodes answer a foreign rclpy node (own process) within
  1 s while the plant steps, in lockstep and in real time: list, describe (description
  starting with the unit, read-only), get;
* a graph started in a namespace with ``commands`` remapped on every node completes (the start
  gate follows the topics the nodes really use), and a foreign reader of ``measurements``
  does not stand in for the observer: the plant waits for the observer's own reader;
* repeated lockstep runs are byte-identical on every topic but ``timing`` (the first step waits
  for every peer's first message).
"""

import json
import re
import subprocess
import sys
import time

import pytest

import ros_graph_runs as G
from clutch_ros.launcher import allocate_domain, node_env

pytestmark = pytest.mark.ros

NODES = ("plant_node", "tcu_node", "thermal_node")
PARAM = "graph.qos_depth"           # every node has it: [messages], read-only


def _probe_run(graph_runs, tmp_path, key, engagements, seconds, **kw):
    """The run ``key`` with the probe (its own process, started before the nodes, not pinned
    with ``clutch run``'s recorder) asking for parameters on the run's private domain."""
    lease = allocate_domain()
    out_path = tmp_path / "probe.jsonl"
    try:
        with open(out_path, "w") as out:       # a file, not a pipe: nobody reads a pipe during the run
            probe = subprocess.Popen(
                [sys.executable, str(G.REPO / "test" / "ros_param_probe.py"), str(seconds), ",".join(NODES), PARAM],
                stdout=out, stderr=subprocess.STDOUT, text=True, env=node_env(lease.domain_id, G.env()))
            res, bag = graph_runs(key, engagements=engagements, domain_id=lease.domain_id, **kw)
            probe.wait(timeout=seconds + 60)
    finally:
        lease.release()
    assert res["completed"], G.log_tail(res)
    text = out_path.read_text()
    rounds = [json.loads(ln) for ln in text.splitlines() if ln.startswith("{")]
    return res, rounds, "\n".join(ln for ln in text.splitlines() if not ln.startswith("{"))


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_parameter_services_answer_within_1s_while_the_graph_runs(mode, graph_runs, tmp_path):
    if mode == "lockstep":
        res, rounds, err = _probe_run(graph_runs, tmp_path, "params_lockstep", 3, 25.0)
    else:
        res, rounds, err = _probe_run(graph_runs, tmp_path, "params_realtime", 1, 25.0, realtime=True)
        assert res["messages"].get("/clock", 0) == 0        # real time: the nodes' system clock, no /clock
    for n in NODES:
        # the first round of a client includes the DDS matching of its request/response pair
        # (0.8 s seen on a loaded box): a warm-up, not a service time
        mine = [r for r in rounds if r["node"] == "/" + n or r["node"] == n][1:]
        # rounds that began and ended while the plant was stepping (wall clock, monotonic)
        during = [r for r in mine if res["t_first_step"] < r["t0"] and r["t1"] < res["t_last_step"]]
        assert during, (f"{n}: no parameter round while stepping ({res['t_first_step']:.2f}-"
                        f"{res['t_last_step']:.2f}): {[round(r['t0'], 2) for r in mine]}\n{err[-2000:]}")
        for r in during:
            assert max(r["list_s"], r["describe_s"], r["get_s"]) < 1.0, r
            assert PARAM in r["names"] and "scenario" in r["names"] and "engagements" in r["names"], r
            assert r["description"].startswith("[messages] ") and r["read_only"] is True, r
            assert r["value_type"] == 2, r          # ParameterType.PARAMETER_INTEGER


def _start(name, args, env, log_dir):
    log = open(log_dir / f"{name}.log", "wb")
    return subprocess.Popen([sys.executable, "-m", f"clutch_ros.{name}", "--ros-args", *args], env=env,
                            stdout=log, stderr=subprocess.STDOUT, cwd=str(G.REPO)), log


def _log(log_dir, name):
    return (log_dir / f"{name}.log").read_text(errors="replace")


def _stamp(text, line):
    m = re.search(r"\[(\d+\.\d+)\] \[[^\]]+\]: " + re.escape(line), text)
    return float(m.group(1)) if m else None


def test_namespaced_remapped_graph_completes_and_a_foreign_reader_is_no_observer(tmp_path):
    """``-r __ns:=/car1 -r commands:=ctl/commands`` on every node, no params file (the shipped
    defaults); a foreign reader on /car1/measurements from the start and the observer only 3 s
    after the plant and the TCU: the plant's gate opens only after the observer is ready, the run
    completes, and the TCU never falls back to conservative friction."""
    lease = allocate_domain()
    env = node_env(lease.domain_id, G.env())
    args = ["-r", "__ns:=/car1", "-r", "commands:=ctl/commands", "-p", "engagements:=1"]
    procs = []
    try:
        reader = subprocess.Popen([sys.executable, "-c", (
            "import rclpy, time\n"
            "from sensor_msgs.msg import JointState\n"
            "rclpy.init(); n = rclpy.create_node('foreign_reader')\n"
            "n.create_subscription(JointState, '/car1/measurements', lambda m: None, 10)\n"
            "end = time.monotonic() + 90\n"
            "while time.monotonic() < end: rclpy.spin_once(n, timeout_sec=0.1)\n")], env=env,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append((reader, None))
        for name in ("tcu_node", "plant_node"):
            procs.append(_start(name, args, env, tmp_path))
        time.sleep(3.0)
        procs.append(_start("thermal_node", args, env, tmp_path))
        plant = procs[2][0]
        assert plant.wait(180) == 0, _log(tmp_path, "plant_node")[-3000:]
        plant_log, tcu_log = _log(tmp_path, "plant_node"), _log(tmp_path, "tcu_node")
        t_gate = _stamp(plant_log, "graph complete: /car1/measurements readers tcu_node, thermal_node, "
                                   "/car1/ctl/commands writers tcu_node matched")
        t_obs = _stamp(_log(tmp_path, "thermal_node"), "observer ready: /car1/observer/estimate readers tcu_node "
                                                       "and /car1/ctl/commands writers tcu_node matched")
        assert t_gate is not None and t_obs is not None, plant_log[-2000:]
        assert t_gate >= t_obs
        assert "observer estimate stale" not in tcu_log and "/car1/ctl/commands readers" in tcu_log, tcu_log[-2000:]
    finally:
        for p, log in procs:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
            if log is not None:
                log.close()
        lease.release()


def test_repeated_lockstep_runs_are_byte_identical(graph_runs):
    """The start-up race of issue #12 (1 run in 6 differed): four more runs against the first."""
    ref = None
    for i in range(4):
        res, bag = graph_runs(f"repeat_{i}")
        assert res["completed"], G.log_tail(res)
        data = G.raw_by_topic(bag)
        data.pop("timing")
        data["diagnostics"] = sorted(data["diagnostics"])      # three publishers: interleaving is the transport's
        if ref is None:
            ref = data
            continue
        assert set(data) == set(ref)
        for topic in sorted(ref):
            assert data[topic] == ref[topic], f"run {i}: {topic} differs from run 0"
