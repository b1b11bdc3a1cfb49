"""``tcu_node``: the TCU - the controller (mMPC by default) behind a thin ROS adapter.

message -> :class:`TcuMeasurement` / :class:`ClutchTemps` -> :class:`clutch_sim.cores.TcuCore`
``.step`` (controller + supervision) -> ``commands`` message.  No physics here.

Subscribes ``measurements`` and the observer's ``observer/estimate`` (mean-radius interface
and cushion-side temperatures in one message); publishes ``commands`` (actuator and engine torque
commands, its clutch torque estimate and the slip it measured), ``diagnostics`` and
``timing``.

* Lockstep: command ``k`` is computed when measurement ``k`` and estimate ``k`` are both
  in.  If the estimate does not come within ``graph.lockstep_timeout_s`` (wall), the
  observer is declared lost and the TCU falls back to conservative friction
  (``graph.fallback_*``; the mMPC's ``'conservative'`` temperature model) and says so on
  ``diagnostics`` (WARN) until estimates are back.  Meanwhile it does not wait for them,
  except for ``graph.observer_rejoin_waits`` steps after the observer's writers reappear
  (a restart), so the new observer catches the next command.
* Real time: command ``k`` is computed on measurement ``k`` with the newest estimate not
  older than ``graph.observer_stale_periods``.  A control-period timer counts periods
  without a new measurement; at ``graph.stale_measurement_periods`` the TCU commands the
  safe state (clutch open, engine to idle) every period and reports ERROR on
  ``diagnostics`` with the count.
* Fault injection for the HIL tests: ``graph.drop_command_fraction`` of the commands are
  computed but not sent (seeded).
"""

from __future__ import annotations

import math
import sys
import time

from rclpy.node import Node

from clutch_core.interface import ClutchTemps
from clutch_ros import msgs as M
from clutch_ros import steptrace as TR
from clutch_core import topics as T
from clutch_ros.graph_params import TcuGraphParams
from clutch_ros.node_common import declare_run_params, node_main
from clutch_ros.params import Block, declare_blocks, params_files
from clutch_tcu.tcu_params import TcuParams
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_core.interface import MODE_CODES
from clutch_sim.cores import period_ns
from clutch_sim.factory import make_controller
from clutch_tcu.supervisor import TcuCore
from clutch_ros.lockstep import spin_fast

NODE_NAME = "tcu_node"
BLOCKS = (Block(None, TcuParams, exclude=("graph",)), Block("graph", TcuGraphParams))


class TcuNode(Node):
    def __init__(self, argv=None):
        super().__init__(NODE_NAME)

        files = params_files(sys.argv if argv is None else argv)
        source = " + ".join(str(f) for f in files) or "<ros parameters>"
        scenario_name, engagements = declare_run_params(self)
        self.tcu_params, self.graph = declare_blocks(self, BLOCKS, source)
        self.scenario = load_scenario(scenario_name)
        self.plant_params = scenario_plant_params(self.scenario)
        self.controller = make_controller(self.graph.controller, self.scenario, self.plant_params,
                                              self.tcu_params)
        self.core = TcuCore(self.controller, self.scenario, self.plant_params, self.graph, engagements)
        self.mode_codes = MODE_CODES
        self.dt_ns = period_ns(self.plant_params.sim.control_period_s)
        self.total_steps = self.core.n_ctrl * engagements

        g = self.graph
        qos = M.publisher_qos(g.qos_depth)
        sub_qos = M.subscriber_qos(g.qos_depth)
        self.pub_cmd = self.create_publisher(M.JointState, T.COMMANDS, qos)
        self.pub_diag = self.create_publisher(M.DiagnosticArray, T.DIAGNOSTICS, qos)
        self.pub_timing = self.create_publisher(M.DiagnosticArray, T.TIMING, qos)
        # raw subscriptions: the CDR bytes are decoded by clutch_ros.cdr (same values)
        self.sub_meas = self.create_subscription(M.JointState, T.MEASUREMENTS, self.on_measurement, sub_qos,
                                                 raw=True)
        self.sub_est = self.create_subscription(M.JointState, T.OBSERVER_ESTIMATE, self.on_estimate, sub_qos,
                                                raw=True)
        # wall-clock (steady) ticks, served by spin_fast: the control period in real time,
        # a fraction of the lockstep timeout in lockstep
        if g.realtime:
            self.tick_period_s, self.on_tick = self.plant_params.sim.control_period_s, self.on_period
        else:
            self.tick_period_s, self.on_tick = min(0.05, g.lockstep_timeout_s / 5.0), self.on_lockstep_timer

        self._est: dict[int, dict[str, float]] = {}
        self.latest_est_k = -10**9
        self.latest_est: ClutchTemps | None = None
        self.observer_absent = False
        self._est_writers = 0
        self._rejoin_waits = 0
        self._cmd_readers = 0
        self.pending = None                 # (k, meas, wall_s)
        self.last_k = -1
        self.last_meas = None
        self.last_meas_wall = None
        self.periods_without_meas = 0
        self.finished = False
        self.n_superseded = 0               # lockstep: measurement k+1 came before command k was computed
        self._last_status = None
        self.step_times: list[float] = []
        self.get_logger().info(f"TCU ready ({g.controller}): waiting for measurements")

    # -- inputs ----------------------------------------------------------------------------
    def on_measurement(self, data: bytes) -> None:
        ns, meas = M.measurement_from_cdr(data)
        k = ns // self.dt_ns
        TR.event("t_meas", k)
        if k <= self.last_k:
            return
        if self.pending is not None and not self.graph.realtime:
            # the plant moved on without our command: it gave up waiting for us because the
            # observer's estimate did not come - declare the observer lost now.  Command
            # pending[0] is never sent (superseded): counted, so a test can account for
            # every command missing from the bag (dropped + superseded)
            self._observer_lost(self.pending[0])
            self.n_superseded += 1
        self.last_meas = meas
        self.last_meas_wall = time.monotonic()
        self.periods_without_meas = 0
        if self.graph.realtime:
            self.compute(k, meas, self._estimate_for(k))
        else:
            self.pending = (k, meas, time.monotonic())
            self._try_compute()

    def on_estimate(self, data: bytes) -> None:
        ns, interface_k, cushion_k = M.estimate_from_cdr(data)
        k = ns // self.dt_ns
        TR.event("t_est", k)
        est = self._est[ns] = ClutchTemps(interface_k, cushion_k)
        if k >= self.latest_est_k:
            self.latest_est_k = k
            self.latest_est = est
        if self.observer_absent:
            self.observer_absent = False
            self._rejoin_waits = 0
            self.get_logger().info(f"observer estimates back at step {k}")
        for old in [s for s in self._est if s < ns - 100 * self.dt_ns]:
            del self._est[old]
        if not self.graph.realtime:
            self._try_compute()

    def _estimate_for(self, k: int) -> ClutchTemps | None:
        est = self._est.get(k * self.dt_ns)
        if est is not None:
            return est
        if self.latest_est is not None and k - self.latest_est_k <= self.graph.observer_stale_periods:
            return self.latest_est
        return None

    def _try_compute(self) -> None:
        if self.pending is None:
            return
        k, meas, _ = self.pending
        est = self._est.get(k * self.dt_ns)
        if est is not None:
            self.compute(k, meas, est)
        elif self.observer_absent and self._rejoin_waits == 0:
            # observer lost: run on without it (conservative friction) instead of waiting each
            # step; after its writers reappear, the next observer_rejoin_waits steps still
            # wait up to lockstep_timeout_s (the timer), so that a restart is picked up
            self.compute(k, meas, self._estimate_for(k))

    # -- timers ----------------------------------------------------------------------------
    def _watch_observer_writers(self) -> None:
        """Log each change of the DDS matches a restarted observer needs, seen from this node:
        the observer's estimate writers matched to this node's reader and the readers matched
        to this node's ``commands`` writer (plant, observer, recorder).  The observer logs the
        other halves.  A killed observer's endpoints stay matched until its DDS lease runs
        out, so a restart shows as an increase."""
        if self._count_changed("_est_writers", self.sub_est.get_publisher_count(), "observer writers"):
            if self.observer_absent and not self.graph.realtime:
                # a restarted observer: wait for it again (bounded), see _try_compute
                self._rejoin_waits = self.graph.observer_rejoin_waits
        self._count_changed("_cmd_readers", self.pub_cmd.get_subscription_count(), "command readers")

    def _count_changed(self, attr: str, n: int, label: str) -> bool:
        """Store and log a new match count; True if it grew."""
        old = getattr(self, attr)
        if n == old:
            return False
        setattr(self, attr, n)
        self.get_logger().info(f"{label} {'matched' if n > old else 'gone'}: {n}")
        return n > old

    def on_lockstep_timer(self) -> None:
        self._watch_observer_writers()
        now = time.monotonic()
        if self.pending is not None and now - self.pending[2] > self.graph.lockstep_timeout_s:
            self._rejoin_waits = max(0, self._rejoin_waits - 1)
            self._observer_lost(self.pending[0])
            k, meas, _ = self.pending
            self.compute(k, meas, self._estimate_for(k))
        if (not self.finished and not self.core.safe and self.last_meas_wall is not None
                and now - self.last_meas_wall > self.graph.lockstep_watchdog_s):
            self.enter_safe(self.last_k + 1, f"{now - self.last_meas_wall:.2f} s wall")

    def _observer_lost(self, k: int) -> None:
        if not self.observer_absent:
            self.observer_absent = True
            self.get_logger().warning(f"no observer estimate for step {k} within "
                                      f"{self.graph.lockstep_timeout_s:g} s: conservative friction")

    def on_period(self) -> None:
        """Real time: one tick per control period; stale measurements -> safe state."""
        self._watch_observer_writers()
        if self.last_meas is None or self.finished:
            return
        self.periods_without_meas += 1
        n = self.periods_without_meas
        if n >= self.graph.stale_measurement_periods:
            self.enter_safe(self.last_k + n, f"{n} control periods", periods=n)

    def enter_safe(self, k: int, age: str, periods: int | None = None) -> None:
        first = not self.core.safe
        cmd = self.core.safe_command(self.last_meas, self.last_meas.gear if self.last_meas else 0)
        self.pub_cmd.publish(M.command_msg(cmd, math.nan, k * self.dt_ns,
                                           mode_code=self.mode_codes.get("safe", -1), raw=True))
        if first:
            self.get_logger().error(f"measurements stale for {age}: safe state")
        st = self.core.status(periods)
        vals = {"step": k, "safe": True, "stale_for": age}
        if periods is not None:
            vals["stale_periods"] = periods
        self.pub_diag.publish(M.diagnostics_msg(k * self.dt_ns, NODE_NAME, st.level, st.message, vals))

    # -- the step --------------------------------------------------------------------------
    def compute(self, k: int, meas, temps) -> None:
        self.pending = None
        self.last_k = k
        t0 = time.perf_counter()
        TR.event("t_c0", k)
        cmd = self.core.step(k, meas, temps)
        TR.event("t_c1", k)
        self.step_times.append(time.perf_counter() - t0)
        slip = meas.omega_engine_rad_s - meas.omega_clutch_rad_s
        refs = getattr(self.controller, "last_reference", (math.nan, math.nan))
        if not self.core.drop_this_command():
            self.pub_cmd.publish(M.command_msg(cmd, slip, k * self.dt_ns, refs=tuple(refs),
                                               mode_code=self.mode_codes.get(cmd.mode, -1), raw=True))
        TR.event("t_pub", k)
        if k >= self.total_steps - 1:
            self.finished = True
        st = self.core.status()
        changed = (st.level, st.message) != self._last_status
        if changed or k % self.graph.diagnostics_every_steps == 0 or self.finished:
            self._last_status = (st.level, st.message)
            vals = {"step": k, "mode": cmd.mode, "controller": self.graph.controller,
                    "observer_fallback": self.core.fallback, "fallback_steps": self.core.n_fallback_steps,
                    "commands_dropped": self.core.n_dropped, "commands_superseded": self.n_superseded}
            self.pub_diag.publish(M.diagnostics_msg(k * self.dt_ns, NODE_NAME, st.level, st.message, vals))
            w = sorted(self.step_times[-1000:])
            self.pub_timing.publish(M.diagnostics_msg(k * self.dt_ns, NODE_NAME, "ok", "timing", {
                "step": k, "controller_step_p50_ms": w[len(w) // 2] * 1e3,
                "controller_step_p99_ms": w[min(len(w) - 1, int(0.99 * (len(w) - 1) + 0.5))] * 1e3,
                "controller_step_last_ms": self.step_times[-1] * 1e3}))

    def run(self) -> int:
        spin_fast(self, self.tick_period_s, self.on_tick)
        return 0


def main(argv=None) -> int:
    argv = sys.argv if argv is None else argv
    return node_main(NODE_NAME, lambda: TcuNode(argv), BLOCKS, argv)


if __name__ == "__main__":
    sys.exit(main())
