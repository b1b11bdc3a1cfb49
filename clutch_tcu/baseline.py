"""Baseline TCU: PI speed loops with model feed-forward (the comparator of the mMPC).

Launch (slip phase), with the references of :mod:`clutch_tcu.references`::

    T_c* = J_eq d(omega_c_ref)/dt + T_road/i + PI_c(omega_c_ref - omega_c)     clutch torque demand
    y*   = T_fc^-1(T_c*; theta_cs, theta_cm, slip)                          inverse of eq. (3)
    T_e* = T_c* + J_e d(omega_e_ref)/dt + PI_e(omega_e_ref - omega_e)        engine torque request

(the feed-forward parts of T_e* are evaluated tau_e ahead, tau_e = engine torque lag)

with J_eq = J_1 + J_2 / i^2 (clutch side).  Together the two loops are a PI on the slip
omega_e - omega_c with an engine-speed reference.  Lock-up is declared when
|slip| < ``lock_slip_rad_s``; the bearing then ramps to the closed end in
``engaged.close_time_s`` and an engine-speed PI (engaged gains) holds or ramps the
speed.  Up-shift (``upshift.enabled``): open the clutch and cut the torque, change gear
once the clutch is open, pull the engine speed to the new gear's speed (closed
throttle), re-engage with a slip ramp ``s0 (1 - h(t/T))``, lock, close.

Interface (docs/architecture.md): ``BaselineController(scenario, plant_params)``;
``reset()``; ``step(meas: TcuMeasurement, temps: ClutchTemps) -> TcuCommand``.  Time is
taken from ``meas.t_s``; the load cycle starts at the first step after ``reset()``.
``last_reference`` is (omega_e_ref, omega_c_ref) of the last step [rad/s] (NaN where the
mode has none), recorded by the simulator.
"""

from __future__ import annotations

import math

from clutch_plant.clutch_model import model_for
from clutch_plant.plant import road_load_force_n
from clutch_core.interface import ClutchTemps, TcuCommand, TcuMeasurement
from clutch_tcu.references import clutch_speed_reference, engine_speed_reference, slip_ramp

__all__ = ["BaselineController"]


class BaselineController:
    name = "baseline"

    def __init__(self, scenario, plant_params, tcu_params=None):
        self.scenario = scenario
        self.params = plant_params
        self.cm = model_for(plant_params)
        self.gains = scenario.baseline
        self.dt_s = plant_params.sim.control_period_s
        e, d, v = plant_params.engine, plant_params.driveline, plant_params.vehicle
        self.je = e.inertia_kg_m2
        self.tau_e = e.tau_s
        self.j1 = d.disc_inertia_kg_m2 + d.gearbox_input_inertia_kg_m2
        self.r = v.tyre_radius_m
        self.j2 = v.mass_kg * self.r ** 2 + v.wheel_inertia_kg_m2
        self.vehicle = v
        self.grade_rad = scenario.road_grade_rad
        self.t_max = max(e.curve_max_torque_nm)
        self.reset()

    def reset(self) -> None:
        self.last_reference = (math.nan, math.nan)   # (omega_e_ref, omega_c_ref) of the last step
        self.t0 = None
        self.mode = "launch"
        self.gear = self.scenario.launch.gear
        self.ie = 0.0
        self.ic = 0.0
        self.t_mode = 0.0
        self.lock_y = 0.0
        self.hold_speed = 0.0
        self.slip0 = 0.0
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

    def _engine_pi(self, err, kp, ki, lo=-200.0, hi=200.0):
        self.ie += ki * err * self.dt_s
        self.ie = lo if self.ie < lo else (hi if self.ie > hi else self.ie)
        return kp * err + self.ie

    def _cmd(self, y, te, est, meas):
        return TcuCommand(actuator_pos_cmd_m=y, engine_torque_cmd_nm=te, gear_cmd=self.gear,
                          clutch_torque_est_nm=est, mode=self.mode)

    def _set_mode(self, mode, tau):
        self.mode = mode
        self.t_mode = tau

    # ------------------------------------------------------------------ step
    def step(self, meas: TcuMeasurement, temps: ClutchTemps) -> TcuCommand:
        if self.t0 is None:
            self.t0 = meas.t_s
        tau = meas.t_s - self.t0
        sc, g = self.scenario, self.gains
        tcs, tcm = temps.cushion_temp_k, temps.facing_temp_k
        we, wc = meas.omega_engine_rad_s, meas.omega_clutch_rad_s
        slip = we - wc
        y_kiss = self.cm.lever * self.cm.kiss(tcs)
        y_closed = y_kiss + self.cm.lever * self.cm.d_closed
        est = self.cm.capacity(meas.actuator_pos_m, tcs, tcm, slip)

        if self.mode == "launch":
            if tau > sc.launch.clutch_ref_start_s and abs(slip) < g.lock_slip_rad_s:
                self._lock(tau, meas, we)
            else:
                wer, _ = engine_speed_reference(sc.engine_ref, tau)
                # feed-forward looks ahead by the engine torque lag (first-order, tau_e)
                _, dwer = engine_speed_reference(sc.engine_ref, tau + self.tau_e)
                _, dwc_ahead = clutch_speed_reference(sc, tau + self.tau_e)
                tc_ahead = self._j_eq(self.gear) * dwc_ahead + self._road_torque_clutch(wc, self.gear)
                if tau < sc.launch.clutch_ref_start_s:
                    tc, y = 0.0, y_kiss        # pre-fill: bearing to the kiss point
                    tc_ahead = tc_ff = 0.0
                    self.last_reference = (wer, 0.0)
                else:
                    wcr, dwcr = clutch_speed_reference(sc, tau)
                    self.last_reference = (wer, wcr)
                    err = wcr - wc
                    self.ic += g.clutch_ki_nm_rad * err * self.dt_s
                    self.ic = min(max(self.ic, -100.0), 100.0)
                    tc_ff = self._j_eq(self.gear) * dwcr + self._road_torque_clutch(wc, self.gear)
                    tc = tc_ff + g.clutch_kp_nm_s_rad * err + self.ic
                    tc = min(max(tc, 0.0), 1.2 * self.t_max)
                    y = self.cm.position_for_torque(tc, tcs, tcm, slip)
                te = (tc_ahead + (tc - tc_ff) + self.je * dwer
                      + self._engine_pi(wer - we, g.engine_kp_nm_s_rad, g.engine_ki_nm_rad))
                return self._cmd(y, te, est, meas)

        if self.mode in ("lockup", "engaged"):
            return self._engaged(tau, meas, y_closed, est)
        if self.mode == "shift_open":
            if meas.actuator_pos_m < y_kiss:
                self.gear = sc.upshift.gear
                self._set_mode("shift_sync", tau)
                self.ie = 0.0
            self.last_reference = (math.nan, math.nan)
            return self._cmd(0.0, 0.0, est, meas)
        if self.mode == "shift_sync":
            it = self._ratio(sc.upshift.gear)
            target = wc if meas.gear == sc.upshift.gear else self.pre_shift_wc * it / self._ratio(sc.launch.gear)
            if meas.gear == sc.upshift.gear and (abs(we - wc) < sc.upshift.reengage_slip_rad_s
                                                 or tau - self.t_mode > sc.upshift.sync_timeout_s):
                self.slip0 = we - wc
                self.ic = 0.0
                self._set_mode("shift_close", tau)
            else:
                te = self._engine_pi(target - we, g.engine_kp_nm_s_rad, 0.0)
                self.last_reference = (target, math.nan)
                return self._cmd(0.5 * y_kiss, te, est, meas)
        if self.mode == "shift_close":
            if abs(slip) < g.lock_slip_rad_s:
                self._lock(tau, meas, we)
                return self._engaged(tau, meas, y_closed, est)
            sr, dsr = slip_ramp(self.slip0, tau - self.t_mode, sc.upshift.reengage_s)
            h = min(1.0, (tau - self.t_mode) / sc.upshift.reengage_s)
            drive = h * self.drive_torque
            err = slip - sr                     # too much slip -> more clutch torque
            self.ic += g.clutch_ki_nm_rad * err * self.dt_s
            tc = max(0.0, drive + g.clutch_kp_nm_s_rad * err + self.ic)
            y = self.cm.position_for_torque(tc, tcs, tcm, slip)
            te = drive + self._engine_pi(wc + sr - we, g.engine_kp_nm_s_rad, g.engine_ki_nm_rad) + self.je * dsr
            self.last_reference = (wc + sr, math.nan)
            return self._cmd(y, te, est, meas)
        raise RuntimeError(f"baseline: unknown mode {self.mode}")

    def _lock(self, tau, meas, we):
        self._set_mode("lockup", tau)
        self.lock_y = meas.actuator_pos_m
        self.hold_speed = we
        self.ie = 0.0

    def _engaged(self, tau, meas, y_closed, est):
        sc, g = self.scenario, self.gains
        dt_lock = tau - self.t_mode
        if self.mode == "lockup":
            ct = sc.engaged.close_time_s
            frac = 1.0 if ct <= 0.0 else min(1.0, dt_lock / ct)
            y = self.lock_y + (y_closed - self.lock_y) * frac
            if frac >= 1.0:
                self.mode = "engaged"
        else:
            y = y_closed
        we = meas.omega_engine_rad_s
        accel = sc.engaged.accel_rad_s2
        if self.gear != sc.launch.gear:
            accel = 0.0                        # after the up-shift: hold the speed
        ref = min(self.hold_speed + accel * dt_lock, max(self.hold_speed, sc.engaged.max_speed_rad_s))
        dref = accel if ref < sc.engaged.max_speed_rad_s else 0.0
        jtot = self.je + self._j_eq(self.gear)
        ff = self._road_torque_clutch(meas.omega_clutch_rad_s, self.gear) + jtot * dref
        te = ff + self._engine_pi(ref - we, g.engaged_kp_nm_s_rad, g.engaged_ki_nm_rad)
        self.last_reference = (ref, ref)
        if (sc.upshift.enabled and self.gear == sc.launch.gear and self.mode == "engaged"
                and we >= sc.upshift.trigger_speed_rad_s):
            self.pre_shift_wc = meas.omega_clutch_rad_s
            # road load at the clutch, referred through the new gear (same vehicle speed)
            self.drive_torque = (ff - jtot * dref) * self._ratio(sc.launch.gear) / self._ratio(sc.upshift.gear)
            self._set_mode("shift_open", tau)
            self.last_reference = (math.nan, math.nan)
            return self._cmd(0.0, 0.0, est, meas)
        return self._cmd(y, te, est, meas)
