"""The private rclpy APIs the project relies on, each behind one function (and nowhere else).

rclpy (Jazzy, the PyPI wheels of ``requirements.txt``) gives no public way to do these:

* :func:`wait_set` - the C ``WaitSet`` of ``rclpy.impl.implementation_singleton``: the
  lockstep poller (:mod:`clutch_ros.lockstep`) waits on its own ``rcl`` wait set and takes
  the ready messages itself, about 5x less CPU per message than an executor;
* :func:`take_message` - the C subscription handle's ``take_message`` (what the executor
  calls), for that poller;
* :func:`take_request` - the C service handle's ``service_take_request`` (what the executor
  calls), so that poller serves the node's parameter services between lockstep steps (the
  response goes back through the public ``Service.send_response``);
* :func:`parameter_override` - ``Node._parameter_overrides``, the value rcl loaded for a
  parameter whose declaration rclpy refused (out of range), so the one-line error can name
  the offending value (:func:`clutch_ros.params.declare_blocks`).

Importing this module does not import rclpy (the node modules validate their parameter
files before they import it).  ``test/test_ros_private_api.py`` pins exactly the behaviour used here, so an rclpy upgrade
that changes one of them fails there, loudly, in one place.
"""

from __future__ import annotations

from typing import Any

__all__ = ["wait_set", "take_message", "take_request", "parameter_override"]


def wait_set(context, n_subscriptions: int, n_guard_conditions: int, n_services: int = 0):
    """A C ``WaitSet`` for ``n_subscriptions`` subscriptions, ``n_guard_conditions`` guard
    conditions and ``n_services`` services (no timers, clients or events) on ``context`` (an
    rclpy Context).

    Used: ``clear_entities()``, ``add_subscription(sub.handle)``,
    ``add_guard_condition(gc.handle)``, ``add_service(srv.handle)``, ``wait(timeout_ns)`` and
    ``get_ready_entities("subscription" | "guard_condition" | "service")`` (a list of handle
    pointers).
    """
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    return _rclpy.WaitSet(n_subscriptions, n_guard_conditions, 0, 0, n_services, 0, context.handle)


def take_request(srv) -> tuple[Any, Any] | None:
    """Take one waiting request from rclpy Service ``srv``: ``(request, header)`` for
    ``srv.send_response(response, header)``, or None if there is none."""
    with srv.handle:
        got = srv.handle.service_take_request(srv.srv_type.Request)
    if got is None or got[1] is None:
        return None
    return got


def take_message(sub) -> Any | None:
    """Take one waiting message from rclpy Subscription ``sub``, or None if there is none:
    the message (``bytes`` for a raw subscription), without its message info."""
    with sub.handle:
        got = sub.handle.take_message(sub.msg_type, sub.raw)
    return None if got is None else got[0]


def parameter_override(node, name: str) -> Any | None:
    """The value rcl loaded for parameter ``name`` of ``node`` (``--params-file`` or ``-p``),
    or None if there is none."""
    override = node._parameter_overrides.get(name)
    return None if override is None else override.value
