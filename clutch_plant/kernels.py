"""The plant's formulas as plain-Python kernels: the one home of eq. (1)-(3) and the sub-step.

Equations: eq. (1)-(3) of the paper (:mod:`clutch_plant.clutch_model`, which documents them
and calls these functions), the implicit-midpoint driveline steps and the slip / lock-up
hybrid of :mod:`clutch_plant.plant` (documented there), the road load of
:func:`clutch_plant.plant.road_load_force_n`.

Every function here takes floats, tuples/lists or flat float arrays only, so that one source
runs two ways (:mod:`clutch_core.jit`): as plain Python (the reference, what
``kernel: python`` runs) and compiled by numba (``kernel: numba``).  The floating-point
order of every expression is the one the plant had before it moved here; the compiled form
equals the reference to round-off (``test/test_plant_kernels.py``: random states and the
whole launch1 closed loop).

Layouts (index constants below):

* ``cp`` clutch parameters ``C_*`` (:func:`clutch_params`); ``ts``, ``fs`` the f(theta) table;
* ``pp`` plant constants ``P_*`` (inertias, shaft, limits, road load), ``ratios`` by gear,
  ``cw``, ``cmax``, ``cdrag`` the engine torque curves;
* ``s`` the plant state ``S_*`` (speeds, twist, bearing, engine torque, gear logic flags as
  0.0 / 1.0, outputs of the last sub-step, energy accounts, the undo slots ``S_SAVE``).
"""

from __future__ import annotations

import math

from clutch_core.jit import jitable

# ------------------------------------------------------------------ clutch parameters (cp)
C_ALPHA, C_BETA, C_P0, C_MU_DELTA, C_V_STAR, C_FADE_ONSET, C_FADE_PER_K, C_MU_FLOOR = range(8)
C_N, C_AREA, C_RM, C_LEVER, C_KISS0, C_KISS_DRIFT, C_KISS_REF, C_D_CLOSED, C_F_CLOSED = range(8, 17)
C_C1, C_C2, C_C3, C_K_SOFT, C_SOFT_REF, C_SOFT_MIN = range(17, 23)
#: correction curves (diagnosis hooks, clutch_model docstring): a block of ``1 + 2 CORR_MAX_KNOTS``
#: floats each, ``[n, knots..., values...]``; n = 0 when the curve is nominal (all values 0), so
#: the nominal model evaluates exactly as without the hook
CORR_MAX_KNOTS = 8
_CORR_BLOCK = 1 + 2 * CORR_MAX_KNOTS
C_F_CORR, C_TOUCH_CORR, C_LOAD_CORR = 23, 23 + _CORR_BLOCK, 23 + 2 * _CORR_BLOCK
N_C = 23 + 3 * _CORR_BLOCK
N_C = 23

# ------------------------------------------------------------------ plant constants (pp)
(P_JE, P_J1, P_J2, P_K, P_C, P_R, P_T_SYNC, P_OPEN_CAP, P_STALL, P_STROKE, P_ACT_RATE,
 P_MG, P_KD, P_CRR, P_EPS, P_COS_GRADE, P_SIN_GRADE) = range(17)
N_P = 17

# ------------------------------------------------------------------ plant state (s)
(S_WE, S_WC, S_WW, S_THETA, S_Y, S_TE, S_GEAR, S_TARGET_GEAR, S_SYNCING, S_LOCKED, S_STALLED,
 S_TF, S_CAP, S_ACCEL, S_Q_W, S_ENGINE_WORK, S_CLUTCH_HEAT, S_SYNC_HEAT, S_ROAD_WORK,
 S_DAMPING_LOSS, S_SHIFT_LOSS) = range(21)
S_SAVE = 21            # 6 undo slots: theta, engine work, clutch heat, sync heat, road work, damping loss
N_S = 27


def _corr_block(knots, values) -> tuple:
    """``[n, knots (padded), values (padded)]`` of one correction curve; n = 0 when nominal."""
    knots, values = [float(v) for v in knots], [float(v) for v in values]
    if len(knots) > CORR_MAX_KNOTS or len(values) != len(knots):
        raise ValueError(f"a correction curve takes at most {CORR_MAX_KNOTS} knots, one value per knot "
                         f"(got {len(knots)} knots, {len(values)} values)")
    n = len(knots) if any(v != 0.0 for v in values) else 0
    pad = [0.0] * (CORR_MAX_KNOTS - len(knots))
    return (float(n), *knots, *pad, *values, *pad)


def clutch_params(params) -> tuple:
    """The ``cp`` tuple of ``params`` (:class:`clutch_plant.params.PlantParams`), floats in ``C_*`` order."""
    fr, cl, cu = params.friction, params.clutch, params.cushion
    return tuple(float(v) for v in (
        fr.alpha, fr.beta, fr.p0_pa, fr.mu_delta, fr.v_star_m_s, fr.fade_onset_k, fr.fade_per_k, fr.mu_floor,
        cl.n_pairs, cl.area_m2, cl.mean_radius_m, cl.lever_ratio, cl.touch_point_m + cl.touch_offset_m,
        cl.touch_drift_m_per_k, cl.touch_ref_temp_k, cu.closed_deflection_m, cu.closed_force_n,
        cu.shape_c1, cu.shape_c2, cu.shape_c3, cu.softening_per_k, cu.softening_ref_temp_k, cu.softening_min,
        *_corr_block(fr.f_corr_temp_k, fr.f_corr_value), *_corr_block(cl.touch_corr_temp_k, cl.touch_corr_m),
        *_corr_block(cu.load_corr_temp_k, cu.load_corr_value)))


# ------------------------------------------------------------------ tables
@jitable
def interp(xs, ys, x):
    """Piecewise-linear table ``ys(xs)`` at ``x``, end values held outside (bisect_right search)."""
    n = len(xs)
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if x < xs[mid]:
            hi = mid
        else:
            lo = mid + 1
    x0, x1 = xs[lo - 1], xs[lo]
    return ys[lo - 1] + (ys[lo] - ys[lo - 1]) * (x - x0) / (x1 - x0)


@jitable
def corr(cp, base, x):
    """Correction curve of the block at ``base`` (``C_*_CORR``) at ``x``: piecewise linear between
    its knots, end values held (the same rule as :func:`interp`); 0 when the block is nominal."""
    n = int(cp[base])
    if n == 0:
        return 0.0
    k0, v0 = base + 1, base + 1 + CORR_MAX_KNOTS
    if x <= cp[k0]:
        return cp[v0]
    if x >= cp[k0 + n - 1]:
        return cp[v0 + n - 1]
    i = 1
    while x >= cp[k0 + i]:
        i += 1
    x0, x1 = cp[k0 + i - 1], cp[k0 + i]
    return cp[v0 + i - 1] + (cp[v0 + i] - cp[v0 + i - 1]) * (x - x0) / (x1 - x0)


# ------------------------------------------------------------------ eq. (1)-(2)
@jitable
def f_theta(cp, ts, fs, temp_k):
    """f(theta_cm) of eq. (1): Figure 2 table (ends held) minus the optional linear fade."""
    f = interp(ts, fs, temp_k)
    if temp_k > cp[C_FADE_ONSET]:
        f -= cp[C_FADE_PER_K] * (temp_k - cp[C_FADE_ONSET])
    if cp[C_F_CORR] > 0.0:
        f += corr(cp, C_F_CORR, temp_k)
    return f


@jitable
def mu_inf(cp, ts, fs, pressure_pa, temp_k):
    """Eq. (1), bounded below by mu_floor."""
    mu = cp[C_ALPHA] + cp[C_BETA] * pressure_pa / cp[C_P0] + f_theta(cp, ts, fs, temp_k)
    return mu if mu > cp[C_MU_FLOOR] else cp[C_MU_FLOOR]


@jitable
def mu(cp, ts, fs, sliding_speed_m_s, pressure_pa, temp_k):
    """Eq. (2), bounded below by mu_floor."""
    v = abs(sliding_speed_m_s)
    m = (cp[C_ALPHA] + cp[C_BETA] * pressure_pa / cp[C_P0] + f_theta(cp, ts, fs, temp_k)
         + cp[C_MU_DELTA] * (math.tanh(v / cp[C_V_STAR]) - 1.0))
    return m if m > cp[C_MU_FLOOR] else cp[C_MU_FLOOR]


# ------------------------------------------------------------------ section 2.2
@jitable
def kiss(cp, cushion_temp_k):
    """Pressure-plate travel of the kiss point [m] (+ the kiss-point correction curve)."""
    k = cp[C_KISS0] + cp[C_KISS_DRIFT] * (cushion_temp_k - cp[C_KISS_REF])
    if cp[C_TOUCH_CORR] > 0.0:
        k += corr(cp, C_TOUCH_CORR, cushion_temp_k)
    return k


@jitable
def deflection(cp, y_m, cushion_temp_k):
    """delta_f in [0, delta_closed] [m]."""
    d = y_m / cp[C_LEVER] - kiss(cp, cushion_temp_k)
    if d <= 0.0:
        return 0.0
    return d if d < cp[C_D_CLOSED] else cp[C_D_CLOSED]


@jitable
def softening(cp, cushion_temp_k):
    """s(theta_cs) >= s_min, times (1 + the clamp-load correction curve)."""
    s = 1.0 - cp[C_K_SOFT] * (cushion_temp_k - cp[C_SOFT_REF])
    s = s if s > cp[C_SOFT_MIN] else cp[C_SOFT_MIN]
    if cp[C_LOAD_CORR] > 0.0:
        s *= 1.0 + corr(cp, C_LOAD_CORR, cushion_temp_k)
    return s


@jitable
def cushion_force(cp, deflection_m, cushion_temp_k):
    """F_fc(delta_f, theta_cs) = F_closed s(theta_cs) g(delta_f / delta_closed) [N]."""
    if deflection_m <= 0.0:
        return 0.0
    u = deflection_m / cp[C_D_CLOSED]
    if u > 1.0:
        u = 1.0
    return (cp[C_F_CLOSED] * softening(cp, cushion_temp_k) * u
            * (cp[C_C1] + u * (cp[C_C2] + u * cp[C_C3])))


@jitable
def force(cp, y_m, cushion_temp_k):
    """Clamp load F_fc(delta_f(x_pp(y, theta_cs), theta_cs), theta_cs) [N]."""
    return cushion_force(cp, deflection(cp, y_m, cushion_temp_k), cushion_temp_k)


# ------------------------------------------------------------------ eq. (3)
@jitable
def capacity(cp, ts, fs, y_m, cushion_temp_k, facing_temp_k, slip_rad_s):
    """Kinetic capacity T_fc of eq. (3) at ``slip_rad_s`` [N m]."""
    f = force(cp, y_m, cushion_temp_k)
    if f <= 0.0:
        return 0.0
    return cp[C_N] * mu(cp, ts, fs, cp[C_RM] * slip_rad_s, f / cp[C_AREA], facing_temp_k) * cp[C_RM] * f


@jitable
def static_capacity(cp, ts, fs, y_m, cushion_temp_k, facing_temp_k):
    """Static capacity: eq. (3) with mu_inf of eq. (1) [N m]."""
    f = force(cp, y_m, cushion_temp_k)
    if f <= 0.0:
        return 0.0
    return cp[C_N] * mu_inf(cp, ts, fs, f / cp[C_AREA], facing_temp_k) * cp[C_RM] * f


@jitable
def capacity_and_slope(cp, ts, fs, y_m, cushion_temp_k, facing_temp_k, slip_rad_s):
    """(T_cap, dT_cap/d|slip|): the slope is what the plant treats implicitly."""
    f = force(cp, y_m, cushion_temp_k)
    if f <= 0.0:
        return 0.0, 0.0
    x = cp[C_RM] * abs(slip_rad_s) / cp[C_V_STAR]
    th = math.tanh(x)
    m = (cp[C_ALPHA] + cp[C_BETA] * f / (cp[C_AREA] * cp[C_P0]) + f_theta(cp, ts, fs, facing_temp_k)
         + cp[C_MU_DELTA] * (th - 1.0))
    k = cp[C_N] * cp[C_RM] * f
    if m <= cp[C_MU_FLOOR]:
        return k * cp[C_MU_FLOOR], 0.0
    return k * m, k * cp[C_MU_DELTA] * (1.0 - th * th) * cp[C_RM] / cp[C_V_STAR]


@jitable
def position_for_torque(cp, ts, fs, torque_nm, cushion_temp_k, facing_temp_k, slip_rad_s):
    """Smallest y with capacity(y) = torque (clipped to [kiss point, closed])."""
    lever, n, rm = cp[C_LEVER], cp[C_N], cp[C_RM]
    y_kiss = lever * kiss(cp, cushion_temp_k)
    if torque_nm <= 0.0:
        return y_kiss
    # T = n R_m F (a + b F): quadratic in F for the mu of eq. (2) at this slip
    a = (cp[C_ALPHA] + f_theta(cp, ts, fs, facing_temp_k)
         + cp[C_MU_DELTA] * (math.tanh(rm * abs(slip_rad_s) / cp[C_V_STAR]) - 1.0))
    b = cp[C_BETA] / (cp[C_AREA] * cp[C_P0])
    c = torque_nm / (n * rm)
    if abs(b) < 1e-15:
        f = c / a if a > 0 else cp[C_F_CLOSED]
    else:
        disc = a * a + 4.0 * b * c
        f = (-a + math.sqrt(disc)) / (2.0 * b) if disc >= 0 else cp[C_F_CLOSED]
    s = softening(cp, cushion_temp_k)
    target = f / (cp[C_F_CLOSED] * s)
    if target >= 1.0:
        return y_kiss + lever * cp[C_D_CLOSED]
    # Newton on g(u) = target (g monotone, convex, g(0)=0, g(1)=1)
    c1, c2, c3 = cp[C_C1], cp[C_C2], cp[C_C3]
    u = target if target > 0 else 0.0
    for _ in range(8):
        g = u * (c1 + u * (c2 + u * c3)) - target
        dg = c1 + u * (2.0 * c2 + 3.0 * u * c3)
        du = g / dg
        u -= du
        if u < 0.0:
            u = 0.0
        if abs(du) < 1e-12:
            break
    return y_kiss + lever * cp[C_D_CLOSED] * u


# ------------------------------------------------------------------ road load
@jitable
def road_load(v_m_s, th, av, mg, kd, crr, cos_grade, sin_grade):
    """F = m g (c_rr tanh(v / eps) cos(grade) + sin(grade)) + rho c_dA v |v| / 2 [N], th = tanh(v / eps), av = |v|."""
    return mg * (crr * th * cos_grade + sin_grade) + kd * v_m_s * av


# ------------------------------------------------------------------ driveline steps
@jitable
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


@jitable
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


@jitable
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


# ------------------------------------------------------------------ the plant's sub-step
@jitable
def _save(s):
    s[S_SAVE] = s[S_THETA]
    s[S_SAVE + 1] = s[S_ENGINE_WORK]
    s[S_SAVE + 2] = s[S_CLUTCH_HEAT]
    s[S_SAVE + 3] = s[S_SYNC_HEAT]
    s[S_SAVE + 4] = s[S_ROAD_WORK]
    s[S_SAVE + 5] = s[S_DAMPING_LOSS]


@jitable
def _undo_last(s):
    s[S_THETA] = s[S_SAVE]
    s[S_ENGINE_WORK] = s[S_SAVE + 1]
    s[S_CLUTCH_HEAT] = s[S_SAVE + 2]
    s[S_SYNC_HEAT] = s[S_SAVE + 3]
    s[S_ROAD_WORK] = s[S_SAVE + 4]
    s[S_DAMPING_LOSS] = s[S_SAVE + 5]


@jitable
def _restore(s, we0, wc0, ww0):
    _undo_last(s)
    s[S_WE] = we0
    s[S_WC] = wc0
    s[S_WW] = ww0


@jitable
def _sync_torque(pp, ratios, s, wc, ww):
    """Synchronizer torque on the disc side, towards the target gear's speed i ww."""
    return pp[P_T_SYNC] if ratios[int(s[S_TARGET_GEAR])] * ww - wc > 0.0 else -pp[P_T_SYNC]


@jitable
def _gear_logic(pp, ratios, s, gear_req, cap_static):
    if gear_req == int(s[S_TARGET_GEAR]) or not 0 <= gear_req < len(ratios):
        return
    if cap_static >= pp[P_OPEN_CAP]:
        return                                   # cannot shift under load: wait
    s[S_TARGET_GEAR] = gear_req
    if s[S_GEAR] != 0.0 or s[S_SYNCING] != 0.0:
        # leave the gear: the drive-shaft spring unloads (its energy is lost)
        s[S_SHIFT_LOSS] += 0.5 * pp[P_K] * s[S_THETA] ** 2
        s[S_THETA] = 0.0
        s[S_GEAR] = 0.0
    s[S_SYNCING] = 1.0 if gear_req != 0 else 0.0


@jitable
def _locked(pp, ratios, s, te, tr, i, dt):
    """One speed omega = omega_e = omega_c; returns the transmitted clutch torque."""
    _save(s)
    w0, ww0 = s[S_WE], s[S_WW]
    syncing = s[S_SYNCING] != 0.0
    tsy = _sync_torque(pp, ratios, s, w0, ww0) if syncing else 0.0
    it = ratios[int(s[S_TARGET_GEAR])] if syncing else 0.0
    c = pp[P_C]
    tf, w1, ww1, xm = locked_step(te, tr, i, dt, pp[P_JE], pp[P_J1], pp[P_J2], pp[P_K], c,
                                  w0, ww0, s[S_THETA], tsy, it)
    s[S_THETA] += dt * xm
    s[S_DAMPING_LOSS] += c * xm * xm * dt
    wm = 0.5 * (w0 + w1)
    if syncing:
        s[S_SYNC_HEAT] += tsy * dt * (it * 0.5 * (ww0 + ww1) - wm)
    s[S_ENGINE_WORK] += te * dt * wm
    s[S_ROAD_WORK] += tr * dt * 0.5 * (ww0 + ww1)
    s[S_WE] = w1
    s[S_WC] = w1
    s[S_WW] = ww1
    return tf


@jitable
def _slipping(pp, cp, ts, fs, ratios, s, te, tr, i, dt, tcs, tcm, sgn):
    """Two speeds; friction torque implicit through its slope. Returns T_fc."""
    _save(s)
    we0, wc0, ww0 = s[S_WE], s[S_WC], s[S_WW]
    cap, slope = capacity_and_slope(cp, ts, fs, s[S_Y], tcs, tcm, we0 - wc0)
    s[S_CAP] = cap
    syncing = s[S_SYNCING] != 0.0
    tsy = _sync_torque(pp, ratios, s, wc0, ww0) if syncing else 0.0
    it = ratios[int(s[S_TARGET_GEAR])] if syncing else 0.0
    c = pp[P_C]
    tf, we1, wc1, ww1, xm = slip_step(te, tr, i, dt, pp[P_JE], pp[P_J1], pp[P_J2], pp[P_K], c,
                                      we0, wc0, ww0, s[S_THETA], sgn * cap, slope, tsy, it)
    s[S_THETA] += dt * xm
    s[S_DAMPING_LOSS] += c * xm * xm * dt
    wem, wcm = 0.5 * (we0 + we1), 0.5 * (wc0 + wc1)
    if syncing:
        s[S_SYNC_HEAT] += tsy * dt * (it * 0.5 * (ww0 + ww1) - wcm)
    s[S_ENGINE_WORK] += te * dt * wem
    s[S_CLUTCH_HEAT] += tf * dt * (wem - wcm)
    s[S_ROAD_WORK] += tr * dt * 0.5 * (ww0 + ww1)
    s[S_WE] = we1
    s[S_WC] = wc1
    s[S_WW] = ww1
    return tf


@jitable
def _sync_finish(pp, ratios, s, ww0, wc0):
    it = ratios[int(s[S_TARGET_GEAR])]
    rel0 = it * ww0 - wc0
    rel1 = it * s[S_WW] - s[S_WC]
    if rel0 == 0.0 or rel0 * rel1 <= 0.0:
        locked = s[S_LOCKED] != 0.0
        j1, j2 = pp[P_J1], pp[P_J2]
        jd = j1 + (pp[P_JE] if locked else 0.0)
        before = 0.5 * jd * s[S_WC] ** 2 + 0.5 * j2 * s[S_WW] ** 2
        ww = (jd * it * s[S_WC] + j2 * s[S_WW]) / (jd * it * it + j2)
        s[S_WW] = ww
        s[S_WC] = it * ww
        if locked:
            s[S_WE] = s[S_WC]
        after = 0.5 * jd * s[S_WC] ** 2 + 0.5 * j2 * s[S_WW] ** 2
        s[S_SYNC_HEAT] += before - after
        s[S_GEAR] = s[S_TARGET_GEAR]
        s[S_SYNCING] = 0.0
        s[S_THETA] = 0.0


@jitable
def advance(pp, cp, ts, fs, ratios, s, gear_req, tcs, tcm, dt):
    """The clutch / driveline part of one sub-step (bearing position and engine torque set)."""
    y = s[S_Y]
    if force(cp, y, tcs) > 0.0:
        cap_static = static_capacity(cp, ts, fs, y, tcs, tcm)
    else:
        cap_static = 0.0
    _gear_logic(pp, ratios, s, gear_req, cap_static)
    heat0 = s[S_CLUTCH_HEAT]
    te = s[S_TE]
    we0, wc0, ww0 = s[S_WE], s[S_WC], s[S_WW]
    r = pp[P_R]
    v = ww0 * r
    eps = pp[P_EPS]
    tr = road_load(v, math.tanh(v / eps), abs(v), pp[P_MG], pp[P_KD], pp[P_CRR],
                   pp[P_COS_GRADE], pp[P_SIN_GRADE]) * r
    i = ratios[int(s[S_GEAR])] if s[S_SYNCING] == 0.0 else 0.0

    if s[S_LOCKED] != 0.0:
        tf = _locked(pp, ratios, s, te, tr, i, dt)
        if abs(tf) <= cap_static:
            s[S_CAP] = cap_static
        else:
            # break-away: undo and slip in the direction of the needed torque
            _restore(s, we0, wc0, ww0)
            s[S_LOCKED] = 0.0
            tf = _slipping(pp, cp, ts, fs, ratios, s, te, tr, i, dt, tcs, tcm, 1.0 if tf > 0.0 else -1.0)
    else:
        s0 = we0 - wc0
        sgn = 1.0 if s0 > 0.0 else -1.0
        tf = _slipping(pp, cp, ts, fs, ratios, s, te, tr, i, dt, tcs, tcm, sgn)
        s1 = s[S_WE] - s[S_WC]
        if s0 != 0.0 and s1 * sgn <= 0.0:
            # slip crossed zero: merge the two speeds (momentum conserving) and try to lock
            _restore(s, we0, wc0, ww0)
            je, j1 = pp[P_JE], pp[P_J1]
            j = je + j1
            w = (je * we0 + j1 * wc0) / j
            s[S_CLUTCH_HEAT] += 0.5 * je * j1 / j * s0 * s0
            s[S_WE] = w
            s[S_WC] = w
            we0 = wc0 = w
            theta0 = s[S_THETA]
            tf = _locked(pp, ratios, s, te, tr, i, dt)
            if abs(tf) <= cap_static:
                s[S_LOCKED] = 1.0
                s[S_CAP] = cap_static
            else:
                s[S_WE], s[S_WC], s[S_WW], s[S_THETA] = we0, wc0, ww0, theta0
                _undo_last(s)
                tf = _slipping(pp, cp, ts, fs, ratios, s, te, tr, i, dt, tcs, tcm, 1.0 if tf > 0.0 else -1.0)
    if s[S_SYNCING] != 0.0:
        _sync_finish(pp, ratios, s, ww0, wc0)
    if s[S_STALLED] == 0.0 and s[S_WE] < pp[P_STALL]:
        s[S_STALLED] = 1.0
    s[S_TF] = tf
    s[S_ACCEL] = (s[S_WW] - ww0) / dt * r
    s[S_Q_W] = (s[S_CLUTCH_HEAT] - heat0) / dt


@jitable
def command_step(pp, cp, ts, fs, ratios, cw, cmax, cdrag, s, y_cmd, req, gear_req, tcs, tcm, dt,
                 a_act, a_eng):
    """One sub-step under a TCU command: actuator servo, engine lag, then :func:`advance`.

    ``a_act``, ``a_eng``: the servo's and the engine's first-order factors 1 - exp(-dt / tau).
    """
    # actuator: first-order position servo with rate and stroke limits
    stroke = pp[P_STROKE]
    y_cmd = 0.0 if y_cmd < 0.0 else (stroke if y_cmd > stroke else y_cmd)
    dy = (y_cmd - s[S_Y]) * a_act
    lim = pp[P_ACT_RATE] * dt
    dy = lim if dy > lim else (-lim if dy < -lim else dy)
    s[S_Y] += dy
    # engine: first-order lag towards the request, inside the torque limits
    if s[S_STALLED] != 0.0:
        s[S_TE] = 0.0
    else:
        we = s[S_WE]
        tmax = interp(cw, cmax, we)
        tmin = interp(cw, cdrag, we)
        req = tmin if req < tmin else (tmax if req > tmax else req)
        te = s[S_TE] + (req - s[S_TE]) * a_eng
        s[S_TE] = tmin if te < tmin else (tmax if te > tmax else te)
    advance(pp, cp, ts, fs, ratios, s, gear_req, tcs, tcm, dt)


def command_steps(pp, cp, ts, fs, ratios, cw, cmax, cdrag, s, y_cmd, req, gear_req, tcs, tcm, dt,
                  a_act, a_eng, n):
    """``n`` sub-steps of :func:`command_step` under one command (an entry point)."""
    for _ in range(n):
        command_step(pp, cp, ts, fs, ratios, cw, cmax, cdrag, s, y_cmd, req, gear_req, tcs, tcm, dt, a_act, a_eng)


@jitable
def replay_step(pp, cp, ts, fs, ratios, s, y_meas, te_meas, gear_req, tcs, tcm, dt, a_tob):
    """One sub-step driven by a measured bearing position (through the lag ``a_tob``) and engine torque."""
    s[S_Y] += (y_meas - s[S_Y]) * a_tob
    s[S_TE] = 0.0 if s[S_STALLED] != 0.0 else te_meas
    advance(pp, cp, ts, fs, ratios, s, gear_req, tcs, tcm, dt)


def replay_steps(pp, cp, ts, fs, ratios, s, y_meas, te_meas, gear_req, tcs, tcm, dt, a_tob):
    """:func:`replay_step` for each entry of the arrays ``y_meas``, ``te_meas`` (an entry point)."""
    for j in range(len(y_meas)):
        replay_step(pp, cp, ts, fs, ratios, s, y_meas[j], te_meas[j], gear_req, tcs, tcm, dt, a_tob)


def one_replay_step(pp, cp, ts, fs, ratios, s, y_meas, te_meas, gear_req, tcs, tcm, dt, a_tob):
    """:func:`replay_step` as an entry point."""
    replay_step(pp, cp, ts, fs, ratios, s, y_meas, te_meas, gear_req, tcs, tcm, dt, a_tob)


#: entry points the plant calls (compiled by :func:`clutch_core.jit.compiled` when selected)
ENTRIES = {"command_steps": command_steps, "replay_steps": replay_steps, "one_replay_step": one_replay_step}


# ------------------------------------------------------------------ lumped thermal step
@jitable
def lumped_step(m, u, w, t_amb, t, q):
    """Backward-Euler step of the 3-node network, factored: t <- M t + u q + w T_amb (in place).

    ``m``: the 3 x 3 matrix M row by row (9 entries); ``t``: the 3 node temperatures [K].
    """
    t0, t1, t2 = t[0], t[1], t[2]
    for r in range(3):
        t[r] = m[3 * r] * t0 + m[3 * r + 1] * t1 + m[3 * r + 2] * t2 + u[r] * q + w[r] * t_amb


def lumped_step_entry(m, u, w, t_amb, t, q):
    """:func:`lumped_step` as an entry point."""
    lumped_step(m, u, w, t_amb, t, q)
