"""``thermal_node``: the thermal observer - the reduced FE model driven by what the TCU knows.

``commands`` message (the TCU's clutch torque estimate and the slip it measured) ->
:class:`clutch_sim.loop.ThermalObserver` ``.on_command`` (ROM step with the estimated flux
per contact pair ``|T_est omega_sl| / (n_pairs A)``, eq. (4) and section 4) ->
``observer/estimate`` (mean-radius interface and cushion-side temperature, the TCU's input)
stamped ``k+1``, and every ``radial_every_steps`` ``observer/<surface>_temp_<radius>``
(``sensor_msgs/Temperature``, three radii).
It never subscribes to a truth topic.

Joining: at the start of a run the measurement stamped 0 makes it publish its initial
state stamped 0 (the estimate the TCU needs for step 0; the plant steps only once every
node is matched).  Once joined it drops its ``measurements`` subscription (it needs only the
commands from then on: one DDS delivery and one wake-up less per step).  After a restart
mid-manoeuvre it rejoins on the first *command* ``k`` it receives (from the initial
temperature: the history is lost with the process) and publishes ``k+1`` on: a reliable
writer that delivered command ``k`` to this reader delivers every later one, so the
estimates run without a gap from the rejoin on.  (Joining
on a measurement mid-run would race the discovery of the TCU's ``commands`` writer: a
command lost before that match would leave a hole right after the rejoin.)  Lost commands
are bridged with the last torque and slip held (:class:`ThermalObserver`).
"""

from __future__ import annotations

import sys

from clutch_ros import msgs as M
from clutch_ros import steptrace as TR
from clutch_ros import validate as V
from clutch_core import topics as T
from clutch_ros.graph_params import ThermalGraphParams
from clutch_ros.node_common import ManagedNode, gate, node_main
from clutch_ros.params import Block
from clutch_thermal.params import ThermalParams
from clutch_plant.scenario import scenario_plant_params
from clutch_thermal import make_model
from clutch_sim.loop import ThermalObserver, period_ns
from clutch_ros.lockstep import Poller
from clutch_plant.params import facing_radii, input_limits

NODE_NAME = "thermal_node"
BLOCKS = (Block(None, ThermalParams), Block("graph", ThermalGraphParams))


class ThermalNode(ManagedNode):
    """The observer as a managed node: configure builds the ROM and the endpoints; while
    inactive it takes no command and publishes no estimate."""

    NODE_NAME = NODE_NAME
    BLOCKS = BLOCKS
    tick_period_s = 0.1         # [s] wall-clock tick (on_tick): start gate, join, matches

    def __init__(self, argv=None, **node_kwargs):
        self.sub_meas = self.sub_cmd = None
        self._ents: list = []
        super().__init__(argv, **node_kwargs)

    def build(self, scenario, engagements, values) -> None:
        self.scenario, self.engagements, (self.thermal_params, self.graph) = scenario, engagements, values
        self.plant_params = scenario_plant_params(self.scenario)
        rom = make_model("rom", facing_radii(self.plant_params), self.thermal_params)
        self.core = ThermalObserver(rom, self.plant_params)
        self.dt_ns = period_ns(self.plant_params.sim.control_period_s)
        self.total_steps = int(round(self.scenario.cycle_s / self.plant_params.sim.control_period_s)) * self.engagements

        g = self.graph
        qos = sub_qos = M.stream_qos(g.qos_depth)
        pub = self.create_lifecycle_publisher
        self.pub_est = pub(M.JointState, T.OBSERVER_ESTIMATE, qos)
        self.pub_temp = {t: pub(M.Temperature, t, qos) for t in T.temp_topics("observer")}
        self.pub_diag = pub(M.DiagnosticArray, T.DIAGNOSTICS, qos)
        # raw subscriptions: the CDR bytes are decoded by clutch_ros.cdr (same values)
        self.sub_cmd = self.create_subscription(M.JointState, T.COMMANDS, self.on_command, sub_qos, raw=True)
        self._sub_qos = sub_qos
        self.sub_meas = None            # once the start gate is open (on_tick)
        self._gate_open = False
        self.joined = False
        self._matched = False
        # input checks (clutch_ros.validate): the plant's limits, stamps, the expected writers
        self.limits = input_limits(self.plant_params)
        self.inputs = V.InputCounter()
        window_ns = int(round(g.stamp_window_s * 1e9))
        self.cmd_gate = V.TopicGate("tcu_node", lambda: M.publishers(self, T.COMMANDS), window_ns)
        self.meas_gate = V.TopicGate("plant_node", lambda: M.publishers(self, T.MEASUREMENTS), window_ns)
        # wire stamps <-> steps: sim time (use_sim_time, lockstep) k*dt; else (real time)
        # t0 + k*dt, t0 from the first message (measurement 0 in a fresh start)
        self.step_clock = V.StepClock(not self.get_parameter("use_sim_time").value)
        self._ents = [self.pub_est, self.pub_diag, self.sub_cmd, *self.pub_temp.values()]
        self.get_logger().info("observer started: waiting for its peers")

    def teardown(self) -> None:
        self.destroy_entities(self.sub_meas, *self._ents)
        self.sub_meas, self.sub_cmd, self._ents = None, None, []

    def work(self, poller: Poller) -> bool:
        self.tick_work(poller, self.tick_period_s, self.on_tick)
        return False

    def on_tick(self) -> None:
        """Say once when the estimates have readers (TCU + recorder): a restart has rejoined.

        Also drops the measurements subscription once joined (outside the wait set's dispatch;
        ``ManagedNode.run`` rebuilds its wait set when the node's subscriptions change)."""
        if self.joined and self.sub_meas is not None:
            self.destroy_subscription(self.sub_meas)
            self.sub_meas = None
        if not self._gate_open:
            # start gate: the estimate readers graph.estimate_readers and the commands writers
            # graph.command_writers matched (the topics as remapped); only then does the observer
            # read measurements (and count for the plant's gate), so estimate 0 reaches the TCU
            g = self.graph
            if gate(self, self.pub_est, g.estimate_readers) or gate(self, self.sub_cmd, g.command_writers):
                return
            self._gate_open = True
            if not self.joined:
                self.sub_meas = self.create_subscription(M.JointState, T.MEASUREMENTS, self.on_measurement,
                                                         self._sub_qos, raw=True)
            self.get_logger().info(f"observer ready: {self.pub_est.topic_name} readers {', '.join(g.estimate_readers)}"
                                   f" and {self.sub_cmd.topic_name} writers {', '.join(g.command_writers)} matched")
        if not self._matched:
            # every estimate topic has its readers: observer/estimate the TCU and the
            # recorder, the Temperature topics the recorder
            counts = {t: p.get_subscription_count() for t, p in self.pub_temp.items()}
            counts[T.OBSERVER_ESTIMATE] = self.pub_est.get_subscription_count()
            ok = all(n >= (2 if t == T.OBSERVER_ESTIMATE else 1) for t, n in counts.items())
            if ok and self.sub_cmd.get_publisher_count() >= 1:
                self._matched = True
                self.get_logger().info(f"observer matched: estimates have {min(counts.values())}-"
                                       f"{max(counts.values())} subscribers, "
                                       f"commands {self.sub_cmd.get_publisher_count()} publisher(s)")

    def publish_estimate(self, k: int, radial: bool) -> None:
        # the TCU's input first; the three-radius Temperature view every radial_every_steps
        # (CDR bytes: clutch_ros.cdr, same content as the message objects)
        ns = self._stamp(k)
        self.pub_est.publish(M.estimate_msg(self.core.state, ns, raw=True))
        if radial:
            for topic, msg in M.thermal_msgs(self.core.state, ns, "observer", raw=True):
                self.pub_temp[topic].publish(msg)

    def _stamp(self, k: int) -> int:
        """Step ``k`` -> its wire stamp (``t0 + k*dt``; validate.StepClock)."""
        return self.step_clock.stamp_ns(k * self.dt_ns)

    def _join(self, k0: int) -> None:
        """First message seen (a fresh start at k0 = 0, or a restart mid-manoeuvre)."""
        self.joined = True
        self.core.last_k = k0 - 1        # no history before k0: the state starts from initial_temp_k
        self.pub_diag.publish(M.diagnostics_cdr(self._stamp(k0), NODE_NAME, "ok",
                                                "observer joined" if k0 == 0 else f"observer rejoined at step {k0}",
                                                {"step": k0}))

    def publish_inputs(self, k: int) -> None:
        """The input checks' status (``thermal_node/inputs``): rejected messages per kind."""
        c = self.inputs
        foreign = self.cmd_gate.foreign_nodes() + self.meas_gate.foreign_nodes()
        self.pub_diag.publish(M.diagnostics_cdr(self._stamp(k), f"{NODE_NAME}/inputs", c.level(), c.message(foreign),
                                                {"step": k} | c.values()))

    @V.with_publisher
    def on_measurement(self, data: bytes, gid: bytes | None = None) -> None:
        if self.joined:
            return
        got = M.checked_measurement(data, gid, self.limits, self.graph.input_range_margin, self.meas_gate, self.inputs)
        if got is None:
            return
        self.step_clock.learn(got[0])
        k0 = self.step_clock.step_ns(got[0]) // self.dt_ns
        if k0 > 0:
            return          # a restart mid-run joins on its first command (module docstring)
        self._join(k0)
        self.publish_estimate(k0, radial=True)      # the estimate command k0 is waiting for

    @V.with_publisher
    def on_command(self, data: bytes, gid: bytes | None = None) -> None:
        """Command k -> estimate k+1; checked first (clutch_ros.validate): the rows the plant
        applies (the observer integrates only what the plant got), the stamp against the TCU's
        last command, the writer.  The clutch torque estimate and slip may be NaN by protocol
        (safe state: no estimate, zero flux)."""
        g = self.graph
        try:
            stamp, y_cmd, te_cmd, gear, torque_est, slip = M.command_from_cdr(data)
            V.check_command(y_cmd, te_cmd, gear, self.limits, g.input_range_margin)
            self.cmd_gate.admit(stamp, gid)
        except V.Rejected as exc:
            self.inputs.reject(exc, T.COMMANDS)       # reported with the next diagnostics
            return
        self.step_clock.learn(stamp)    # a (re)join on a command: its step is this node's 0
        k = self.step_clock.step_ns(stamp) // self.dt_ns
        TR.event("o_cmd", k)
        if not self.joined:
            self._join(k)
        gaps = self.core.n_gap_steps
        est = self.core.on_command(k, torque_est, slip)
        if est is None:
            return
        k1 = k + 1
        radial = k1 % self.graph.radial_every_steps == 0 or k1 >= self.total_steps
        self.publish_estimate(k1, radial)
        TR.event("o_pub", k1)
        if k1 % self.graph.diagnostics_every_steps == 0 or self.core.n_gap_steps != gaps:
            level = "ok" if self.core.n_gap_steps == 0 else "warn"
            text = "estimating" if level == "ok" else f"{self.core.n_gap_steps} periods without command bridged"
            self.pub_diag.publish(M.diagnostics_cdr(self._stamp(k1), NODE_NAME, level, text, {
                "step": k1, "gap_steps": self.core.n_gap_steps,
                "heat_flux_est_w_m2": self.core.heat_flux_w_m2(torque_est, slip)}))
        if (k1 % self.graph.diagnostics_every_steps == 0 and self.inputs.report_due()) or k1 >= self.total_steps:
            self.publish_inputs(k1)
        if k1 >= self.total_steps:
            self.get_logger().info(f"finished: {self.inputs.total} input message(s) rejected "
                                   f"({self.inputs.summary()})")


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    return node_main(NODE_NAME, lambda: ThermalNode(argv), argv)


if __name__ == "__main__":
    sys.exit(main())
