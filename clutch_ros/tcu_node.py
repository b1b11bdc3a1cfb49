"""``tcu_node``: the TCU - the controller (mMPC by default) behind a thin ROS adapter.

message -> :class:`TcuMeasurement` / :class:`ClutchTemps` -> the pure
:class:`clutch_tcu.supervisor.TcuSupervisor` (the TCU's protocol around
:class:`clutch_tcu.supervisor.TcuCore`: controller + supervision) -> ``commands`` /
``diagnostics`` / ``timing`` messages and log lines.  No physics and no decisions here.

Subscribes ``measurements`` and the observer's ``observer/estimate`` (mean-radius interface
and cushion-side temperatures in one message); publishes ``commands`` (actuator and engine torque
commands, its clutch torque estimate and the slip it measured), ``diagnostics`` and
``timing``.  A wall-clock (steady) tick feeds the supervisor the DDS match counts and the
time: every control period in real time, ``min(graph.lockstep_tick_max_s,
graph.lockstep_timeout_s / graph.lockstep_ticks_per_timeout)`` in lockstep.

* Lockstep: command ``k`` is computed when measurement ``k`` and estimate ``k`` are both
  in.  If the estimate does not come within ``graph.lockstep_timeout_s`` (wall), the
  observer is declared lost and the TCU falls back to conservative friction
  (``graph.fallback_*``; the mMPC's ``'conservative'`` temperature model) and says so on
  ``diagnostics`` (WARN) until estimates are back.  Meanwhile it does not wait for them,
  except for ``graph.observer_rejoin_waits`` steps after the observer's writers reappear
  (a restart), so the new observer catches the next command.
* Real time: command ``k`` is computed on measurement ``k`` with the newest estimate not
  older than ``graph.observer_stale_periods``.  The tick counts periods without a new
  measurement; at ``graph.stale_measurement_periods`` the TCU commands the safe state
  (clutch open, engine to idle) every period and reports ERROR on ``diagnostics`` with the
  count.
* The plant's lifecycle state (its standard ``plant_node/transition_event``, relative to the
  namespace): in lockstep a paused plant holds the watchdog (sim time stops with it), so a
  graph paused and resumed one node at a time (``ros2 lifecycle set``) takes no safe state.
* Fault injection for the HIL tests: ``graph.drop_command_fraction`` of the commands are
  computed but not sent (seeded).
"""

from __future__ import annotations

import dataclasses
import sys
import time

from clutch_core import topics as T
from clutch_core.interface import ClutchTemps
from clutch_plant.params import input_limits
from clutch_plant.scenario import scenario_plant_params
from clutch_ros import msgs as M
from clutch_ros import steptrace as TR
from clutch_ros import validate as V
from clutch_ros.graph_params import TcuGraphParams
from clutch_ros.lockstep import Poller
from clutch_ros.node_common import ManagedNode, gate, node_main
from clutch_ros.params import Block
from clutch_sim.cores import period_ns
from clutch_sim.factory import make_controller
from clutch_tcu.supervisor import CommandOut, DiagnosticOut, LogOut, TcuCore, TcuSupervisor, TimingOut
from clutch_tcu.tcu_params import TcuParams, conservative_temps

NODE_NAME = "tcu_node"
PLANT_TRANSITIONS = "plant_node/transition_event"   # the plant's lifecycle events (rcl_lifecycle)
BLOCKS = (Block(None, TcuParams), Block("graph", TcuGraphParams))


class TcuNode(ManagedNode):
    """The TCU as a managed node: configure builds the controller, the supervisor and the
    endpoints; while inactive it takes no message and sends no command."""

    NODE_NAME = NODE_NAME
    BLOCKS = BLOCKS

    def __init__(self, argv=None, **node_kwargs):
        self.sub_meas = self.sub_est = self.sub_plant_state = None
        self._ents: list = []
        super().__init__(argv, **node_kwargs)

    def build(self, scenario, engagements, values) -> None:
        self.scenario, (self.tcu_params, self.graph) = scenario, values
        self.plant_params = scenario_plant_params(self.scenario)
        self.controller = make_controller(self.graph.controller, self.scenario, self.plant_params,
                                              self.tcu_params)
        self.core = TcuCore(self.controller, self.scenario, self.plant_params, self.graph, engagements,
                            conservative_temps(self.tcu_params))
        self.dt_ns = period_ns(self.plant_params.sim.control_period_s)
        self.sup = TcuSupervisor(self.core, self.graph, self.dt_ns, self.graph.controller, self._emit, TR.event)

        g = self.graph
        # input checks (clutch_ros.validate): the plant's limits, stamps, the expected writers
        self.limits = input_limits(self.plant_params)
        self.inputs = V.InputCounter()
        window_ns = int(round(g.stamp_window_s * 1e9))
        self.meas_gate = V.TopicGate("plant_node", lambda: M.publishers(self, T.MEASUREMENTS), window_ns)
        self.est_gate = V.TopicGate("thermal_node", lambda: M.publishers(self, T.OBSERVER_ESTIMATE), window_ns)
        self.plant_state_gate = V.PublisherGate("plant_node", lambda: M.publishers(self, PLANT_TRANSITIONS))
        self._inputs_final = False
        # wire stamps <-> steps: real time t0 + k*dt (t0 from measurement 0), lockstep k*dt;
        # commands carry the stamp of the measurement they answer (t0 + k*dt)
        self.step_clock = V.StepClock(g.realtime)
        self._early_est: list = []      # real time: estimates that came before measurement 0
        qos = sub_qos = M.stream_qos(g.qos_depth)
        self.pub_cmd = self.create_lifecycle_publisher(M.JointState, T.COMMANDS, qos)
        self.pub_diag = self.create_lifecycle_publisher(M.DiagnosticArray, T.DIAGNOSTICS, qos)
        self.pub_timing = self.create_lifecycle_publisher(M.DiagnosticArray, T.TIMING, qos)
        # raw subscriptions: the CDR bytes are decoded by clutch_ros.cdr (same values).  The
        # measurements one only once the start gate is open (_open_gate)
        self._sub_qos = sub_qos
        self.sub_meas = None
        self.sub_est = self.create_subscription(M.JointState, T.OBSERVER_ESTIMATE, self.on_estimate, sub_qos,
                                                raw=True)
        self.sub_plant_state = self.create_subscription(M.TransitionEvent, PLANT_TRANSITIONS, self.on_plant_transition,
                                                        M.lifecycle_event_qos(), raw=True)
        # wall-clock (steady) ticks (ManagedNode.tick_work): the control period in real time,
        # a fraction of the lockstep timeout in lockstep
        if g.realtime:
            self.tick_period_s, self.on_tick = self.plant_params.sim.control_period_s, self.on_period
        else:
            self.tick_period_s = min(g.lockstep_tick_max_s, g.lockstep_timeout_s / g.lockstep_ticks_per_timeout)
            self.on_tick = self.on_lockstep_timer
        self._ents = [self.pub_cmd, self.pub_diag, self.pub_timing, self.sub_est, self.sub_plant_state]
        self.get_logger().info(f"TCU started ({g.controller}): waiting for its peers")

    def teardown(self) -> None:
        self.destroy_entities(self.sub_meas, *self._ents)
        self.sub_meas, self.sub_est, self.sub_plant_state, self._ents = None, None, None, []

    def resumed(self) -> None:
        """After a pause the wall clock jumped: the supervisor's waits restart now (a paused
        graph is not a lost plant or observer)."""
        now = time.monotonic()
        super().resumed()
        sup = getattr(self, "sup", None)
        if sup is None:
            return
        if sup.last_meas_wall is not None:
            sup.last_meas_wall = now
        if sup.pending is not None:
            sup.pending = (*sup.pending[:2], now)

    def work(self, poller: Poller) -> bool:
        """One wait of the active TCU: messages and requests, then the wall-clock tick."""
        self.tick_work(poller, self.tick_period_s, self.on_tick)
        return False

    def _open_gate(self) -> bool:
        """Start gate (once): the commands readers ``graph.command_readers`` and the estimate
        writers ``graph.estimate_writers`` matched, on the topics the node really uses; only then
        does the TCU read ``measurements`` - and only then does the plant's gate count it - so
        neither command 0 nor estimate 0 can be published before its reader is matched."""
        if self.sub_meas is not None:
            return True
        g = self.graph
        if gate(self, self.pub_cmd, g.command_readers) or gate(self, self.sub_est, g.estimate_writers):
            return False
        self.sub_meas = self.create_subscription(M.JointState, T.MEASUREMENTS, self.on_measurement, self._sub_qos,
                                                 raw=True)       # ManagedNode.run then rebuilds its wait set
        self.get_logger().info(f"TCU ready ({g.controller}): {self.pub_cmd.topic_name} readers "
                               f"{', '.join(g.command_readers)} and {self.sub_est.topic_name} writers "
                               f"{', '.join(g.estimate_writers)} matched: waiting for measurements")
        return True

    # -- outputs of the supervisor -> messages / log lines ---------------------------------
    def _stamp(self, k: int) -> int:
        """Step ``k`` -> its wire stamp (``t0 + k*dt``: command ``k`` carries measurement ``k``'s)."""
        return self.step_clock.stamp_ns(k * self.dt_ns)

    def _emit(self, out) -> None:
        if type(out) is CommandOut:
            self.pub_cmd.publish(M.command_msg(out.cmd, out.slip_rad_s, self._stamp(out.k), refs=out.refs,
                                               mode_code=out.mode_code, raw=True))
            TR.event("t_pub", out.k)
        elif type(out) is DiagnosticOut:
            self.pub_diag.publish(M.diagnostics_cdr(self._stamp(out.k), NODE_NAME, out.level, out.message,
                                                    out.values))
        elif type(out) is TimingOut:
            self.pub_timing.publish(M.diagnostics_cdr(self._stamp(out.k), NODE_NAME, "ok", "timing", out.values))
        elif type(out) is LogOut:
            # one call site per severity: rclpy refuses a severity change at one call site
            log = self.get_logger()
            if out.level == "error":
                log.error(out.text)
            elif out.level == "warning":
                log.warning(out.text)
            else:
                log.info(out.text)

    # -- inputs -> supervisor events -------------------------------------------------------
    # every message is checked before use (clutch_ros.validate): a bad one is counted, never used
    @V.with_publisher
    def on_measurement(self, data: bytes, gid: bytes | None = None) -> None:
        got = M.checked_measurement(data, gid, self.limits, self.graph.input_range_margin, self.meas_gate, self.inputs)
        if got is None:
            return
        ns, meas = got
        clock = self.step_clock
        if not clock.known:
            clock.learn(ns)             # measurement 0: t0 (validate.StepClock)
            for ens, temps in self._early_est:
                self.sup.on_estimate(clock.step_ns(ens), temps)
            self._early_est = []
        if clock.epoch_ns:              # the supervisor and the controller run on k*dt
            ns = clock.step_ns(ns)
            meas = dataclasses.replace(meas, t_s=ns * 1e-9)
        self.sup.on_measurement(ns, meas, time.monotonic())

    @V.with_publisher
    def on_estimate(self, data: bytes, gid: bytes | None = None) -> None:
        try:
            ns, interface_k, cushion_k = M.estimate_from_cdr(data)
            V.check_estimate(interface_k, cushion_k)
            # estimate k+1 comes with (or before) measurement k+1: a window after the last measurement
            self.est_gate.admit(ns, gid, self.meas_gate.last_ns)
        except V.Rejected as exc:
            self.inputs.reject(exc, T.OBSERVER_ESTIMATE)
            return
        if not self.step_clock.known:   # before measurement 0 (real time): kept until it comes
            self._early_est.append((ns, ClutchTemps(interface_k, cushion_k)))
            return
        self.sup.on_estimate(self.step_clock.step_ns(ns), ClutchTemps(interface_k, cushion_k))

    @V.with_publisher
    def on_plant_transition(self, data: bytes, gid: bytes | None = None) -> None:
        """The plant's lifecycle transition event: active or not (the supervisor's watchdog)."""
        try:
            active = M.lifecycle_active_from_cdr(data)
            if not self.plant_state_gate.trusted(gid):
                raise V.Rejected("foreign_publisher",
                                 f"writer of node {self.plant_state_gate.foreign_nodes[gid]!r}")
        except V.Rejected as exc:
            self.inputs.reject(exc, PLANT_TRANSITIONS)
            return
        self.sup.on_plant_state(active, time.monotonic())

    def _report_inputs(self) -> None:
        """On the wall-clock tick: the input checks' status (``tcu_node/inputs``) when the counts
        changed, and once at the end with the final log line."""
        c = self.inputs
        final = self.sup.finished and not self._inputs_final
        if not (c.report_due() or final):
            return
        k = max(self.sup.last_k, 0)
        foreign = (self.meas_gate.foreign_nodes() + self.est_gate.foreign_nodes()
                   + list(self.plant_state_gate.foreign_nodes.values()))
        self.pub_diag.publish(M.diagnostics_cdr(self._stamp(k), f"{NODE_NAME}/inputs", c.level(), c.message(foreign),
                                                {"step": k} | c.values()))
        if final:
            self._inputs_final = True
            self.get_logger().info(f"finished: {c.total} input message(s) rejected ({c.summary()})")

    def on_lockstep_timer(self) -> None:
        if not self._open_gate():
            return
        self.sup.on_lockstep_tick(time.monotonic(), self.sub_est.get_publisher_count(),
                                  self.pub_cmd.get_subscription_count())
        self._report_inputs()

    def on_period(self) -> None:
        if not self._open_gate():
            return
        step_now = None
        if self.step_clock.known:           # the step whose nominal time the clock has reached
            step_now = self.step_clock.step_ns(self.get_clock().now().nanoseconds) // self.dt_ns
        self.sup.on_period(self.sub_est.get_publisher_count(), self.pub_cmd.get_subscription_count(), step_now)
        self._report_inputs()


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    return node_main(NODE_NAME, lambda: TcuNode(argv), argv)


if __name__ == "__main__":
    sys.exit(main())
