"""``plant_node``: vehicle, engine, actuator and clutch with the FULL thermal model as truth.

A thin adapter over :class:`clutch_sim.loop.ClosedLoop` (which does per control
period exactly what :func:`clutch_sim.simulator.simulate` does): command message ->
:class:`PlantCommand` -> ``ClosedLoop.advance``/``complete`` -> messages.  No physics here.

Publishes (layout: :mod:`clutch_core.topics`): ``measurements`` (what a TCU measures:
engine and disc speed, bearing position, ECU torque estimate), the truth topics
``truth/driveline``, ``truth/clutch_state``, ``truth/<surface>_temp_<radius>``,
``/clock`` (sim time, every ``graph.clock_every_steps`` steps and at the end),
``diagnostics`` and ``timing`` (wall-clock figures, the only non-deterministic topic), and
the latched ``graph/parameters``.  Subscribes ``commands``.

Modes (``graph.realtime``):

* lockstep (default): publish step ``k``, wait for command ``k`` (``graph.lockstep_timeout_s``,
  else hold the last command and count a missed deadline), integrate, repeat - as fast as
  the graph answers, deterministic;
* real time: a 100 Hz loop on the node clock (ROS time; absolute deadlines); a command for
  step ``k`` that is not in by the start of period ``k+1`` is a missed control deadline (the
  last command is held).

Stamps: step ``k`` is stamped ``t0 + k*dt`` (measurement ``k``, diagnostics; the truth of
period ``k`` ``t0 + (k+1)*dt``).  Lockstep: ``t0 = 0`` (sim time, the ``/clock`` it
publishes).  Real time: ``t0`` is the node clock (ROS time) when measurement 0 goes out and
the deadlines are ``t0 + (k+1)*dt`` on that same clock, so every stamp is the ROS time of its
step's nominal deadline (the lateness after it is in ``timing``); ``t0`` is in
``graph/parameters`` (``stamp_epoch_ns``).  A pause does not move ``t0``: after a resume the
stamps run behind ROS time by the pause.
"""

from __future__ import annotations

import sys
import time

import yaml

from clutch_core.config import to_mapping
from clutch_plant.params import PlantParams, input_limits
from clutch_core.interface import PlantCommand
from clutch_ros import msgs as M
from clutch_ros import steptrace as TR
from clutch_ros import validate as V
from clutch_core import topics as T
from clutch_ros.graph_params import PlantGraphParams
from clutch_ros.node_common import ManagedNode, gate, gate_text, node_main
from clutch_ros.params import Block

from clutch_sim.factory import make_thermal
from clutch_sim.loop import ClosedLoop
from clutch_ros.lockstep import Poller

NODE_NAME = "plant_node"
TCU_NODE = "tcu_node"           # the one writer of `commands` the plant obeys
BLOCKS = (Block(None, PlantParams), Block("graph", PlantGraphParams))


def _percentile(values, q):
    if not values:
        return float("nan")
    s = sorted(values)
    i = min(len(s) - 1, max(0, int(round(q / 100.0 * (len(s) - 1)))))
    return s[i]


class PlantNode(ManagedNode):
    """The plant as a managed node: configure builds the closed loop and the endpoints,
    activate opens the start gate and steps, deactivate pauses between two steps."""

    NODE_NAME = NODE_NAME
    BLOCKS = BLOCKS

    def __init__(self, argv=None, **node_kwargs):
        self.sub_cmd = None
        self._pubs: list = []
        self.exit_code = 0
        super().__init__(argv, **node_kwargs)

    def build(self, scenario, engagements, values) -> None:
        self.scenario, (self.params, self.graph) = scenario, values
        thermal, kind = make_thermal(self.graph.truth_thermal_model, self.params)
        self.core = ClosedLoop(self.scenario, self.params, thermal, engagements)
        self.thermal_kind = kind

        g = self.graph
        qos = M.stream_qos(g.qos_depth)
        pub = self.create_lifecycle_publisher
        # /clock only in lockstep (sim time); real time runs on the nodes' system clock
        self.pub_clock = None if g.realtime else pub(M.Clock, T.CLOCK, qos)
        self.pub_meas = pub(M.JointState, T.MEASUREMENTS, qos)
        self.pub_drive = pub(M.JointState, T.TRUTH_DRIVELINE, qos)
        self.pub_state = pub(M.JointState, T.TRUTH_CLUTCH_STATE, qos)
        self.pub_temp = {t: pub(M.Temperature, t, qos) for t in T.temp_topics("truth")}
        self.pub_diag = pub(M.DiagnosticArray, T.DIAGNOSTICS, qos)
        self.pub_timing = pub(M.DiagnosticArray, T.TIMING, qos)
        self.pub_params = pub(M.String, T.PARAMETERS, M.latched_qos())
        self._pubs = [p for p in (self.pub_clock, self.pub_meas, self.pub_drive, self.pub_state, self.pub_diag,
                                  self.pub_timing, self.pub_params, *self.pub_temp.values()) if p is not None]
        self.sub_cmd = self.create_subscription(M.JointState, T.COMMANDS, self.on_command,
                                                M.stream_qos(g.qos_depth), raw=True)
        # input checks (clutch_ros.validate): physical limits, stamps, the TCU's writer only
        self.limits = input_limits(self.params)
        self.inputs = V.InputCounter()
        self.cmd_gate = V.TopicGate(TCU_NODE, lambda: M.publishers(self, T.COMMANDS),
                                    int(round(g.stamp_window_s * 1e9)) if g.realtime else 0)
        self._cmd = PlantCommand(0.0, 0.0, self.scenario.launch.gear)   # before any command: clutch open
        self._cmd_stamp = -1
        self._epoch_ns = 0              # t0 of the stamps (module docstring): 0 in lockstep
        self.missed_deadlines = 0
        self.late_commands = 0          # commands that arrived after their step was taken
        self._consecutive_misses = 0
        self.tcu_absent = False
        self.step_wall_s: list[float] = []
        self.jitter_s: list[float] = []
        self.wait_s: list[float] = []
        self._gate_open = False
        self._started = False
        self._t_next = None             # real time: the next absolute deadline (reset on resume)

    def teardown(self) -> None:
        self.destroy_entities(self.sub_cmd, *self._pubs)
        self.sub_cmd, self._pubs = None, []

    def resumed(self) -> None:
        self._t_next = None             # real time: a paused plant restarts its period clock

    # -- callbacks -------------------------------------------------------------------------
    @V.with_publisher
    def on_command(self, data: bytes, gid: bytes | None = None) -> None:
        """Command k, checked before use (clutch_ros.validate): a bad one is counted, never applied."""
        g = self.graph
        try:
            stamp, y_cmd, te_cmd, gear, _, _ = M.command_from_cdr(data)      # raw subscription
            gear = V.check_command(y_cmd, te_cmd, gear, self.limits, g.input_range_margin)
            # the plant knows its step k: nothing stamped after t_k (real time: + the window)
            self.cmd_gate.admit(stamp, gid, self.stamp_ns())
        except V.Rejected as exc:
            self.inputs.reject(exc, T.COMMANDS)
            return
        TR.event("p_cmd", (stamp - self._epoch_ns) // self.core.dt_ns)
        if stamp < self.stamp_ns():
            self.late_commands += 1     # came after the plant stepped without it (a missed deadline)
        self._cmd_stamp = stamp
        self._cmd = PlantCommand(y_cmd, te_cmd, gear)
        if self.tcu_absent:
            self.tcu_absent = False
            self._consecutive_misses = 0

    # -- publishing ------------------------------------------------------------------------
    def stamp_ns(self, step_ns: int | None = None) -> int:
        """The stamp of step ``k`` (``step_ns`` = ``k*dt``, default the current step): ``t0 + k*dt``."""
        return (self.core.stamp_ns() if step_ns is None else step_ns) + self._epoch_ns

    # (the per-step messages go out as CDR bytes: clutch_ros.cdr, same content)
    def publish_parameters(self) -> None:
        doc = {"scenario": to_mapping(self.scenario), "plant": to_mapping(self.params),
               "graph": to_mapping(self.graph), "engagements": self.core.engagements,
               "truth_thermal_model": self.thermal_kind,
               "control_period_ns": self.core.dt_ns, "total_steps": self.core.total_steps,
               "stamp_epoch_ns": self._epoch_ns}
        self.pub_params.publish(M.String(data=yaml.safe_dump(doc, sort_keys=True)))

    def publish_measurement(self) -> None:
        """Measurement k (the TCU starts on it), then ``/clock`` = t_k every ``clock_every_steps``."""
        core = self.core
        ns = self.stamp_ns()
        self.pub_meas.publish(M.measurement_msg(core.measure(), ns, raw=True))
        if self.pub_clock is not None and core.k % self.graph.clock_every_steps == 0:
            self.pub_clock.publish(M.clock(ns, raw=True))

    def publish_sample(self, s) -> None:
        ns = self.stamp_ns(s.stamp_ns)
        self.pub_drive.publish(M.truth_driveline_msg(s.out, ns, raw=True))
        self.pub_state.publish(M.truth_clutch_state_msg(s, ns, self.missed_deadlines, raw=True))
        # the mean radius is in truth/clutch_state every step; the Temperature topics (three
        # radii) every radial_every_steps and at the end (topics module docstring)
        if (s.k + 1) % self.graph.radial_every_steps == 0 or self.core.done:
            for topic, msg in M.thermal_msgs(s.thermal, ns, "truth", raw=True):
                self.pub_temp[topic].publish(msg)

    def publish_diagnostics(self, level="ok", message="running") -> None:
        core = self.core
        ns = self.stamp_ns()
        vals = {"step": core.k, "total_steps": core.total_steps, "engagement": core.engagement_of(min(core.k, core.total_steps - 1)),
                "missed_deadlines": self.missed_deadlines, "late_commands": self.late_commands,
                "tcu_absent": self.tcu_absent,
                "mode": "realtime" if self.graph.realtime else "lockstep"}
        self.pub_diag.publish(M.diagnostics_cdr(ns, NODE_NAME, level, message, vals))

    def publish_inputs(self) -> None:
        """The input checks' status (``plant_node/inputs``): rejected messages per kind."""
        c = self.inputs
        self.pub_diag.publish(M.diagnostics_cdr(self.stamp_ns(), f"{NODE_NAME}/inputs", c.level(),
                                                c.message(self.cmd_gate.foreign_nodes()),
                                                {"step": self.core.k} | c.values()))

    def publish_timing(self) -> None:
        """Wall-clock figures over the last 1000 steps (over the whole run at the end)."""
        n = None if self.core.done else -1000
        w = self.step_wall_s[n:] if n else self.step_wall_s
        j = self.jitter_s[n:] if n else self.jitter_s
        ws = self.wait_s[n:] if n else self.wait_s
        vals = {"step": self.core.k, "step_wall_p50_ms": _percentile(w, 50) * 1e3,
                "step_wall_p99_ms": _percentile(w, 99) * 1e3,
                "wait_p50_ms": _percentile(ws, 50) * 1e3,
                "wait_p99_ms": _percentile(ws, 99) * 1e3,
                "steps_in_figures": len(w),
                # lateness of each tick after its absolute deadline, and period jitter
                # |t_k - t_{k-1} - T| of the real-time loop (real-time mode only)
                "lateness_p99_ms": _percentile(j, 99) * 1e3 if j else float("nan"),
                "lateness_p50_ms": _percentile(j, 50) * 1e3 if j else float("nan"),
                "lateness_max_ms": max(j) * 1e3 if j else float("nan"),
                "ticks_late_over_period": sum(1 for x in j if x > self.core.dt_ns * 1e-9) if j else 0,
                "period_jitter_p99_ms": _percentile([abs(b - a) for a, b in zip(j, j[1:])], 99) * 1e3
                if len(j) > 1 else float("nan"),
                "missed_deadlines": self.missed_deadlines}
        self.pub_timing.publish(M.diagnostics_cdr(self.stamp_ns(), NODE_NAME, "ok", "timing", vals))

    # -- loops -----------------------------------------------------------------------------
    def _wait_for_graph(self, poller) -> bool:
        """Start gate: the named peers' endpoints on the topics this node really uses
        (``graph.measurement_readers`` on ``measurements``, ``graph.command_writers`` on
        ``commands``, remapped and namespaced) are in the graph and DDS-matched.  The TCU and
        the observer read ``measurements`` only once their own peers are matched, so an open
        gate means every first message of the run reaches its reader."""
        g = self.graph
        deadline = time.monotonic() + g.start_timeout_s

        def missing():
            return (gate(self, self.pub_meas, g.measurement_readers), gate(self, self.sub_cmd, g.command_writers))
        while any(m := missing()):
            if time.monotonic() > deadline:
                self.get_logger().error(f"graph not complete after {g.start_timeout_s:g} s (waiting for "
                                        f"{gate_text(self.pub_meas, 'readers', m[0])}; "
                                        f"{gate_text(self.sub_cmd, 'writers', m[1])})")
                return False
            poller.spin_once(0.05)
            if poller.interrupted or not self.active:
                return None
        self.get_logger().info(f"graph complete: {self.pub_meas.topic_name} readers "
                               f"{', '.join(g.measurement_readers)}, {self.sub_cmd.topic_name} writers "
                               f"{', '.join(g.command_writers)} matched")
        # then the settle time, and until every reader already discovered on the plant's
        # other topics is DDS-matched too (the streams are volatile: the recorder's readers must
        # be matched before the first sample); a reader that never matches (incompatible QoS)
        # delays the start by at most start_settle_s more
        t0 = time.monotonic()
        while not poller.interrupted and self.active:
            now = time.monotonic()
            unmatched = [p.topic_name for p in self._pubs if gate(self, p, ())]
            if now - t0 >= g.start_settle_s and (not unmatched or now - t0 >= 2 * g.start_settle_s):
                if unmatched:
                    self.get_logger().warning(f"starting with unmatched readers on {', '.join(unmatched)}")
                break
            poller.spin_once(0.02)
        return None if (poller.interrupted or not self.active) else True

    def _step(self, cmd_in_time: bool) -> None:
        core = self.core
        if not cmd_in_time:
            self.missed_deadlines += 1
            self._consecutive_misses += 1
            if self._consecutive_misses >= self.graph.absent_after_misses and not self.tcu_absent:
                self.tcu_absent = True
                self.get_logger().warning(f"no command for {self._consecutive_misses} steps: TCU absent, "
                                          "holding the last command")
        else:
            self._consecutive_misses = 0
        t0 = time.perf_counter()
        core.advance(self._cmd)
        TR.event("p_adv", core.k)
        # measurement first: the TCU computes while the FE truth steps and the truth goes out
        if not core.done:
            self.publish_measurement()
        elif self.pub_clock is not None:
            self.pub_clock.publish(M.clock(self.stamp_ns(), raw=True))    # the end of the run
        TR.event("p_meas", core.k)
        sample = core.complete()
        TR.event("p_fe", core.k)
        self.publish_sample(sample)
        TR.event("p_truth", core.k)
        self.step_wall_s.append(time.perf_counter() - t0)
        if core.k % self.graph.diagnostics_every_steps == 0 or core.done:
            self.publish_diagnostics("ok" if not self.tcu_absent else "warn",
                                     "finished" if core.done else
                                     ("running" if not self.tcu_absent else "TCU absent: holding last command"))
            self.publish_timing()
            if self.inputs.report_due() or core.done:
                self.publish_inputs()

    def work(self, poller: Poller) -> bool:
        """The active plant: the start gate once, then steps until paused or done (True:
        the manoeuvre is over, the node exits with ``exit_code``)."""
        if not self._gate_open:
            opened = self._wait_for_graph(poller)
            if opened is None:
                return False                # paused or interrupted during the gate
            if not opened:
                self.exit_code = 1
                return True
            self._gate_open = True
        if not self._started:
            self._started = True
            if self.graph.realtime:
                self._epoch_ns = self._clock_ns()      # t0: ROS time of step 0 (module docstring)
                self._t_next = self._epoch_ns + self.core.dt_ns
            self.publish_parameters()
            self.publish_diagnostics("ok", "started")
            self.publish_measurement()
        if self.graph.realtime:
            self._run_realtime(poller)
        else:
            self._run_lockstep(poller)
        if not self.core.done:
            return False                    # paused (or interrupted): run() decides
        late = self.late_commands
        self._finish()
        poller.take_all()           # the last command may come after the last step
        if self.late_commands != late or self.inputs.report_due():
            self.publish_diagnostics("ok", "finished")
            self.publish_inputs()
            self._finish()
        self.get_logger().info(f"finished: {self.inputs.total} input message(s) rejected "
                               f"({self.inputs.summary()})")
        return True

    def run(self) -> int:
        rc = super().run()
        return self.exit_code or rc

    def _run_lockstep(self, poller) -> None:
        core, g = self.core, self.graph
        while not core.done and self.active:
            target = self.stamp_ns()
            timeout = 0.0 if self.tcu_absent else g.lockstep_timeout_s
            t0 = time.perf_counter()
            got = poller.spin_until(lambda: self._cmd_stamp >= target, timeout) if timeout > 0 else \
                (poller.spin_once(0.0), self._cmd_stamp >= target)[1]
            if poller.interrupted or not self.active:
                return                      # a pause waits again for command k on resume
            self.wait_s.append(time.perf_counter() - t0)
            self._step(got)

    def _clock_ns(self) -> int:
        """The node clock [ns] (ROS time; system time in real-time mode, no sim time)."""
        return self.get_clock().now().nanoseconds

    def _run_realtime(self, poller) -> None:
        """Absolute deadlines ``t0 + (k+1)*dt`` on the node clock (``_clock_ns``); after a
        pause the next deadline is one period after the resume (``t0`` stays)."""
        core = self.core
        period_ns = core.dt_ns
        if self._t_next is None:
            self._t_next = self._clock_ns() + period_ns
        t_next = self._t_next
        while not core.done and self.active:
            target = self.stamp_ns()
            while True:
                left = (t_next - self._clock_ns()) * 1e-9
                if left <= 0.0:
                    break
                poller.spin_once(left)
                if poller.interrupted or not self.active:
                    return
            now = self._clock_ns()
            self.jitter_s.append((now - t_next) * 1e-9)      # lateness after the deadline
            poller.take_all()
            self._step(self._cmd_stamp >= target)
            t_next += period_ns
            self._t_next = t_next

    def _finish(self) -> None:
        deadline = time.monotonic() + self.graph.finish_timeout_s
        for p in self._pubs:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                p.wait_for_all_acked(M.Duration(seconds=left))
            except Exception:  # noqa: BLE001 - best effort; a reader that left is not an error
                pass


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    return node_main(NODE_NAME, lambda: PlantNode(argv), argv)


if __name__ == "__main__":
    sys.exit(main())
