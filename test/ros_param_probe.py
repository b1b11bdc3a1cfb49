"""A foreign rclpy node (own process) that asks the graph's nodes for their parameters while
the graph runs, and prints one JSON line per round (for test/test_ros_params.py).

``python ros_param_probe.py SECONDS NODE[,NODE...] PARAM``: for SECONDS of wall time, round
after round, for each node: ``list_parameters``, ``describe_parameters([PARAM])`` and
``get_parameters([PARAM])`` through the node's parameter services, each timed; with the
round's ``time.monotonic()`` span (system-wide: the caller compares it with the run's
``t_first_step`` and ``t_last_step``).
"""

import json
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter_client import AsyncParameterClient


def main() -> int:
    seconds, nodes, param = float(sys.argv[1]), sys.argv[2].split(","), sys.argv[3]
    rclpy.init()
    node = rclpy.create_node("param_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    clients = {n: AsyncParameterClient(node, n) for n in nodes}

    def call(fut, timeout=5.0):
        t0 = time.monotonic()
        ex.spin_until_future_complete(fut, timeout_sec=timeout)
        return fut.result() if fut.done() else None, time.monotonic() - t0

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for n, c in clients.items():
            if not c.services_are_ready():
                ex.spin_once(timeout_sec=0.05)
                continue
            t0 = time.monotonic()
            lst, t_list = call(c.list_parameters())
            desc, t_desc = call(c.describe_parameters([param]))
            got, t_get = call(c.get_parameters([param]))
            print(json.dumps({
                "node": n, "t0": t0, "t1": time.monotonic(), "list_s": t_list,
                "describe_s": t_desc, "get_s": t_get,
                "names": sorted(lst.result.names) if lst else None,
                "description": desc.descriptors[0].description if desc and desc.descriptors else None,
                "read_only": desc.descriptors[0].read_only if desc and desc.descriptors else None,
                "value_type": got.values[0].type if got and got.values else None}), flush=True)
        ex.spin_once(timeout_sec=0.02)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
