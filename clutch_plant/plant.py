"""Vehicle / driveline plant with a slip / lock-up hybrid dry clutch.

Degrees of freedom (rad/s, rad)::

    J_e  d(omega_e)/dt = T_e - T_fc                               engine (+ flywheel, cover)
    J_1  d(omega_c)/dt = T_fc - T_s / i            (geared)       clutch disc + gearbox input
    J_2  d(omega_w)/dt = T_s - T_r                                wheels + vehicle, J_2 = m r^2 + J_w
    d(theta)/dt = omega_c / i - omega_w,   T_s = k theta + c (omega_c / i - omega_w)
    T_r = r [m g (c_rr tanh(v / eps) cos(grade) + sin(grade)) + rho c_d A v |v| / 2],  v = r omega_w

with i = i_gear * i_final (Pisaturo, Senatore et al. driveline model, the paper's refs
[16-18]; drive-shaft compliance k, c referred to the wheels).  The clutch torque T_fc is
eq. (3) (:mod:`clutch_plant.clutch_model`):

* slipping: T_fc = sign(omega_e - omega_c) T_cap(y, theta_cs, theta_cm, slip);
* locked (omega_e = omega_c, one speed): T_fc is the reaction the driveline needs,
  allowed while |T_fc| <= static capacity (eq. (3) with mu_inf of eq. (1)).
  Lock-up when the slip crosses zero *and* the needed torque is inside the static
  capacity (the residual relative kinetic energy J_e J_1 / (J_e + J_1) slip^2 / 2 is
  the last friction heat); break-away when it leaves it.

Integrator: implicit midpoint (trapezoidal) rule for the linear part (inertias, shaft
spring and damper), the friction torque taken implicitly through its slope
dT_cap/d|slip| (eq. (2) is stiff near zero slip), engine torque, road load and clamp
load held over the sub-step.  Every power term is evaluated with the same midpoint
speeds the update uses, so the energy balance

    engine work = kinetic + spring energy change + clutch heat + synchronizer heat
                  + road work + shaft damping loss + shift loss

holds to round-off over any manoeuvre (:meth:`Plant.energy`).

Heat: Q = T_fc omega_sl (eq. (4)); flux per contact pair Q / n / A (section 4).
``PlantOutput.heat_power_w`` is the mean over the last sub-step (clutch heat / dt);
``clutch_capacity_nm`` is eq. (3) at the current slip while slipping and the static
capacity while locked.

Engine: net torque follows the request through a first-order lag, limited to
[drag(omega_e), full_load(omega_e)]; below the stall speed the engine stalls
(torque 0 until reset).  Actuator: position servo (first-order, rate and stroke
limited).  Gearbox: a gear leaves only with the clutch open (static capacity below
``driveline.shift_open_capacity_nm``), goes
through neutral (the drive-shaft spring unloads: shift loss) and is engaged after a
synchronizer with constant torque ``sync_torque_nm`` matches the disc speed to the
wheel speed (momentum-conserving merge).

Pure Python floats inside (no numpy per step): the batch simulator needs >= 200x real time.
"""

from __future__ import annotations

import bisect
import math

from clutch_plant.clutch_model import model_for
from clutch_core.geometry import heat_flux_per_pair_w_m2
from clutch_core.interface import ClutchTemps, PlantCommand, PlantOutput, TcuMeasurement

__all__ = ["Plant", "road_load_force_n", "road_load_slope_n_s_m", "slip_step", "locked_step", "slip_step_geared"]


def road_load_force_n(v_m_s, vehicle, grade_rad: float = 0.0):
    """Road load on the vehicle [N]: rolling resistance, grade and aerodynamic drag.

    ``F = m g (c_rr tanh(v / eps) cos(grade) + sin(grade)) + rho c_dA v |v| / 2``
    (the T_r of the module docstring divided by r; tanh regularises the sign of the
    rolling resistance at rest).  ``v_m_s``: vehicle speed [m/s], a float (fast path,
    used by the plant every sub-step) or an array; ``vehicle``: ``PlantParams.vehicle``;
    ``grade_rad``: road grade, positive uphill.  The one definition of the road load:
    the baseline and mMPC controllers model it with this function.
    """
    mg = vehicle.mass_kg * vehicle.gravity_m_s2
    kd = 0.5 * vehicle.air_density_kg_m3 * vehicle.drag_area_m2
    if isinstance(v_m_s, (int, float)):
        th, av = math.tanh(v_m_s / vehicle.rolling_speed_eps_m_s), abs(v_m_s)
    else:
        import numpy as np
        v_m_s = np.asarray(v_m_s, float)
        th, av = np.tanh(v_m_s / vehicle.rolling_speed_eps_m_s), np.abs(v_m_s)
    return mg * (vehicle.rolling_coeff * th * math.cos(grade_rad) + math.sin(grade_rad)) + kd * v_m_s * av


def road_load_slope_n_s_m(v_m_s, vehicle, grade_rad: float = 0.0):
    """dF/dv [N s/m] of :func:`road_load_force_n` (float or array, same conventions)."""
    mg = vehicle.mass_kg * vehicle.gravity_m_s2
    kd = 0.5 * vehicle.air_density_kg_m3 * vehicle.drag_area_m2
    eps = vehicle.rolling_speed_eps_m_s
    if isinstance(v_m_s, (int, float)):
        th, av = math.tanh(v_m_s / eps), abs(v_m_s)
    else:
        import numpy as np
        v_m_s = np.asarray(v_m_s, float)
        th, av = np.tanh(v_m_s / eps), np.abs(v_m_s)
    return vehicle.rolling_coeff * mg * math.cos(grade_rad) * (1.0 - th * th) / eps + 2.0 * kd * av


def slip_step_geared(te, tr, i, dt, je, j1, j2, k, c, wc0, ww0, theta, t0, kf):
    """One implicit-midpoint step of the slipping driveline in gear (floats or numpy arrays).

    Engine inertia ``je``, disc + gearbox input ``j1``, vehicle side ``j2`` (at the wheels),
    drive shaft stiffness ``k`` and damping ``c``, total ratio ``i``; the friction torque is
    implicit through its slope: T_fc = t0 + kf * (slip_mid - slip_0), the midpoint
    linearisation of eq. (3) in the slip speed.  Returns (T_fc, omega_c1, omega_w1,
    shaft twist rate at the midpoint).  The geared part of :func:`slip_step`.
    """
    h = 0.5 * dt
    c1 = k * h + c
    x0 = wc0 / i - ww0
    a11 = 1.0 + kf * h * (1.0 / je + 1.0 / j1)
    a12 = -kf * h / (i * j1)
    b1 = t0 + kf * h * te / je
    a21 = -c1 * h / (i * j1)
    a22 = 1.0 + c1 * h * (1.0 / (i * i * j1) + 1.0 / j2)
    b2 = k * theta + c1 * (x0 + h * tr / j2)
    det = a11 * a22 - a12 * a21
    tf = (b1 * a22 - a12 * b2) / det
    ts = (a11 * b2 - a21 * b1) / det
    wc1 = wc0 + dt / j1 * (tf - ts / i)
    ww1 = ww0 + dt / j2 * (ts - tr)
    xm = 0.5 * (wc1 + wc0) / i - 0.5 * (ww1 + ww0)
    return tf, wc1, ww1, xm


def slip_step(te, tr, i, dt, je, j1, j2, k, c, we0, wc0, ww0, theta, t0, kf, tsy=0.0, it=0.0):
    """One implicit-midpoint sub-step of the slipping clutch: engine and disc at two speeds.

    The kernel of :class:`Plant` and of the diagnosis' batched replay: plain arithmetic, so
    the states, inputs and clutch terms may be floats (the plant) or numpy arrays (one entry
    per parameter set); the ratio ``i`` is a float.  Engine torque ``te``, road load ``tr``
    (at the wheels), friction torque ``t0 + kf (slip_mid - slip_0)`` (``t0`` signed eq. (3)
    capacity, ``kf`` its slope in |slip|, taken implicitly).  In gear (``i > 0``)
    :func:`slip_step_geared`; in neutral (``i = 0``) the disc side is free but for the
    synchronizer torque ``tsy`` towards the target ratio ``it`` (0 without synchronizer).
    Returns (T_fc, omega_e1, omega_c1, omega_w1, shaft twist rate at the midpoint (0 in neutral)).
    """
    if i > 0.0:
        tf, wc1, ww1, xm = slip_step_geared(te, tr, i, dt, je, j1, j2, k, c, wc0, ww0, theta, t0, kf)
    else:
        h = 0.5 * dt
        tf = (t0 + kf * h * (te / je - tsy / j1)) / (1.0 + kf * h * (1.0 / je + 1.0 / j1))
        wc1 = wc0 + dt / j1 * (tf + tsy)
        ww1 = ww0 - dt / j2 * (tr + tsy * it)
        xm = 0.0
    we1 = we0 + dt / je * (te - tf)
    return tf, we1, wc1, ww1, xm


def locked_step(te, tr, i, dt, je, j1, j2, k, c, w0, ww0, theta, tsy=0.0, it=0.0):
    """One implicit-midpoint sub-step of the locked clutch: one speed omega = omega_e = omega_c.

    Same conventions as :func:`slip_step` (floats or numpy arrays; shared by :class:`Plant`
    and the diagnosis' batched replay).  Returns (T_fc, omega_1, omega_w1, shaft twist rate at
    the midpoint (0 in neutral)); T_fc is the torque the clutch transmits, the reaction the
    engine side needs (allowed while it is inside the static capacity).
    """
    h = 0.5 * dt
    j = je + j1
    if i > 0.0:
        c1 = k * h + c
        x0 = w0 / i - ww0
        a22 = 1.0 + c1 * h * (1.0 / (i * i * j) + 1.0 / j2)
        ts = (k * theta + c1 * (x0 + h * te / (i * j) + h * tr / j2)) / a22
        w1 = w0 + dt / j * (te - ts / i)
        ww1 = ww0 + dt / j2 * (ts - tr)
        xm = 0.5 * (w1 + w0) / i - 0.5 * (ww1 + ww0)
    else:
        w1 = w0 + dt / j * (te + tsy)
        ww1 = ww0 - dt / j2 * (tr + tsy * it)
        xm = 0.0
    return te - je * (w1 - w0) / dt, w1, ww1, xm


def _interp(xs, ys, x):
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x)
    x0, x1 = xs[i - 1], xs[i]
    return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - x0) / (x1 - x0)


class Plant:
    """The plant of docs/architecture.md: ``reset()``, ``step(cmd, temps, dt_s)``, ``measure()``.

    ``step_replay(actuator_pos_m, engine_torque_nm, gear, temps, dt_s)`` drives it by a
    measured bearing position and engine torque (servo and torque lag bypassed; the
    ``actuator.tob_lag_s`` lag between measured and effective position is applied).
    """

    def __init__(self, params):
        self.params = params
        self.clutch = model_for(params)
        e, d, v, a = params.engine, params.driveline, params.vehicle, params.actuator
        self.je = e.inertia_kg_m2
        self.j1 = d.disc_inertia_kg_m2 + d.gearbox_input_inertia_kg_m2
        self.r = v.tyre_radius_m
        self.j2 = v.mass_kg * self.r ** 2 + v.wheel_inertia_kg_m2
        self.k = d.shaft_stiffness_nm_rad
        self.c = d.shaft_damping_nm_s_rad
        self.ratios = tuple(params.gear_ratio(g) for g in range(params.n_gears + 1))
        self._gears = frozenset(range(params.n_gears + 1))
        self.t_sync = d.sync_torque_nm
        self.open_capacity = d.shift_open_capacity_nm
        self.vehicle = v
        self.eng_tau = e.tau_s
        self.stall = e.stall_speed_rad_s
        self.idle = e.idle_speed_rad_s
        self.curve_w = tuple(e.curve_speed_rad_s)
        self.curve_max = tuple(e.curve_max_torque_nm)
        self.curve_drag = tuple(e.curve_drag_torque_nm)
        self.stroke = a.stroke_m
        self.act_tau = a.tau_s
        self.act_rate = a.rate_max_m_s
        self.tob_tau = a.tob_lag_s
        self.area = params.clutch.area_m2
        self.n_pairs = params.clutch.n_pairs
        self._alpha_cache = {}
        self.set_road_grade(0.0)
        self.reset()

    # ------------------------------------------------------------------ set-up
    def set_road_grade(self, grade_rad: float) -> None:
        """Road grade [rad] (positive uphill); held until changed (not reset by reset())."""
        self.grade_rad = float(grade_rad)

    def reset(self, t_s: float = 0.0, gear: int = 1, engine_speed_rad_s: float | None = None) -> None:
        """Vehicle at rest in ``gear`` with the clutch open, engine at idle (or the given speed)."""
        if not 0 <= gear < len(self.ratios):
            raise ValueError(f"gear {gear} not in 0..{len(self.ratios) - 1}")
        self.t_s = float(t_s)
        self.we = self.idle if engine_speed_rad_s is None else float(engine_speed_rad_s)
        self.wc = 0.0
        self.ww = 0.0
        self.theta = 0.0
        self.y = 0.0            # effective throwout bearing position
        self.te = 0.0           # actual net engine torque
        self.gear = gear        # engaged gear (0 = neutral)
        self.target_gear = gear
        self.syncing = False
        self.locked = False
        self.stalled = False
        self.tf = 0.0
        self.cap = 0.0
        self.accel = 0.0
        self.q_w = 0.0
        self.engine_work_j = 0.0
        self.clutch_heat_j = 0.0
        self.sync_heat_j = 0.0
        self.road_work_j = 0.0
        self.damping_loss_j = 0.0
        self.shift_loss_j = 0.0
        self._e0 = self.stored_energy_j()

    # ------------------------------------------------------------------ queries
    def stored_energy_j(self) -> float:
        """Kinetic energy of all inertias + drive-shaft spring energy [J]."""
        return (0.5 * self.je * self.we ** 2 + 0.5 * self.j1 * self.wc ** 2
                + 0.5 * self.j2 * self.ww ** 2 + 0.5 * self.k * self.theta ** 2)

    def energy(self) -> dict:
        """Energy accounts since the last reset [J] and the balance residual."""
        stored = self.stored_energy_j() - self._e0
        losses = (self.clutch_heat_j + self.sync_heat_j + self.road_work_j
                  + self.damping_loss_j + self.shift_loss_j)
        return {
            "engine_work_j": self.engine_work_j,
            "stored_change_j": stored,
            "clutch_heat_j": self.clutch_heat_j,
            "sync_heat_j": self.sync_heat_j,
            "road_work_j": self.road_work_j,
            "damping_loss_j": self.damping_loss_j,
            "shift_loss_j": self.shift_loss_j,
            "residual_j": self.engine_work_j - stored - losses,
        }

    def measure(self) -> TcuMeasurement:
        """What the TCU measures (engine torque: the ECU's estimate = actual net torque)."""
        return TcuMeasurement(self.t_s, self.we, self.wc, self.y, self.te,
                              self.gear if not self.syncing else 0)

    def output(self) -> PlantOutput:
        v = self.ww * self.r
        return PlantOutput(
            t_s=self.t_s, omega_engine_rad_s=self.we, omega_clutch_rad_s=self.wc,
            slip_rad_s=self.we - self.wc, actuator_pos_m=self.y, engine_torque_nm=self.te,
            clutch_torque_nm=self.tf, clutch_capacity_nm=self.cap, locked=self.locked,
            vehicle_speed_m_s=v, vehicle_accel_m_s2=self.accel, heat_power_w=self.q_w,
            heat_flux_w_m2=heat_flux_per_pair_w_m2(self.q_w, self.n_pairs, self.area),
            gear=self.gear if not self.syncing else 0)

    # ------------------------------------------------------------------ stepping
    def _alpha(self, tau: float, dt: float) -> float:
        key = (tau, dt)
        a = self._alpha_cache.get(key)
        if a is None:
            a = 1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0
            self._alpha_cache[key] = a
        return a

    def step(self, cmd: PlantCommand, temps: ClutchTemps, dt_s: float) -> PlantOutput:
        """Advance ``dt_s`` (one sub-step) under the TCU command.

        ValueError for a command the plant cannot take: a non-finite actuator position or
        engine torque, a gear that is not one of ``0..n_gears`` (out-of-range positions and
        torques are physics: the servo's stroke and the engine's torque limits clamp them).
        """
        y_cmd = cmd.actuator_pos_cmd_m
        req = cmd.engine_torque_cmd_nm
        if y_cmd - y_cmd != 0.0 or req - req != 0.0 or cmd.gear not in self._gears:    # NaN / inf
            raise ValueError(f"Plant.step: invalid command {cmd} (actuator position and engine torque must be "
                             f"finite, gear one of 0..{len(self.ratios) - 1})")
        # actuator: first-order position servo with rate and stroke limits
        y_cmd = 0.0 if y_cmd < 0.0 else (self.stroke if y_cmd > self.stroke else y_cmd)
        dy = (y_cmd - self.y) * self._alpha(self.act_tau, dt_s)
        lim = self.act_rate * dt_s
        dy = lim if dy > lim else (-lim if dy < -lim else dy)
        self.y += dy
        # engine: first-order lag towards the request, inside the torque limits
        if self.stalled:
            self.te = 0.0
        else:
            tmax = _interp(self.curve_w, self.curve_max, self.we)
            tmin = _interp(self.curve_w, self.curve_drag, self.we)
            req = tmin if req < tmin else (tmax if req > tmax else req)
            te = self.te + (req - self.te) * self._alpha(self.eng_tau, dt_s)
            self.te = tmin if te < tmin else (tmax if te > tmax else te)
        return self._advance(cmd.gear, temps, dt_s)

    def step_replay(self, actuator_pos_m: float, engine_torque_nm: float, gear: int,
                    temps: ClutchTemps, dt_s: float) -> PlantOutput:
        """Advance ``dt_s`` driven by a measured bearing position and engine torque."""
        a = self._alpha(self.tob_tau, dt_s)
        self.y += (actuator_pos_m - self.y) * a
        self.te = 0.0 if self.stalled else float(engine_torque_nm)
        return self._advance(gear, temps, dt_s)

    # ------------------------------------------------------------------ internals
    def _road_torque(self, ww: float) -> float:
        return road_load_force_n(ww * self.r, self.vehicle, self.grade_rad) * self.r

    def _gear_logic(self, gear_req: int, cap_static: float) -> None:
        if gear_req == self.target_gear or not 0 <= gear_req < len(self.ratios):
            return
        if cap_static >= self.open_capacity:
            return                                   # cannot shift under load: wait
        self.target_gear = gear_req
        if self.gear != 0 or self.syncing:
            # leave the gear: the drive-shaft spring unloads (its energy is lost)
            self.shift_loss_j += 0.5 * self.k * self.theta ** 2
            self.theta = 0.0
            self.gear = 0
        self.syncing = gear_req != 0

    def _advance(self, gear_req: int, temps: ClutchTemps, dt: float) -> PlantOutput:
        cm = self.clutch
        tcs, tcm = temps.cushion_temp_k, temps.facing_temp_k
        force = cm.force(self.y, tcs)
        if force > 0.0:
            cap_static = cm.static_capacity(self.y, tcs, tcm)
        else:
            cap_static = 0.0
        self._gear_logic(gear_req, cap_static)
        heat0 = self.clutch_heat_j
        te = self.te
        we0, wc0, ww0 = self.we, self.wc, self.ww
        tr = self._road_torque(ww0)
        i = self.ratios[self.gear] if not self.syncing else 0.0

        if self.locked:
            tf = self._locked_step(te, tr, i, dt)
            if abs(tf) <= cap_static:
                self.cap = cap_static
            else:
                # break-away: undo and slip in the direction of the needed torque
                self._restore(we0, wc0, ww0)
                self.locked = False
                tf = self._slip_step(te, tr, i, dt, tcs, tcm, 1.0 if tf > 0.0 else -1.0)
        else:
            s0 = we0 - wc0
            sgn = 1.0 if s0 > 0.0 else -1.0
            tf = self._slip_step(te, tr, i, dt, tcs, tcm, sgn)
            s1 = self.we - self.wc
            if s0 != 0.0 and s1 * sgn <= 0.0:
                # slip crossed zero: merge the two speeds (momentum conserving) and try to lock
                self._restore(we0, wc0, ww0)
                j = self.je + self.j1
                w = (self.je * we0 + self.j1 * wc0) / j
                self.clutch_heat_j += 0.5 * self.je * self.j1 / j * s0 * s0
                self.we = self.wc = w
                we0 = wc0 = w
                theta0 = self.theta
                tf = self._locked_step(te, tr, i, dt)
                if abs(tf) <= cap_static:
                    self.locked = True
                    self.cap = cap_static
                else:
                    self.we, self.wc, self.ww, self.theta = we0, wc0, ww0, theta0
                    self._undo_last()
                    tf = self._slip_step(te, tr, i, dt, tcs, tcm, 1.0 if tf > 0.0 else -1.0)
        if self.syncing:
            self._sync_finish(ww0, wc0)
        if not self.stalled and self.we < self.stall:
            self.stalled = True
        self.tf = tf
        self.accel = (self.ww - ww0) / dt * self.r
        self.q_w = (self.clutch_heat_j - heat0) / dt
        self.t_s = round(self.t_s + dt, 9)     # ns resolution, no drift over long runs
        return self.output()

    def _restore(self, we0, wc0, ww0):
        self._undo_last()
        self.we, self.wc, self.ww = we0, wc0, ww0

    def _undo_last(self):
        (self.theta, self.engine_work_j, self.clutch_heat_j, self.sync_heat_j,
         self.road_work_j, self.damping_loss_j) = self._saved

    def _save(self):
        self._saved = (self.theta, self.engine_work_j, self.clutch_heat_j, self.sync_heat_j,
                       self.road_work_j, self.damping_loss_j)

    def _sync_torque(self, wc: float, ww: float) -> float:
        """Synchronizer torque on the disc side, towards the target gear's speed i ww."""
        return self.t_sync if self.ratios[self.target_gear] * ww - wc > 0.0 else -self.t_sync

    def _locked_step(self, te: float, tr: float, i: float, dt: float) -> float:
        """One speed omega = omega_e = omega_c; returns the transmitted clutch torque."""
        self._save()
        w0, ww0 = self.we, self.ww
        tsy = self._sync_torque(w0, ww0) if self.syncing else 0.0
        it = self.ratios[self.target_gear] if self.syncing else 0.0
        tf, w1, ww1, xm = locked_step(te, tr, i, dt, self.je, self.j1, self.j2, self.k, self.c,
                                      w0, ww0, self.theta, tsy, it)
        self.theta += dt * xm
        self.damping_loss_j += self.c * xm * xm * dt
        wm = 0.5 * (w0 + w1)
        if self.syncing:
            self.sync_heat_j += tsy * dt * (it * 0.5 * (ww0 + ww1) - wm)
        self.engine_work_j += te * dt * wm
        self.road_work_j += tr * dt * 0.5 * (ww0 + ww1)
        self.we = self.wc = w1
        self.ww = ww1
        return tf

    def _slip_step(self, te, tr, i, dt, tcs, tcm, sgn) -> float:
        """Two speeds; friction torque implicit through its slope. Returns T_fc."""
        self._save()
        we0, wc0, ww0 = self.we, self.wc, self.ww
        cap, slope = self.clutch.capacity_and_slope(self.y, tcs, tcm, we0 - wc0)
        self.cap = cap
        tsy = self._sync_torque(wc0, ww0) if self.syncing else 0.0
        it = self.ratios[self.target_gear] if self.syncing else 0.0
        tf, we1, wc1, ww1, xm = slip_step(te, tr, i, dt, self.je, self.j1, self.j2, self.k, self.c,
                                          we0, wc0, ww0, self.theta, sgn * cap, slope, tsy, it)
        self.theta += dt * xm
        self.damping_loss_j += self.c * xm * xm * dt
        wem, wcm = 0.5 * (we0 + we1), 0.5 * (wc0 + wc1)
        if self.syncing:
            self.sync_heat_j += tsy * dt * (it * 0.5 * (ww0 + ww1) - wcm)
        self.engine_work_j += te * dt * wem
        self.clutch_heat_j += tf * dt * (wem - wcm)
        self.road_work_j += tr * dt * 0.5 * (ww0 + ww1)
        self.we, self.wc, self.ww = we1, wc1, ww1
        return tf

    def _sync_finish(self, ww0: float, wc0: float) -> None:
        it = self.ratios[self.target_gear]
        rel0 = it * ww0 - wc0
        rel1 = it * self.ww - self.wc
        if rel0 == 0.0 or rel0 * rel1 <= 0.0:
            jd = self.j1 + (self.je if self.locked else 0.0)
            before = 0.5 * jd * self.wc ** 2 + 0.5 * self.j2 * self.ww ** 2
            ww = (jd * it * self.wc + self.j2 * self.ww) / (jd * it * it + self.j2)
            self.ww = ww
            self.wc = it * ww
            if self.locked:
                self.we = self.wc
            after = 0.5 * jd * self.wc ** 2 + 0.5 * self.j2 * self.ww ** 2
            self.sync_heat_j += before - after
            self.gear = self.target_gear
            self.syncing = False
            self.theta = 0.0

    # ------------------------------------------------------------------ test rig
    def brake(self, decel_m_s2: float, dt_s: float) -> None:
        """Rig brake for ``dt_s``: the vehicle towards rest at ``decel_m_s2``; the disc follows it
        through the engaged gear (clutch open), the drive shaft unloaded (no energy accounts)."""
        self.ww = max(0.0, self.ww - decel_m_s2 / self.r * dt_s)
        self.wc = self.ww * self.ratios[self.gear]
        self.theta = 0.0
