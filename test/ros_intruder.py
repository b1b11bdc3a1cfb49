"""A foreign rclpy node for test_ros_inputs.py: publishes the bad messages of issue #12.

Run as ``python ros_intruder.py`` in the graph's ROS domain (the environment of
``run_graph``).  It waits until its writers are matched (``commands``: plant, observer,
recorder; ``measurements`` and ``observer/estimate``: the TCU and the recorder), follows the
plant's step ``k`` from ``measurements``, publishes each message of :data:`COMMANDS`,
:data:`MEASUREMENTS` and :data:`ESTIMATES` 30 ms apart (stamped ``k+3``,
unless the case is about the stamp), prints ``sent N`` and exits.
"""

from __future__ import annotations

import math
import sys
import time

import rclpy
from sensor_msgs.msg import JointState

from clutch_core import topics as T
from clutch_core.interface import TcuCommand, TcuMeasurement, ThermalState
from clutch_ros import msgs as M

NAN, INF = math.nan, math.inf
DT_NS = 10_000_000


def _cmd(y=0.0, te=20.0, gear=1):
    return TcuCommand(actuator_pos_cmd_m=y, engine_torque_cmd_nm=te, gear_cmd=gear, clutch_torque_est_nm=0.0,
                      mode="launch")


# (kind the plant and the observer count, message builder of the stamp) - kinds: clutch_ros.validate
COMMANDS = [
    ("non_finite", lambda ns: M.command_msg(_cmd(y=NAN), 0.0, ns, raw=True)),
    ("non_finite", lambda ns: M.command_msg(_cmd(te=NAN), 0.0, ns, raw=True)),
    ("non_finite", lambda ns: M.command_msg(_cmd(gear=NAN), 0.0, ns, raw=True)),
    ("non_finite", lambda ns: M.command_msg(_cmd(gear=INF), 0.0, ns, raw=True)),
    ("non_finite", lambda ns: M.command_msg(_cmd(y=INF), 0.0, ns, raw=True)),
    ("non_finite", lambda ns: M.command_msg(_cmd(y=-INF), 0.0, ns, raw=True)),
    ("out_of_range", lambda ns: M.command_msg(_cmd(y=1.0), 0.0, ns, raw=True)),
    ("out_of_range", lambda ns: M.command_msg(_cmd(te=1e6), 0.0, ns, raw=True)),
    ("out_of_range", lambda ns: M.command_msg(_cmd(gear=9), 0.0, ns, raw=True)),
    ("bad_shape", lambda ns: _short(ns)),
    ("bad_shape", lambda ns: M.command_msg(_cmd(), 0.0, ns, raw=True)[:40]),       # truncated CDR
    ("unknown_row", lambda ns: _missing_row(ns)),
    ("stamp_ahead", lambda ns: M.command_msg(_cmd(y=0.0, te=0.0), 0.0, ns + 20 * DT_NS, raw=True)),  # 'open', +0.2 s
] + [("foreign_publisher", lambda ns: M.command_msg(_cmd(y=0.0, te=0.0), 0.0, ns, raw=True))] * 5

# (kind the TCU counts, builder)
MEASUREMENTS = [
    ("non_finite", lambda ns: M.measurement_msg(TcuMeasurement(0.0, NAN, 0.0, 0.0, 10.0, 1), ns, raw=True)),
    ("out_of_range", lambda ns: M.measurement_msg(TcuMeasurement(0.0, 100.0, 0.0, 0.0, 10.0, 9), ns, raw=True)),
    ("foreign_publisher", lambda ns: M.measurement_msg(TcuMeasurement(0.0, 100.0, 0.0, 0.0, 10.0, 1), ns, raw=True)),
]
ESTIMATES = [
    ("non_finite", lambda ns: M.estimate_msg(ThermalState(NAN, NAN, NAN, 300.0, 300.0, 300.0), ns, raw=True)),
    ("out_of_range", lambda ns: M.estimate_msg(ThermalState(-5.0, -5.0, -5.0, 300.0, 300.0, 300.0), ns, raw=True)),
]


def _short(ns: int) -> bytes:
    m = M.command_msg(_cmd(), 0.0, ns)
    m.position = list(m.position)[:-1]
    return _serialize(m)


def _missing_row(ns: int) -> bytes:
    m = M.command_msg(_cmd(), 0.0, ns)
    keep = [i for i, n in enumerate(m.name) if n != "gearbox"]
    m.name = [m.name[i] for i in keep]
    m.position = [m.position[i] for i in keep]
    m.velocity = [m.velocity[i] for i in keep]
    m.effort = [m.effort[i] for i in keep]
    return _serialize(m)


def _serialize(m) -> bytes:
    from rclpy.serialization import serialize_message
    return serialize_message(m)


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("intruder")
    qos = M.publisher_qos(100)
    pubs = {T.COMMANDS: node.create_publisher(JointState, T.COMMANDS, qos),
            T.MEASUREMENTS: node.create_publisher(JointState, T.MEASUREMENTS, qos),
            T.OBSERVER_ESTIMATE: node.create_publisher(JointState, T.OBSERVER_ESTIMATE, qos)}
    need = {T.COMMANDS: 3, T.MEASUREMENTS: 2, T.OBSERVER_ESTIMATE: 2}
    last = {"ns": None}

    def on_meas(data):
        last["ns"] = M.cdr.parse_joint_state(data)[0]
    node.create_subscription(JointState, T.MEASUREMENTS, on_meas, M.subscriber_qos(100), raw=True)
    deadline = time.monotonic() + 20.0
    while (last["ns"] is None or any(p.get_subscription_count() < need[t] for t, p in pubs.items())) \
            and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    n = 0
    for topic, cases in ((T.COMMANDS, COMMANDS), (T.MEASUREMENTS, MEASUREMENTS), (T.OBSERVER_ESTIMATE, ESTIMATES)):
        for _kind, build in cases:
            end = time.monotonic() + 0.03
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.005)
            # 3 steps on: not older than what the receivers have accepted, inside their 5-step window
            pubs[topic].publish(build(last["ns"] + 3 * DT_NS))
            n += 1
    for p in pubs.values():
        p.wait_for_all_acked(M.Duration(seconds=5.0))
    print(f"sent {n}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
