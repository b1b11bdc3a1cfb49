"""What the three node modules share: run parameters, start-up validation, the main() shape.

``main()`` of every node follows the Jazzy pattern (``demo_nodes_py`` talker)::

    prevalidate --params-file YAML (one-line error, exit 2, before rcl parses it)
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
from clutch_ros.params import prevalidate
from clutch_ros import steptrace

__all__ = ["RUN_PARAMS", "declare_run_params", "node_main", "ensure_log_dir", "batch_dds_threads", "pin_process",
           "set_process_affinity"]

#: parameters of a run (not physics): set by ``clutch run`` / the launch file with ``-p``
RUN_PARAMS = {
    "scenario": ("string", "scenario name (config/scenarios) or path to a scenario YAML"),
    "engagements": ("integer", "number of load cycles (paper section 5: 5)"),
}


def declare_run_params(node) -> tuple[str, int]:
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor

    d_sc = ParameterDescriptor(description=RUN_PARAMS["scenario"][1], read_only=True, dynamic_typing=True)
    d_n = ParameterDescriptor(description=RUN_PARAMS["engagements"][1] + " [-]", read_only=True,
                              dynamic_typing=True, additional_constraints="range [1, 1000]")
    d_n.integer_range = [IntegerRange(from_value=1, to_value=1000, step=1)]
    from rclpy.exceptions import InvalidParameterValueException
    sc = node.declare_parameter("scenario", None, d_sc).value
    try:
        n = node.declare_parameter("engagements", None, d_n).value
    except InvalidParameterValueException:
        raise ConfigError("<ros parameters>: engagements: out of range (must be 1..1000)") from None
    if not isinstance(sc, str) or not sc:
        raise ConfigError("<ros parameters>: scenario: missing (set -p scenario:=NAME)")
    if isinstance(n, bool) or not isinstance(n, int):
        raise ConfigError(f"<ros parameters>: engagements: expected an integer, got {n!r}")
    return sc, n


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


def node_main(node_name: str, make_node: Callable[[], object], prevalidate_blocks, argv: Sequence[str] | None = None) -> int:
    """Run one node; returns the exit code (2 = refused to start: bad parameters)."""
    argv = list(sys.argv if argv is None else argv)
    try:
        prevalidate(argv, node_name, prevalidate_blocks, run_keys=RUN_PARAMS)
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
