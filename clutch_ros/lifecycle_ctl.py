"""Drive managed (lifecycle) nodes through their standard services, as a HIL harness would.

``/<node>/change_state`` (``lifecycle_msgs/srv/ChangeState``, by transition label:
``configure``, ``activate``, ``deactivate``, ``cleanup``, ``shutdown``) and
``/<node>/get_state``.  :class:`LifecycleClient` sends a transition to several nodes in the
given order and waits for every answer (the nodes work in parallel: the three configure
transitions build the FE model, the controller and the ROM at the same time), on its own
rclpy node, spun only while it waits.  ``clutch run`` (:mod:`clutch_ros.graph_run`) brings the
graph up with it: configure thermal, TCU, plant; activate in the same order (the plant's
activation opens its start gate).
"""

from __future__ import annotations

import time
from typing import Callable, Sequence

import rclpy
from rclpy.executors import SingleThreadedExecutor
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState

__all__ = ["LifecycleClient", "TransitionFailed"]

#: the state a transition ends in, and the states it starts from
GOAL = {"configure": "inactive", "activate": "active", "deactivate": "inactive", "cleanup": "unconfigured",
        "shutdown": "finalized"}
START = {"configure": ("unconfigured",), "activate": ("inactive",), "deactivate": ("active",),
         "cleanup": ("inactive",), "shutdown": ("unconfigured", "inactive", "active")}
#: [s] wait this long for an answer before asking get_state (a lost request or response)
RETRY_S = 5.0


class TransitionFailed(Exception):
    def __init__(self, node: str, label: str, why: str):
        super().__init__(f"{node}: {label} {why}")
        self.node, self.label, self.why = node, label, why


class LifecycleClient:
    """Lifecycle service clients of the named nodes (names relative to ``namespace``)."""

    def __init__(self, context=None, names: Sequence[str] = (), namespace: str = "/",
                 node_name: str = "graph_lifecycle_client"):
        self.node = rclpy.create_node(node_name, context=context)
        self._exec = SingleThreadedExecutor(context=self.node.context)
        self._exec.add_node(self.node)
        ns = namespace.rstrip("/")
        self._change = {n: self.node.create_client(ChangeState, f"{ns}/{n}/change_state") for n in names}
        self._get = {n: self.node.create_client(GetState, f"{ns}/{n}/get_state") for n in names}

    def _spin(self, until: Callable[[], bool], timeout_s: float, abort: Callable[[], str | None]) -> bool:
        deadline = time.monotonic() + timeout_s
        while not until():
            why = abort() if abort else None
            if why:
                raise TransitionFailed("graph", "wait", why)
            if time.monotonic() > deadline:
                return False
            self._exec.spin_once(timeout_sec=0.05)
        return True

    def wait_ready(self, timeout_s: float, abort=None) -> list[str]:
        """Wait until every node's services are there; returns the nodes still missing."""
        self._spin(lambda: all(c.service_is_ready() for c in (*self._change.values(), *self._get.values())),
                   timeout_s, abort)
        return [n for n, c in self._change.items() if not (c.service_is_ready() and self._get[n].service_is_ready())]

    def transition(self, names: Sequence[str], label: str, timeout_s: float, abort=None) -> None:
        """Send ``label`` to ``names`` in order, then wait for every answer; raises
        :class:`TransitionFailed` for the first node that refused or did not answer.

        A request or its response can be lost right after the service is discovered (the
        server's response writer not yet matched to this client's reader): an answer that
        does not come within ``RETRY_S`` is replaced by ``get_state`` - the goal state
        reached counts as done, the start state means the request was lost and it is sent
        again."""
        goal = GOAL[label]
        pending = {n: self._send(n, label) for n in names}
        deadline = time.monotonic() + timeout_s
        while pending:
            sent = time.monotonic()
            self._spin(lambda: all(f.done() for f in pending.values()) or time.monotonic() - sent > RETRY_S,
                       max(0.0, deadline - time.monotonic()), abort)
            for n, f in list(pending.items()):
                if f.done():
                    if not f.result().success:
                        raise TransitionFailed(n, label, "refused")
                    del pending[n]
                    continue
                if time.monotonic() > deadline:
                    raise TransitionFailed(n, label, f"not answered within {timeout_s:g} s")
                try:
                    st = self.state(n, RETRY_S)
                except TransitionFailed:
                    continue                    # busy (a configure builds its model): wait on
                if st == goal:
                    del pending[n]
                elif st in START[label]:
                    pending[n] = self._send(n, label)

    def _send(self, name: str, label: str):
        req = ChangeState.Request()
        req.transition = Transition(label=label)
        return self._change[name].call_async(req)

    def in_order(self, names: Sequence[str], label: str, timeout_s: float, abort=None) -> None:
        """``label`` to each node in turn, each answer awaited before the next request."""
        for n in names:
            self.transition([n], label, timeout_s, abort)

    def state(self, name: str, timeout_s: float = 5.0) -> str:
        """The node's current state label (``unconfigured``, ``inactive``, ``active``, ...)."""
        fut = self._get[name].call_async(GetState.Request())
        if not self._spin(fut.done, timeout_s, None):
            raise TransitionFailed(name, "get_state", f"not answered within {timeout_s:g} s")
        return fut.result().current_state.label

    def destroy(self) -> None:
        self._exec.shutdown()
        self.node.destroy_node()
