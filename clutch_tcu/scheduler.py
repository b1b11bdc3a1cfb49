"""The mode scheduler of an engagement, shared by every controller (written once).

Sequence (:class:`clutch_core.interface.Mode`)::

    launch --lock--> lockup --closed--> engaged [--trigger--> shift_open --open--> shift_sync
           --synchronised--> shift_close --lock--> lockup --closed--> engaged]

Conditions, evaluated in this order once per control step (a step may take several):

* lock (launch after ``launch.clutch_ref_start_s``, or shift_close): ``|slip| <
  lock_slip_rad_s`` on ``lock_hold_steps`` consecutive steps (counted every step);
* closed (lockup -> engaged): ``engaged.close_time_s`` since the lock (or none configured);
* trigger (engaged -> shift_open): ``upshift.enabled``, not shifted yet in this load cycle,
  engine speed >= ``upshift.trigger_speed_rad_s``;
* open (shift_open -> shift_sync): bearing before the kiss point; the gear command changes
  to ``upshift.gear`` here;
* synchronised (shift_sync -> shift_close): the gearbox reports the new gear and
  ``|slip| < upshift.reengage_slip_rad_s``, or ``upshift.sync_timeout_s`` has passed.

What the scheduler records at a transition (time, bearing position and engine speed at the
lock, clutch speed before the shift, speeds at the start of the synchronisation, slip at
the re-engagement) is what the control laws start from; the control laws themselves (PI
loops, MPC bank members) stay with each controller, which selects its law by :attr:`mode`
and reads :attr:`path` (the modes this step went through) for one-step entry actions.
Time is the time since the first :meth:`step` after :meth:`reset` (one load cycle).
"""

from __future__ import annotations

from clutch_core.interface import Mode, TcuMeasurement

__all__ = ["ModeScheduler", "Scheduled", "LAUNCH", "LOCKUP", "ENGAGED", "SHIFT_OPEN", "SHIFT_SYNC", "SHIFT_CLOSE"]

# the members as module constants: ``Mode.X`` is a ~0.2 us class-attribute lookup in
# Python 3.11 (enum descriptor), ~20 of them per control step
LAUNCH, LOCKUP, ENGAGED = Mode.LAUNCH, Mode.LOCKUP, Mode.ENGAGED
SHIFT_OPEN, SHIFT_SYNC, SHIFT_CLOSE = Mode.SHIFT_OPEN, Mode.SHIFT_SYNC, Mode.SHIFT_CLOSE


class ModeScheduler:
    """Launch / lock-up / engaged / up-shift phase logic of one scenario.

    ``lock_slip_rad_s``, ``lock_hold_steps``: the lock condition (each controller's tuning).
    ``gear_ratio``: ``PlantParams.gear_ratio`` (the new gear's synchronisation speed).
    """

    def __init__(self, scenario, gear_ratio, lock_slip_rad_s: float, lock_hold_steps: int):
        self.scenario = scenario
        self._ratio = gear_ratio
        self.lock_slip_rad_s = lock_slip_rad_s
        self.lock_hold_steps = lock_hold_steps
        self.reset()

    def reset(self) -> None:
        """A new load cycle: launch in the scenario's launch gear."""
        self.t0: float | None = None
        self.mode = LAUNCH
        self.path: tuple[Mode, ...] = (LAUNCH,)  # modes this step went through, first = at its start
        self.changed = False       # this step took a transition (len(path) > 1)
        self.gear = self.scenario.launch.gear          # the gear command
        self.t_mode = 0.0          # time the current mode was entered [s]
        self.t_lock = 0.0          # time of the last lock (lockup and engaged run from it) [s]
        self.lock_y = 0.0          # bearing position at the lock [m]
        self.hold_speed = 0.0      # engine speed at the lock [rad/s]
        self.pre_shift_wc = 0.0    # clutch speed when the up-shift started [rad/s]
        self.sync0 = (0.0, 0.0)    # (engine, clutch) speed at the start of the synchronisation [rad/s]
        self.slip0 = 0.0           # slip at the re-engagement [rad/s]
        self.shift_done = False
        self.locked_count = 0      # consecutive steps with |slip| < lock_slip_rad_s

    def entered(self, mode: Mode) -> bool:
        """True if this step entered ``mode`` (a transition into it was taken)."""
        return self.changed and mode in self.path[1:]

    def _to(self, mode: Mode, tau: float) -> None:
        self.mode = mode
        self.t_mode = tau
        self.path += (mode,)
        self.changed = True

    def sync_speed_target(self, omega_clutch_rad_s: float, meas_gear: int) -> float:
        """Clutch speed the synchronisation aims at: the pre-shift speed in the new gear's
        ratio, or the disc speed itself once the gearbox reports the new gear [rad/s]."""
        sc = self.scenario
        if meas_gear == sc.upshift.gear:
            return omega_clutch_rad_s
        return self.pre_shift_wc * self._ratio(sc.upshift.gear) / self._ratio(sc.launch.gear)

    def step(self, meas: TcuMeasurement, y_kiss_m: float) -> float:
        """Take this step's transitions; returns the time since the load cycle started [s].

        ``y_kiss_m``: the kiss-point bearing position at the controller's temperature model.
        """
        if self.t0 is None:
            self.t0 = meas.t_s
        tau = meas.t_s - self.t0
        sc = self.scenario
        we, wc = meas.omega_engine_rad_s, meas.omega_clutch_rad_s
        slip = we - wc
        self.path = (self.mode,)
        self.changed = False
        self.locked_count = self.locked_count + 1 if abs(slip) < self.lock_slip_rad_s else 0
        locked = self.locked_count >= self.lock_hold_steps
        if locked and (self.mode == SHIFT_CLOSE
                       or (self.mode == LAUNCH and tau > sc.launch.clutch_ref_start_s)):
            self._to(LOCKUP, tau)
            self.t_lock = tau
            self.lock_y = meas.actuator_pos_m
            self.hold_speed = we
        if self.mode == LOCKUP:
            ct = sc.engaged.close_time_s
            if ct <= 0.0 or tau - self.t_lock >= ct:
                self._to(ENGAGED, tau)
        if (self.mode == ENGAGED and sc.upshift.enabled and not self.shift_done
                and we >= sc.upshift.trigger_speed_rad_s):
            self.pre_shift_wc = wc
            self._to(SHIFT_OPEN, tau)
        if self.mode == SHIFT_OPEN and meas.actuator_pos_m < y_kiss_m:
            self.gear = sc.upshift.gear
            self.sync0 = (we, wc)
            self._to(SHIFT_SYNC, tau)
        if self.mode == SHIFT_SYNC and meas.gear == sc.upshift.gear and (
                abs(slip) < sc.upshift.reengage_slip_rad_s
                or tau - self.t_mode > sc.upshift.sync_timeout_s):
            self.slip0 = slip
            self.shift_done = True
            self._to(SHIFT_CLOSE, tau)
        return tau


class Scheduled:
    """Base of a controller driven by a :class:`ModeScheduler` (``self.sched``): its mode and
    gear command are the scheduler's."""

    sched: ModeScheduler

    @property
    def mode(self) -> Mode:
        return self.sched.mode

    @property
    def gear(self) -> int:
        return self.sched.gear
