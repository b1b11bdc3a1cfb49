"""What the three node modules share: run parameters, start-up validation, the main() shape.

``main()`` of every node follows the Jazzy pattern (``demo_nodes_py`` talker)::

    check every --params-file is YAML (one-line error, exit 2, before rcl parses it)
    rclpy.init(args)
    try:   node = Cls(); [autostart: configure, activate]; node.run()
    except (KeyboardInterrupt, ExternalShutdownException): pass
    finally: node.destroy_node(); rclpy.try_shutdown()

The three nodes are managed (lifecycle) nodes, :class:`ManagedNode`: ``on_configure`` reads
and validates the parameters, builds the pure core and creates the (lifecycle) publishers and
the subscriptions; ``on_activate`` starts the work (the plant: its start gate, then stepping);
``on_deactivate`` pauses it (nothing is taken from the subscriptions while inactive: the
messages wait in the reader's history, so a paused lockstep graph resumes where it stopped);
``on_cleanup`` destroys what ``on_configure`` made; ``on_shutdown`` ends :meth:`ManagedNode.run`.
The transitions come through the standard services (``/<node>/change_state``,
``get_state``, ...), served by the node's own wait set (:mod:`clutch_ros.lockstep`) like the
parameter services, or, with the ``autostart`` parameter (graph.yaml: true), from ``main()``.

A :class:`ConfigError` raised while the node declares/validates its parameters is
printed as one line ``<node>: error: <file>: <field>: <what>``: with autostart the node exits
with code 2; a managed node stays unconfigured (the configure transition fails) and the
same line is the last of its output (``clutch run`` reports it, exit 2).
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import tempfile
import threading
import time
from typing import Callable, Sequence

from rcl_interfaces.msg import ParameterDescriptor  # noqa: F401
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from clutch_core.config import ConfigError
from clutch_plant.scenario import load_scenario
from clutch_ros.graph_params import RunParams
from clutch_ros.params import Block, NodeParams, check_files, shipped_files
from clutch_ros import steptrace
from clutch_ros.lockstep import Poller

__all__ = ["ManagedNode", "declare_node_params", "node_main", "missing_peers", "gate", "gate_text", "ensure_log_dir", "batch_dds_threads", "pin_process",
           "set_process_affinity"]

def declare_run_params(node, node_name: str, argv: Sequence[str]):
    """Declare the run parameters (``scenario``, ``engagements``, ``autostart``) on ``node``;
    returns ``(NodeParams, RunParams)`` (the node's other blocks follow in
    :func:`declare_node_params`)."""
    params = NodeParams(node, node_name, argv)
    (run,) = params.declare((Block(None, RunParams),), shipped_files(None))
    return params, run


def declare_node_params(params: NodeParams, run: RunParams, node_name: str, blocks):
    """Declare ``blocks`` (:class:`clutch_ros.params.NodeParams`: shipped defaults, then
    ``--params-file`` and ``-p``) after the run parameters and refuse unknown keys.

    Returns ``(scenario, engagements, [one dataclass per block])``; ``engagements`` 0 (the
    shipped default) is the scenario's ``load_cycles``, as ``clutch run`` without ``-n``."""
    scenario = load_scenario(run.scenario)
    values = params.declare(blocks, shipped_files(node_name, scenario))
    params.check_unknown()
    return scenario, run.engagements_of(scenario), values


SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE


class ManagedNode(LifecycleNode):
    """A graph node as a managed (lifecycle) node; no process-global state, so several can
    live in one process (each with its own ``argv`` for ``--params-file``/``-p``).

    Subclasses set ``NODE_NAME`` and ``BLOCKS`` and implement :meth:`build` (the part of
    ``on_configure`` after the parameters: core, publishers, subscriptions), :meth:`teardown`
    (undo it) and :meth:`work` (one slice of the active work; True when the node is done and
    ``run`` should return).  Construction only declares the run parameters: ``Cls(argv)``,
    ``Cls(argv, context=ctx)``, ``Cls(argv, namespace="/car1")``.
    """

    NODE_NAME = ""
    BLOCKS: tuple = ()

    def __init__(self, argv=None, *, node_name: str | None = None, **node_kwargs):
        super().__init__(node_name or self.NODE_NAME, **node_kwargs)
        self.argv = list(sys.argv if argv is None else argv)
        self.config_error: str | None = None
        self.active = False
        self.shut_down = False
        self.configured = False
        self._declared = None           # (scenario, engagements, values): parameters are read-only
        self.owns_process = False       # node_main: this node is the process (CPU pinning)
        self._pinned = False
        self._next_tick = None
        # SIGINT/SIGTERM (node_main's Python handler, or a composing process): request_stop
        self.stop_requested = False
        self.stop_guard = self.create_guard_condition(lambda: None)
        self._params, self.run_params = declare_run_params(self, self.NODE_NAME, self.argv)
        self.autostart = self.run_params.autostart

    # -- lifecycle transitions (called by the change_state service or by main) --------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            if self._declared is None:
                self._declared = declare_node_params(self._params, self.run_params, self.NODE_NAME, self.BLOCKS)
            self.build(*self._declared)
        except ConfigError as exc:
            self.config_error = f"{self.NODE_NAME}: error: {exc}"
            self.teardown()
            print(self.config_error, file=sys.stderr, flush=True)
            return FAILURE
        self.configured = True
        if self.owns_process:
            # the start-up's objects (models, QP solvers, rclpy) out of every later collection:
            # a full collection walked them all, a pause of tens of ms (missed real-time deadlines)
            gc.collect()
            gc.freeze()
        if self.owns_process and not self._pinned:
            self._pinned = True
            batch_dds_threads()                 # the DDS timer thread does not preempt the node
            cpu = pin_process(self.graph.cpu_index)
            if cpu is not None:
                self.get_logger().info(f"pinned to CPU {cpu} (graph.cpu_index)")
        self.get_logger().info("configured")
        return super().on_configure(state)

    def on_activate(self, state) -> TransitionCallbackReturn:
        ret = super().on_activate(state)          # enables the lifecycle publishers
        self.active = True
        self.resumed()
        self.get_logger().info("activated")
        return ret

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self.active = False
        self.get_logger().info("deactivated: paused")
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self.teardown()
        self.configured = False
        self.get_logger().info("cleaned up")
        return super().on_cleanup(state)

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self.active = False
        self.shut_down = True
        self.teardown()
        self.configured = False
        return SUCCESS

    # -- what a node implements ------------------------------------------------------------
    def build(self, scenario, engagements, values) -> None:
        raise NotImplementedError

    def teardown(self) -> None:
        """Destroy what :meth:`build` made (the publishers and subscriptions)."""

    def resumed(self) -> None:
        """Called on every activation (after a pause: reset wall-clock references)."""
        self._next_tick = None

    def tick_work(self, poller: Poller, period_s: float, on_tick) -> None:
        """One wait for messages and requests, then ``on_tick`` every ``period_s`` of wall
        time (steady clock) instead of an rclpy timer (what :func:`lockstep.spin_fast` did)."""
        now = time.monotonic()
        if self._next_tick is None:
            self._next_tick = now + period_s
        timeout = max(0.0, min(0.5, self._next_tick - now))
        poller.spin_once(timeout if timeout > 0 else 1e-6)
        if not self.active or poller.stale or poller.interrupted:
            return
        now = time.monotonic()
        if now >= self._next_tick:
            self._next_tick += period_s
            if self._next_tick < now:       # fell behind: no burst of catch-up ticks
                self._next_tick = now + period_s
            on_tick()

    def work(self, poller: Poller) -> bool:
        raise NotImplementedError

    def destroy_entities(self, *entities) -> None:
        for e in entities:
            if e is None:
                continue
            if e in self.subscriptions:
                self.destroy_subscription(e)
            elif e in self.publishers:
                self.destroy_lifecycle_publisher(e)

    # -- the node's thread -----------------------------------------------------------------
    def request_stop(self) -> None:
        """End :meth:`run` (signal-safe: a flag and a guard condition that wakes the wait)."""
        self.stop_requested = True
        try:
            self.stop_guard.trigger()
        except Exception:  # noqa: BLE001 - already destroyed
            pass

    def autostart_now(self) -> int | None:
        """``autostart``: configure and activate; returns 2 if the parameters are refused."""
        if self.trigger_configure() != SUCCESS:
            return 2 if self.config_error else 1
        if self.trigger_activate() != SUCCESS:
            return 1
        return None

    def run(self) -> int:
        """Serve the node's services (lifecycle, parameters) at all times; while active, do
        the node's work.  Returns when the work is done (plant: the manoeuvre), on the
        shutdown transition, or on SIGINT/SIGTERM."""
        poller, key = None, None
        try:
            while not self.shut_down and not self.stop_requested and self.context.ok():
                subs = list(self.subscriptions)
                if poller is None or key != [id(s) for s in subs]:
                    if poller is not None:
                        poller.destroy()
                    poller = Poller(self, [(s, s.callback) for s in subs])
                    key = [id(s) for s in subs]
                if self.active:
                    if self.work(poller):
                        return 0
                else:
                    poller.spin_once(0.5, take=False)   # inactive: only the services
                if poller.interrupted:
                    return 0
            return 0
        finally:
            if poller is not None:
                poller.destroy()


def _node_fqn(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def missing_peers(expected: Sequence[str], namespace: str, endpoints: Sequence[tuple[str, str]],
                  matched: int) -> list[str]:
    """What keeps a start gate closed: the ``expected`` peers (node names relative to
    ``namespace``, or absolute) without an endpoint among ``endpoints`` (``(namespace, name)``
    of the other side's endpoints on the topic, from the ROS graph), or, once all are there,
    ``"k/n matched"`` while fewer than all ``n`` of those endpoints are DDS-matched (``matched``),
    so the named peers are matched too: a foreign reader (``ros2 topic hz``) never stands in
    for a peer.  Empty: the gate is open."""
    have = {_node_fqn(ns, name) for ns, name in endpoints}
    want = [p if p.startswith("/") else _node_fqn(namespace, p) for p in expected]
    missing = [w for w in want if w not in have]
    if not missing and matched < len(endpoints):
        return [f"{matched}/{len(endpoints)} matched"]
    return missing


def gate(node, entity, expected: Sequence[str]) -> list[str]:
    """:func:`missing_peers` for ``entity``, a publisher (its readers) or a subscription (its
    writers) of ``node``, on the topic it really uses (remapped, namespaced: ``topic_name``)."""
    topic = entity.topic_name
    if hasattr(entity, "get_subscription_count"):           # a publisher: its readers
        infos, matched = node.get_subscriptions_info_by_topic(topic), entity.get_subscription_count()
    else:
        infos, matched = node.get_publishers_info_by_topic(topic), entity.get_publisher_count()
    return missing_peers(expected, node.get_namespace(), [(i.node_namespace, i.node_name) for i in infos],
                         matched)


def gate_text(entity, kind: str, missing: Sequence[str]) -> str:
    return f"{entity.topic_name} {kind}: " + (", ".join(missing) if missing else "ok")


def batch_dds_threads(prefixes: tuple[str, ...] = ("dds.ev",)) -> int:
    """Put this process's DDS threads named ``prefixes*`` under ``SCHED_BATCH``; returns how many.

    Fast DDS wakes its event thread (``dds.ev.N``: heartbeat and acknowledgement timers) on
    every write, about 14 times per lockstep step in the plant; as a normal thread it
    preempts the node's own thread each time.  ``SCHED_BATCH`` keeps its fair CPU share
    (no starvation, unlike a nice value) and only stops it preempting on wake-up
    (sched(7)); unprivileged, Linux only (elsewhere, or if refused, nothing changes).
    """
    if not hasattr(os, "SCHED_BATCH") or not os.path.isdir("/proc/self/task"):
        return 0
    n = 0
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                comm = f.read().strip()
            if comm.startswith(prefixes):
                os.sched_setscheduler(int(tid), os.SCHED_BATCH, os.sched_param(0))
                n += 1
        except (OSError, ValueError):
            pass
    return n


def pin_process(cpu_index: int) -> int | None:
    """Pin every thread of this process to one CPU (``graph.cpu_index``); returns the CPU.

    ``cpu_index`` indexes the sorted set this process may run on (``sched_getaffinity``,
    modulo its size, so a container's cpuset works the same); -1, a single allowed CPU, or a
    system without ``sched_setaffinity`` (non-Linux): nothing changes, None.  Threads started
    later (DDS, rclpy) inherit the mask.  Why: on two cores the TCU's Python controller step
    ran ~2.4x slower in the graph than alone (0.49 vs 0.2 ms) - the plant, observer and
    recorder kept evicting its caches and preempting it; with the TCU and the observer on one
    CPU and the plant and the recorder on the other, launch1 x 5 stepped at 10.2-10.4x
    instead of 7.8-8.3x (docs/ros.md, per-step cost).
    """
    if cpu_index < 0 or not hasattr(os, "sched_setaffinity") or not os.path.isdir("/proc/self/task"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    if len(allowed) < 2:
        return None
    cpu = allowed[cpu_index % len(allowed)]
    set_process_affinity({cpu})
    return cpu


def set_process_affinity(cpus) -> None:
    """Every thread of this process to the CPU set ``cpus`` (undoes :func:`pin_process`)."""
    if not hasattr(os, "sched_setaffinity") or not os.path.isdir("/proc/self/task"):
        return
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), cpus)
        except (OSError, ValueError):
            pass


def ensure_log_dir() -> None:
    """rcl needs a writable log directory (the PyPI wheels: HOME or ROS_LOG_DIR)."""
    if not os.environ.get("ROS_LOG_DIR"):
        home = os.environ.get("HOME") or tempfile.gettempdir()
        os.environ["ROS_LOG_DIR"] = os.path.join(home, ".ros", "log")


def start_signal_thread() -> dict:
    """Block SIGINT and SIGTERM in this thread (and every thread started after) and take them
    in a daemon thread with ``sigwait``: each one calls ``holder["node"].request_stop()``.
    Returns ``holder`` (``"sig"``: the last signal, None until one came)."""
    holder: dict = {"node": None, "sig": None}
    sigs = {signal.SIGINT, signal.SIGTERM}

    def stop(signum, frame=None):  # noqa: ARG001
        holder["sig"] = signum
        node = holder["node"]
        if node is not None:
            node.request_stop()
    for sig in sigs:
        # also a Python handler: an inherited SIG_IGN (a shell's background job) would discard
        # the signal, and a thread started before this call (e.g. OpenBLAS's, unless
        # OMP_NUM_THREADS=1 as the launcher sets) does not block it, so the kernel may deliver
        # it there; the handler then runs on the main thread
        signal.signal(sig, stop)
    signal.pthread_sigmask(signal.SIG_BLOCK, sigs)

    def wait():
        while True:
            stop(signal.sigwait(sigs))
    threading.Thread(target=wait, name="clutch_signals", daemon=True).start()
    return holder


def node_main(node_name: str, make_node: Callable[[], object], argv: Sequence[str] | None = None) -> int:
    """Run one node; returns the exit code (2 = refused to start: bad parameters)."""
    argv = list(sys.argv if argv is None else argv)
    try:
        check_files(argv)
    except ConfigError as exc:
        print(f"{node_name}: error: {exc}", file=sys.stderr, flush=True)
        return 2
    ensure_log_dir()
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    # SIGINT/SIGTERM: blocked in every thread (before rcl starts the DDS threads, which inherit
    # the mask) and taken by one thread with sigwait, which ends the node's loop
    # (request_stop); then this thread alone destroys the node and shuts rcl down.  Why: (1)
    # rclpy's own handler triggers the wait's guard condition and then shuts the context down
    # from its signal thread, while the woken node thread already destroys its entities; (2)
    # OSQP installs its own SIGINT handler during every solve and swallows a SIGINT that comes
    # then ("Solver interrupted": the TCU ignored the SIGINT and ran on).  A blocked signal
    # reaches no handler at all, so neither can happen.
    holder = start_signal_thread()
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl's parse errors are multi-line: keep the first line
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"{node_name}: error: {first}", file=sys.stderr, flush=True)
        return 2
    node = None
    rc = 0
    steptrace.enable(node_name)             # profiling aid (CLUTCH_NODE_TRACE=DIR), else a no-op
    try:
        node = make_node()
        holder["node"] = node
        if holder["sig"] is not None:
            return 0                        # stopped while starting
        node.owns_process = True            # pin the process on configure (graph.cpu_index)
        if node.autostart:
            rc = node.autostart_now()
            if rc is not None:
                return rc                   # refused its parameters: the one line is printed
        prof_dir = os.environ.get("CLUTCH_NODE_PROFILE")   # profiling aid: cProfile of run()
        if prof_dir:
            import cProfile
            prof = cProfile.Profile()
            try:
                rc = int(prof.runcall(node.run) or 0)
            finally:
                prof.dump_stats(os.path.join(prof_dir, f"{node_name}.prof"))
        else:
            rc = int(node.run() or 0)
    except ConfigError as exc:
        print(f"{node_name}: error: {exc}", file=sys.stderr, flush=True)
        rc = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        rc = 0
    finally:
        holder["node"] = None
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - context may already be gone
                pass
        rclpy.try_shutdown()
    return rc
