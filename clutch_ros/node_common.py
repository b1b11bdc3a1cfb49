"""What the three node modules share: run parameters, start-up validation, the main() shape.

``main()`` of every node follows the Jazzy pattern (``demo_nodes_py`` talker)::

    check every --params-file is YAML (one-line error, exit 2, before rcl parses it)
    rclpy.init(args)
    try:   node = Cls(); node.run()          # run() = rclpy.spin or the lockstep loop
    except (KeyboardInterrupt, ExternalShutdownException): pass
    finally: node.destroy_node(); rclpy.try_shutdown()

A :class:`ConfigError` raised while the node declares/validates its parameters is
printed as one line ``<node>: error: <file>: <field>: <what>`` with exit code 2.
"""

from __future__ import annotations

import os
import sys
import tempfile
from typing import Callable, Sequence

from clutch_core.config import ConfigError
from clutch_plant.scenario import load_scenario
from clutch_ros.graph_params import RunParams
from clutch_ros.params import Block, NodeParams, check_files, shipped_files
from clutch_ros import steptrace

__all__ = ["declare_node_params", "node_main", "missing_peers", "gate", "gate_text", "ensure_log_dir", "batch_dds_threads", "pin_process",
           "set_process_affinity"]

def declare_node_params(node, node_name: str, argv: Sequence[str], blocks):
    """Declare the run parameters and ``blocks`` on ``node`` (:class:`clutch_ros.params.NodeParams`:
    shipped defaults, then ``--params-file`` and ``-p``) and refuse unknown keys.

    Returns ``(scenario, engagements, [one dataclass per block])``; ``engagements`` 0 (the
    shipped default) is the scenario's ``load_cycles``, as ``clutch run`` without ``-n``."""
    params = NodeParams(node, node_name, argv)
    (run,) = params.declare((Block(None, RunParams),), shipped_files(None))
    scenario = load_scenario(run.scenario)
    values = params.declare(blocks, shipped_files(node_name, scenario))
    params.check_unknown()
    return scenario, run.engagements_of(scenario), values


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

    try:
        rclpy.init(args=argv)
    except Exception as exc:  # rcl's parse errors are multi-line: keep the first line
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"{node_name}: error: {first}", file=sys.stderr, flush=True)
        return 2
    node = None
    rc = 0
    steptrace.enable(node_name)             # profiling aid (CLUTCH_NODE_TRACE=DIR), else a no-op
    try:
        node = make_node()
        batch_dds_threads()                 # the DDS timer thread does not preempt the node
        cpu = pin_process(node.graph.cpu_index)
        if cpu is not None:
            node.get_logger().info(f"pinned to CPU {cpu} (graph.cpu_index)")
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
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - context may already be gone
                pass
        rclpy.try_shutdown()
    return rc
