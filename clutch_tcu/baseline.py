"""Baseline TCU: PI speed loops with model feed-forward (the comparator of the mMPC).

Launch (slip phase), with the references of :mod:`clutch_tcu.references`::

    T_c* = J_eq d(omega_c_ref)/dt + T_road/i + PI_c(omega_c_ref - omega_c)     clutch torque demand
    y*   = T_fc^-1(T_c*; theta_cs, theta_cm, slip)                          inverse of eq. (3)
    T_e* = T_c* + J_e d(omega_e_ref)/dt + PI_e(omega_e_ref - omega_e)        engine torque request

(the feed-forward parts of T_e* are evaluated tau_e ahead, tau_e = engine torque lag)

with J_eq = J_1 + J_2 / i^2 (clutch side).  Together the two loops are a PI on the slip
omega_e - omega_c with an engine-speed reference.  The modes and their transitions are the
shared :class:`clutch_tcu.scheduler.ModeScheduler` (lock: ``|slip| <
lock_slip_rad_s`` of the scenario's baseline gains on ``baseline.lock_hold_steps`` steps);
here are the control laws: after the lock the bearing ramps to the closed end in
``engaged.close_time_s`` and an engine-speed PI (engaged gains) holds or ramps the speed.
Up-shift (``upshift.enabled``): open the clutch and cut the torque, change gear once the
clutch is open, pull the engine speed to the new gear's speed (closed throttle), re-engage
with a slip ramp ``s0 (1 - h(t/T))``, lock, close.  Limits: ``config/tcu.yaml``
``baseline``.

Interface (docs/architecture.md): ``BaselineController(scenario, plant_params, tcu_params)``;
``reset()``; ``step(meas: TcuMeasurement, temps: ClutchTemps) -> TcuCommand``.  Time is
taken from ``meas.t_s``; the load cycle starts at the first step after ``reset()``.
``last_reference`` is (omega_e_ref, omega_c_ref) of the last step [rad/s] (NaN where the
mode has none), recorded by the simulator.
"""

from __future__ import annotations

import math

from clutch_core.interface import ClutchTemps, TcuCommand, TcuMeasurement
from clutch_plant.clutch_model import model_for
from clutch_plant.plant import road_load_force_n
from clutch_tcu.references import clutch_speed_reference, engine_speed_reference, slip_ramp
from clutch_tcu.scheduler import (ENGAGED, LAUNCH, LOCKUP, SHIFT_CLOSE, SHIFT_OPEN, SHIFT_SYNC,
                                  ModeScheduler, Scheduled)
from clutch_tcu.tcu_params import TcuParams

__all__ = ["BaselineController"]

_NO_REFERENCE = (math.nan, math.nan)


class BaselineController(Scheduled):
    name = "baseline"

    def __init__(self, scenario, plant_params, tcu_params: TcuParams):
        self.scenario = scenario
        self.params = plant_params
        self.cm = model_for(plant_params)
        self.gains = scenario.baseline
        self.limits = tcu_params.baseline
        self.sync_kiss_fraction = tcu_params.scheduler.sync_position_kiss_fraction
        self.dt_s = plant_params.sim.control_period_s
        e, d, v = plant_params.engine, plant_params.driveline, plant_params.vehicle
        self.je = e.inertia_kg_m2
        self.tau_e = e.tau_s
        self.j1 = d.disc_inertia_kg_m2 + d.gearbox_input_inertia_kg_m2
        self.r = v.tyre_radius_m
        self.j2 = v.mass_kg * self.r ** 2 + v.wheel_inertia_kg_m2
        self.vehicle = v
        self.grade_rad = scenario.road_grade_rad
        self.tc_max = self.limits.clutch_torque_max_factor * max(e.curve_max_torque_nm)
        self.sched = ModeScheduler(scenario, plant_params.gear_ratio, self.gains.lock_slip_rad_s,
                                   self.limits.lock_hold_steps)
        self.reset()

    def reset(self) -> None:
        self.last_reference = _NO_REFERENCE   # (omega_e_ref, omega_c_ref) of the last step
        self.sched.reset()
        self.ie = 0.0
        self.ic = 0.0
        self.drive_torque = 0.0

    # ------------------------------------------------------------------ helpers
    def _ratio(self, gear: int) -> float:
        return self.params.gear_ratio(gear)

    def _road_torque_clutch(self, omega_c: float, gear: int) -> float:
        i = self._ratio(gear)
        if i <= 0.0:
            return 0.0
        return road_load_force_n(omega_c / i * self.r, self.vehicle, self.grade_rad) * self.r / i

    def _j_eq(self, gear: int) -> float:
        i = self._ratio(gear)
        return self.j1 + self.j2 / (i * i) if i > 0 else self.j1

    def _engine_pi(self, err, kp, ki):
        lim = self.limits.engine_integrator_limit_nm
        self.ie += ki * err * self.dt_s
        self.ie = -lim if self.ie < -lim else (lim if self.ie > lim else self.ie)
        return kp * err + self.ie

    def _clutch_integrate(self, err, limit: bool) -> None:
        self.ic += self.gains.clutch_ki_nm_rad * err * self.dt_s
        if limit:
            lim = self.limits.clutch_integrator_limit_nm
            self.ic = min(max(self.ic, -lim), lim)

    def _cmd(self, y, te, est):
        return TcuCommand(actuator_pos_cmd_m=y, engine_torque_cmd_nm=te, gear_cmd=self.sched.gear,
                          clutch_torque_est_nm=est, mode=self.sched.mode)

    def _open(self, est):
        """Clutch open, no torque request (shift: torque cut, gear change)."""
        self.last_reference = _NO_REFERENCE
        return self._cmd(0.0, 0.0, est)

    def _engaged_feedforward(self, tau: float, omega_c: float):
        """(engine speed reference, its rate, J_tot, road load + inertia feed-forward) after the lock."""
        s, sc = self.sched, self.scenario
        dt_lock = tau - s.t_lock
        accel = sc.engaged.accel_rad_s2 if s.gear == sc.launch.gear else 0.0  # after the up-shift: hold
        ref = min(s.hold_speed + accel * dt_lock, max(s.hold_speed, sc.engaged.max_speed_rad_s))
        dref = accel if ref < sc.engaged.max_speed_rad_s else 0.0
        jtot = self.je + self._j_eq(s.gear)
        return ref, dref, jtot, self._road_torque_clutch(omega_c, s.gear) + jtot * dref

    # ------------------------------------------------------------------ step
    def step(self, meas: TcuMeasurement, temps: ClutchTemps) -> TcuCommand:
        sc, g, s = self.scenario, self.gains, self.sched
        tcs, tcm = temps.cushion_temp_k, temps.facing_temp_k
        we, wc = meas.omega_engine_rad_s, meas.omega_clutch_rad_s
        slip = we - wc
        y_kiss = self.cm.lever * self.cm.kiss(tcs)
        y_closed = y_kiss + self.cm.lever * self.cm.d_closed
        est = self.cm.capacity(meas.actuator_pos_m, tcs, tcm, slip)
        tau = s.step(meas, y_kiss)
        # entry actions of this step's transitions
        if s.changed:
            if s.entered(LOCKUP) or s.entered(SHIFT_SYNC):
                self.ie = 0.0
            if s.entered(SHIFT_CLOSE):
                self.ic = 0.0
            if s.entered(SHIFT_OPEN):
                # road load at the clutch, referred through the new gear (same vehicle speed)
                _, dref, jtot, ff = self._engaged_feedforward(tau, wc)
                self.drive_torque = (ff - jtot * dref) * self._ratio(sc.launch.gear) / self._ratio(sc.upshift.gear)
        mode = s.mode

        if mode == LAUNCH:
            wer, _ = engine_speed_reference(sc.engine_ref, tau)
            # feed-forward looks ahead by the engine torque lag (first-order, tau_e)
            _, dwer = engine_speed_reference(sc.engine_ref, tau + self.tau_e)
            _, dwc_ahead = clutch_speed_reference(sc, tau + self.tau_e)
            tc_ahead = self._j_eq(s.gear) * dwc_ahead + self._road_torque_clutch(wc, s.gear)
            if tau < sc.launch.clutch_ref_start_s:
                tc, y = 0.0, y_kiss        # pre-fill: bearing to the kiss point
                tc_ahead = tc_ff = 0.0
                self.last_reference = (wer, 0.0)
            else:
                wcr, dwcr = clutch_speed_reference(sc, tau)
                self.last_reference = (wer, wcr)
                err = wcr - wc
                self._clutch_integrate(err, limit=True)
                tc_ff = self._j_eq(s.gear) * dwcr + self._road_torque_clutch(wc, s.gear)
                tc = tc_ff + g.clutch_kp_nm_s_rad * err + self.ic
                tc = min(max(tc, 0.0), self.tc_max)
                y = self.cm.position_for_torque(tc, tcs, tcm, slip)
            te = (tc_ahead + (tc - tc_ff) + self.je * dwer
                  + self._engine_pi(wer - we, g.engine_kp_nm_s_rad, g.engine_ki_nm_rad))
            return self._cmd(y, te, est)

        if mode in (LOCKUP, ENGAGED):
            if LOCKUP in s.path:          # ramping (also on the step the ramp ends)
                ct = sc.engaged.close_time_s
                frac = 1.0 if ct <= 0.0 else min(1.0, (tau - s.t_lock) / ct)
                y = s.lock_y + (y_closed - s.lock_y) * frac
            else:
                y = y_closed
            ref, _, _, ff = self._engaged_feedforward(tau, wc)
            te = ff + self._engine_pi(ref - we, g.engaged_kp_nm_s_rad, g.engaged_ki_nm_rad)
            self.last_reference = (ref, ref)
            return self._cmd(y, te, est)

        if mode == SHIFT_OPEN or (mode == SHIFT_SYNC and s.entered(SHIFT_SYNC)):
            return self._open(est)           # the synchronisation law starts on the next step

        if mode == SHIFT_SYNC:
            target = s.sync_speed_target(wc, meas.gear)
            te = self._engine_pi(target - we, g.engine_kp_nm_s_rad, 0.0)
            self.last_reference = (target, math.nan)
            return self._cmd(self.sync_kiss_fraction * y_kiss, te, est)

        if mode == SHIFT_CLOSE:
            sr, dsr = slip_ramp(s.slip0, tau - s.t_mode, sc.upshift.reengage_s)
            h = min(1.0, (tau - s.t_mode) / sc.upshift.reengage_s)
            drive = h * self.drive_torque
            err = slip - sr                     # too much slip -> more clutch torque
            self._clutch_integrate(err, limit=False)
            tc = max(0.0, drive + g.clutch_kp_nm_s_rad * err + self.ic)
            y = self.cm.position_for_torque(tc, tcs, tcm, slip)
            te = drive + self._engine_pi(wc + sr - we, g.engine_kp_nm_s_rad, g.engine_ki_nm_rad) + self.je * dsr
            self.last_reference = (wc + sr, math.nan)
            return self._cmd(y, te, est)
        raise RuntimeError(f"baseline: unknown mode {mode}")
