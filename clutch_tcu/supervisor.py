"""TCU supervision around a controller, free of ROS (tested without rclpy).

What a real TCU does around its control law (docs/ros.md):

* :class:`TcuCore` (per step): the controller is reset at each load cycle; a stale
  thermal-observer estimate switches the controller to conservative friction
  (``tcu.yaml`` ``model.conservative_*``); the safe state (clutch open, engine to idle); a seeded
  fraction of commands can be dropped (fault injection).
* :class:`TcuSupervisor` (per event): the protocol of ``tcu_node`` around a
  :class:`TcuCore`, driven by its inputs (measurement ``k``, estimate ``k``, the wall-clock
  tick, the DDS match counts) with the wall time passed in, so every transition is a unit
  test: lockstep (command ``k`` once measurement and estimate ``k`` are in; observer lost
  after ``graph.lockstep_timeout_s`` or when the plant moved on; run on without it;
  ``graph.observer_rejoin_waits`` bounded waits once its writers reappear; rejoin when an
  estimate comes), real time (the newest estimate not older than
  ``graph.observer_stale_periods``), stale measurements -> safe state (real time:
  ``graph.stale_measurement_periods`` ticks; lockstep: ``graph.lockstep_watchdog_s`` while
  the plant is active - a paused plant stops sim time, it is not a silent one).
  What it decides goes to a sink as :class:`CommandOut` / :class:`DiagnosticOut` /
  :class:`TimingOut` / :class:`LogOut`, in order, as it decides it (the node turns them
  into messages and log lines; the command is out before the diagnostics are computed).
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass

from clutch_core.interface import MODE_CODES, ClutchTemps, Mode, TcuCommand, TcuMeasurement

__all__ = ["TcuCore", "TcuStatus", "TcuSupervisor", "CommandOut", "DiagnosticOut", "TimingOut", "LogOut"]


@dataclass(frozen=True)
class TcuStatus:
    level: str               # 'ok' | 'warn' | 'error'
    message: str
    safe: bool
    fallback: bool


class TcuCore:
    """The controller plus the TCU's supervision (reset per cycle, safe state, fallback)."""

    def __init__(self, controller, scenario, plant_params, graph, engagements: int, fallback_temps: ClutchTemps):
        self.controller = controller
        self.g = graph
        self.tc = plant_params.sim.control_period_s
        self.n_ctrl = int(round(scenario.cycle_s / self.tc))
        self.engagements = engagements
        self.fallback_temps = fallback_temps     # clutch_tcu.tcu_params.conservative_temps
        self._cycle = -1
        self.fallback = False
        self.safe = False
        self._rng = random.Random(graph.drop_seed)
        self.n_dropped = 0
        self.n_fallback_steps = 0

    def _set_fallback(self, on: bool) -> None:
        if on != self.fallback:
            self.fallback = on
            setm = getattr(self.controller, "set_temperature_model", None)
            if setm is not None:
                setm("conservative" if on else "estimate")

    def step(self, k: int, meas: TcuMeasurement, est: ClutchTemps | None) -> TcuCommand:
        """Command ``k``; ``est`` None (stale) = observer lost: conservative friction."""
        cycle = k // self.n_ctrl
        if cycle != self._cycle:
            self._cycle = cycle
            self.controller.reset()
        self.safe = False
        self._set_fallback(est is None)
        if est is None:
            self.n_fallback_steps += 1
            temps = self.fallback_temps
        else:
            temps = est
        return self.controller.step(meas, temps)

    def safe_command(self, meas: TcuMeasurement | None, gear: int) -> TcuCommand:
        """Safe state: clutch open, engine torque to idle (the controller's own if it has one)."""
        self.safe = True
        sc = getattr(self.controller, "safe_command", None)
        if sc is not None and meas is not None:
            return sc(meas)
        return TcuCommand(actuator_pos_cmd_m=self.g.safe_actuator_pos_m,
                          engine_torque_cmd_nm=self.g.safe_engine_torque_nm,
                          gear_cmd=int(gear), clutch_torque_est_nm=0.0, mode=Mode.SAFE)

    def drop_this_command(self) -> bool:
        """Fault injection: True for a ``drop_command_fraction`` of the commands (seeded)."""
        if self.g.drop_command_fraction <= 0.0:
            return False
        drop = self._rng.random() < self.g.drop_command_fraction
        self.n_dropped += int(drop)
        return drop

    def status(self, meas_age_periods: int | None = None) -> TcuStatus:
        if self.safe:
            age = "" if meas_age_periods is None else f" for {meas_age_periods} control periods"
            return TcuStatus("error", f"measurements stale{age}: safe state (clutch open, engine to idle)",
                             True, self.fallback)
        if self.fallback:
            return TcuStatus("warn", "observer estimate stale: conservative friction "
                             f"(facing {self.fallback_temps.facing_temp_k:.1f} K, cushion "
                             f"{self.fallback_temps.cushion_temp_k:.1f} K)", False, True)
        return TcuStatus("ok", "tracking", False, False)


# ---------------------------------------------------------------------- the node's protocol
@dataclass(frozen=True)
class CommandOut:
    """Command ``k`` to send (``refs``: the controller's (engine, clutch) speed references)."""

    k: int
    cmd: TcuCommand
    slip_rad_s: float
    refs: tuple[float, float]
    mode_code: int


@dataclass(frozen=True)
class DiagnosticOut:
    k: int
    level: str               # 'ok' | 'warn' | 'error'
    message: str
    values: dict


@dataclass(frozen=True)
class TimingOut:
    k: int
    values: dict


@dataclass(frozen=True)
class LogOut:
    level: str               # 'info' | 'warning' | 'error'
    text: str


_NAN2 = (math.nan, math.nan)


def _no_trace(name: str, k: int) -> None:  # noqa: ARG001
    pass


class TcuSupervisor:
    """``tcu_node``'s state machine: events in, :class:`CommandOut` & co. to ``sink``.

    ``dt_ns``: the control period [ns] (step ``k`` is stamped ``k * dt_ns``);
    ``controller_name``: reported on ``diagnostics``; ``trace(name, k)``: profiling stamps
    (``t_meas``, ``t_est``, ``t_c0``, ``t_c1``).  Times ``now_s`` are wall (monotonic) seconds.
    """

    def __init__(self, core: TcuCore, graph, dt_ns: int, controller_name: str,
                 sink: Callable[[object], None], trace: Callable[[str, int], None] | None = None):
        self.core = core
        self.g = graph
        self.dt_ns = dt_ns
        self.controller_name = controller_name
        self.sink = sink
        self.trace = trace if trace is not None else _no_trace
        self.total_steps = core.n_ctrl * core.engagements
        self._est: dict[int, ClutchTemps] = {}      # stamp [ns] -> estimate
        self.latest_est_k = -10**9
        self.latest_est: ClutchTemps | None = None
        self.observer_absent = False
        self.est_writers = 0                        # DDS match counts last seen
        self.cmd_readers = 0
        self.rejoin_waits = 0                       # bounded waits left for a restarted observer
        self.pending: tuple[int, TcuMeasurement, float] | None = None   # lockstep: (k, meas, wall_s)
        self.last_k = -1
        self.last_meas: TcuMeasurement | None = None
        self.last_meas_wall: float | None = None
        self.plant_paused = False                   # the plant's lifecycle state is not active
        self.periods_without_meas = 0
        self.finished = False
        self.n_superseded = 0       # lockstep: measurement k+1 came before command k was computed
        self._last_status = None
        self.step_times: list[float] = []

    # -- inputs ----------------------------------------------------------------------------
    def on_measurement(self, stamp_ns: int, meas: TcuMeasurement, now_s: float) -> None:
        k = stamp_ns // self.dt_ns
        self.trace("t_meas", k)
        if k <= self.last_k:
            return
        if self.pending is not None and not self.g.realtime:
            # the plant moved on without our command: it gave up waiting for us because the
            # observer's estimate did not come - declare the observer lost now.  Command
            # pending[0] is never sent (superseded): counted, so a test can account for
            # every command missing from the bag (dropped + superseded)
            self._observer_lost(self.pending[0])
            self.n_superseded += 1
        self.last_meas = meas
        self.last_meas_wall = now_s
        self.periods_without_meas = 0
        if self.g.realtime:
            self._compute(k, meas, self.estimate_for(k))
        else:
            self.pending = (k, meas, now_s)
            self._try_compute()

    def on_estimate(self, stamp_ns: int, est: ClutchTemps) -> None:
        k = stamp_ns // self.dt_ns
        self.trace("t_est", k)
        self._est[stamp_ns] = est
        if k >= self.latest_est_k:
            self.latest_est_k = k
            self.latest_est = est
        if self.observer_absent:
            self.observer_absent = False
            self.rejoin_waits = 0
            self.sink(LogOut("info", f"observer estimates back at step {k}"))
        keep_ns = stamp_ns - self.g.estimate_keep_periods * self.dt_ns
        for old in [s for s in self._est if s < keep_ns]:
            del self._est[old]
        if not self.g.realtime:
            self._try_compute()

    def on_lockstep_tick(self, now_s: float, estimate_writers: int, command_readers: int) -> None:
        """Lockstep wall-clock tick: lost observer (timeout on the pending step), lost plant."""
        self._watch_matches(estimate_writers, command_readers)
        if self.pending is not None and now_s - self.pending[2] > self.g.lockstep_timeout_s:
            self.rejoin_waits = max(0, self.rejoin_waits - 1)
            self._observer_lost(self.pending[0])
            k, meas, _ = self.pending
            self._compute(k, meas, self.estimate_for(k))
        if (not self.finished and not self.core.safe and not self.plant_paused and self.last_meas_wall is not None
                and now_s - self.last_meas_wall > self.g.lockstep_watchdog_s):
            self._enter_safe(self.last_k + 1, f"{now_s - self.last_meas_wall:.2f} s wall")

    def on_plant_state(self, active: bool, now_s: float) -> None:
        """The plant's lifecycle state changed (its ``transition_event``: ``active`` or not).

        Lockstep: the plant is the clock, so a paused (inactive) plant stops sim time: the
        watchdog holds while it is paused and counts again from its activation - a HIL harness
        pausing the graph one node at a time (``ros2 lifecycle set``, seconds apart) puts no
        safe state into the run.  Real time: recorded only (a TCU sees a paused plant as
        stale measurements: safe state until the next one)."""
        if active == (not self.plant_paused):
            return
        self.plant_paused = not active
        if self.g.realtime:
            return
        if active and self.last_meas_wall is not None:
            self.last_meas_wall = now_s
        self.sink(LogOut("info", "plant active: lockstep watchdog on" if active
                         else "plant paused: lockstep watchdog held"))

    def on_period(self, estimate_writers: int, command_readers: int, step_now: int | None = None) -> None:
        """Real time: one tick per control period; stale measurements -> safe state.

        ``step_now``: the step whose nominal time the node's clock has reached (``(now - t0) //
        dt``).  The tick's phase is not the plant's, so ``last_k + n`` can lie up to one period
        in the future; the safe command is stamped no later than ``step_now`` (never ahead of
        the clock), and after ``last_k``."""
        self._watch_matches(estimate_writers, command_readers)
        if self.last_meas is None or self.finished:
            return
        self.periods_without_meas += 1
        n = self.periods_without_meas
        if n >= self.g.stale_measurement_periods:
            k = self.last_k + n if step_now is None else max(min(self.last_k + n, step_now), self.last_k + 1)
            self._enter_safe(k, f"{n} control periods", periods=n)

    # -- decisions -------------------------------------------------------------------------
    def estimate_for(self, k: int) -> ClutchTemps | None:
        """Estimate ``k``, else the newest one not older than ``observer_stale_periods``;
        None: stale (conservative friction)."""
        est = self._est.get(k * self.dt_ns)
        if est is not None:
            return est
        if self.latest_est is not None and k - self.latest_est_k <= self.g.observer_stale_periods:
            return self.latest_est
        return None

    def _try_compute(self) -> None:
        if self.pending is None:
            return
        k, meas, _ = self.pending
        est = self._est.get(k * self.dt_ns)
        if est is not None:
            self._compute(k, meas, est)
        elif self.observer_absent and self.rejoin_waits == 0:
            # observer lost: run on without it (conservative friction) instead of waiting each
            # step; after its writers reappear, the next observer_rejoin_waits steps still
            # wait up to lockstep_timeout_s (the tick), so that a restart is picked up
            self._compute(k, meas, self.estimate_for(k))

    def _watch_matches(self, estimate_writers: int, command_readers: int) -> None:
        """Log each change of the DDS matches a restarted observer needs, seen from this node:
        the observer's estimate writers matched to this node's reader and the readers matched
        to this node's ``commands`` writer (plant, observer, recorder).  The observer logs the
        other halves.  A killed observer's endpoints stay matched until its DDS lease runs
        out, so a restart shows as an increase."""
        if self._count_changed("est_writers", estimate_writers, "observer writers"):
            if self.observer_absent and not self.g.realtime:
                # a restarted observer: wait for it again (bounded), see _try_compute
                self.rejoin_waits = self.g.observer_rejoin_waits
        self._count_changed("cmd_readers", command_readers, "command readers")

    def _count_changed(self, attr: str, n: int, label: str) -> bool:
        """Store and log a new match count; True if it grew."""
        old = getattr(self, attr)
        if n == old:
            return False
        setattr(self, attr, n)
        self.sink(LogOut("info", f"{label} {'matched' if n > old else 'gone'}: {n}"))
        return n > old

    def _observer_lost(self, k: int) -> None:
        if not self.observer_absent:
            self.observer_absent = True
            self.sink(LogOut("warning", f"no observer estimate for step {k} within "
                                        f"{self.g.lockstep_timeout_s:g} s: conservative friction"))

    def _enter_safe(self, k: int, age: str, periods: int | None = None) -> None:
        first = not self.core.safe
        meas = self.last_meas
        cmd = self.core.safe_command(meas, meas.gear if meas else 0)
        self.sink(CommandOut(k, cmd, math.nan, _NAN2, MODE_CODES.get(Mode.SAFE, -1)))
        if first:
            self.sink(LogOut("error", f"measurements stale for {age}: safe state"))
        st = self.core.status(periods)
        vals = {"step": k, "safe": True, "stale_for": age}
        if periods is not None:
            vals["stale_periods"] = periods
        self.sink(DiagnosticOut(k, st.level, st.message, vals))

    def _compute(self, k: int, meas: TcuMeasurement, temps: ClutchTemps | None) -> None:
        self.pending = None
        self.last_k = k
        t0 = time.perf_counter()
        self.trace("t_c0", k)
        cmd = self.core.step(k, meas, temps)
        self.trace("t_c1", k)
        self.step_times.append(time.perf_counter() - t0)
        slip = meas.omega_engine_rad_s - meas.omega_clutch_rad_s
        refs = getattr(self.core.controller, "last_reference", _NAN2)
        if not self.core.drop_this_command():
            self.sink(CommandOut(k, cmd, slip, tuple(refs), MODE_CODES.get(cmd.mode, -1)))
        if k >= self.total_steps - 1:
            self.finished = True
        st = self.core.status()
        changed = (st.level, st.message) != self._last_status
        if changed or k % self.g.diagnostics_every_steps == 0 or self.finished:
            self._last_status = (st.level, st.message)
            vals = {"step": k, "mode": cmd.mode, "controller": self.controller_name,
                    "observer_fallback": self.core.fallback, "fallback_steps": self.core.n_fallback_steps,
                    "commands_dropped": self.core.n_dropped, "commands_superseded": self.n_superseded}
            self.sink(DiagnosticOut(k, st.level, st.message, vals))
            w = sorted(self.step_times[-self.g.timing_window_steps:])
            self.sink(TimingOut(k, {
                "step": k, "controller_step_p50_ms": w[len(w) // 2] * 1e3,
                "controller_step_p99_ms": w[min(len(w) - 1, int(0.99 * (len(w) - 1) + 0.5))] * 1e3,
                "controller_step_last_ms": self.step_times[-1] * 1e3}))
