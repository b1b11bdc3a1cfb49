"""Multiple model predictive controller (mMPC) of the dry-clutch engagement.

Paper section 3 and its refs. [16-19]: a *bank* of linear MPCs, one per engagement
phase, each built on an affine linearisation of the control model of
:mod:`clutch_tcu.linearize` (engine and actuator lags, clutch transmissibility of
eq. (3) at the current temperature estimate, rigid driveline reflected to the disc), and
a scheduler that picks the member of the current phase.

Bank members (``config/tcu.yaml`` ``phases``):

=========  ==============  ===============================================================
member     model phase     operating point / references
=========  ==============  ===============================================================
closing    slipping        y* = eq. (3) inverse of the torque the clutch-speed reference
                           needs, T_e* = J_e domega_e_ref/dt + T_fc*; tracks both speeds
lockup     slipping        same model, tighter slip weight (speeds meet with zero slip
                           acceleration: the references do, the MPC follows them)
engaged    locked          y -> closed (ramp in engaged.close_time_s), engine speed ramp,
                           T_e -> road load + inertia feed-forward
opening    locked          y -> 0, T_e -> 0 (torque handover before the shift)
sync       clutch open     disc follows the synchroniser to the new gear's speed, engine
                           speed -> that speed, y waits at half the kiss point
=========  ==============  ===============================================================

Bumpless switching: all members share the inputs ``[y_cmd, T_cmd]`` and every QP
carries the hard rate rows ``|u_k - u_{k-1}| <= du_max`` with ``u_{-1}`` the input
applied last step, whichever member computed it; the new member is warm-started with
the shifted primal/dual solution of the previous one.  A solve that does not end ``OSQP_SOLVED``
applies the shifted previous plan (projected on the constraints).

Constraints: stroke ``0 <= y_cmd <= stroke`` and bearing speed ``|dy_cmd/dt| <=
rate_max`` (plant actuator limits), engine torque between the drag and full-load
curves (stage 0 at the measured, later stages at the reference engine speed), torque
request rate; engine speed above idle as a *soft* constraint (slack, exact penalty) so
that every QP is feasible.  Design, tuning and results: docs/mpc.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from clutch_plant.clutch_model import model_for
from clutch_plant.plant import road_load_force_n, road_load_slope_n_s_m
from clutch_tcu.linearize import (NX, PHASE_LOCKED, PHASE_OPEN, PHASE_SLIP,
                                  DrivelineConstants, OperatingPoint, clutch_linearisation,
                                  continuous_model, discretise)
from clutch_core.interface import ClutchTemps, Mode, TcuCommand, TcuMeasurement
from clutch_tcu.qp import LinearMpc, MpcInputs, OsqpSettings
from clutch_tcu.references import engine_speed_reference_values, slip_ramp, smoothstep_values
from clutch_tcu.scheduler import (ENGAGED, LAUNCH, LOCKUP, SHIFT_OPEN, SHIFT_SYNC,
                                  ModeScheduler, Scheduled)
from clutch_tcu.tcu_params import PhaseTuning, TcuParams

__all__ = ["MEMBERS", "MEMBER_PHASE", "StageTargets", "BankResult", "MpcBank",
           "MmpcController", "MmpcAmbientController", "driveline_constants", "road_load_nm"]

MEMBERS = ("closing", "lockup", "engaged", "opening", "sync")
MEMBER_PHASE = {"closing": PHASE_SLIP, "lockup": PHASE_SLIP, "engaged": PHASE_LOCKED,
                "opening": PHASE_LOCKED, "sync": PHASE_OPEN}


def driveline_constants(plant_params, gear: int, dt_s: float) -> DrivelineConstants:
    """Rigid driveline of ``gear`` reflected to the clutch disc (plant parameters)."""
    dl, veh = plant_params.driveline, plant_params.vehicle
    jd = dl.disc_inertia_kg_m2 + dl.gearbox_input_inertia_kg_m2
    i = plant_params.gear_ratio(gear)
    if i > 0.0:
        jd += (veh.mass_kg * veh.tyre_radius_m ** 2 + veh.wheel_inertia_kg_m2) / i ** 2
    return DrivelineConstants(
        engine_inertia_kg_m2=plant_params.engine.inertia_kg_m2,
        driveline_inertia_kg_m2=jd,
        actuator_tau_s=plant_params.actuator.tau_s,
        engine_tau_s=plant_params.engine.tau_s,
        sync_tau_s=dt_s,      # replaced per step from the synchroniser torque
    )


def road_load_nm(omega_clutch_rad_s: float, gear: int, plant_params, grade_rad: float = 0.0):
    """Road load at the clutch disc and its slope ``(T_L [N m], dT_L/domega [N m s])``
    (floats, or arrays for an array of speeds).

    ``F = m g (c_rr tanh(v / eps) cos(grade) + sin(grade)) + 1/2 rho c_dA v |v|``,
    ``v = omega_c r / i``, ``T_L = F r / i`` (the plant's road load, same parameters).
    """
    i = plant_params.gear_ratio(gear)
    if isinstance(omega_clutch_rad_s, (int, float)):
        # scalar fast path (the same float operations as the array path below)
        if i <= 0.0:
            return 0.0, 0.0
        veh = plant_params.vehicle
        r = veh.tyre_radius_m
        v = float(omega_clutch_rad_s * r / i)
        g = r / i
        return (float(road_load_force_n(v, veh, grade_rad) * g),
                float(road_load_slope_n_s_m(v, veh, grade_rad) * g * g))
    if i <= 0.0:
        z = 0.0 * np.asarray(omega_clutch_rad_s, float)
        return (0.0, 0.0) if np.ndim(z) == 0 else (z, z)
    veh = plant_params.vehicle
    r = veh.tyre_radius_m
    v = np.asarray(omega_clutch_rad_s, float) * r / i
    if np.ndim(v) == 0:
        v = float(v)
    F = road_load_force_n(v, veh, grade_rad)
    dF_dv = road_load_slope_n_s_m(v, veh, grade_rad)
    g = r / i
    if np.ndim(v) == 0:
        return float(F * g), float(dF_dv * g * g)
    return F * g, dF_dv * g * g


def _weights(t: PhaseTuning):
    """Q (4x4), R (2x2), S (2x2) of one member from its tolerances."""
    e, c = np.eye(NX)[0], np.eye(NX)[1]
    s = e - c
    Q = (np.outer(e, e) / t.omega_engine_rad_s ** 2 + np.outer(c, c) / t.omega_clutch_rad_s ** 2
         + np.outer(s, s) / t.slip_rad_s ** 2)
    Q[2, 2] += 1.0 / t.position_m ** 2
    Q[3, 3] += 1.0 / t.engine_torque_nm ** 2
    R = np.diag([1.0 / t.position_cmd_m ** 2, 1.0 / t.engine_torque_cmd_nm ** 2])
    S = np.diag([1.0 / t.position_step_m ** 2, 1.0 / t.engine_torque_step_nm ** 2])
    return Q, t.terminal_factor * Q, R, S


def _jerk_weight(t: PhaseTuning, dt_s: float) -> np.ndarray:
    """W2 on the second difference of omega_c: (d2 omega_c / dt2 / tol)^2, d2 ~ diff2 / dt^2."""
    W2 = np.zeros((NX, NX))
    W2[1, 1] = 1.0 / (t.clutch_jerk_rad_s3 * dt_s ** 2) ** 2
    return W2


@dataclass
class StageTargets:
    """What the scheduler asks of the bank for one step (arrays over the horizon)."""

    omega_engine_ref_rad_s: np.ndarray      # (N+1,) at t, t+dt, ..., t+N dt
    omega_clutch_ref_rad_s: np.ndarray      # (N+1,)
    gear: int                               # gear the driveline model uses
    position_target_m: float | None = None  # explicit y target (engaged/opening/sync)
    engine_torque_target_nm: float | None = None   # explicit T_e target (engaged/opening)
    omega_clutch_target_rad_s: float = 0.0  # synchroniser target (sync)


@dataclass
class BankResult:
    u: np.ndarray                 # applied [y_cmd, T_cmd]
    member: str
    ok: bool                      # QP solved (False: shifted previous plan applied)
    status: str
    iterations: int


class MpcBank:
    """The bank of linear MPCs and the switching logic between them.

    ``temperature_model``: ``'estimate'`` uses the temperatures passed to :meth:`step`
    (the observer's estimate); ``'ambient'`` always assumes the ambient temperature
    (the temperature-blind comparator); ``'conservative'`` assumes the configured high
    temperature (low friction) for running without an observer.

    Per-step cost: the per-gear constants are cached, the reference/bound arrays handed
    to :class:`~clutch_tcu.qp.LinearMpc` are preallocated and filled in place, and the
    smoothed reference rates are computed only where the member's model uses them; the
    numbers are those of the plain formulas (``bench/bench_mpc_equivalence.py``,
    ``test/test_mpc_speed_equivalence.py``).
    """

    def __init__(self, plant_params, tcu_params: TcuParams, *, temperature_model: str = "estimate",
                 grade_rad: float = 0.0):
        if temperature_model not in ("estimate", "ambient", "conservative"):
            raise ValueError(f"temperature_model: unknown {temperature_model!r}")
        self.pp = plant_params
        self.tp = tcu_params
        self.temperature_model = temperature_model
        self.grade_rad = float(grade_rad)
        self.dt_s = plant_params.sim.control_period_s
        self.N = tcu_params.horizon
        self.clutch = model_for(plant_params)
        act, eng = plant_params.actuator, plant_params.engine
        self.stroke_m = act.stroke_m
        N = self.N
        # the members' per-step inputs, written in place here and read by every member
        # (the generated solver's C vector assembly reads them through bound pointers)
        self.inputs = inp = MpcInputs(N, NX, 2, 1)
        inp.du_hi[:] = [act.rate_max_m_s * self.dt_s,
                        tcu_params.scheduler.engine_torque_rate_nm_s * self.dt_s]
        np.negative(inp.du_hi, out=inp.du_lo)
        self.du_hi, self.du_lo = inp.du_hi, inp.du_lo
        self._curve_w = np.asarray(eng.curve_speed_rad_s)
        self._curve_max = np.asarray(eng.curve_max_torque_nm)
        self._curve_min = np.asarray(eng.curve_drag_torque_nm)
        self.idle_lo = eng.idle_speed_rad_s + tcu_params.idle.margin_rad_s
        w_scale = tcu_params.model.speed_scale_rad_s
        x_scale = np.array([w_scale, w_scale, act.stroke_m, max(self._curve_max.max(), 1.0)])
        u_scale = x_scale[2:].copy()
        self.x_scale, self.u_scale = x_scale, u_scale
        self._d_scale = np.concatenate([x_scale, u_scale, x_scale])   # of discretise
        idle = tcu_params.idle
        s = OsqpSettings(eps_abs=tcu_params.osqp.eps_abs, eps_rel=tcu_params.osqp.eps_rel,
                         max_iter=tcu_params.osqp.max_iter, polishing=tcu_params.osqp.polishing,
                         rho=tcu_params.osqp.rho,
                         adaptive_rho_interval=tcu_params.osqp.adaptive_rho_interval,
                         check_termination=tcu_params.osqp.check_termination,
                         backend=tcu_params.osqp.backend)
        self.members: dict[str, LinearMpc] = {}
        self._cache: dict[str, tuple] = {}
        # per-step work that does not depend on the state: per-gear constants, buffers
        self._const_cache: dict[int, DrivelineConstants] = {}
        self._load_cache: dict[int, tuple] = {}
        self._ker_cache: dict[int, np.ndarray] = {}
        self._pad = np.empty(0)
        self._stage = np.arange(N, dtype=float)            # x of the y* interpolation
        self._knots = np.array([0, N // 2, N - 1], dtype=float)
        self._x_ref = inp.x_ref                            # (N, 4)
        self._u_ref = inp.u_ref                            # (N, 2)
        self._u_lo = inp.u_lo                              # column 0: stroke >= 0
        self._u_lo[:, 0] = 0.0
        self._u_hi = inp.u_hi
        self._u_hi[:, 0] = self.stroke_m
        self._soft_lo = inp.soft_lo
        self._soft_lo[...] = self.idle_lo
        self._soft_hi = inp.soft_hi
        self._soft_hi[...] = np.inf
        const = driveline_constants(plant_params, 1, self.dt_s)
        for name in MEMBERS:
            tune = getattr(tcu_params.phases, name)
            Q, PN, R, S = _weights(tune)
            op = self._nominal_op(MEMBER_PHASE[name])
            Ac, Bc, ec = continuous_model(const, op)
            A, B, G = discretise(Ac, Bc, self.dt_s)
            e = G @ ec
            self.members[name] = LinearMpc(
                A, B, e, self.N, Q, PN, R, S, soft_idx=[0],
                rho1=[idle.linear_weight_per_rad_s], rho2=[1.0 / idle.quadratic_tol_rad_s ** 2],
                x_scale=x_scale, u_scale=u_scale, settings=s, W2=_jerk_weight(tune, self.dt_s),
                inputs=inp)
        self.reset()

    # ------------------------------------------------------------------ helpers
    def _nominal_op(self, phase: str) -> OperatingPoint:
        return OperatingPoint(phase=phase, torque_nm=0.0, dtorque_dy_nm_m=0.0,
                              dtorque_dslip_nm_s=0.0, y_m=0.0, slip_rad_s=0.0, load_nm=0.0,
                              dload_domega_nm_s=0.0, omega_c_rad_s=0.0)

    def reset(self) -> None:
        for m in getattr(self, "members", {}).values():
            m.reset_warm_start()
        self.u_prev: np.ndarray | None = None
        self.member: str | None = None
        self._plan_u: np.ndarray | None = None
        self.n_fallback = 0
        self.step_times_s: list[float] = []
        self.iters: list[int] = []

    def model_temps(self, temps):
        """(cushion, facing) temperatures the model uses under ``temperature_model``."""
        m = self.tp.model
        if self.temperature_model == "ambient":
            return m.ambient_temp_k, m.ambient_temp_k
        if self.temperature_model == "conservative":
            return m.conservative_cushion_temp_k, m.conservative_facing_temp_k
        return temps.cushion_temp_k, temps.facing_temp_k

    def constants(self, gear: int) -> DrivelineConstants:
        """:func:`driveline_constants` of ``gear`` (cached: plant parameters are fixed)."""
        c = self._const_cache.get(gear)
        if c is None:
            c = self._const_cache[gear] = driveline_constants(self.pp, gear, self.dt_s)
        return c

    def _load_torques(self, omega_clutch_rad_s: np.ndarray, gear: int) -> np.ndarray:
        """``road_load_nm(omega, gear, pp, grade)[0]`` for an array (the same operations,
        without the slope that the caller does not use)."""
        k = self._load_cache.get(gear)
        if k is None:
            k = self._load_cache[gear] = (self.pp.gear_ratio(gear), self.pp.vehicle.tyre_radius_m)
        i, r = k
        if i <= 0.0:
            return road_load_nm(omega_clutch_rad_s, gear, self.pp, self.grade_rad)[0]
        return road_load_force_n(omega_clutch_rad_s * r / i, self.pp.vehicle, self.grade_rad) * (r / i)

    def _smoothed_rate(self, w_ref: np.ndarray, dt: float, w: int) -> np.ndarray:
        """``diff(w_ref) / dt`` smoothed by a ``w``-step moving average, the last value
        held beyond the horizon (``np.convolve`` of the padded rates with ``ones(w) / w``)."""
        d = (w_ref[1:] - w_ref[:-1]) / dt          # np.diff
        if w <= 1:
            return d
        ker = self._ker_cache.get(w)
        if ker is None:
            ker = self._ker_cache[w] = np.ones(w) / w
        n = d.shape[0]
        pad = self._pad
        if pad.shape[0] != n + w - 1:
            pad = self._pad = np.empty(n + w - 1)
        pad[:n] = d
        pad[n:] = d[-1]
        return np.convolve(pad, ker, "valid")

    def torque_limits(self, omega_engine_rad_s):
        """Drag and full-load engine torque at the given speed(s) [N m]."""
        w = np.asarray(omega_engine_rad_s, float)
        return (np.interp(w, self._curve_w, self._curve_min),
                np.interp(w, self._curve_w, self._curve_max))

    def _relinearise(self, member: str, const, op, x_op, u_op) -> None:
        """New affine model of ``member`` at ``op``.

        The matrices (discretisation and OSQP refactorisation) are renewed only if an
        entry of ``[A_c B_c]`` moved by more than ``model.relinearise_rel_tol`` of its
        size since the member's last renewal; otherwise only the affine term changes,
        corrected so that the kept matrices agree with the new model at the operating
        point: ``e_c' = e_c + (A_c - A_c,kept) x_op + (B_c - B_c,kept) u_op``,
        ``e = G e_c'`` (``G`` from the kept discretisation)."""
        Ac, Bc, ec = continuous_model(const, op)
        mpc = self.members[member]
        c = self._cache.get(member)
        tol = self.tp.model.relinearise_rel_tol
        if c is not None and tol > 0.0:
            Ac0, Bc0, G0, tol0, limA, limB = c      # lim = tol |M_kept| + 1e-12
            if tol0 != tol:                         # tolerance changed at run time
                limA, limB = tol * np.abs(Ac0) + 1e-12, tol * np.abs(Bc0) + 1e-12
                self._cache[member] = (Ac0, Bc0, G0, tol, limA, limB)
            dA = Ac - Ac0
            if (np.abs(dA) <= limA).all():
                dB = Bc - Bc0
                if (np.abs(dB) <= limB).all():
                    mpc.set_affine(G0 @ (ec + dA @ x_op + dB @ u_op))
                    return
        if mpc.c_fill:    # the generated solver's C form of discretise (same operations)
            A, B, G = mpc.osqp.discretise(Ac, Bc, self.dt_s, self._d_scale)
        else:
            A, B, G = discretise(Ac, Bc, self.dt_s, self.x_scale, self.u_scale)
        self._cache[member] = (Ac, Bc, G, tol, tol * np.abs(Ac) + 1e-12, tol * np.abs(Bc) + 1e-12)
        mpc.set_model(A, B, G @ ec)

    # ------------------------------------------------------------------ step
    def step(self, member: str, x0, tg: StageTargets, temps) -> BankResult:
        """One control step of bank member ``member`` from measured state ``x0`` (4,)."""
        t0 = time.perf_counter()
        N, dt = self.N, self.dt_s
        pp, mp = self.pp, self.tp.model
        mpc = self.members[member]
        phase = MEMBER_PHASE[member]
        cs, cm = self.model_temps(temps)
        x0 = np.asarray(x0, float)
        we_ref = np.asarray(tg.omega_engine_ref_rad_s, float)
        wc_ref = np.asarray(tg.omega_clutch_ref_rad_s, float)
        const = self.constants(tg.gear)
        Je, Jd = const.engine_inertia_kg_m2, const.driveline_inertia_kg_m2
        # reference accelerations, smoothed over a short window (computed where used:
        # the locked model needs neither, the open one only the engine's)
        w = mp.accel_window_steps
        load, dload = road_load_nm(float(x0[1]), tg.gear, pp, self.grade_rad)
        clutch = self.clutch
        y_kiss = clutch.lever * clutch.kiss(cs)
        if phase == PHASE_SLIP:
            # clutch torque the references need, per stage, and its bearing position
            loads = self._load_torques(wc_ref[1:], tg.gear)
            dwe = self._smoothed_rate(we_ref, dt, w)
            dwc = self._smoothed_rate(wc_ref, dt, w)
            tc_ref = np.maximum(Jd * dwc + loads, 0.0)
            slip_now = float(x0[0] - x0[1])
            # eq. (3) inverse at the first, middle and last stage, interpolated between
            # (the torque reference is smooth over 0.2 s)
            yk = [clutch.position_for_torque(float(tc_ref[k]), cs, cm,
                                             max(abs(float(we_ref[k + 1] - wc_ref[k + 1])),
                                                 mp.min_slip_rad_s))
                  for k in (0, N // 2, N - 1)]
            y_ref = np.interp(self._stage, self._knots, yk)
            te_ref = Je * dwe + tc_ref
            s_lin = slip_now if abs(slip_now) >= mp.min_slip_rad_s else math.copysign(
                mp.min_slip_rad_s, slip_now if slip_now != 0.0 else 1.0)
            y_op = float(y_ref[0])
            if x0[2] < y_kiss:
                # bearing still before the kiss point: the clutch transmits nothing, and
                # a line through (y*, T*) would predict a negative (driving) torque there
                T, ay, a_s = 0.0, 0.0, 0.0
            else:
                T, ay, a_s = clutch_linearisation(clutch, y_op, cs, cm, s_lin, mp.position_step_m)
            op = OperatingPoint(phase=phase, torque_nm=T, dtorque_dy_nm_m=ay,
                                dtorque_dslip_nm_s=a_s, y_m=y_op, slip_rad_s=s_lin,
                                load_nm=load, dload_domega_nm_s=dload,
                                omega_c_rad_s=float(x0[1]))
        else:
            y_t = tg.position_target_m if tg.position_target_m is not None else y_kiss
            y_ref = np.full(N, y_t)
            if phase == PHASE_LOCKED:
                te_t = (tg.engine_torque_target_nm if tg.engine_torque_target_nm is not None
                        else load)
                te_ref = np.full(N, te_t)
                op = OperatingPoint(phase=phase, torque_nm=0.0, dtorque_dy_nm_m=0.0,
                                    dtorque_dslip_nm_s=0.0, y_m=y_t, slip_rad_s=0.0,
                                    load_nm=load, dload_domega_nm_s=dload,
                                    omega_c_rad_s=float(x0[1]))
            else:   # open: disc follows the synchroniser, clutch torque ~ 0
                te_ref = Je * self._smoothed_rate(we_ref, dt, w)
                if tg.engine_torque_target_nm is not None:
                    te_ref = np.full(N, tg.engine_torque_target_nm)
                dw = tg.omega_clutch_target_rad_s - float(x0[1])
                j_in = pp.driveline.disc_inertia_kg_m2 + pp.driveline.gearbox_input_inertia_kg_m2
                rate = pp.driveline.sync_torque_nm / j_in
                tau = max(abs(dw) / rate, dt) if rate > 0.0 else dt
                const = DrivelineConstants(Je, Jd, const.actuator_tau_s, const.engine_tau_s, tau)
                # the clutch stays open while the synchroniser works: no clutch torque in
                # the model (a slope here would let the MPC brake the engine with it)
                op = OperatingPoint(phase=phase, torque_nm=0.0, dtorque_dy_nm_m=0.0,
                                    dtorque_dslip_nm_s=0.0, y_m=y_kiss, slip_rad_s=0.0,
                                    load_nm=0.0, dload_domega_nm_s=0.0,
                                    omega_c_rad_s=float(x0[1]),
                                    omega_c_target_rad_s=tg.omega_clutch_target_rad_s)
        self._relinearise(member, const, op, x0, np.array([y_ref[0], te_ref[0]]))
        # input bounds: stroke, engine torque curves at the reference engine speed
        # (stage 0 at the measured speed: the applied request is inside the curves now)
        w_lim = np.maximum(we_ref[:N], 0.0)
        w_lim[0] = max(float(x0[0]), 0.0)
        tlo, thi = self.torque_limits(w_lim)
        # preallocated (N, 4) / (N, 2) arrays, filled column by column (LinearMpc copies them)
        u_lo, u_hi, x_ref, u_ref = self._u_lo, self._u_hi, self._x_ref, self._u_ref
        u_lo[:, 1] = tlo
        u_hi[:, 1] = thi
        # = clip (NaN propagates alike), without np.clip's Python-level dispatch
        y_ref = np.minimum(np.maximum(y_ref, 0.0), self.stroke_m)
        te_ref = np.minimum(np.maximum(te_ref, tlo), thi)
        x_ref[:, 0] = we_ref[1:]
        x_ref[:, 1] = wc_ref[1:]
        x_ref[:, 2] = u_ref[:, 0] = y_ref
        x_ref[:, 3] = u_ref[:, 1] = te_ref
        u_prev = self.u_prev if self.u_prev is not None else np.array([x0[2], x0[3]])
        prev = self.members[self.member] if self.member is not None else None
        sol = mpc.solve(x0, x_ref, u_ref, u_prev, u_lo, u_hi, self.du_lo, self.du_hi,
                        soft_lo=self._soft_lo, soft_hi=self._soft_hi,
                        warm_from=prev if prev is not mpc else None)
        if sol.ok:
            u = sol.u0
            self._plan_u = sol.u_plan              # a fresh array of this solve
        else:
            self.n_fallback += 1
            up_clipped = np.minimum(np.maximum(u_prev, u_lo[0]), u_hi[0])
            if self._plan_u is not None and len(self._plan_u) > 1:
                self._plan_u = np.vstack([self._plan_u[1:], self._plan_u[-1:]])
                cand = self._plan_u[0]
            else:
                cand = up_clipped
            u = mpc.project_first_input(cand, up_clipped, u_lo, u_hi, self.du_lo, self.du_hi)
        self.u_prev = u.copy()
        self.member = member
        dt_step = time.perf_counter() - t0
        self.step_times_s.append(dt_step)
        self.iters.append(sol.iterations)
        return BankResult(u=u, member=member, ok=sol.ok, status=sol.status, iterations=sol.iterations)


# ====================================================================== controller
class MmpcController(Scheduled):
    """The mMPC TCU of docs/architecture.md: ``reset()``, ``step(meas, temps) -> TcuCommand``.

    Sequencing: the shared :class:`clutch_tcu.scheduler.ModeScheduler` (the baseline's
    modes and transitions; lock after ``scheduler.locked_hold_steps`` steps below
    ``scheduler.locked_slip_rad_s``): ``launch`` (members ``closing`` then ``lockup``) ->
    ``lockup`` (locked; bearing to the closed end in ``engaged.close_time_s``) ->
    ``engaged`` -> [``shift_open`` -> ``shift_sync`` -> ``shift_close``
    (``closing``/``lockup``) -> ``lockup`` -> ``engaged``].  Time is the time since the
    first step after :meth:`reset` (one load cycle).

    References over the horizon: :mod:`clutch_tcu.references` (engine knots, clutch
    smoothstep meeting the engine speed at ``launch.lock_s``; the re-engagement slip ramp
    of ``upshift.reengage_s``); engaged phase: hold / ramp the lock-up speed at
    ``engaged.accel_rad_s2`` up to ``engaged.max_speed_rad_s``.

    Options: ``temperature_model`` (``'estimate'``, ``'ambient'``, ``'conservative'``,
    see :class:`MpcBank`; switchable at run time with :meth:`set_temperature_model`);
    :meth:`safe_command` (clutch open, engine held at idle) for a dead observer/TCU
    fault.  Per-step timing: :attr:`step_times_s` (linearise + update + solve +
    overhead, wall clock), :attr:`step_cpu_times_s` (the same, thread CPU time) and
    :attr:`last_step_time_s`; :attr:`last_reference` = (engine, clutch)
    speed references at the end of the current control period [rad/s].
    """

    name = "mmpc"

    def __init__(self, scenario, plant_params, tcu_params: TcuParams, *,
                 temperature_model: str = "estimate"):
        self.scenario = scenario
        self.pp = plant_params
        self.tp = tcu_params
        self.bank = MpcBank(plant_params, self.tp, temperature_model=temperature_model,
                            grade_rad=scenario.road_grade_rad)
        self.dt_s = self.bank.dt_s
        self.N = self.tp.horizon
        self.clutch = self.bank.clutch
        self._k = np.arange(self.N + 1) * self.dt_s
        self._ramp_lead = (None, 0.0)       # (key, _ramp(accel_lead_s, accel)) cache
        self.sched = ModeScheduler(scenario, plant_params.gear_ratio, self.tp.scheduler.locked_slip_rad_s,
                                   self.tp.scheduler.locked_hold_steps)
        self.reset()

    # ------------------------------------------------------------------ public
    @property
    def temperature_model(self) -> str:
        return self.bank.temperature_model

    def set_temperature_model(self, name: str) -> None:
        """Switch the model temperatures (e.g. to ``'conservative'`` when the observer dies)."""
        if name not in ("estimate", "ambient", "conservative"):
            raise ValueError(f"temperature_model: unknown {name!r}")
        self.bank.temperature_model = name

    @property
    def step_times_s(self) -> list[float]:
        return self.bank.step_times_s

    @property
    def n_fallback(self) -> int:
        return self.bank.n_fallback

    def reset(self) -> None:
        self.bank.reset()
        self.sched.reset()
        self.drive_torque = 0.0
        self._we_prev = None
        self.last_step_time_s = 0.0
        self.last_result: BankResult | None = None
        self.last_reference = (math.nan, math.nan)
        #: per-step CPU time of this thread [s] (excludes time the OS gave to others)
        self.step_cpu_times_s: list[float] = []

    def safe_command(self, meas: TcuMeasurement) -> TcuCommand:
        """Clutch open, engine torque holding idle (no model, no temperature needed)."""
        eng = self.pp.engine
        w = meas.omega_engine_rad_s if math.isfinite(meas.omega_engine_rad_s) else eng.idle_speed_rad_s
        tlo, thi = self.bank.torque_limits(w)
        # first-order pull to idle: T = J_e (w_idle - w) / tau
        te = eng.inertia_kg_m2 * (eng.idle_speed_rad_s - w) / self.tp.scheduler.safe_idle_time_s
        te = float(min(max(te, tlo), thi))
        self.bank.u_prev = None         # the next MPC step starts from the measured state
        return TcuCommand(actuator_pos_cmd_m=0.0, engine_torque_cmd_nm=te,
                          gear_cmd=int(meas.gear), clutch_torque_est_nm=0.0, mode=Mode.SAFE)

    # ------------------------------------------------------------------ helpers
    def _j_tot(self, gear: int) -> float:
        c = self.bank.constants(gear)
        return c.engine_inertia_kg_m2 + c.driveline_inertia_kg_m2

    def _ramp(self, t_s, accel: float) -> np.ndarray:
        """``accel * int_0^t h(s / T_b) ds``: the scenario's engaged-phase speed ramp with
        a smooth onset (h = smoothstep, T_b = ``scheduler.accel_blend_s``), 0 for t < 0."""
        t = np.maximum(np.asarray(t_s, float), 0.0)
        tb = self.tp.scheduler.accel_blend_s
        blend = t < tb
        if not blend.any():                   # past the onset everywhere: one branch only
            return accel * (t - 0.5 * tb)
        u = np.minimum(t / tb, 1.0)
        if blend.all():
            return accel * (tb * (u ** 3 - 0.5 * u ** 4))
        return accel * np.where(blend, tb * (u ** 3 - 0.5 * u ** 4), t - 0.5 * tb)

    def _launch_refs(self, tau: float):
        """Scenario references (:mod:`clutch_tcu.references`) over the horizon, with the
        engaged-phase ramp added to *both* speeds from ``scheduler.accel_lead_s`` before
        the reference lock-up: the slip reference (and so the lock-up time and the
        zero slip acceleration at lock-up) is the scenario's, but the vehicle
        acceleration does not drop to zero at lock-up and step up again after it."""
        sc = self.scenario
        ts = tau + self._k
        we = engine_speed_reference_values(sc.engine_ref, ts)
        # = clutch_speed_reference_values(sc, ts), reusing the engine values
        t0, t1 = sc.launch.clutch_ref_start_s, sc.launch.lock_s
        wc = we * smoothstep_values((ts - t0) / (t1 - t0))
        g = self._ramp(ts - (sc.launch.lock_s - self.tp.scheduler.accel_lead_s),
                       sc.engaged.accel_rad_s2)
        return we + g, wc + g

    def _engaged_refs(self, tau: float):
        sc, s = self.scenario, self.sched
        dt_lock = tau - s.t_lock
        top = max(s.hold_speed, sc.engaged.max_speed_rad_s)
        if s.gear != sc.launch.gear:
            return np.full(self.N + 1, s.hold_speed)     # after the up-shift: hold
        lead = self.tp.scheduler.accel_lead_s
        accel = sc.engaged.accel_rad_s2
        key = (lead, accel, self.tp.scheduler.accel_blend_s)
        if self._ramp_lead[0] != key:               # constant offset, once per scenario
            self._ramp_lead = (key, self._ramp(lead, accel))
        g = self._ramp(dt_lock + self._k + lead, accel) - self._ramp_lead[1]
        return np.minimum(s.hold_speed + g, top)

    # ------------------------------------------------------------------ step
    def step(self, meas: TcuMeasurement, temps: ClutchTemps) -> TcuCommand:
        t_start = time.perf_counter()
        c_start = time.thread_time()
        isfinite = math.isfinite
        if not (isfinite(meas.t_s) and isfinite(meas.omega_engine_rad_s)
                and isfinite(meas.omega_clutch_rad_s) and isfinite(meas.actuator_pos_m)
                and isfinite(meas.engine_torque_nm) and isfinite(temps.facing_temp_k)
                and isfinite(temps.cushion_temp_k)):
            # a broken measurement or temperature: no model step, hold the clutch open
            cmd = self.safe_command(meas)
            self.last_step_time_s = time.perf_counter() - t_start
            return cmd
        sc, tp, s = self.scenario, self.tp, self.sched
        we, wc = meas.omega_engine_rad_s, meas.omega_clutch_rad_s
        slip = we - wc
        x0 = np.array([we, wc, meas.actuator_pos_m, meas.engine_torque_nm])
        cs, cm = self.bank.model_temps(temps)
        y_kiss = self.clutch.lever * self.clutch.kiss(cs)
        y_closed = y_kiss + self.clutch.lever * self.clutch.d_closed
        lock_slip = tp.scheduler.locked_slip_rad_s
        tau = s.step(meas, y_kiss)
        if s.entered(SHIFT_OPEN):
            self.drive_torque = road_load_nm(wc, sc.launch.gear, self.pp, sc.road_grade_rad)[0]
        mode = s.mode

        # ---- targets of the bank member ----
        N = self.N
        if mode == LAUNCH:
            we_ref, wc_ref = self._launch_refs(tau)
            member = "lockup" if (tau > sc.launch.clutch_ref_start_s
                                  and abs(slip) < tp.scheduler.lockup_slip_rad_s) else "closing"
            tg = StageTargets(we_ref, wc_ref, s.gear)
        elif mode in (LOCKUP, ENGAGED):
            ref = self._engaged_refs(tau)
            if mode == LOCKUP:
                ct = sc.engaged.close_time_s
                frac = 1.0 if ct <= 0.0 else min(1.0, (tau - s.t_lock) / ct)
                y_t = s.lock_y + (y_closed - s.lock_y) * frac
            else:
                y_t = y_closed
            dref = (ref[-1] - ref[0]) / (N * self.dt_s)
            ff = (road_load_nm(wc, s.gear, self.pp, sc.road_grade_rad)[0]
                  + self._j_tot(s.gear) * dref)
            member = "engaged"
            tg = StageTargets(ref, ref, s.gear, position_target_m=y_t,
                              engine_torque_target_nm=ff)
        elif mode == SHIFT_OPEN:
            member = "opening"
            ref = np.full(N + 1, we)
            # hand the torque over first, then open (else the unloaded engine flares)
            handed_over = abs(meas.engine_torque_nm) < tp.scheduler.handover_torque_nm
            y_t = 0.0 if handed_over else y_closed
            tg = StageTargets(ref, ref, sc.launch.gear, position_target_m=y_t,
                              engine_torque_target_nm=0.0)
        elif mode == SHIFT_SYNC:
            member = "sync"
            target = s.sync_speed_target(wc, meas.gear)
            # feasible references from the start of the synchronisation: the engine falls
            # at its closed-throttle (drag) rate, the disc moves at the synchroniser's rate
            t_rel = tau - s.t_mode + self._k
            we0, wc0 = s.sync0
            drag, _ = self.bank.torque_limits(we0)
            rate_e = float(drag) / self.pp.engine.inertia_kg_m2
            we_ref = np.maximum(target, we0 + rate_e * t_rel) if we0 > target else np.full(N + 1, target)
            dl = self.pp.driveline
            rate_c = dl.sync_torque_nm / (dl.disc_inertia_kg_m2 + dl.gearbox_input_inertia_kg_m2)
            wc_ref = (np.maximum(target, wc0 - rate_c * t_rel) if wc0 > target
                      else np.minimum(target, wc0 + rate_c * t_rel))
            tg = StageTargets(we_ref, wc_ref, 0,
                              position_target_m=tp.scheduler.sync_position_kiss_fraction * y_kiss,
                              omega_clutch_target_rad_s=target)
        else:  # shift_close: slip ramp on top of the disc speed
            # consistent references: engine torque restored along h, the clutch torque
            # is what the slip ramp needs, the disc speed integrates it:
            #   T_c = (T_e,d - J_e ds_ref/dt + J_e T_L / J_d) / (1 + J_e / J_d)
            t_rel = tau - s.t_mode + self._k
            ramp = [slip_ramp(s.slip0, float(t), sc.upshift.reengage_s) for t in t_rel]
            sr = np.array([r[0] for r in ramp])
            dsr = np.array([r[1] for r in ramp])
            h = np.minimum(1.0, t_rel / sc.upshift.reengage_s)
            load, _ = road_load_nm(wc, s.gear, self.pp, sc.road_grade_rad)
            c = self.bank.constants(s.gear)
            je, jd = c.engine_inertia_kg_m2, c.driveline_inertia_kg_m2
            tc = (h * self.drive_torque - je * dsr + je * load / jd) / (1.0 + je / jd)
            wc_ref = wc + np.concatenate([[0.0], np.cumsum((tc[:-1] - load) / jd * self.dt_s)])
            we_ref = wc_ref + sr
            member = "lockup" if abs(slip) < tp.scheduler.lockup_slip_rad_s else "closing"
            tg = StageTargets(we_ref, wc_ref, s.gear)

        res = self.bank.step(member, x0, tg, temps)
        self.last_result = res
        # references at the end of this control period (the time of the plant sample)
        self.last_reference = (float(tg.omega_engine_ref_rad_s[1]),
                               float(tg.omega_clutch_ref_rad_s[1]))
        # ---- clutch torque estimate ----
        if abs(slip) < lock_slip and self._we_prev is not None:
            est = meas.engine_torque_nm - self.pp.engine.inertia_kg_m2 * (we - self._we_prev) / self.dt_s
        else:
            cap = self.clutch.capacity(meas.actuator_pos_m, cs, cm, abs(slip))
            est = math.copysign(cap, slip) if slip != 0.0 else cap
        self._we_prev = we
        self.last_step_time_s = time.perf_counter() - t_start
        self.step_cpu_times_s.append(time.thread_time() - c_start)
        return TcuCommand(actuator_pos_cmd_m=float(res.u[0]), engine_torque_cmd_nm=float(res.u[1]),
                          gear_cmd=int(s.gear), clutch_torque_est_nm=float(est), mode=mode)


class MmpcAmbientController(MmpcController):
    """The mMPC with a temperature-blind model (ambient temperature): the comparator."""

    name = "mmpc_ambient"

    def __init__(self, scenario, plant_params, tcu_params: TcuParams):
        super().__init__(scenario, plant_params, tcu_params, temperature_model="ambient")
