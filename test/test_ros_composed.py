"""The composed graph (``clutch_ros.composed``): plant, TCU, observer and the recorder in one
process, one wait set - real processes over DDS, against the separate-process graph.

* ``clutch run --composed`` completes launch1 x 1 and its bag holds, on every topic but
  ``timing``, byte for byte the messages of the separate-process run (``closed_loop_a``, the
  same session run as ``test_ros_graph.py``'s); ``diagnostics`` as a multiset (three writers);
* the lifecycle services of the composed nodes, driven by a foreign process
  (``test/ros_lifecycle_probe.py --composed``): deactivate pauses the composed graph (no
  measurement for 1.5 s), activate resumes it, the run completes with every step once;
* the launch file's ``composed`` argument: evaluated with stand-ins for ``launch`` /
  ``launch_ros`` (not on PyPI), the composed action's arguments are accepted by the composed
  process's own parser and give the nodes the parameters ``clutch run`` gives them.
"""

from __future__ import annotations

import importlib.util
import json
import sys
import types
from pathlib import Path

import pytest

import ros_graph_runs as G

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def composed_cli(tmp_path_factory):
    d = tmp_path_factory.mktemp("composed")
    bag = d / "bag"
    r = G.clutch("run", "launch1", "-n", "1", "--composed", "--no-progress", "--bag", str(bag), "--json",
                 timeout=240)
    return r, bag


def test_clutch_run_composed_completes_launch1_in_one_process(composed_cli):
    import yaml

    r, bag = composed_cli
    assert r.returncode == 0, r.stdout + r.stderr
    assert "launch1 x 1: 8.45 s simulated" in r.stderr, r.stderr
    report = json.loads(r.stdout)
    assert len(report["engagements"]) == 1 and report["engagements"][0]["missed_deadlines"] == 0, report
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = meta.get("custom_data") or {}          # written by the composed process's own recorder
    assert custom.get("clutch_tcu.graph") == "composed", custom


def test_composed_message_data_equal_the_separate_process_run(composed_cli, graph_runs):
    r, bag_c = composed_cli
    assert r.returncode == 0, r.stderr
    res_s, bag_s = graph_runs("closed_loop_a")
    assert res_s["completed"], G.log_tail(res_s)
    a, b = G.raw_by_topic(bag_c), G.raw_by_topic(bag_s)
    assert set(a) == set(b)
    assert len(a["commands"]) == 845
    for topic in sorted(a):
        if topic == "timing":          # wall-clock figures: the one topic meant to differ
            continue
        if topic == "diagnostics":     # three publishers: their interleaving is not part of the data
            assert sorted(a[topic]) == sorted(b[topic]), "diagnostics differ (composed vs separate)"
            continue
        assert a[topic] == b[topic], f"{topic}: composed and separate-process messages differ"
    assert a["timing"] != b["timing"]  # the comparison compares something that can differ


def test_lifecycle_services_pause_and_resume_the_composed_graph(tmp_path):
    import subprocess

    from clutch_ros.launcher import allocate_domain, node_env

    lease = allocate_domain()
    env = node_env(lease.domain_id, G.env())
    out, result = tmp_path / "probe.json", tmp_path / "result.json"
    probe = proc = None
    try:
        # the plant waits for the probe's measurements reader too: it sees every step from 0
        probe = subprocess.Popen([sys.executable, str(G.REPO / "test" / "ros_lifecycle_probe.py"), str(out),
                                  "--composed"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        with open(tmp_path / "composed.log", "wb") as log:
            proc = subprocess.Popen([sys.executable, "-m", "clutch_ros.composed", "--engagements", "1",
                                     "--measurement-readers-extra", "lifecycle_probe", "--result", str(result)],
                                    env=env, stdout=log, stderr=subprocess.STDOUT, cwd=str(G.REPO))
            assert probe.wait(300) == 0
            rc = proc.wait(60)
    finally:
        for p in (probe, proc):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
        lease.release()
    text = (tmp_path / "composed.log").read_text(errors="replace")
    r = json.loads(out.read_text())
    assert r["errors"] == [], (r, text[-2000:])
    assert rc == 0, text[-2000:]
    st = dict((tag, s) for tag, s in r["states"])
    assert set(st["active"].values()) == {"active"}
    assert set(st["paused"].values()) == {"inactive"}
    assert set(st["resumed"].values()) == {"active"}
    assert all(ok for _, _, ok, _ in r["transitions"]), r["transitions"]
    assert r["measurements_at_pause"] >= 200 and r["measurements_during_pause"] == 0, r
    assert r["measurements"] == 845 and r["stamps_unique_increasing"] and r["first_stamp_ns"] == 0, r
    res = json.loads(result.read_text())
    assert res["completed"] and res["missed_deadlines"] == 0, res


def test_a_composed_node_refusing_its_parameters_is_one_line_and_exit_2(tmp_path):
    # the configure transition of tcu_node fails (in-process, composed.bring_up): as separate
    r = G.clutch("run", "launch1", "-n", "1", "--composed", "--controller", "nope", "--no-progress",
                 "--bag", str(tmp_path / "bag"), timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines[-1].startswith("clutch run: error: tcu_node: error: ") and "'nope'" in lines[-1], r.stderr
    assert "Traceback" not in r.stderr


def test_the_recorder_pads_an_in_process_payload_as_the_transport_does():
    from clutch_ros.composed import wire_padded

    got = []
    h = wire_padded(got.append)
    for n in range(4, 12):
        h(b"\x01" * n)
    assert [len(x) for x in got] == [4, 8, 8, 8, 8, 12, 12, 12]
    assert got[1] == b"\x01" * 5 + b"\x00" * 3 and got[4] == b"\x01" * 8


# -- the launch file, evaluated with stand-ins for launch / launch_ros ----------------------

class _Sub:
    """A substitution stand-in: ``kind`` and its arguments, evaluated by :func:`_perform`."""

    def __init__(self, kind, *args, **kw):
        self.kind, self.args, self.kw = kind, args, kw


class _Action:
    def __init__(self, kind, *args, **kw):
        self.kind, self.args, self.kw = kind, args, kw


def _perform(x, config: dict) -> str:
    if isinstance(x, str):
        return x
    if isinstance(x, (list, tuple)):
        return "".join(_perform(p, config) for p in x)
    if x.kind == "LaunchConfiguration":
        return config[x.args[0]]
    if x.kind == "PythonExpression":
        return str(eval(_perform(x.args[0], config)))  # noqa: S307 - the launch file's own expressions
    if x.kind in ("PathJoinSubstitution",):
        return "/".join(_perform(p, config) for p in x.args[0])
    if x.kind == "FindPackageShare":
        return "/share/" + x.args[0]
    if x.kind == "EnvironmentVariable":
        return _perform(x.kw.get("default_value", ""), config)
    raise AssertionError(x.kind)


def _stub_modules(share: str) -> dict:
    def factory(kind):
        return lambda *a, **k: (_Action if kind[0].isupper() and kind not in _SUBS else _Sub)(kind, *a, **k)
    mods = {}
    layout = {
        "launch": ["LaunchDescription"],
        "launch.actions": ["DeclareLaunchArgument", "EmitEvent", "ExecuteProcess", "RegisterEventHandler",
                           "SetEnvironmentVariable"],
        "launch.conditions": ["IfCondition", "UnlessCondition"],
        "launch.event_handlers": ["OnProcessExit"],
        "launch.events": ["Shutdown", "matches_action"],
        "launch.substitutions": list(_SUBS - {"FindPackageShare"}),
        "launch_ros": [], "launch_ros.actions": ["Node", "LifecycleNode"],
        "launch_ros.substitutions": ["FindPackageShare"],
        "launch_ros.event_handlers": ["OnStateTransition"], "launch_ros.events": [],
        "launch_ros.events.lifecycle": ["ChangeState"],
        "ament_index_python": [], "ament_index_python.packages": [],
    }
    for name, attrs in layout.items():
        m = types.ModuleType(name)
        for a in attrs:
            setattr(m, a, factory(a))
        mods[name] = m
    mods["ament_index_python.packages"].get_package_share_directory = lambda pkg: share
    return mods


_SUBS = {"LaunchConfiguration", "PathJoinSubstitution", "PythonExpression", "EnvironmentVariable",
         "FindPackageShare"}


@pytest.fixture(scope="module")
def launch_description(tmp_path_factory, monkeypatch_module):
    from clutch_core.config import config_dir

    share = tmp_path_factory.mktemp("share")
    (share / "config").symlink_to(config_dir())
    for name, mod in _stub_modules(str(share)).items():
        monkeypatch_module.setitem(sys.modules, name, mod)
    path = Path(__file__).resolve().parent.parent / "launch" / "clutch_graph.launch.py"
    spec = importlib.util.spec_from_file_location("clutch_graph_launch", path)
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m.generate_launch_description()


@pytest.fixture(scope="module")
def monkeypatch_module():
    mp = pytest.MonkeyPatch()
    yield mp
    mp.undo()


def _actions(ld):
    (items,) = ld.args
    return items


def _config(ld, **overrides) -> dict:
    cfg = {a.args[0]: a.kw["default_value"] for a in _actions(ld) if a.kind == "DeclareLaunchArgument"}
    cfg.update(overrides)
    return cfg


def _nodes(ld, cfg):
    """The Node / LifecycleNode actions whose condition holds under ``cfg``."""
    out = []
    for a in _actions(ld):
        if a.kind not in ("Node", "LifecycleNode"):
            continue
        cond = a.kw.get("condition")
        on = True
        if cond is not None:
            val = _perform(cond.args[0], cfg) == "true"
            on = val if cond.kind == "IfCondition" else not val
        if on:
            out.append(a)
    return out


def test_launch_file_composed_argument_starts_one_process_with_clutch_runs_parameters(launch_description):
    from clutch_plant.scenario import load_scenario
    from clutch_ros.composed import _parse
    from clutch_ros.graph_run import node_commands

    ld = launch_description
    cfg = _config(ld)
    assert cfg["composed"] == "false"
    assert sorted(n.kw["executable"] for n in _nodes(ld, cfg)) == ["plant_node", "tcu_node", "thermal_node"]
    for record in ("false", "true"):
        cfg = _config(ld, composed="true", record=record, engagements="2", realtime="true")
        (one,) = _nodes(ld, cfg)
        assert one.kw["executable"] == "composed_graph" and "name" not in one.kw
        assert (Path(__file__).resolve().parent.parent / "ros2_wrappers" / "composed_graph").is_file()
        argv = [_perform(x, cfg) for x in one.kw["arguments"]]
        opts, ros = _parse(argv)
        assert (opts.scenario, opts.engagements, opts.realtime) == (cfg["scenario"], 2, "true")
        assert opts.controller == cfg["controller"] and ros == []
        assert opts.measurement_readers_extra == ("rosbag2_recorder" if record == "true" else "")
        sc = load_scenario(opts.scenario)
        cmds = node_commands(opts.scenario, sc, 2, realtime=True, controller=opts.controller, recorder=False)
        assert "graph.realtime:=true" in cmds["plant_node"] and "engagements:=2" in cmds["tcu_node"]
    # the composed process ends the launch as the plant does in the separate set-up
    handlers = [a for a in _actions(ld) if a.kind == "RegisterEventHandler"]
    exits = [h for h in handlers if h.args[0].kind == "OnProcessExit"]
    targets = {h.args[0].kw["target_action"].kw["executable"] for h in exits}
    assert targets == {"plant_node", "composed_graph"}
    # the separate nodes' lifecycle bring-up (configure, activate events) only without composed:=true
    bring_up = [a for a in _actions(ld) if a.kind == "EmitEvent" or
                (a.kind == "RegisterEventHandler" and a.args[0].kind == "OnStateTransition")]
    assert len(bring_up) == 6
    # each bring-up step fires once: a pause by hand (the plant inactive again) must not send
    # the observer `activate` again (launch_ros ChangeState by id)
    assert all(a.args[0].kw.get("handle_once") is True for a in bring_up if a.kind == "RegisterEventHandler")
    for a in bring_up:
        cond = a.kw["condition"]
        assert cond.kind == "UnlessCondition" and _perform(cond.args[0], _config(ld, composed="true")) == "true"


def test_a_node_rename_is_not_applied_to_the_three_nodes():
    from clutch_ros.composed import _parse

    opts, ros = _parse(["--engagements", "1", "--ros-args", "-r", "__node:=x", "-r", "__ns:=/car1", "--log-level",
                        "warn"])
    assert opts.engagements == 1 and ros == ["--ros-args", "-r", "__ns:=/car1", "--log-level", "warn"]


def test_rt_priority_is_refused_in_lockstep_before_anything_starts(tmp_path):
    from clutch_core.config import ConfigError
    from clutch_ros.composed import main, run_composed
    from clutch_ros.graph_run import run_graph

    for runner in (run_graph, run_composed):
        with pytest.raises(ConfigError, match="--rt-priority: only with --realtime"):
            runner("launch1", 1, tmp_path / "bag", realtime=False, rt_priority=5, progress=False)
    assert not (tmp_path / "bag").exists()
    assert main(["--engagements", "1", "--rt-priority", "5"]) == 2


def test_set_fifo_gives_every_thread_the_policy_or_says_it_was_refused():
    import os
    import subprocess

    from clutch_ros.launcher import set_fifo, set_normal

    code = "import threading, time; ts = [threading.Thread(target=time.sleep, args=(30,)) for _ in range(2)]; " \
           "[t.start() for t in ts]; print('up', flush=True); time.sleep(30)"
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "up"
        tids = [int(t) for t in os.listdir(f"/proc/{p.pid}/task")]
        assert len(tids) == 3
        got = set_fifo(p.pid, 1)
        policies = {os.sched_getscheduler(t) for t in tids}
        if got == "SCHED_FIFO 1":
            assert policies == {os.SCHED_FIFO}
            set_normal(p.pid)
            assert {os.sched_getscheduler(t) for t in tids} == {os.SCHED_OTHER}
        else:                          # not permitted here: said so, nothing changed
            assert got.startswith("SCHED_OTHER (SCHED_FIFO refused") and policies == {os.SCHED_OTHER}
    finally:
        p.kill()
        p.wait()


def test_small_chunks_keep_every_message_of_a_standard_bag(tmp_path):
    """The real-time composed recorder closes MCAP chunks early (``close_chunk_over``): the
    bag holds the same messages, in more chunks, and reads back with an independent reader."""
    import glob

    from mcap.reader import make_reader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from clutch_analysis.bag import raw_messages
    from clutch_ros.composed import close_chunk_over

    w = Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conn = w.add_connection("t", "std_msgs/msg/String", typestore=get_typestore(Stores.ROS2_JAZZY))
    payloads = [b"\x00\x01\x00\x00" + (8).to_bytes(4, "little") + b"msg%04d\x00" % i for i in range(500)]
    closed = 0
    for i, data in enumerate(payloads):
        w.write(conn, i, data)
        closed += close_chunk_over(w, 1024)
    w.close()
    assert closed >= 5
    (f,) = glob.glob(str(tmp_path / "bag" / "*.mcap"))
    with open(f, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert len(summary.chunk_indexes) == closed + 1 and summary.statistics.message_count == 500
    assert [raw for _, _, _, raw in raw_messages(tmp_path / "bag")] == payloads
