"""The private rclpy APIs behind :mod:`clutch_ros.rclpy_private` behave as the project relies on.

One test per fenced API: an rclpy upgrade that changes one of them fails here (in-process,
no node processes, no other domain traffic: a private ``ROS_DOMAIN_ID``).
"""

import os
import time

import pytest

from clutch_ros.launcher import allocate_domain
from clutch_ros.rclpy_private import parameter_override, take_message, wait_set


@pytest.fixture
def context(monkeypatch):
    import rclpy
    from rclpy.context import Context

    lease = allocate_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(lease.domain_id))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.environ.get("HOME", "/tmp"), ".ros", "log"))
    ctx = Context()
    rclpy.init(context=ctx, args=["--ros-args", "-p", "graph.qos_depth:=0", "-p", "name:=plant"])
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)
        lease.release()


def test_wait_set_reports_the_ready_subscription_and_take_message_takes_raw_bytes(context):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    node = rclpy.create_node("private_api", context=context)
    try:
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        sub = node.create_subscription(String, "private_api", lambda m: None, qos, raw=True)
        pub = node.create_publisher(String, "private_api", qos)
        gc = node.create_guard_condition(lambda: None)
        ws = wait_set(context, 1, 1)
        assert take_message(sub) is None                     # nothing waiting: None, no exception
        ready: list = []
        for _ in range(100):                                # discovery of the local pair, then the sample
            pub.publish(String(data="x" * 7))
            ws.clear_entities()
            ws.add_subscription(sub.handle)
            ws.add_guard_condition(gc.handle)
            ws.wait(100_000_000)                            # timeout in ns
            ready = ws.get_ready_entities("subscription")
            if ready:
                break
        assert list(ready) == [sub.handle.pointer]          # ready entities = the handles' pointers
        assert ws.get_ready_entities("guard_condition") == []
        msg = take_message(sub)
        assert isinstance(msg, bytes) and msg[4:8] == (8).to_bytes(4, "little")   # CDR: string length 7 + NUL
        while take_message(sub) is not None:                # drain: then None again
            pass
        gc.trigger()
        ws.clear_entities()
        ws.add_subscription(sub.handle)
        ws.add_guard_condition(gc.handle)
        ws.wait(1_000_000_000)
        assert ws.get_ready_entities("guard_condition") == [gc.handle.pointer]
    finally:
        node.destroy_node()


def test_parameter_override_is_the_value_rcl_loaded_even_when_the_declaration_is_refused(context):
    import rclpy
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
    from rclpy.exceptions import InvalidParameterValueException

    node = rclpy.create_node("private_api_params", context=context)
    try:
        d = ParameterDescriptor(dynamic_typing=True, integer_range=[IntegerRange(from_value=1, to_value=10, step=1)])
        with pytest.raises(InvalidParameterValueException):
            node.declare_parameter("graph.qos_depth", None, d)
        assert parameter_override(node, "graph.qos_depth") == 0
        assert parameter_override(node, "name") == "plant"
        assert parameter_override(node, "no_such_parameter") is None
    finally:
        node.destroy_node()


def test_take_serialized_with_publisher_gives_the_bytes_and_the_writers_endpoint_gid(context):
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from clutch_ros.rclpy_private import take_serialized_with_publisher

    node = rclpy.create_node("private_gid", context=context)
    try:
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        sub = node.create_subscription(String, "private_gid", lambda m: None, qos, raw=True)
        pubs = [node.create_publisher(String, "private_gid", qos) for _ in range(2)]
        assert take_serialized_with_publisher(sub) is None
        got = []
        for _ in range(100):
            if len(got) == 2:
                break
            if sub.get_publisher_count() == 2 and not got:
                for i, p in enumerate(pubs):
                    p.publish(String(data=f"w{i}"))
            time.sleep(0.05)
            while (m := take_serialized_with_publisher(sub)) is not None:
                got.append(m)
        gids = {bytes(i.endpoint_gid) for i in node.get_publishers_info_by_topic("private_gid")}
        assert len(got) == 2 and {g for _, g in got} == gids              # one gid per writer, as listed
        assert got[0][0][8:10] == b"w0" or got[1][0][8:10] == b"w0"       # CDR: length, then the text
    finally:
        node.destroy_node()


def test_wait_set_reports_a_ready_service_and_take_request_takes_the_request(context):
    """``wait_set(..., n_services)`` + ``add_service`` + ``get_ready_entities("service")`` and
    ``take_request`` (the C handle's ``service_take_request``): what the lockstep poller uses to
    answer the parameter and lifecycle services without an executor."""
    import rclpy
    from rcl_interfaces.srv import ListParameters
    from rclpy.executors import SingleThreadedExecutor

    from clutch_ros.rclpy_private import take_request

    server = rclpy.create_node("private_srv", context=context)
    client_node = rclpy.create_node("private_cli", context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(client_node)
    try:
        srv = next(s for s in server.services if s.srv_name.endswith("/list_parameters"))
        assert take_request(srv) is None                       # nothing waiting: None
        cli = client_node.create_client(ListParameters, "/private_srv/list_parameters")
        assert cli.wait_for_service(timeout_sec=10.0)
        fut = cli.call_async(ListParameters.Request())
        ws = wait_set(context, 0, 0, len(list(server.services)))
        ready: list = []
        for _ in range(100):
            ws.clear_entities()
            for s in server.services:
                ws.add_service(s.handle)
            ws.wait(100_000_000)
            ready = ws.get_ready_entities("service")
            if ready:
                break
        assert list(ready) == [srv.handle.pointer]             # ready entities = the handles' pointers
        request, header = take_request(srv)
        assert isinstance(request, ListParameters.Request)
        srv.send_response(srv.callback(request, ListParameters.Response()), header)
        ex.spin_until_future_complete(fut, timeout_sec=10.0)
        assert fut.done() and "use_sim_time" in fut.result().result.names
        assert take_request(srv) is None
    finally:
        ex.shutdown()
        client_node.destroy_node()
        server.destroy_node()


def test_lifecycle_services_are_in_node_services_with_synchronous_callbacks(context):
    """rclpy's LifecycleNode appends its five lifecycle services to ``Node.services`` (a
    private list it extends) with plain ``callback(request, response)``: the poller of
    :mod:`clutch_ros.lockstep` serves them from there, like the parameter services."""
    from lifecycle_msgs.srv import ChangeState, GetState
    from rclpy.lifecycle import LifecycleNode

    node = LifecycleNode("private_lifecycle", context=context)
    try:
        by_name = {s.srv_name.rsplit("/", 1)[-1]: s for s in node.services}
        assert {"change_state", "get_state", "get_available_states", "get_available_transitions",
                "get_transition_graph"} <= set(by_name)
        get = by_name["get_state"]
        assert get.srv_type is GetState
        assert get.callback(GetState.Request(), GetState.Response()).current_state.label == "unconfigured"
        req = ChangeState.Request()
        req.transition.label = "configure"
        assert by_name["change_state"].callback(req, ChangeState.Response()).success is True
        assert get.callback(GetState.Request(), GetState.Response()).current_state.label == "inactive"
    finally:
        node.destroy_node()
