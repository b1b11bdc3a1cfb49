"""A light WaitSet poller for the lockstep loops (plant master loop, bag recorder).

rclpy's executor rebuilds its wait set and runs generators per callback (about 100 us of
CPU a message here); the plant's lockstep loop and the recorder instead wait on one
``rcl`` wait set and take every ready message directly (about 20 us).  A SIGINT/SIGTERM
guard condition wakes the wait, so Ctrl-C is never stuck in a wait.  The node's services
(the parameter services: ``ros2 param list/get/describe/set``, and the type description) are in
the same wait set, so they are answered at any time, between two lockstep steps too: a
request wakes the wait like a message, and no request costs only their places in the wait set.

Lockstep protocol (docs/ros.md): the plant publishes measurement ``k`` stamped ``k*dt``
(then ``/clock`` every ``graph.clock_every_steps`` steps, the FE step and the truth); the TCU answers with ``commands`` stamped ``k`` once it has measurement
``k`` and the observer estimate ``k``; the observer turns command ``k`` (torque estimate x
measured slip) into estimate ``k+1``; the plant steps when command ``k`` is in (or after
``lockstep_timeout_s``, holding the last command).
"""

from __future__ import annotations

import time
from typing import Callable

from rclpy.signals import SignalHandlerGuardCondition

from clutch_ros.rclpy_private import take_message, take_request, take_serialized_with_publisher, wait_set

__all__ = ["Poller", "answer"]


def answer(srv, request, header, logger=None) -> None:
    """Answer one request with the service's own callback (as an rclpy executor does).  A
    callback that raises - rclpy's lifecycle ``change_state`` for a transition id that is not
    valid in the current state (``ros2 service call /<node>/change_state ... "{transition:
    {id: 1}}"`` to an active node, or a launch_ros ``ChangeState`` event): ``RCLError``
    "Transition is not registered" - is answered with the default response (``success``
    false) and a warning: a bad request never ends the node, and the client is not left
    waiting."""
    try:
        response = srv.callback(request, srv.srv_type.Response())
    except Exception as exc:  # noqa: BLE001 - any failure of a callback is the request's
        if logger is not None:
            logger.warning(f"{srv.srv_name}: request refused: {exc}")
        response = srv.srv_type.Response()
    srv.send_response(response, header)


class Poller:
    """Wait on a fixed set of subscriptions and dispatch each message to its handler; serve
    the node's services (``services``: True = every service of the node, as an executor)."""

    def __init__(self, node, subscriptions: list[tuple[object, Callable]], *, sigint: bool = True,
                 services: bool = True):
        self.node = node
        self.subs = list(subscriptions)
        self.services = list(node.services) if services else []
        # the node's own stop guard (clutch_ros.node_common.ManagedNode.request_stop), else
        # rclpy's SIGINT guard condition
        own = getattr(node, "stop_guard", None) if sigint else None
        self._own_guard = own is not None
        self._guard = own if own is not None else (SignalHandlerGuardCondition(context=node.context) if sigint else None)
        self._ws = wait_set(node.context, len(self.subs), 1 if self._guard else 0, len(self.services))
        self.interrupted = False
        self.stale = False
        self.requests_served = 0

    def take_all(self) -> int:
        """Take every message already waiting on any subscription; returns how many."""
        return sum(self._take(sub, handler) for sub, handler in self.subs)

    def _take(self, sub, handler) -> int:
        n = 0
        if getattr(handler, "wants_publisher", False):
            # a raw subscription whose handler checks the writer: handler(bytes, gid)
            while True:
                got = take_serialized_with_publisher(sub)
                if got is None:
                    return n
                handler(*got)
                n += 1
        while True:
            msg = take_message(sub)
            if msg is None:
                return n
            handler(msg)
            n += 1

    def _serve(self, ready) -> None:
        """Answer every waiting request of the ready services (parameter services: rclpy's
        own callbacks, synchronous)."""
        for srv in self.services:
            if srv.handle.pointer not in ready:
                continue
            while True:
                got = take_request(srv)
                if got is None:
                    break
                answer(srv, *got, self.node.get_logger())
                self.requests_served += 1

    def spin_once(self, timeout_s: float, take: bool = True) -> int:
        """Wait up to ``timeout_s`` for messages (or service requests), then take the messages
        from the ready subscriptions and answer the requests; returns the messages taken.
        ``take`` False: only the services (an inactive lifecycle node: its messages wait in
        the readers' history).  A request that destroyed a subscription (a lifecycle
        transition) makes this poller stale: nothing more is taken from it."""
        if self.stale:
            return 0
        ws = self._ws
        ws.clear_entities()
        if take:
            for sub, _ in self.subs:
                ws.add_subscription(sub.handle)
        for srv in self.services:
            ws.add_service(srv.handle)
        if self._guard is not None:
            ws.add_guard_condition(self._guard.handle)
        ws.wait(max(0, int(timeout_s * 1e9)))
        if self._guard is not None and ws.get_ready_entities("guard_condition"):
            self.interrupted = True
        if getattr(self.node, "stop_requested", False):
            self.interrupted = True
            return 0
        if not self.node.context.ok():
            self.interrupted = True
            return 0
        if self.services:
            ready_srv = ws.get_ready_entities("service")
            if ready_srv:
                self._serve(set(ready_srv))
                live = self.node.subscriptions
                if any(sub not in live for sub, _ in self.subs):
                    self.stale = True
                    return 0
        if not take:
            return 0
        ready = set(ws.get_ready_entities("subscription"))
        n = 0
        for sub, handler in self.subs:
            if sub.handle.pointer in ready:
                n += self._take(sub, handler)
        return n

    def spin_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        """Dispatch messages until ``done()`` or the wall ``timeout_s`` passes or a signal."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if self.interrupted or not self.node.context.ok():
                self.interrupted = True
                return False
            if self.stale or not getattr(self.node, "active", True):
                return done()           # a lifecycle transition paused the node
            left = deadline - time.monotonic()
            if left <= 0.0:
                return done()
            self.spin_once(min(left, 0.5))
        return True

    def destroy(self) -> None:
        if self._guard is not None and not self._own_guard:
            try:
                self._guard.destroy()
            except Exception:  # noqa: BLE001 - already gone at shutdown
                pass
            self._guard = None


def spin_fast(node, tick_period_s: float | None = None, on_tick: Callable[[], None] | None = None) -> None:
    """Run ``node``'s subscription callbacks from one wait set (see the module docstring).

    Replaces ``rclpy.spin(node)`` for the graph's nodes: every subscription of the node
    (its own and the ``/clock`` one of ``use_sim_time``) is served; ``on_tick`` is called
    every ``tick_period_s`` of wall time (steady clock) instead of an rclpy timer.
    Returns on SIGINT/SIGTERM or when the context is shut down.
    """
    poller = None
    n_subs = -1
    next_tick = time.monotonic() + (tick_period_s or 0.0)
    try:
        while node.context.ok():
            subs = list(node.subscriptions)
            if len(subs) != n_subs:
                if poller is not None:
                    poller.destroy()
                poller = Poller(node, [(s, s.callback) for s in subs])
                n_subs = len(subs)
            timeout = 0.5
            if tick_period_s:
                timeout = max(0.0, min(timeout, next_tick - time.monotonic()))
            poller.spin_once(timeout if timeout > 0 else 1e-6)
            if poller.interrupted:
                return
            if tick_period_s and time.monotonic() >= next_tick:
                next_tick += tick_period_s
                if next_tick < time.monotonic():       # fell behind: no burst of catch-up ticks
                    next_tick = time.monotonic() + tick_period_s
                on_tick()
    finally:
        if poller is not None:
            poller.destroy()
