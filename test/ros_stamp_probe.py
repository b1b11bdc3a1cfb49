"""A foreign rclpy node for test_ros_graph.py: header stamp against receive time (issue #12).

Run as ``python ros_stamp_probe.py SECONDS`` in the graph's ROS domain.  It subscribes to
``measurements`` and ``commands`` (raw), notes for every message ``time.time_ns()`` on
arrival minus the header stamp, and when no message came for 2 s (or after SECONDS) prints
one JSON line ``{topic: [receive - stamp in ms, ...]}`` and exits.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy
from sensor_msgs.msg import JointState

from clutch_core import topics as T
from clutch_ros import msgs as M


def main() -> int:
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("stamp_probe")
    delays: dict[str, list[float]] = {T.MEASUREMENTS: [], T.COMMANDS: []}
    last = {"t": None}

    def on(topic):
        def cb(data):
            now = time.time_ns()
            delays[topic].append((now - M.cdr.parse_joint_state(data)[0]) * 1e-6)
            last["t"] = time.monotonic()
        return cb
    for topic in delays:
        node.create_subscription(JointState, topic, on(topic), M.subscriber_qos(1000), raw=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end and (last["t"] is None or time.monotonic() - last["t"] < 2.0):
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps(delays), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
