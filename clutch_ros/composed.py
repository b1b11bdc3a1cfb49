"""The composed graph: ``plant_node``, ``tcu_node``, ``thermal_node`` and the bag recorder in ONE
process, served by ONE wait set (:class:`GraphLoop`, the process's only executor).

The nodes are the managed (lifecycle) node classes of the separate processes, used through
their public surface only: constructed with their own ``--ros-args`` (``cli_args``, the same
arguments :func:`clutch_ros.graph_run.node_commands` gives the separate processes), brought up
in-process with the lifecycle API in ``clutch run``'s order (``trigger_configure`` thermal, TCU,
plant, then ``trigger_activate`` in the same order), their subscriptions and wall-clock ticks
served by the one loop while they are active, the plant's active work (its start gate, then the
lockstep / real-time loop: ``PlantNode.work(poller)``) run with that loop as its wait set,
destroyed at the end.  Their lifecycle services stay up (served on the service poll), so
``ros2 lifecycle set /plant_node deactivate`` pauses the composed graph as the separate one.  Every message still goes over its topic (Fast DDS delivers between
endpoints of one participant in the writer's thread, without a transport or a receive thread),
so the recorder, ``ros2 topic echo`` and the input checks (the writer's gid) see exactly what
they see in the separate-process graph; a composed lockstep run gives byte-identical message
data on every topic but ``timing`` (``test/test_ros_composed.py``).

What the one loop waits on: the control-path subscriptions of the three nodes (``commands``,
``measurements``, ``observer/estimate``, the ``/clock`` of ``use_sim_time``).  Not in the wait
set, taken on a wall-clock poll instead (``RECORDER_POLL_S``, ``SERVICE_POLL_S``): the
recorder's ~20 subscriptions (it is off the control path; ``clutch run``'s recorder batches
the same way; it subscribes to a topic once a publisher of it is discovered,
:meth:`clutch_ros.recorder.BagRecorder.refresh`) and the parameter and lifecycle services
(answered within ``SERVICE_POLL_S``).  An inactive node's subscriptions are not in the wait set
(its messages wait in the readers' history, as in its own process).  A wait set
is rebuilt on every wait, so each entity in it costs every wait (~0.5 us); the per-step loop
cost is in ``docs/ros.md`` (composed graph).

Processes: :func:`main` is the composed process (``python -m clutch_ros.composed``, the
``composed_graph`` executable of ``ros2 run`` / the launch file's ``composed:=true``);
:func:`run_composed` is ``clutch run --composed``: it starts that process on a private
domain (single-threaded numerics, as every node process: :data:`~clutch_ros.launcher.NUMERIC_THREAD_ENV`),
shows the progress and returns the same result dict as :func:`clutch_ros.graph_run.run_graph`.
The separate-process graph stays the default (HIL: a node per process, killable, restartable).

Real time: the composed process can run its thread under ``SCHED_FIFO`` (``--rt-priority``;
root or ``RLIMIT_RTPRIO``), and collects and freezes the garbage of the start-up
(``gc.freeze``) so that the collector never walks the model objects during the run.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np
import rclpy
from rclpy.guard_condition import GuardCondition
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from clutch_core import topics as T
from clutch_core.config import ConfigError
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_ros import steptrace
from clutch_ros.graph_params import RunParams
from clutch_ros.graph_run import (EXPECTED_PUBLISHERS, RECORDER_NODE, _Progress, check_run_args, node_commands,
                                  parse_extra, wrapper_executable)
from clutch_ros.launcher import allocate_domain, node_env, set_fifo
from clutch_ros.lockstep import answer
from clutch_ros.node_common import batch_dds_threads, ensure_log_dir, pin_process, start_signal_thread
from clutch_ros.params import Block, check_files, load_block
from clutch_ros.plant_node import PlantNode
from clutch_ros.rclpy_private import take_message, take_request, take_serialized_with_publisher, wait_set
from clutch_ros.recorder import BagRecorder
from clutch_ros.tcu_node import TcuNode
from clutch_ros.thermal_node import ThermalNode

__all__ = ["GraphLoop", "run_composed", "main", "COMPOSED_NODE", "RECORDER_POLL_S", "SERVICE_POLL_S"]

#: the name of the composed process in logs and in ``clutch run``'s results
COMPOSED_NODE = "composed_graph"
#: [s] wall time between two takes of the recorder's subscriptions (off the control path;
#: at <= 2 ms per lockstep step that is <= 80 messages per topic, far below the QoS depth 1000)
RECORDER_POLL_S = 0.01
#: [s] wall time between two polls of the nodes' parameter services (``ros2 param`` answered within it)
SERVICE_POLL_S = 0.05
#: [bytes] real time: the composed recorder closes the bag's MCAP chunk at this size (rosbags: 1 MiB)
RT_CHUNK_BYTES = 64 * 1024
#: [s] wall time between two progress lines of the composed process (read by :func:`run_composed`)
PROGRESS_EVERY_S = 0.2
PROGRESS_TAG = "composed-progress "


def wire_padded(handler: Callable[[bytes], None]) -> Callable[[bytes], None]:
    """``handler`` of a raw subscription, fed the payload as it goes over a transport.

    A sample delivered between endpoints of one participant is the writer's serialized
    payload as it is; over a transport Fast DDS pads it with zeros to a multiple of 4 bytes
    (the RTPS serialized payload).  The raw CDR of :mod:`clutch_ros.cdr` is padded already;
    the messages rclpy serializes (``diagnostics``, ``timing``, ``graph/parameters``) are not.
    So the composed recorder pads what it takes: the bag bytes are those of the separate
    processes (the padding is after the last field: no reader decodes it)."""
    def on_raw(data: bytes) -> None:
        pad = -len(data) % 4
        handler(data + b"\x00" * pad if pad else data)
    return on_raw


def close_chunk_over(writer, max_bytes: int) -> bool:
    """Close the pending MCAP chunk of a rosbags ``Writer`` once it holds more than ``max_bytes``.

    rosbags (0.11) closes a chunk at 1 MiB, and closing one writes its message index in a
    Python loop: ~10,000 messages, a 5-16 ms pause in one go, which in the composed real-time
    graph is a late tick (the same tick of every run, ~10.7 s in).  Smaller chunks spread that
    cost evenly (the bag is the same standard MCAP, with more chunks).  Uses rosbags' writer
    internals (``storage.chunk.bio``, ``storage.close_chunk``): another version or storage
    without them -> nothing happens (False)."""
    st = getattr(writer, "storage", None)
    bio = getattr(getattr(st, "chunk", None), "bio", None)
    if bio is None or not callable(getattr(st, "close_chunk", None)):
        return False
    if bio.tell() > max_bytes:
        st.close_chunk()
        return True
    return False


def _take(sub, handler) -> int:
    """Take every waiting message of ``sub`` into ``handler`` (as :class:`clutch_ros.lockstep.Poller`)."""
    n = 0
    if getattr(handler, "wants_publisher", False):
        while (got := take_serialized_with_publisher(sub)) is not None:
            handler(*got)
            n += 1
        return n
    while (msg := take_message(sub)) is not None:
        handler(msg)
        n += 1
    return n


class GraphLoop:
    """One wait set over the subscriptions of several nodes, wall-clock ticks and polls.

    The plant runs its own loop with this object as its wait set (``spin_once``,
    ``spin_until``, ``take_all``, ``interrupted``: :class:`clutch_ros.lockstep.Poller`'s
    surface), so every wait of the plant serves the TCU and the observer as well.
    ``cpu_ns``: thread CPU of each member's callbacks (and ``"loop"``: the waits and the
    wait-set building) while :attr:`accounting` is on.
    """

    def __init__(self, context, stop: Callable[[], bool] = lambda: False):
        self.context = context
        self._stop = stop
        self._members: list[tuple[str, object, Callable[[], list]]] = []
        self._polled: list[tuple[str, Callable[[], list]]] = []
        self._services: list = []           # (service, its node's logger)
        self._ticks: list[list] = []          # [next_due_monotonic, period_s, fn]
        self._next_due = float("inf")
        self._entries: list[tuple[object, Callable, str]] = []
        self._sig = None
        self._ws = None
        self.interrupted = False
        self.stale = False                  # (the Poller surface: a loop is never stale)
        self.accounting = False
        self.cpu_ns: dict[str, int] = {"loop": 0}
        self.spins = 0
        self.wait_wall_ns = 0               # wall time inside the waits while accounting
        self.tick_max_ns: dict[str, int] = {}   # the longest call of each tick (wall)
        self.requests_served = 0
        # in every wait: a wait set is never empty (every node inactive: only ticks and
        # services), and request_stop (the signal thread) wakes the wait at once
        self._guard = GuardCondition(None, None, context)

    def request_stop(self) -> None:
        """Wake the wait (signal-safe); the loop then asks ``stop()``."""
        try:
            self._guard.trigger()
        except Exception:  # noqa: BLE001 - already destroyed
            pass

    # -- what the loop serves --------------------------------------------------------------
    def add_node(self, name: str, node, subscriptions: Callable[[], list] | None = None) -> None:
        """Serve ``node``'s subscriptions from the wait set (default: every subscription of the
        node with its callback while the node is active, as :meth:`ManagedNode.run
        <clutch_ros.node_common.ManagedNode.run>`; the set is re-read after every tick) and its
        services on the service poll."""
        def active_subs():
            return [(s, s.callback) for s in node.subscriptions] if getattr(node, "active", True) else []
        self._members.append((name, node, subscriptions or active_subs))
        self._services.extend((srv, node.get_logger()) for srv in node.services)
        self.cpu_ns.setdefault(name, 0)
        self._sig = None

    def add_polled(self, name: str, subscriptions: Callable[[], list], node=None,
                   period_s: float = RECORDER_POLL_S) -> None:
        """Take ``subscriptions`` (``[(sub, handler)]``) every ``period_s`` without waiting on them."""
        self._polled.append((name, subscriptions))
        self.cpu_ns.setdefault(name, 0)
        if node is not None:
            self._services.extend((srv, node.get_logger()) for srv in node.services)
        self.add_tick(period_s, lambda: self._take_polled(subscriptions), name)

    def add_tick(self, period_s: float, fn: Callable[[], None], name: str = "ticks") -> None:
        """Call ``fn`` every ``period_s`` of wall time (steady clock; no catch-up bursts); its
        thread CPU counts to ``cpu_ns[name]``."""
        self._ticks.append([time.monotonic() + period_s, period_s, fn, name])
        self.cpu_ns.setdefault(name, 0)
        self._next_due = min(t[0] for t in self._ticks)

    def start_service_poll(self, period_s: float = SERVICE_POLL_S) -> None:
        self.add_tick(period_s, self._serve, "services")

    # -- internals -------------------------------------------------------------------------
    def _signature(self):
        return tuple(id(s) for _, _, subs in self._members for s, _ in subs())

    def _rebuild(self) -> None:
        self._entries = [(s, h, name, s.handle.pointer) for name, _, subs in self._members for s, h in subs()]
        self._ws = wait_set(self.context, len(self._entries), 1, 0)
        self._sig = self._signature()

    @staticmethod
    def _take_polled(subscriptions) -> None:
        for sub, handler in subscriptions():
            _take(sub, handler)

    def _serve(self) -> None:
        for srv, logger in self._services:
            while (got := take_request(srv)) is not None:
                answer(srv, *got, logger)
                self.requests_served += 1

    def _run_ticks(self, now: float) -> None:
        ran = False
        acc = self.accounting
        for t in self._ticks:
            if now >= t[0]:
                t[0] += t[1]
                if t[0] < now:
                    t[0] = now + t[1]
                c0 = time.thread_time_ns() if acc else 0
                w0 = time.monotonic_ns()
                t[2]()
                w = time.monotonic_ns() - w0
                if w > self.tick_max_ns.get(t[3], 0):
                    self.tick_max_ns[t[3]] = w
                if acc:
                    self.cpu_ns[t[3]] += time.thread_time_ns() - c0
                ran = True
        self._next_due = min(t[0] for t in self._ticks)
        if ran and self._signature() != self._sig:     # a tick created or destroyed a subscription
            self._rebuild()

    # -- the Poller surface ----------------------------------------------------------------
    def spin_once(self, timeout_s: float) -> int:
        """Wait up to ``timeout_s`` (or the next tick) for a message on the wait set, take
        every ready subscription into its handler, run the due ticks; -> messages taken."""
        acc = self.accounting
        c0 = time.thread_time_ns() if acc else 0
        if self._sig is None:
            self._rebuild()
        self.spins += 1
        timeout_s = min(timeout_s, self._next_due - time.monotonic())
        ws = self._ws
        ws.clear_entities()
        for sub, _, _, _ in self._entries:
            ws.add_subscription(sub.handle)
        ws.add_guard_condition(self._guard.handle)
        if acc:
            w0 = time.monotonic_ns()
            ws.wait(max(0, int(timeout_s * 1e9)))
            self.wait_wall_ns += time.monotonic_ns() - w0
        else:
            ws.wait(max(0, int(timeout_s * 1e9)))
        if self._stop() or not self.context.ok():
            self.interrupted = True
            return 0
        ready = ws.get_ready_entities("subscription")
        n = 0
        if ready:
            ready = set(ready)
            for sub, handler, name, ptr in self._entries:
                if ptr in ready:
                    if acc:
                        c1 = time.thread_time_ns()
                        n += _take(sub, handler)
                        c2 = time.thread_time_ns()
                        self.cpu_ns[name] += c2 - c1
                        c0 += c2 - c1               # not the loop's
                    else:
                        n += _take(sub, handler)
        now = time.monotonic()
        if now >= self._next_due:
            c1 = time.thread_time_ns() if acc else 0
            self._run_ticks(now)
            if acc:
                c0 += time.thread_time_ns() - c1       # the ticks count to their own names
        if acc:
            self.cpu_ns["loop"] += time.thread_time_ns() - c0
        return n

    def spin_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not done():
            if self.interrupted:
                return False
            left = deadline - time.monotonic()
            if left <= 0.0:
                return done()
            self.spin_once(min(left, 0.5))
        return True

    def take_all(self) -> int:
        n = sum(_take(s, h) for s, h, _, _ in self._entries)
        for _, subs in self._polled:
            n += sum(_take(s, h) for s, h in subs())
        return n

    def destroy(self) -> None:
        self._ws = None
        try:
            self._guard.destroy()
        except Exception:  # noqa: BLE001 - context already gone
            pass


class _PlantView:
    """The loop as the plant's wait set (``PlantNode.work(poller)``): a wait for a command ends
    when a lifecycle transition pauses the plant (as :class:`clutch_ros.lockstep.Poller`'s);
    its ``destroy`` leaves the loop running for the other nodes' last messages."""

    def __init__(self, loop: GraphLoop, node):
        self._loop = loop
        self._node = node

    def __getattr__(self, name):
        return getattr(self._loop, name)

    def spin_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        self._loop.spin_until(lambda: done() or not self._node.active, timeout_s)
        return done()

    def destroy(self) -> None:
        pass


def _tick_of(node) -> tuple[float, Callable[[], None]] | None:
    """A configured node's wall-clock tick (what :meth:`ManagedNode.tick_work
    <clutch_ros.node_common.ManagedNode.tick_work>` calls in its own process), called only while
    the node is active (``on_tick`` looked up at each call: configure sets it)."""
    period = getattr(node, "tick_period_s", None)
    if not period or getattr(node, "on_tick", None) is None:
        return None

    def tick():
        if node.active:
            node.on_tick()
    return period, tick


def bring_up(nodes: dict) -> int | None:
    """Configure thermal, TCU, plant, then activate them in the same order (``clutch run``'s
    order, :mod:`clutch_ros.lifecycle_ctl`), in-process; -> None, or the exit code when a node
    refused (2: its parameters, the one line is printed by the node)."""
    order = ("thermal_node", "tcu_node", "plant_node")
    for name in order:
        if nodes[name].trigger_configure() != TransitionCallbackReturn.SUCCESS:
            return 2 if nodes[name].config_error else 1
    for name in order:
        if nodes[name].trigger_activate() != TransitionCallbackReturn.SUCCESS:
            return 1
    return None


def _default_scenario() -> str:
    return load_block([], "plant_node", Block(None, RunParams)).scenario


def _parse(argv):
    """``[options] [--ros-args ...]`` -> (options, the ROS arguments every node gets)."""
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        own, ros = argv[:i], argv[i:]
    else:
        own, ros = argv, []
    ap = argparse.ArgumentParser(prog=COMPOSED_NODE, description="plant, TCU and observer (and the recorder) in one "
                                 "process, one wait set (clutch_ros.composed)")
    ap.add_argument("--scenario", default=None, help="scenario name or YAML (default: graph.yaml's)")
    ap.add_argument("--engagements", "-n", type=int, default=0, help="load cycles (0: the scenario's load_cycles)")
    ap.add_argument("--realtime", default="false", choices=("true", "false"), help="wall-clock 100 Hz mode")
    ap.add_argument("--controller", default=None, help="controller of tcu_node (default: graph.yaml's)")
    ap.add_argument("--param", action="append", default=[], metavar="NODE:NAME:=VALUE")
    ap.add_argument("--bag", default=None, help="record every topic into this new rosbag2 (in this process)")
    ap.add_argument("--measurement-readers-extra", default="",
                    help="comma-separated extra readers the plant waits for (e.g. rosbag2_recorder)")
    ap.add_argument("--result", default=None, help="write the outcome as JSON to this file")
    ap.add_argument("--rt-priority", type=int, default=0, help="SCHED_FIFO priority of the thread (0: none)")
    ap.add_argument("--cpu", type=int, default=-1, help="pin the process to this CPU index (-1: no pinning)")
    ap.add_argument("--progress", action="store_true", help=f"print '{PROGRESS_TAG}<sim s>' lines")
    return ap.parse_args(own), _without_node_rename(ros)


def _without_node_rename(ros: list[str]) -> list[str]:
    """The process's ROS arguments without a ``__node`` remap (it would give all three nodes
    one name: each node keeps its own; ``ros2 run ... --ros-args -r __node:=x`` has no meaning here)."""
    out, i = [], 0
    while i < len(ros):
        if ros[i] in ("-r", "--remap") and i + 1 < len(ros) and ros[i + 1].startswith("__node:="):
            i += 2
            continue
        out.append(ros[i])
        i += 1
    return out


def main(argv=None) -> int:
    """The composed process; exit 0 (done or stopped by a signal), 1 (incomplete), 2 (bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        opts, ros = _parse(argv)
        check_files(ros)
        scenario_arg = opts.scenario or _default_scenario()
        scenario = load_scenario(scenario_arg)
        engagements = opts.engagements or scenario.load_cycles
        cmds = node_commands(scenario_arg, scenario, engagements, realtime=opts.realtime == "true",
                             controller=opts.controller, extra=parse_extra(opts.param), recorder=opts.bag is not None)
        if opts.measurement_readers_extra:
            readers = ["tcu_node", "thermal_node"] + [r for r in opts.measurement_readers_extra.split(",") if r]
            cmds["plant_node"] += ["-p", f"graph.measurement_readers:=[{', '.join(readers)}]"]
        if opts.rt_priority > 0 and opts.realtime != "true":
            raise ConfigError("--rt-priority: only with --realtime true (a lockstep graph computes all the time)")
        if opts.bag and Path(opts.bag).exists():
            raise ConfigError(f"{opts.bag}: --bag: exists already (rosbag2 directories are never overwritten)")
    except ConfigError as exc:
        print(f"{COMPOSED_NODE}: error: {exc}", file=sys.stderr, flush=True)
        return 2
    ensure_log_dir()
    # SIGINT/SIGTERM taken by a sigwait thread, blocked everywhere else (before rcl starts its
    # threads; OSQP's own SIGINT handler during a solve never sees one): node_common.node_main's
    stop = start_signal_thread()
    rclpy.init(args=["composed", *(ros or ["--ros-args"])], signal_handler_options=SignalHandlerOptions.NO)
    steptrace.enable(COMPOSED_NODE)
    loop = GraphLoop(rclpy.get_default_context(), stop=lambda: stop["sig"] is not None)
    stop["node"] = loop                 # a signal wakes the loop's wait
    nodes = {}
    recorder = rec_node = None
    result = {"completed": False, "signal": None, "sim_s": 0.0}
    try:
        try:
            for name, cls in (("thermal_node", ThermalNode), ("tcu_node", TcuNode), ("plant_node", PlantNode)):
                node_args = ["--ros-args", *cmds[name], *ros[1:]]
                nodes[name] = cls([COMPOSED_NODE, *node_args], cli_args=node_args, use_global_arguments=False)
        except ConfigError as exc:
            print(f"{COMPOSED_NODE}: error: {exc}", file=sys.stderr, flush=True)
            return 2
        refused = bring_up(nodes)
        if refused is not None:
            return refused
        plant = nodes["plant_node"]
        for name in ("thermal_node", "tcu_node", "plant_node"):
            loop.add_node(name, nodes[name])
            tick = _tick_of(nodes[name])
            if tick:
                loop.add_tick(*tick, name)
        if opts.bag:
            realtime = opts.realtime == "true"
            # as clutch run's recorder: its clock is ROS time (/clock in lockstep), its log time
            # that clock at reception
            rec_node = rclpy.create_node(RECORDER_NODE, parameter_overrides=[
                Parameter("use_sim_time", value=not realtime)])
            gated = {t: ty for t, ty in T.TOPIC_TYPES.items() if t != T.MEASUREMENTS}
            recorder = BagRecorder(rec_node, opts.bag, gated, 1000, custom={
                "clutch_tcu.scenario": scenario.name, "clutch_tcu.engagements": str(engagements),
                "clutch_tcu.mode": "realtime" if realtime else "lockstep",
                "clutch_tcu.graph": "composed"})
            padded = {"src": None, "subs": []}

            def recorder_subs():
                src = recorder.subscriptions        # a new list after each change (refresh, add)
                if padded["src"] is not src:
                    # the raw topic subscriptions padded; the time source's /clock one as it is
                    padded["subs"] = [(sub, wire_padded(h) if getattr(sub, "raw", False) else h) for sub, h in src]
                    padded["src"] = src
                return padded["subs"]
            loop.add_polled("recorder", recorder_subs, rec_node)
            if realtime:
                loop.add_tick(RECORDER_POLL_S, lambda: close_chunk_over(recorder.writer, RT_CHUNK_BYTES), "recorder")
            gate = {"open": False}
            expected = {t: n for t, n in EXPECTED_PUBLISHERS.items() if not (realtime and t == T.CLOCK)}

            def recorder_gate():
                # subscribe to topics whose publishers appeared; as clutch run's recorder: the
                # measurements only once every expected publisher is discovered and matched
                recorder.refresh()
                if not gate["open"] and all(rec_node.count_publishers(t) >= n for t, n in expected.items()) \
                        and recorder.matched():
                    recorder.add(T.MEASUREMENTS, T.TOPIC_TYPES[T.MEASUREMENTS])
                    gate["open"] = True
            loop.add_tick(0.05, recorder_gate, "recorder")
        loop.start_service_poll()
        tc = scenario_plant_params(scenario).sim.control_period_s
        total_s = int(round(scenario.cycle_s / tc)) * engagements * tc
        last_ns = int(round(total_s * 1e9))
        marks = {}

        def watch():
            sim_s = plant.core.k * tc
            now = time.monotonic()
            if sim_s > 0 and "t0" not in marks:
                marks["t0"], marks["cpu0"] = now, time.thread_time_ns()
                marks["k0"] = plant.core.k
                loop.accounting = True
            if opts.progress and now - marks.get("shown", 0.0) >= PROGRESS_EVERY_S:
                marks["shown"] = now
                print(f"{PROGRESS_TAG}{sim_s:.3f}", flush=True)
        loop.add_tick(0.01, watch, "loop")
        batch_dds_threads()                 # the DDS timer thread does not preempt the node thread
        pin_process(opts.cpu)
        result["priority"] = set_fifo(os.getpid(), opts.rt_priority) if opts.rt_priority > 0 else "SCHED_OTHER"
        gc.collect()
        gc.freeze()                         # start-up objects (models, rclpy) out of every later collection
        gc_pause = {"t0": 0, "max_ns": [0, 0, 0], "n": [0, 0, 0]}

        def on_gc(phase, info):
            if phase == "start":
                gc_pause["t0"] = time.monotonic_ns()
            else:
                g, d = info["generation"], time.monotonic_ns() - gc_pause["t0"]
                gc_pause["n"][g] += 1
                gc_pause["max_ns"][g] = max(gc_pause["max_ns"][g], d)
        gc.callbacks.append(on_gc)
        # the plant's active work with the loop as its wait set (ManagedNode.run's loop, over
        # the one wait set): returns when the manoeuvre is done; a pause (deactivate through
        # the lifecycle service) waits here for the activation
        view = _PlantView(loop, plant)
        while not loop.interrupted and not plant.shut_down and loop.context.ok():
            if plant.active:
                if plant.work(view):
                    break
            else:
                loop.spin_once(0.5)
        rc = plant.exit_code
        t_end = time.monotonic()
        cpu_end = time.thread_time_ns()
        loop.accounting = False
        if "t0" in marks and plant.core.done:
            steps = plant.core.k - marks["k0"]
            wall = t_end - marks["t0"]
            result["stepping_wall_s"] = wall
            result["stepping_rtf"] = steps * tc / wall if wall > 0 else float("nan")
            result["cpu_ms_per_step"] = {k: v / steps / 1e6 for k, v in loop.cpu_ns.items()}
            result["cpu_ms_per_step"]["plant_node step"] = (
                (cpu_end - marks["cpu0"]) - sum(loop.cpu_ns.values())) / steps / 1e6
            result["cpu_ms_per_step_total"] = (cpu_end - marks["cpu0"]) / steps / 1e6
            result["spins_per_step"] = loop.spins / max(plant.core.k, 1)
            result["wait_wall_ms_per_step"] = loop.wait_wall_ns / steps / 1e6
        # the observer's and the TCU's last messages, then what is still in flight (as clutch run)
        end = time.monotonic() + 5.0
        final = [T.TRUTH_DRIVELINE, T.TRUTH_CLUTCH_STATE, T.OBSERVER_ESTIMATE]
        while recorder is not None and plant.core.done and time.monotonic() < end and not loop.interrupted:
            loop.spin_once(0.01)
            loop.take_all()
            if all(recorder.has_stamp(t, last_ns) for t in final):
                break
        end = time.monotonic() + 0.3
        while time.monotonic() < end and not loop.interrupted:
            loop.spin_once(0.05)
        loop.take_all()
        result["sim_s"] = plant.core.k * tc
        result["completed"] = bool(plant.core.done and rc == 0 and
                                   (recorder is None or recorder.has_stamp(T.TRUTH_DRIVELINE, last_ns)))
        result["signal"] = stop["sig"]
        result["missed_deadlines"] = plant.missed_deadlines
        result["gc"] = {"collections": gc_pause["n"], "max_pause_ms": [x / 1e6 for x in gc_pause["max_ns"]]}
        result["tick_max_ms"] = {k: v / 1e6 for k, v in loop.tick_max_ns.items()}
        if plant.jitter_s:
            late = np.asarray(plant.jitter_s) * 1e3
            result["lateness_ms"] = {"p50": float(np.percentile(late, 50)), "p99": float(np.percentile(late, 99)),
                                     "max": float(late.max()), "ticks": int(late.size),
                                     "max_at_tick": int(late.argmax()),
                                     "late_over_period_at": np.nonzero(late > tc * 1e3)[0].tolist()[:50]}
        return 0 if result["completed"] or stop["sig"] is not None else 1
    finally:
        if recorder is not None:
            loop.take_all() if rclpy.ok() else None
            recorder.close()
            result["messages"] = dict(recorder.counts)
        for node in (*nodes.values(), rec_node):
            if node is not None:
                try:
                    node.destroy_node()
                except Exception:  # noqa: BLE001 - context may already be gone
                    pass
        rclpy.try_shutdown()
        if opts.result:
            Path(opts.result).write_text(json.dumps(result))


def _last_progress(log_path: Path) -> float | None:
    try:
        with open(log_path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 4096))
            tail = f.read().decode(errors="replace")
    except OSError:
        return None
    for ln in reversed(tail.splitlines()):
        if ln.startswith(PROGRESS_TAG):
            try:
                return float(ln[len(PROGRESS_TAG):])
            except ValueError:          # a line still being written
                continue
    return None


def _last_error_line(log_path: Path) -> str:
    try:
        lines = [ln.strip() for ln in log_path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    errs = [ln for ln in lines if ": error: " in ln]
    return (errs or lines or [""])[-1]


def run_composed(scenario_arg: str, engagements: int, bag: Path, *, realtime: bool = False,
                 controller: str | None = None, domain_id: int | None = None, progress: bool = True,
                 extra_params: dict[str, list[str]] | None = None, log_dir: Path | None = None,
                 rt_priority: int = 0, cpu: int = -1, wrappers: bool = False, on_start=None) -> dict:
    """``clutch run --composed``: the composed process (:func:`main`) on a private domain, which
    records the bag itself; -> the keys of :func:`clutch_ros.graph_run.run_graph` (``node_exit``
    has the one process) plus the composed process's own figures (``cpu_ms_per_step``: thread
    CPU of each node's callbacks, of the plant's step and of the loop; ``lateness_ms``).
    ``on_start(proc)``: called with the :class:`subprocess.Popen` (the bench reads its CPU)."""
    bag, scenario = check_run_args(scenario_arg, engagements, bag, realtime, rt_priority)
    tc = scenario_plant_params(scenario).sim.control_period_s
    total_s = int(round(scenario.cycle_s / tc)) * engagements * tc
    log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix="clutch_run_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    result_file = log_dir / f"{COMPOSED_NODE}.json"
    log_path = log_dir / f"{COMPOSED_NODE}.log"
    args = ["--scenario", scenario_arg, "--engagements", str(engagements), "--bag", str(bag),
            "--realtime", "true" if realtime else "false", "--result", str(result_file), "--progress",
            "--rt-priority", str(rt_priority), "--cpu", str(cpu)]
    if controller:
        args += ["--controller", controller]
    for node, items in (extra_params or {}).items():
        args += [a for it in items for a in ("--param", f"{node}:{it}")]
    if wrappers:
        head = [wrapper_executable(COMPOSED_NODE)]
    else:
        head = [sys.executable, "-m", "clutch_ros.composed"]
    lease = allocate_domain(domain_id)
    env = node_env(lease.domain_id)
    stop = {"sig": None}

    def on_signal(signum, frame):  # noqa: ARG001
        stop["sig"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    bar = _Progress(total_s, progress)
    out = {"completed": False, "signal": None, "bag": str(bag), "domain_id": lease.domain_id, "node_exit": {},
           "log_dir": str(log_dir), "sim_s": 0.0, "total_s": total_s, "composed": True}
    t0 = time.monotonic()
    proc = None
    try:
        with open(log_path, "wb") as log:
            proc = subprocess.Popen([*head, *args], env=env, stdin=subprocess.DEVNULL, stdout=log,
                                    stderr=subprocess.STDOUT, process_group=0)
            if on_start is not None:
                on_start(proc)
            forwarded = False
            while proc.poll() is None:
                time.sleep(0.1)
                sim_s = _last_progress(log_path)
                if sim_s is not None:
                    out["sim_s"] = sim_s
                    bar.update(sim_s)
                if stop["sig"] is not None and not forwarded:
                    os.killpg(proc.pid, signal.SIGINT)       # the composed process closes the bag
                    forwarded = True
            rc = proc.wait()
    finally:
        if proc is not None and proc.poll() is None:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(proc.pid, sig)
                    proc.wait(5.0)
                    break
                except (subprocess.TimeoutExpired, ProcessLookupError):
                    continue
        for s, h in old.items():
            signal.signal(s, h)
        lease.release()
    out["node_exit"][COMPOSED_NODE] = rc
    if rc == 2:                         # refused its input (a node's parameters): its one line
        raise ConfigError(_last_error_line(log_path) or f"{COMPOSED_NODE}: refused to start (exit 2)")
    if result_file.exists():
        out.update(json.loads(result_file.read_text()))
    if stop["sig"] is not None:
        out["signal"] = stop["sig"]
    bar.update(out["sim_s"], force=True)
    bar.close()
    out["wall_s"] = time.monotonic() - t0
    out["bag_bytes"] = sum(f.stat().st_size for f in bag.glob("*")) if bag.exists() else 0
    return out


if __name__ == "__main__":
    sys.exit(main())
