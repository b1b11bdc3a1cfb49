"""A foreign rclpy node (its own process) that drives the graph's managed nodes as a HIL harness
would, through the standard lifecycle services only, and checks QoS by kind from outside.

    python test/ros_lifecycle_probe.py OUT.json [--composed] [--gap S]

Sequence: get_state (unconfigured) -> configure thermal, TCU, plant -> get_state (inactive) ->
activate thermal, TCU, plant -> wait for 200 live measurements (a volatile subscriber, as
``ros2 topic echo``) -> deactivate plant, TCU, observer -> 1.5 s with no measurement ->
activate thermal, TCU, plant -> until no measurement for 3 s (the plant finished) -> shutdown
TCU and observer.  ``--gap S``: S seconds of wall time between two pause or resume requests,
as a user typing ``ros2 lifecycle set`` one node at a time (each call a few seconds here).  Meanwhile a volatile publisher on ``commands`` (as ``ros2 topic pub``)
never publishes: its matched-reader count is recorded.  Writes one JSON document.

``--bad-transition NODE``: instead, ask the active ``NODE`` for ``configure`` by transition id
only (as ``ros2 service call /NODE/change_state ... "{transition: {id: 1}}"`` or a launch_ros
``ChangeState`` event do), which is not a transition of the active state; record the answer and
the state before and after, then shut the node down by label.

``--composed``: the nodes of the composed graph (``clutch_ros.composed``, one process), which
brings itself up: no configure/activate at the start (its states are read as "active"), no
shutdown at the end (the process ends with the manoeuvre).
"""

import json
import sys
import time

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

NODES = ("thermal_node", "tcu_node", "plant_node")


def _start():
    """rclpy, the probe node and its executor."""
    rclpy.init()
    node = rclpy.create_node("lifecycle_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    return node, ex


def _finish(out_path: str, out: dict, node, ex) -> None:
    """The result as JSON (the test reads it), then the probe's node and rclpy down."""
    with open(out_path, "w") as f:
        json.dump(out, f)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()


def main(out_path: str, composed: bool = False, gap_s: float = 0.0) -> int:
    node, ex = _start()
    out: dict = {"states": [], "errors": []}
    meas: list[tuple[int, float]] = []

    def on_meas(m):
        meas.append((m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, time.monotonic()))

    # (a lockstep graph steps faster than this Python executor takes under load: a reader
    # history as deep as the graph's qos_depth keeps every step)
    volatile = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    node.create_subscription(JointState, "measurements", on_meas, volatile)
    foreign_pub = node.create_publisher(JointState, "commands", volatile)
    change = {n: node.create_client(ChangeState, f"/{n}/change_state") for n in NODES}
    get = {n: node.create_client(GetState, f"/{n}/get_state") for n in NODES}

    def call(client, req, timeout=30.0):
        fut = client.call_async(req)
        ex.spin_until_future_complete(fut, timeout_sec=timeout)
        if not fut.done():
            raise RuntimeError(f"{client.srv_name}: no answer in {timeout} s")
        return fut.result()

    def state_of(n, attempts=6):
        # get_state is idempotent: asked again when an answer is lost (sent before the node
        # had matched this client's response reader: DDS discovery on a loaded machine)
        for i in range(attempts):
            try:
                return call(get[n], GetState.Request(), 5.0).current_state.label
            except RuntimeError:
                if i == attempts - 1:
                    raise

    def states(tag):
        out["states"].append([tag, {n: state_of(n) for n in NODES}])

    def transition(names, label, gap=0.0):
        for i, n in enumerate(names):
            if i:
                spin_for(gap)
            req = ChangeState.Request()
            req.transition = Transition(label=label)
            t0 = time.monotonic()
            ok = call(change[n], req, 120.0).success
            out.setdefault("transitions", []).append([n, label, ok, round(time.monotonic() - t0, 3)])

    def spin_for(seconds, until=None):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (until and until()):
            ex.spin_once(timeout_sec=0.05)

    try:
        for n in NODES:
            if not (change[n].wait_for_service(timeout_sec=60.0) and get[n].wait_for_service(timeout_sec=60.0)):
                raise RuntimeError(f"{n}: lifecycle services not there")
        if not composed:
            states("start")
            transition(NODES, "configure")
            states("configured")
            spin_for(2.0, lambda: foreign_pub.get_subscription_count() >= 2)
            out["foreign_commands_pub_matched"] = foreign_pub.get_subscription_count()
            out["qos"] = {t: [[i.node_name, int(i.qos_profile.durability), int(i.qos_profile.reliability),
                               int(i.qos_profile.depth)] for i in node.get_publishers_info_by_topic(t)]
                          for t in ("/measurements", "/commands", "/graph/parameters", "/truth/driveline")}
            transition(NODES, "activate")
        states("active")
        spin_for(120.0, lambda: len(meas) >= 200)
        transition(tuple(reversed(NODES)), "deactivate", gap_s)
        states("paused")
        n_paused = len(meas)
        spin_for(1.5)
        out["measurements_at_pause"] = n_paused
        out["measurements_during_pause"] = len(meas) - n_paused
        transition(NODES, "activate", gap_s)
        states("resumed")
        last = [time.monotonic()]

        def quiet():
            if meas and meas[-1][1] > last[0]:
                last[0] = meas[-1][1]
            return time.monotonic() - last[0] > 3.0
        spin_for(180.0, quiet)
        out["measurements"] = len(meas)
        out["stamps_unique_increasing"] = all(b[0] > a[0] for a, b in zip(meas, meas[1:]))
        out["first_stamp_ns"] = meas[0][0] if meas else None
        if not composed:
            transition(("tcu_node", "thermal_node"), "shutdown")
    except Exception as exc:  # noqa: BLE001 - reported in the JSON, the test fails on it
        out["errors"].append(repr(exc))
    finally:
        _finish(out_path, out, node, ex)
    return 0


def bad_transition(out_path: str, name: str) -> int:
    node, ex = _start()
    out: dict = {"errors": []}
    change = node.create_client(ChangeState, f"/{name}/change_state")
    get = node.create_client(GetState, f"/{name}/get_state")

    def call(client, req, timeout=20.0):
        fut = client.call_async(req)
        ex.spin_until_future_complete(fut, timeout_sec=timeout)
        if not fut.done():
            raise RuntimeError(f"{client.srv_name}: no answer in {timeout} s")
        return fut.result()

    try:
        if not (change.wait_for_service(timeout_sec=60.0) and get.wait_for_service(timeout_sec=60.0)):
            raise RuntimeError(f"{name}: lifecycle services not there")
        t_end = time.monotonic() + 120.0
        state = None
        while state != "active" and time.monotonic() < t_end:
            try:                            # autostart: configuring, then active
                state = call(get, GetState.Request(), 5.0).current_state.label
            except RuntimeError:
                # the first answer can be lost while the node has not yet matched this
                # client's response reader (DDS discovery on a loaded machine): ask again
                continue
            time.sleep(0.2)
        out["before"] = state
        req = ChangeState.Request()
        req.transition = Transition(id=Transition.TRANSITION_CONFIGURE)
        out["bad_success"] = call(change, req).success
        out["after"] = call(get, GetState.Request()).current_state.label
        req = ChangeState.Request()
        req.transition = Transition(label="shutdown")
        out["shutdown_success"] = call(change, req).success
    except Exception as exc:  # noqa: BLE001 - reported in the JSON, the test fails on it
        out["errors"].append(repr(exc))
    finally:
        _finish(out_path, out, node, ex)
    return 0


if __name__ == "__main__":
    args = sys.argv[2:]
    if "--bad-transition" in args:
        sys.exit(bad_transition(sys.argv[1], args[args.index("--bad-transition") + 1]))
    sys.exit(main(sys.argv[1], "--composed" in args, float(args[args.index("--gap") + 1]) if "--gap" in args else 0.0))
