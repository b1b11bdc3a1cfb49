"""The node graph over DDS, run from one process: start the nodes, record the bag, watch the run.

Starts ``thermal_node``, ``tcu_node`` and ``plant_node`` as separate processes, each in
its own process group, on a private ``ROS_DOMAIN_ID`` with localhost-only discovery
(:mod:`clutch_ros.launcher`), records every topic into one rosbag2 (MCAP, metadata
version 9, written by ``rosbags`` from the serialized messages, :mod:`.recorder`) and shows
a progress bar of simulated time on stderr.  ``clutch run`` (:mod:`clutch_cli.run`) is its
command line.

SIGINT/SIGTERM: the nodes are stopped (SIGINT to each group, then SIGTERM, SIGKILL), the
messages already received are written and the bag is closed - it opens and holds every
message up to the stop.  An existing bag directory, an unknown scenario or a node refusing
its parameters: :class:`~clutch_core.errors.ConfigError`.
"""

from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from clutch_core import topics as T
from clutch_core.config import ConfigError
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_ros.graph_params import GRAPH_KEY, PlantGraphParams
from clutch_ros.launcher import NodeProcess, allocate_domain, node_env, set_fifo, set_normal
from clutch_ros.lifecycle_ctl import LifecycleClient, TransitionFailed
from clutch_ros.lockstep import Poller
from clutch_ros.node_common import batch_dds_threads, pin_process, set_process_affinity
from clutch_ros.params import Block, load_block, shipped_files
from clutch_ros.recorder import BagRecorder

__all__ = ["NODES", "EXPECTED_PUBLISHERS", "node_commands", "parse_extra", "run_graph", "GraphControl",
           "wrapper_executable"]

NODES = (
    ("thermal_node", "clutch_ros.thermal_node"),
    ("tcu_node", "clutch_ros.tcu_node"),
    ("plant_node", "clutch_ros.plant_node"),
)

#: topic -> publishers the recorder must have matched before the plant may start (/clock:
#: lockstep only)
EXPECTED_PUBLISHERS = {
    "/clock": 1, "commands": 1, "truth/driveline": 1, "truth/clutch_state": 1,
    "truth/interface_temp_mean": 1, "observer/estimate": 1, "observer/interface_temp_mean": 1,
    "diagnostics": 3, "timing": 2, "graph/parameters": 1,
}


#: the recorder's node name: one of the plant's graph.measurement_readers in a `clutch run`
RECORDER_NODE = "graph_recorder"


def node_commands(scenario_arg: str, scenario, engagements: int, *, realtime: bool, controller: str | None,
                  extra: dict[str, list[str]] | None = None, recorder: bool = True) -> dict[str, list[str]]:
    """``--ros-args`` of each node (after ``python -m module``)."""
    out = {}
    for name, _ in NODES:
        args = []
        for f in shipped_files(name, scenario):
            args += ["--params-file", str(f)]
        args += ["-p", f"scenario:={scenario_arg}", "-p", f"engagements:={engagements}"]
        if recorder:
            args += ["-p", "autostart:=false"]      # managed: clutch run drives the lifecycle
        if name != "thermal_node":
            args += ["-p", f"graph.realtime:={'true' if realtime else 'false'}"]
        if name != "plant_node" and not realtime:
            # the plant is the clock source (its stamps are sim time); the others follow /clock
            args += ["-p", "use_sim_time:=true"]
        if name == "tcu_node" and controller:
            args += ["-p", f"graph.controller:={controller}"]
        for p in (extra or {}).get(name, []):
            args += ["-p", p]
        if name == "plant_node" and recorder:
            args += _with_recorder(args, scenario)
        out[name] = args
    return out


def _with_recorder(plant_args: list[str], scenario) -> list[str]:
    """``-p graph.measurement_readers:=[...]`` with the recorder added to the plant's own list
    (as loaded from ``plant_args``): the plant's first step then also waits for the recorder."""
    try:
        readers = load_block(["--ros-args", *plant_args], "plant_node", Block(GRAPH_KEY, PlantGraphParams),
                             scenario).measurement_readers
    except ConfigError:
        return []           # the plant refuses its parameters itself, with its one-line error
    if RECORDER_NODE in readers:
        return []
    return ["-p", f"graph.measurement_readers:=[{', '.join((*readers, RECORDER_NODE))}]"]


def _recorder_cpu_index(plant_args: list[str]) -> int:
    """``graph.cpu_index`` of plant_node, loaded from the plant's own ``--ros-args``
    (``plant_args``: its parameter files and ``-p`` overrides, ``--param`` included) by the
    loader the node uses: the recorder runs on the plant's CPU.  -1 (no pinning) when the
    plant's graph parameters are bad: the plant then refuses them with its one-line error."""
    try:
        return load_block(["--ros-args", *plant_args], "plant_node", Block(GRAPH_KEY, PlantGraphParams)).cpu_index
    except ConfigError:
        return -1


class _Progress:
    def __init__(self, total_s: float, enabled: bool):
        self.total_s = total_s
        self.enabled = enabled
        self.tty = sys.stderr.isatty()
        self._last_q = -1
        self._t0 = time.monotonic()
        self._last_draw = 0.0

    def update(self, sim_s: float, force: bool = False) -> None:
        if not self.enabled or self.total_s <= 0:
            return
        frac = min(1.0, max(0.0, sim_s / self.total_s))
        wall = time.monotonic() - self._t0
        rtf = sim_s / wall if wall > 0 else 0.0
        if self.tty:
            now = time.monotonic()
            if not force and now - self._last_draw < 0.1:
                return
            self._last_draw = now
            n = int(frac * 30)
            sys.stderr.write(f"\r[{'#' * n}{'.' * (30 - n)}] {sim_s:7.2f}/{self.total_s:.2f} s sim  {rtf:5.1f}x ")
            sys.stderr.flush()
        else:
            q = int(frac * 4)
            if q > self._last_q or force:
                self._last_q = q
                sys.stderr.write(f"sim {sim_s:7.2f}/{self.total_s:.2f} s ({frac * 100:3.0f} %, {rtf:.1f}x real time)\n")
                sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")
            sys.stderr.flush()


def parse_extra(items) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for it in items:
        node, sep, rest = it.partition(":")
        if not sep or ":=" not in rest or node not in dict(NODES):
            raise ConfigError(f"--param: expected NODE:NAME:=VALUE with NODE in "
                              f"{', '.join(n for n, _ in NODES)}, got {it!r}")
        out.setdefault(node, []).append(rest)
    return out


class _Stop(Exception):
    def __init__(self, signum):
        self.signum = signum


class GraphControl:
    """Handed to ``on_progress``: kill or restart a node mid-run (fault tests)."""

    def __init__(self, procs, start):
        self.procs = procs
        self._start = start
        self.events: list[tuple[float, str, str]] = []
        self.restart_expected: set[str] = set()

    def kill(self, name: str, sig: int = signal.SIGKILL, restart_later: bool = False) -> None:
        if restart_later:
            self.restart_expected.add(name)
        self.procs[name].signal(sig)
        self.procs[name].wait(10.0)
        self.events.append((time.monotonic(), "kill", name))

    def restart(self, name: str) -> None:
        old = self.procs[name]
        if old.poll() is None:
            old.stop()
        self.procs[name] = self._start(name, autostart=True)
        self.restart_expected.discard(name)
        self.events.append((time.monotonic(), "restart", name))

    def pause(self, name: str) -> None:
        """SIGSTOP the node's group (in lockstep this freezes simulated time with the plant)."""
        self.procs[name].signal(signal.SIGSTOP)
        self.events.append((time.monotonic(), "pause", name))

    def resume(self, name: str) -> None:
        self.procs[name].signal(signal.SIGCONT)
        self.events.append((time.monotonic(), "resume", name))

    def log_count(self, name: str, text: str) -> int:
        """How often ``text`` appears in the node's log (restarts append to the same log)."""
        try:
            return self.procs[name].log_path.read_text(errors="replace").count(text)
        except OSError:
            return 0


#: the order in which `clutch run` configures and activates the nodes (the plant last: its
#: activation opens its start gate)
BRING_UP = ("thermal_node", "tcu_node", "plant_node")


def _bring_up(procs, stop, keep_recording, timeout_s: float = 120.0) -> None:
    """Configure the managed nodes (the three at once, requests in BRING_UP order), then
    activate them one after the other, through their standard lifecycle services."""
    def abort():
        if stop["sig"] is not None:
            raise _Stop(stop["sig"])
        for name, p in procs.items():
            rc = p.poll()
            if rc == 2:
                raise ConfigError(p.last_error_line() or f"{name}: refused to start (exit 2)")
            if rc is not None:
                raise _NodeDied(name)
        keep_recording()
        return None

    client = LifecycleClient(None, BRING_UP)
    try:
        _transitions(client, procs, abort, timeout_s)
    except _NodeDied:
        return                  # the run loop sees the dead node and ends the run (exit 1)
    finally:
        client.destroy()


class _NodeDied(Exception):
    pass


def _transitions(client, procs, abort, timeout_s: float) -> None:
    missing = client.wait_ready(timeout_s, abort)
    if missing:
        raise RuntimeError(f"lifecycle services of {', '.join(missing)} not there after {timeout_s:g} s")
    try:
        client.transition(BRING_UP, "configure", timeout_s, abort)
    except TransitionFailed as exc:
        if exc.why == "refused":
            p = procs[exc.node]
            time.sleep(0.2)             # the node's one-line error is its last output
            raise ConfigError(p.last_error_line() or f"{exc.node}: refused its parameters") from None
        raise RuntimeError(str(exc)) from None
    try:
        client.in_order(BRING_UP, "activate", timeout_s, abort)
    except TransitionFailed as exc:
        raise RuntimeError(str(exc)) from None


def wrapper_executable(name: str) -> str:
    """``<prefix>/lib/clutch_tcu/<name>``, found the way ``ros2 run`` does (AMENT_PREFIX_PATH)."""
    prefix = None
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import get_package_prefix
            prefix = get_package_prefix("clutch_tcu")
        except Exception:  # noqa: BLE001 - fall back to this interpreter's prefix
            prefix = None
    exe = Path(prefix or sys.prefix) / "lib" / "clutch_tcu" / name
    if not exe.is_file():
        raise ConfigError(f"{exe}: node executable not installed (pip install . installs lib/clutch_tcu/*)")
    return str(exe)


def check_run_args(scenario_arg: str, engagements: int, bag, realtime: bool, rt_priority: int):
    """The checks of a ``clutch run`` (separate processes or composed) before anything starts;
    -> ``(bag Path, scenario)``; bad input raises :class:`ConfigError` naming the flag."""
    if rt_priority > 0 and not realtime:
        raise ConfigError("--rt-priority: only with --realtime (a lockstep graph computes all the time)")
    if engagements < 1:
        raise ConfigError(f"--engagements: must be >= 1 (got {engagements})")
    bag = Path(bag)
    if bag.exists():
        raise ConfigError(f"{bag}: --bag: exists already (rosbag2 directories are never overwritten)")
    if not bag.parent.exists():
        raise ConfigError(f"{bag}: --bag: parent directory does not exist")
    return bag, load_scenario(scenario_arg)


def run_graph(scenario_arg: str, engagements: int, bag: Path, *, realtime: bool = False,
              controller: str | None = None, domain_id: int | None = None, progress: bool = True,
              extra_params: dict[str, list[str]] | None = None, log_dir: Path | None = None,
              on_progress=None, wrappers: bool = False, grace_s: float = 1.0, rt_priority: int = 0) -> dict:
    """Run the graph once; returns a dict with the outcome (raises ConfigError on bad input).

    Keys: ``completed`` (bool), ``signal`` (None or signum), ``bag`` (path), ``messages``
    (per topic), ``wall_s``, ``sim_s``, ``node_exit`` (per node), ``domain_id``.
    ``on_progress(sim_s, ctl)`` is called from the loop with a :class:`GraphControl` (tests
    use it to kill/restart nodes).  ``wrappers``: start the nodes through the installed
    ``lib/clutch_tcu/<node>`` executables (what ``ros2 run`` starts) instead of ``python -m``.
    A node that dies mid-run ends the run after ``grace_s`` more seconds of recording
    (``completed`` False), so the survivors' reaction is in the bag.  ``rt_priority`` > 0 (real
    time only): the node processes under ``SCHED_FIFO`` (:func:`clutch_ros.launcher.set_fifo`).
    """
    bag, scenario = check_run_args(scenario_arg, engagements, bag, realtime, rt_priority)
    pp = scenario_plant_params(scenario)
    tc = pp.sim.control_period_s
    n_steps = int(round(scenario.cycle_s / tc)) * engagements
    total_s = n_steps * tc
    cmds = node_commands(scenario_arg, scenario, engagements, realtime=realtime, controller=controller,
                         extra=extra_params)

    lease = allocate_domain(domain_id)
    env = node_env(lease.domain_id)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "HOME", "ROS_LOG_DIR",
                                           "FASTRTPS_DEFAULT_PROFILES_FILE") if k in env})
    log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix="clutch_run_"))
    log_dir.mkdir(parents=True, exist_ok=True)

    stop = {"sig": None}

    def on_signal(signum, frame):  # noqa: ARG001
        stop["sig"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    mask0 = None
    ctx_init = False
    procs: dict[str, NodeProcess] = {}
    recorder = None
    node = None
    poller = None
    result = {"completed": False, "signal": None, "bag": str(bag), "domain_id": lease.domain_id,
              "node_exit": {}, "log_dir": str(log_dir), "sim_s": 0.0, "total_s": total_s}
    bar = _Progress(total_s, progress)
    t_wall0 = time.monotonic()
    cpu0 = time.process_time()
    try:
        rclpy.init(args=["--ros-args", "--log-level", "warn"], signal_handler_options=SignalHandlerOptions.NO)
        ctx_init = True
        # the recorder's clock is ROS time: simulated time (/clock) in lockstep, as
        # `ros2 bag record --use-sim-time`; its log time is that clock at reception
        node = rclpy.create_node(RECORDER_NODE, parameter_overrides=[Parameter("use_sim_time", value=not realtime)])
        depth = 1000
        # every topic but the measurements first: the plant starts stepping only when the
        # recorder subscribes to the measurements, which it does once it has discovered every
        # publisher of the graph (start gate below)
        gated = {t: ty for t, ty in T.TOPIC_TYPES.items() if t != T.MEASUREMENTS}
        recorder = BagRecorder(node, bag, gated, depth, custom={
            "clutch_tcu.scenario": scenario.name, "clutch_tcu.engagements": str(engagements),
            "clutch_tcu.mode": "realtime" if realtime else "lockstep"})
        poller = Poller(node, recorder.subscriptions, sigint=False)
        # the recorder's start gate: every expected writer discovered, each matched by its reader
        expected = {t: n for t, n in EXPECTED_PUBLISHERS.items() if not (realtime and t == T.CLOCK)}
        # the recorder is off the control path: its DDS threads (one wake-up per message)
        # must not preempt the nodes' (SCHED_BATCH: same CPU share, no wake-up preemption)
        batch_dds_threads(("dds.",))
        # the recorder shares the plant's CPU (graph.cpu_index of plant_node); undone at the end
        mask0 = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
        pin_process(_recorder_cpu_index(cmds["plant_node"]))
        modules = dict(NODES)

        def start(name, autostart=False):
            # a restarted node (fault tests) comes up alone: autostart, as under a supervisor
            args = cmds[name] + (["-p", "autostart:=true"] if autostart else [])
            return NodeProcess(name, modules[name], args, env, log_dir,
                               executable=wrapper_executable(name) if wrappers else None, cpus=mask0)
        for name, _ in NODES:
            procs[name] = start(name)
        ctl = GraphControl(procs, start)
        _bring_up(procs, stop, lambda: poller.take_all())
        dt_ns = int(round(tc * 1e9))
        last_ns = (n_steps) * dt_ns
        # the stamps' t0 (plant_node docstring): 0 in lockstep; in real time the plant's ROS
        # time at step 0 = the first truth sample's stamp - dt (the plant's start gate matched
        # the recorder before it)
        epoch_ns = 0 if not realtime else None
        final_topics = [T.TRUTH_DRIVELINE, T.TRUTH_CLUTCH_STATE, T.OBSERVER_ESTIMATE]
        plant_done_at = None
        dead: dict[str, tuple[float, int]] = {}
        gate_open = False
        while True:
            if poller.spin_once(0.05):
                # the recorder is not on the control path: let messages pile up a little
                # and take them in batches (fewer wake-ups: ~3x less CPU per message)
                time.sleep(0.005)
            if recorder.refresh():              # publishers discovered: subscriptions changed
                poller.destroy()
                poller = Poller(node, recorder.subscriptions, sigint=False)
            # (and the recorder matched with every publisher it discovered: a volatile
            # stream's first messages reach the bag)
            if not gate_open and all(node.count_publishers(t) >= n for t, n in expected.items()) \
                    and recorder.matched():
                recorder.add(T.MEASUREMENTS, T.TOPIC_TYPES[T.MEASUREMENTS])
                poller.destroy()
                poller = Poller(node, recorder.subscriptions, sigint=False)
                gate_open = True
                if rt_priority > 0:     # the nodes have started (every publisher is up): real time now
                    result["scheduling"] = {name: set_fifo(p.pid, rt_priority) for name, p in procs.items()}
                    # the recorder too (one priority below): a normal recorder preempted while it
                    # holds a lock of the shared-memory transport would stall a node's publish
                    result["scheduling"][RECORDER_NODE] = set_fifo(os.getpid(), max(1, rt_priority - 1))
            # simulated time: the truth sample of every step (/clock goes out every
            # graph.clock_every_steps steps and at the end)
            if epoch_ns is None and T.TRUTH_DRIVELINE in recorder.first_stamp_ns:
                epoch_ns = recorder.first_stamp_ns[T.TRUTH_DRIVELINE] - dt_ns
            sim_s = max(recorder.last_stamp_ns.get(T.CLOCK, 0),
                        recorder.last_stamp_ns.get(T.TRUTH_DRIVELINE, 0) - (epoch_ns or 0)) * 1e-9
            if sim_s > 0.0 and "t_first_step" not in result:
                result["t_first_step"] = time.monotonic()
                cpu_first, msgs_first = time.process_time(), recorder.total()
            if sim_s >= total_s - 1e-9 and "t_last_step" not in result:
                result["t_last_step"] = time.monotonic()
                n_msgs = recorder.total() - msgs_first
                result["recorder_cpu_per_msg_s"] = (time.process_time() - cpu_first) / max(n_msgs, 1)
            result["sim_s"] = sim_s
            bar.update(sim_s)
            if on_progress is not None:
                on_progress(sim_s, ctl)
            if stop["sig"] is not None:
                raise _Stop(stop["sig"])
            now = time.monotonic()
            for name, p in procs.items():
                rc = p.poll()
                if rc is None:
                    dead.pop(name, None)          # running (again, after a restart)
                    continue
                if rc == 2 and sim_s == 0.0:
                    raise ConfigError(p.last_error_line() or f"{name}: refused to start (exit 2)")
                if name == "plant_node" and rc == 0:
                    plant_done_at = plant_done_at or now
                    continue
                dead.setdefault(name, (now, rc))
            # a node that died (and is not about to be restarted by the caller) ends the run
            # after grace_s more seconds of recording, so the others' reaction is in the bag
            expired = {n: rc for n, (t, rc) in dead.items() if now - t > grace_s and n not in ctl.restart_expected}
            if expired:
                result["node_exit"].update(expired)
                break
            if plant_done_at is not None:
                complete = all(recorder.has_stamp(t, last_ns + (epoch_ns or 0)) for t in final_topics)
                if complete or time.monotonic() - plant_done_at > 5.0:
                    # take what is still in flight, then stop
                    end = time.monotonic() + 0.3
                    while time.monotonic() < end:
                        poller.spin_once(0.05)
                    result["completed"] = bool(recorder.has_stamp(T.TRUTH_DRIVELINE, last_ns + (epoch_ns or 0)))
                    # simulated time over the wall time of the stepping alone (start-up excluded)
                    run_wall = result.get("t_last_step", plant_done_at) - result.get("t_first_step", t_wall0)
                    result["stepping_wall_s"] = run_wall
                    result["stepping_rtf"] = sim_s / run_wall if run_wall > 0 else float("nan")
                    break
    except _Stop as s:
        result["signal"] = s.signum
        # take what already arrived, then stop the nodes and keep taking until they are gone
        for p in procs.values():
            p.signal(signal.SIGINT)
        end = time.monotonic() + 1.0
        while time.monotonic() < end and any(p.poll() is None for p in procs.values()):
            poller.spin_once(0.05)
    finally:
        for name, p in procs.items():
            rc = p.stop(timeout_s=3.0)
            result["node_exit"].setdefault(name, rc)
        if poller is not None:
            poller.take_all()
            poller.destroy()
        if recorder is not None:
            recorder.close()
            result["messages"] = dict(recorder.counts)
        if node is not None:
            node.destroy_node()
        if ctx_init:
            rclpy.try_shutdown()
        bar.update(result["sim_s"], force=True)
        bar.close()
        for s, h in old.items():
            signal.signal(s, h)
        lease.release()
        if mask0 is not None:
            set_process_affinity(mask0)
        if rt_priority > 0:
            set_normal(os.getpid())
    result["wall_s"] = time.monotonic() - t_wall0
    result["recorder_cpu_s"] = time.process_time() - cpu0
    result["bag_bytes"] = sum(f.stat().st_size for f in bag.glob("*")) if bag.exists() else 0
    return result
