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

The sub-step itself is :func:`clutch_plant.kernels.command_step` / ``replay_step`` (one
plain-Python source): run as Python or compiled by numba, chosen by ``sim.kernel`` of
``config/plant.yaml`` (``auto | python | numba``, :mod:`clutch_core.jit`); the two are tested
equal (``test/test_plant_kernels.py``).  :class:`Plant` keeps the state in one flat
sequence (``kernels.S_*``) and exposes it as attributes.
"""

from __future__ import annotations

import math

import numpy as np

from clutch_core import jit
from clutch_core.geometry import heat_flux_per_pair_w_m2
from clutch_core.interface import ClutchTemps, PlantCommand, PlantOutput, TcuMeasurement
from clutch_plant import kernels as K
from clutch_plant.clutch_model import model_for
from clutch_plant.kernels import locked_step, slip_step, slip_step_geared

__all__ = ["Plant", "road_load_force_n", "road_load_slope_n_s_m", "slip_step", "locked_step", "slip_step_geared"]


def _road_consts(vehicle, grade_rad: float):
    """(m g, rho c_dA / 2, c_rr, cos(grade), sin(grade)) of the road load."""
    return (vehicle.mass_kg * vehicle.gravity_m_s2, 0.5 * vehicle.air_density_kg_m3 * vehicle.drag_area_m2,
            vehicle.rolling_coeff, math.cos(grade_rad), math.sin(grade_rad))


def road_load_force_n(v_m_s, vehicle, grade_rad: float = 0.0):
    """Road load on the vehicle [N]: rolling resistance, grade and aerodynamic drag.

    ``F = m g (c_rr tanh(v / eps) cos(grade) + sin(grade)) + rho c_dA v |v| / 2``
    (the T_r of the module docstring divided by r; tanh regularises the sign of the
    rolling resistance at rest).  ``v_m_s``: vehicle speed [m/s], a float (fast path,
    used by the plant every sub-step) or an array; ``vehicle``: ``PlantParams.vehicle``;
    ``grade_rad``: road grade, positive uphill.  The one definition of the road load
    (:func:`clutch_plant.kernels.road_load`): the baseline and mMPC controllers model it with
    this function.
    """
    if isinstance(v_m_s, (int, float)):
        th, av = math.tanh(v_m_s / vehicle.rolling_speed_eps_m_s), abs(v_m_s)
    else:
        v_m_s = np.asarray(v_m_s, float)
        th, av = np.tanh(v_m_s / vehicle.rolling_speed_eps_m_s), np.abs(v_m_s)
    return K.road_load(v_m_s, th, av, *_road_consts(vehicle, grade_rad))


def road_load_slope_n_s_m(v_m_s, vehicle, grade_rad: float = 0.0):
    """dF/dv [N s/m] of :func:`road_load_force_n` (float or array, same conventions)."""
    mg = vehicle.mass_kg * vehicle.gravity_m_s2
    kd = 0.5 * vehicle.air_density_kg_m3 * vehicle.drag_area_m2
    eps = vehicle.rolling_speed_eps_m_s
    if isinstance(v_m_s, (int, float)):
        th, av = math.tanh(v_m_s / eps), abs(v_m_s)
    else:
        v_m_s = np.asarray(v_m_s, float)
        th, av = np.tanh(v_m_s / eps), np.abs(v_m_s)
    return vehicle.rolling_coeff * mg * math.cos(grade_rad) * (1.0 - th * th) / eps + 2.0 * kd * av


def _state_attr(index: int, kind=float):
    def get(self):
        return kind(self._s[index])

    def set_(self, value):
        self._s[index] = float(value)
    return property(get, set_)


class Plant:
    """The plant of docs/architecture.md: ``reset()``, ``step(cmd, temps, dt_s)``, ``measure()``.

    ``step_replay(actuator_pos_m, engine_torque_nm, gear, temps, dt_s)`` drives it by a
    measured bearing position and engine torque (servo and torque lag bypassed; the
    ``actuator.tob_lag_s`` lag between measured and effective position is applied).
    ``step_n(cmd, temps, dt_s, n)``: ``n`` sub-steps under one command in one kernel call
    (the closed loop's control period).  ``kernel``: ``"auto" | "python" | "numba"``
    (:mod:`clutch_core.jit`; default ``params.sim.kernel``); :attr:`kernel` is the one in use.
    """

    we = _state_attr(K.S_WE)
    wc = _state_attr(K.S_WC)
    ww = _state_attr(K.S_WW)
    theta = _state_attr(K.S_THETA)
    y = _state_attr(K.S_Y)                    # effective throwout bearing position
    te = _state_attr(K.S_TE)                  # actual net engine torque
    gear = _state_attr(K.S_GEAR, int)         # engaged gear (0 = neutral)
    target_gear = _state_attr(K.S_TARGET_GEAR, int)
    syncing = _state_attr(K.S_SYNCING, bool)
    locked = _state_attr(K.S_LOCKED, bool)
    stalled = _state_attr(K.S_STALLED, bool)
    tf = _state_attr(K.S_TF)
    cap = _state_attr(K.S_CAP)
    accel = _state_attr(K.S_ACCEL)
    q_w = _state_attr(K.S_Q_W)
    engine_work_j = _state_attr(K.S_ENGINE_WORK)
    clutch_heat_j = _state_attr(K.S_CLUTCH_HEAT)
    sync_heat_j = _state_attr(K.S_SYNC_HEAT)
    road_work_j = _state_attr(K.S_ROAD_WORK)
    damping_loss_j = _state_attr(K.S_DAMPING_LOSS)
    shift_loss_j = _state_attr(K.S_SHIFT_LOSS)

    def __init__(self, params, kernel: str | None = None):
        self.params = params
        self.clutch = model_for(params)
        self.kernel = jit.resolve(params.sim.kernel if kernel is None else kernel, "sim.kernel")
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
        self._pure = self.kernel != "numba"
        if not self._pure:
            self._seq = np.array             # flat float64 arrays for the compiled kernels
            self._s = np.zeros(K.N_S)
            self._command_steps = jit.compiled(K.command_steps)
            self._replay_steps = jit.compiled(K.replay_steps)
            self._replay_step = jit.compiled(K.one_replay_step)
        else:
            self._seq = tuple                # Python floats for the reference
            self._s = [0.0] * K.N_S
            self._command_steps = K.command_steps
            self._replay_steps = K.replay_steps
            self._replay_step = K.one_replay_step
        f = lambda xs: self._seq([float(x) for x in xs])   # noqa: E731
        self._cp = f(K.clutch_params(params))
        self._ts, self._fs = f(params.friction.f_table_temp_k), f(params.friction.f_table_value)
        self._ratios = f(self.ratios)
        self._cw, self._cmax, self._cdrag = f(self.curve_w), f(self.curve_max), f(self.curve_drag)
        self.set_road_grade(0.0)
        self.reset()

    # ------------------------------------------------------------------ set-up
    def set_road_grade(self, grade_rad: float) -> None:
        """Road grade [rad] (positive uphill); held until changed (not reset by reset())."""
        self.grade_rad = float(grade_rad)
        mg, kd, crr, cg, sg = _road_consts(self.vehicle, self.grade_rad)
        pp = [0.0] * K.N_P
        for idx, val in ((K.P_JE, self.je), (K.P_J1, self.j1), (K.P_J2, self.j2), (K.P_K, self.k),
                         (K.P_C, self.c), (K.P_R, self.r), (K.P_T_SYNC, self.t_sync),
                         (K.P_OPEN_CAP, self.open_capacity), (K.P_STALL, self.stall), (K.P_STROKE, self.stroke),
                         (K.P_ACT_RATE, self.act_rate), (K.P_MG, mg), (K.P_KD, kd), (K.P_CRR, crr),
                         (K.P_EPS, self.vehicle.rolling_speed_eps_m_s), (K.P_COS_GRADE, cg), (K.P_SIN_GRADE, sg)):
            pp[idx] = float(val)
        self._pp = self._seq(pp)

    def reset(self, t_s: float = 0.0, gear: int = 1, engine_speed_rad_s: float | None = None) -> None:
        """Vehicle at rest in ``gear`` with the clutch open, engine at idle (or the given speed)."""
        if not 0 <= gear < len(self.ratios):
            raise ValueError(f"gear {gear} not in 0..{len(self.ratios) - 1}")
        self.t_s = float(t_s)
        for j in range(K.N_S):
            self._s[j] = 0.0
        self.we = self.idle if engine_speed_rad_s is None else float(engine_speed_rad_s)
        self.gear = gear
        self.target_gear = gear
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
        s = self._s
        we, wc, _, _, y, te, gear, _, syncing = s[:K.S_SYNCING + 1] if self._pure else s[:K.S_SYNCING + 1].tolist()
        return TcuMeasurement(self.t_s, we, wc, y, te, 0 if syncing != 0.0 else int(gear))

    def output(self) -> PlantOutput:
        s = self._s
        (we, wc, ww, _, y, te, gear, _, syncing, locked, _, tf, cap, accel, q_w) = \
            s[:K.S_Q_W + 1] if self._pure else s[:K.S_Q_W + 1].tolist()
        return PlantOutput(
            t_s=self.t_s, omega_engine_rad_s=we, omega_clutch_rad_s=wc,
            slip_rad_s=we - wc, actuator_pos_m=y, engine_torque_nm=te,
            clutch_torque_nm=tf, clutch_capacity_nm=cap, locked=locked != 0.0,
            vehicle_speed_m_s=ww * self.r, vehicle_accel_m_s2=accel, heat_power_w=q_w,
            heat_flux_w_m2=heat_flux_per_pair_w_m2(q_w, self.n_pairs, self.area),
            gear=0 if syncing != 0.0 else int(gear))

    # ------------------------------------------------------------------ stepping
    def _alphas(self, dt: float) -> tuple:
        """First-order factors 1 - exp(-dt / tau) of the servo, the engine and the bearing lag at ``dt``."""
        a = self._alpha_cache.get(dt)
        if a is None:
            a = tuple(1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0
                      for tau in (self.act_tau, self.eng_tau, self.tob_tau))
            self._alpha_cache[dt] = a
        return a

    def step(self, cmd: PlantCommand, temps: ClutchTemps, dt_s: float) -> PlantOutput:
        """Advance ``dt_s`` (one sub-step) under the TCU command.

        ValueError for a command the plant cannot take: a non-finite actuator position or
        engine torque, a gear that is not one of ``0..n_gears`` (out-of-range positions and
        torques are physics: the servo's stroke and the engine's torque limits clamp them).
        """
        return self.step_n(cmd, temps, dt_s, 1)

    def step_n(self, cmd: PlantCommand, temps: ClutchTemps, dt_s: float, n: int) -> PlantOutput:
        """``n`` sub-steps of ``dt_s`` under one command (:meth:`step` ``n`` times); the last output."""
        y_cmd = cmd.actuator_pos_cmd_m
        req = cmd.engine_torque_cmd_nm
        if y_cmd - y_cmd != 0.0 or req - req != 0.0 or cmd.gear not in self._gears:    # NaN / inf
            raise ValueError(f"Plant.step: invalid command {cmd} (actuator position and engine torque must be "
                             f"finite, gear one of 0..{len(self.ratios) - 1})")
        a_act, a_eng, _ = self._alphas(dt_s)
        self._command_steps(self._pp, self._cp, self._ts, self._fs, self._ratios, self._cw, self._cmax,
                            self._cdrag, self._s, float(y_cmd), float(req), int(cmd.gear),
                            float(temps.cushion_temp_k), float(temps.facing_temp_k), float(dt_s), a_act, a_eng, int(n))
        t = self.t_s
        for _ in range(n):
            t = round(t + dt_s, 9)     # ns resolution, no drift over long runs
        self.t_s = t
        return self.output()

    def step_replay(self, actuator_pos_m: float, engine_torque_nm: float, gear: int,
                    temps: ClutchTemps, dt_s: float) -> PlantOutput:
        """Advance ``dt_s`` driven by a measured bearing position and engine torque."""
        self._replay_step(self._pp, self._cp, self._ts, self._fs, self._ratios, self._s,
                          float(actuator_pos_m), float(engine_torque_nm), int(gear),
                          float(temps.cushion_temp_k), float(temps.facing_temp_k), float(dt_s),
                          self._alphas(dt_s)[2])
        self.t_s = round(self.t_s + dt_s, 9)
        return self.output()

    def replay(self, actuator_pos_m, engine_torque_nm, gear: int, temps: ClutchTemps, dt_s: float) -> PlantOutput:
        """:meth:`step_replay` for each entry of the sequences ``actuator_pos_m``, ``engine_torque_nm``
        (one kernel call); the last output."""
        y = self._seq([float(v) for v in actuator_pos_m])
        te = self._seq([float(v) for v in engine_torque_nm])
        if len(y) != len(te):
            raise ValueError("Plant.replay: actuator_pos_m and engine_torque_nm differ in length")
        self._replay_steps(self._pp, self._cp, self._ts, self._fs, self._ratios, self._s, y, te, int(gear),
                           float(temps.cushion_temp_k), float(temps.facing_temp_k), float(dt_s),
                           self._alphas(dt_s)[2])
        t = self.t_s
        for _ in range(len(y)):
            t = round(t + dt_s, 9)
        self.t_s = t
        return self.output()

    # ------------------------------------------------------------------ test rig
    def brake(self, decel_m_s2: float, dt_s: float) -> None:
        """Rig brake for ``dt_s``: the vehicle towards rest at ``decel_m_s2``; the disc follows it
        through the engaged gear (clutch open), the drive shaft unloaded (no energy accounts)."""
        self.ww = max(0.0, self.ww - decel_m_s2 / self.r * dt_s)
        self.wc = self.ww * self.ratios[self.gear]
        self.theta = 0.0
