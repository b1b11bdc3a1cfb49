"""Profiling aid: per-step event stamps of the lockstep graph (``CLUTCH_NODE_TRACE=DIR``).

With the variable set, each node records ``(event, step, monotonic_ns, thread_cpu_ns)`` at
fixed points of its step (the plant: command taken, mechanics done, measurement out, FE done,
truth out; the TCU: measurement and estimates taken, controller start/end, command out; the
observer: command taken, estimate out) and writes them to ``DIR/<node>.json`` at exit.
``CLOCK_MONOTONIC`` is shared by the processes, so :func:`critical_path` can put the
segments of one step (DDS hops, compute, publishing) side by side
(``bench/bench_graph.py --trace``).  Unset (the default), :func:`event` is a no-op.
"""

from __future__ import annotations

import atexit
import json
import os
import time

__all__ = ["event", "enable", "critical_path"]

ENV = "CLUTCH_NODE_TRACE"
_events: list = []


def _noop(name: str, k: int) -> None:  # noqa: ARG001
    pass


event = _noop


def enable(node_name: str) -> None:
    """Start recording if ``CLUTCH_NODE_TRACE`` names a directory (called by ``node_main``)."""
    global event
    out_dir = os.environ.get(ENV)
    if not out_dir:
        return
    add, mono, cpu = _events.append, time.monotonic_ns, time.thread_time_ns

    def _event(name: str, k: int) -> None:
        add((name, k, mono(), cpu()))
    event = _event

    def _dump():
        with open(os.path.join(out_dir, f"{node_name}.json"), "w") as f:
            json.dump(_events, f)
    atexit.register(_dump)


#: (label, event a, step offset a, event b, step offset b, use thread CPU instead of wall)
SEGMENTS = (
    ("step period (measurement k -> k+1)", "p_meas", 0, "p_meas", 1, False),
    ("plant: mechanics (command k taken -> done)", "p_cmd", 0, "p_adv", 1, False),
    ("hop: plant mechanics done -> TCU has measurement", "p_adv", 0, "t_meas", 0, False),
    ("TCU: measurement -> controller start (estimate wait)", "t_meas", 0, "t_c0", 0, False),
    ("TCU: controller step", "t_c0", 0, "t_c1", 0, False),
    ("hop: controller done -> plant has command", "t_c1", 0, "p_cmd", 0, False),
    ("hop: controller done -> observer has command", "t_c1", 0, "o_cmd", 0, False),
    ("observer: command k -> estimate k+1 out", "o_cmd", 0, "o_pub", 1, False),
    ("plant: measurement out -> FE done", "p_meas", 0, "p_fe", 0, False),
    ("plant: FE done -> truth out", "p_fe", 0, "p_truth", 0, False),
    ("CPU plant thread per step", "p_meas", 0, "p_meas", 1, True),
    ("CPU plant: publish measurement (+/clock)", "p_adv", 0, "p_meas", 0, True),
    ("CPU plant: FE step", "p_meas", 0, "p_fe", 0, True),
    ("CPU plant: truth publishing", "p_fe", 0, "p_truth", 0, True),
    ("CPU TCU: controller step", "t_c0", 0, "t_c1", 0, True),
    ("CPU TCU: command encode + publish", "t_c1", 0, "t_pub", 0, True),
    ("CPU TCU thread per step", "t_c0", 0, "t_c0", 1, True),
    ("CPU observer thread per step", "o_cmd", 0, "o_cmd", 1, True),
)


def critical_path(trace_dir) -> list[tuple[str, float, float, float]]:
    """-> [(label, p50, mean, p90)] in microseconds from the ``*.json`` files of one run."""
    import glob

    import numpy as np

    wall: dict[str, dict[int, int]] = {}
    cpu: dict[str, dict[int, int]] = {}
    for f in glob.glob(os.path.join(str(trace_dir), "*.json")):
        with open(f) as fh:
            for name, k, t, c in json.load(fh):
                wall.setdefault(name, {})[k] = t
                cpu.setdefault(name, {})[k] = c
    out = []
    for label, a, ka, b, kb, use_cpu in SEGMENTS:
        src = cpu if use_cpu else wall
        ea, eb = src.get(a, {}), src.get(b, {})
        xs = [(eb[k + kb - ka] - ea[k]) / 1e3 for k in sorted(ea) if k + kb - ka in eb]
        if use_cpu and a[0] != b[0]:
            continue
        xs = np.asarray(xs[50:-50] if len(xs) > 200 else xs)
        if xs.size:
            out.append((label, float(np.percentile(xs, 50)), float(xs.mean()), float(np.percentile(xs, 90))))
    return out
