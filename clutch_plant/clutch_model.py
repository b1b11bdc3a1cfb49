"""Clutch torque transmissibility model, eq. (1)-(3) of the paper, as pure functions.

Chain (paper section 2, symbols as in eq. (3))::

    y (throwout bearing)  --diaphragm lever-->  x_pp(y, theta_cs) = y / lever_ratio
    delta_f = clip(x_pp - x_kiss(theta_cs), 0, delta_closed)          (section 2.2)
    F_fc(delta_f, theta_cs) = F_closed s(theta_cs) g(delta_f / delta_closed)
    p = F_fc / A,  A = pi (R_e^2 - R_i^2)
    mu_inf(p, theta_cm) = alpha + beta p / p0 + f(theta_cm)                    eq. (1)
    mu(v_s, p, theta_cm) = mu_inf + mu_delta (tanh(v_s / v*) - 1)             eq. (2)
    v_s = R_m |omega_e - omega_c|
    T_fc = n mu R_m F_fc,  R_m = 2/3 (R_e^3 - R_i^3) / (R_e^2 - R_i^2)          eq. (3)

* ``f(theta_cm)``: piecewise-linear table of Figure 2 (``friction.f_table_*`` in
  ``config/plant.yaml``, where the points and their reasoning are documented).
  Outside the table the end values are held (explicit domain limits: below 100 degC
  the data sheet gives no data and the friction is taken as at 100 degC; above 350
  degC the facing is destroyed and the last value is held).  An optional extra linear
  fade ``fade_per_k * max(0, theta - fade_onset_k)`` (nominal 0) is the diagnosis hook.
  mu is bounded below by ``friction.mu_floor``.
* ``g(u) = c1 u + c2 u^2 + c3 u^3`` (progressive, g(0) = 0, g(1) = 1): *open* at
  ``delta_f = 0`` (cushion uncompressed), *closed* at ``delta_f = delta_closed``
  (fully compressed; further bearing travel does not move the plate, the clamp load is
  the diaphragm spring's).  ``s(theta) = max(s_min, 1 - k_soft (theta - theta_ref))``
  softens the load with temperature (Figure 4 trend).
* x_pp depends on theta_cs through the kiss point, which drifts with the thermal
  expansion of the cushion/plate stack: ``x_kiss = touch_point + offset + drift (theta_cs - theta_ref)``.
* Eq. (2) holds for strictly positive slip.  When locked, the clutch transmits the
  torque the driveline needs up to the *static* capacity, taken as eq. (3) with the
  plateau coefficient ``mu_inf`` of eq. (1) (the v_s -> inf limit of eq. (2), the
  largest value over v_s), so static >= kinetic capacity at the same clamp load; with
  lock-up only at a zero crossing of the slip (:mod:`clutch_plant.plant`) this keeps
  the lock/slip switching free of chattering.

Two forms of the same equations: :class:`ClutchModel` for floats (the plant's inner loop and
the controllers) and :class:`ClutchModelArray` for numpy arrays, where the diagnosis hooks
(:data:`ARRAY_OVERRIDES`: fade, softening, kiss-point offset/drift, mu_delta, v*, beta, ...)
may also be arrays, so many parameter sets are evaluated in one call (the diagnosis replay).

All functions take the plant parameters (:class:`clutch_plant.params.PlantParams`)
as last argument and plain floats (SI: m, K, rad/s, Pa, N, N m).  They are written
for the mMPC to call and differentiate (finite differences are smooth away from the
open/closed ends and the table knots).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

__all__ = [
    "ClutchModel", "model_for", "mean_radius_m", "facing_area_m2", "f_theta",
    "friction_coefficient", "static_friction_coefficient", "cushion_force_n",
    "cushion_deflection_m", "pressure_plate_position_m", "kiss_point_m",
    "clamp_force_n", "clutch_torque_capacity_nm", "static_torque_capacity_nm",
    "actuator_position_for_torque_m", "touch_point_actuator_m", "closed_actuator_m",
    "ARRAY_OVERRIDES", "ClutchModelArray",
]


class ClutchModel:
    """Eq. (1)-(3) with the parameters cached as floats (the plant's inner loop)."""

    def __init__(self, params):
        fr, cl, cu = params.friction, params.clutch, params.cushion
        self.params = params
        self.alpha = fr.alpha
        self.beta = fr.beta
        self.p0 = fr.p0_pa
        self.mu_delta = fr.mu_delta
        self.v_star = fr.v_star_m_s
        self.table_t = tuple(fr.f_table_temp_k)
        self.table_f = tuple(fr.f_table_value)
        self.fade_onset = fr.fade_onset_k
        self.fade_per_k = fr.fade_per_k
        self.mu_floor = fr.mu_floor
        self.n = float(cl.n_pairs)
        self.area = cl.area_m2
        self.rm = cl.mean_radius_m
        self.lever = cl.lever_ratio
        self.kiss0 = cl.touch_point_m + cl.touch_offset_m
        self.kiss_drift = cl.touch_drift_m_per_k
        self.kiss_ref = cl.touch_ref_temp_k
        self.d_closed = cu.closed_deflection_m
        self.f_closed = cu.closed_force_n
        self.c1, self.c2, self.c3 = cu.shape_c1, cu.shape_c2, cu.shape_c3
        self.k_soft = cu.softening_per_k
        self.soft_ref = cu.softening_ref_temp_k
        self.soft_min = cu.softening_min

    # --- eq. (1)-(2) ----------------------------------------------------------------
    def f_theta(self, temp_k: float) -> float:
        ts, fs = self.table_t, self.table_f
        if temp_k <= ts[0]:
            f = fs[0]
        elif temp_k >= ts[-1]:
            f = fs[-1]
        else:
            i = bisect.bisect_right(ts, temp_k)
            t0, t1 = ts[i - 1], ts[i]
            f = fs[i - 1] + (fs[i] - fs[i - 1]) * (temp_k - t0) / (t1 - t0)
        if temp_k > self.fade_onset:
            f -= self.fade_per_k * (temp_k - self.fade_onset)
        return f

    def mu_inf(self, pressure_pa: float, temp_k: float) -> float:
        mu = self.alpha + self.beta * pressure_pa / self.p0 + self.f_theta(temp_k)
        return mu if mu > self.mu_floor else self.mu_floor

    def mu(self, sliding_speed_m_s: float, pressure_pa: float, temp_k: float) -> float:
        v = abs(sliding_speed_m_s)
        mu = (self.alpha + self.beta * pressure_pa / self.p0 + self.f_theta(temp_k)
              + self.mu_delta * (math.tanh(v / self.v_star) - 1.0))
        return mu if mu > self.mu_floor else self.mu_floor

    # --- section 2.2: lever, kiss point, cushion ----------------------------------------
    def x_pp(self, y_m: float) -> float:
        return y_m / self.lever

    def kiss(self, cushion_temp_k: float) -> float:
        return self.kiss0 + self.kiss_drift * (cushion_temp_k - self.kiss_ref)

    def deflection(self, y_m: float, cushion_temp_k: float) -> float:
        d = y_m / self.lever - self.kiss(cushion_temp_k)
        if d <= 0.0:
            return 0.0
        return d if d < self.d_closed else self.d_closed

    def softening(self, cushion_temp_k: float) -> float:
        s = 1.0 - self.k_soft * (cushion_temp_k - self.soft_ref)
        return s if s > self.soft_min else self.soft_min

    def cushion_force(self, deflection_m: float, cushion_temp_k: float) -> float:
        if deflection_m <= 0.0:
            return 0.0
        u = deflection_m / self.d_closed
        if u > 1.0:
            u = 1.0
        return self.f_closed * self.softening(cushion_temp_k) * u * (self.c1 + u * (self.c2 + u * self.c3))

    def force(self, y_m: float, cushion_temp_k: float) -> float:
        return self.cushion_force(self.deflection(y_m, cushion_temp_k), cushion_temp_k)

    # --- eq. (3) ------------------------------------------------------------------
    def capacity(self, y_m: float, cushion_temp_k: float, facing_temp_k: float, slip_rad_s: float) -> float:
        f = self.force(y_m, cushion_temp_k)
        if f <= 0.0:
            return 0.0
        return self.n * self.mu(self.rm * slip_rad_s, f / self.area, facing_temp_k) * self.rm * f

    def static_capacity(self, y_m: float, cushion_temp_k: float, facing_temp_k: float) -> float:
        f = self.force(y_m, cushion_temp_k)
        if f <= 0.0:
            return 0.0
        return self.n * self.mu_inf(f / self.area, facing_temp_k) * self.rm * f

    def capacity_and_slope(self, y_m, cushion_temp_k, facing_temp_k, slip_rad_s):
        """(T_cap, dT_cap/d|slip|): the slope is what the plant treats implicitly."""
        f = self.force(y_m, cushion_temp_k)
        if f <= 0.0:
            return 0.0, 0.0
        x = self.rm * abs(slip_rad_s) / self.v_star
        th = math.tanh(x)
        mu = (self.alpha + self.beta * f / (self.area * self.p0) + self.f_theta(facing_temp_k)
              + self.mu_delta * (th - 1.0))
        k = self.n * self.rm * f
        if mu <= self.mu_floor:
            return k * self.mu_floor, 0.0
        return k * mu, k * self.mu_delta * (1.0 - th * th) * self.rm / self.v_star

    # --- inverse: bearing position for a wanted torque --------------------------------
    def position_for_torque(self, torque_nm: float, cushion_temp_k: float, facing_temp_k: float,
                            slip_rad_s: float) -> float:
        """Smallest y with capacity(y) = torque (clipped to [kiss point, closed])."""
        y_kiss = self.lever * self.kiss(cushion_temp_k)
        if torque_nm <= 0.0:
            return y_kiss
        # T = n R_m F (a + b F): quadratic in F for the mu of eq. (2) at this slip
        a = (self.alpha + self.f_theta(facing_temp_k)
             + self.mu_delta * (math.tanh(self.rm * abs(slip_rad_s) / self.v_star) - 1.0))
        b = self.beta / (self.area * self.p0)
        c = torque_nm / (self.n * self.rm)
        if abs(b) < 1e-15:
            force = c / a if a > 0 else self.f_closed
        else:
            disc = a * a + 4.0 * b * c
            force = (-a + math.sqrt(disc)) / (2.0 * b) if disc >= 0 else self.f_closed
        s = self.softening(cushion_temp_k)
        target = force / (self.f_closed * s)
        if target >= 1.0:
            return y_kiss + self.lever * self.d_closed
        # Newton on g(u) = target (g monotone, convex, g(0)=0, g(1)=1)
        c1, c2, c3 = self.c1, self.c2, self.c3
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
        return y_kiss + self.lever * self.d_closed * u


_CACHE: dict[int, ClutchModel] = {}


def model_for(params) -> ClutchModel:
    """The cached :class:`ClutchModel` of ``params`` (keyed by identity)."""
    m = _CACHE.get(id(params))
    if m is None or m.params is not params:
        if len(_CACHE) > 64:
            _CACHE.clear()
        m = ClutchModel(params)
        _CACHE[id(params)] = m
    return m


def mean_radius_m(params) -> float:
    """R_m = 2/3 (R_e^3 - R_i^3)/(R_e^2 - R_i^2) [m], uniform pressure (eq. (3))."""
    return params.clutch.mean_radius_m


def facing_area_m2(params) -> float:
    """Facing area of one contact pair pi (R_e^2 - R_i^2) [m^2]."""
    return params.clutch.area_m2


def f_theta(facing_temp_k: float, params) -> float:
    """f(theta_cm) of eq. (1): Figure 2 table (+ optional fade) [-]."""
    return model_for(params).f_theta(facing_temp_k)


def friction_coefficient(sliding_speed_m_s: float, pressure_pa: float, facing_temp_k: float, params) -> float:
    """mu(v_s, p, theta_cm), eq. (1)-(2) [-]; v_s = R_m |omega_e - omega_c| in m/s."""
    return model_for(params).mu(sliding_speed_m_s, pressure_pa, facing_temp_k)


def static_friction_coefficient(pressure_pa: float, facing_temp_k: float, params) -> float:
    """mu_inf(p, theta_cm) of eq. (1), used as the static (locked) coefficient [-]."""
    return model_for(params).mu_inf(pressure_pa, facing_temp_k)


def pressure_plate_position_m(y_m: float, cushion_temp_k: float, params) -> float:
    """x_pp(y, theta_cs) [m] from the open end: bearing travel through the diaphragm lever,
    stopped by the fully compressed cushion (closed clutch)."""
    m = model_for(params)
    return min(y_m / m.lever, m.kiss(cushion_temp_k) + m.d_closed)


def kiss_point_m(cushion_temp_k: float, params) -> float:
    """Pressure-plate travel at which the cushion starts to be compressed [m]."""
    return model_for(params).kiss(cushion_temp_k)


def cushion_deflection_m(y_m: float, cushion_temp_k: float, params) -> float:
    """delta_f(x_pp(y, theta_cs), theta_cs) in [0, delta_closed] [m]."""
    return model_for(params).deflection(y_m, cushion_temp_k)


def cushion_force_n(deflection_m: float, cushion_temp_k: float, params) -> float:
    """F_fc(delta_f, theta_cs) [N]: 0 when open, F_closed s(theta_cs) when closed."""
    return model_for(params).cushion_force(deflection_m, cushion_temp_k)


def clamp_force_n(y_m: float, cushion_temp_k: float, params) -> float:
    """F_fc(delta_f(x_pp(y, theta_cs), theta_cs), theta_cs) [N]."""
    return model_for(params).force(y_m, cushion_temp_k)


def clutch_torque_capacity_nm(y_m: float, cushion_temp_k: float, facing_temp_k: float,
                              slip_rad_s: float, params) -> float:
    """T_fc of eq. (3) [N m] (>= 0): the torque transmitted while slipping at ``slip_rad_s``."""
    return model_for(params).capacity(y_m, cushion_temp_k, facing_temp_k, slip_rad_s)


def static_torque_capacity_nm(y_m: float, cushion_temp_k: float, facing_temp_k: float, params) -> float:
    """Largest torque a locked clutch holds [N m]: eq. (3) with mu_inf of eq. (1)."""
    return model_for(params).static_capacity(y_m, cushion_temp_k, facing_temp_k)


def actuator_position_for_torque_m(torque_nm: float, cushion_temp_k: float, facing_temp_k: float,
                                   slip_rad_s: float, params) -> float:
    """Inverse of :func:`clutch_torque_capacity_nm` in y [m], clipped to [kiss, closed]."""
    return model_for(params).position_for_torque(torque_nm, cushion_temp_k, facing_temp_k, slip_rad_s)


def touch_point_actuator_m(cushion_temp_k: float, params) -> float:
    """Bearing position of the kiss point [m]."""
    m = model_for(params)
    return m.lever * m.kiss(cushion_temp_k)


def closed_actuator_m(cushion_temp_k: float, params) -> float:
    """Bearing position at which the clutch is closed (cushion fully compressed) [m]."""
    m = model_for(params)
    return m.lever * (m.kiss(cushion_temp_k) + m.d_closed)


# ---------------------------------------------------------------------- array form
#: parameters the array form may take as arrays, one entry per parameter set (the diagnosis
#: fits many parameter sets at once): field name -> section of ``PlantParams``
ARRAY_OVERRIDES = {
    "alpha": "friction", "beta": "friction", "p0_pa": "friction", "mu_delta": "friction",
    "v_star_m_s": "friction", "fade_onset_k": "friction", "fade_per_k": "friction", "mu_floor": "friction",
    "touch_offset_m": "clutch", "touch_drift_m_per_k": "clutch",
    "closed_force_n": "cushion", "softening_per_k": "cushion",
}


class ClutchModelArray:
    """Eq. (1)-(3) for numpy arrays: the array form of :class:`ClutchModel`.

    ``overrides`` maps names of :data:`ARRAY_OVERRIDES` to arrays (one entry per parameter
    set, shape (B,) or broadcastable); every other parameter is the float of ``params``.
    States (positions [m], temperatures [K], slip [rad/s]) are arrays broadcastable against
    the parameters.  Same equations, clipping and floating-point order as the scalar form
    (``test_plant_clutch_model.py`` checks them against each other); ``prep`` / ``fast`` split
    :meth:`capacity_slope_static` into the terms that are constant over a control period and
    the per-sub-step rest (the diagnosis replay's inner loop).
    """

    def __init__(self, params, overrides: dict | None = None):
        ov = dict(overrides or {})
        unknown = sorted(set(ov) - set(ARRAY_OVERRIDES))
        if unknown:
            raise TypeError(f"cannot override {unknown[0]!r} in the array form "
                            f"(allowed: {', '.join(sorted(ARRAY_OVERRIDES))})")

        def g(name):
            if name in ov:
                return np.asarray(ov[name], float)
            return float(getattr(getattr(params, ARRAY_OVERRIDES[name]), name))

        fr, cl, cu = params.friction, params.clutch, params.cushion
        self.params = params
        self.alpha = g("alpha")
        self.beta = g("beta")
        self.p0 = g("p0_pa")
        self.mu_delta = g("mu_delta")
        self.v_star = g("v_star_m_s")
        self.table_t = np.asarray(fr.f_table_temp_k, float)
        self.table_f = np.asarray(fr.f_table_value, float)
        self.fade_onset = g("fade_onset_k")
        self.fade_per_k = g("fade_per_k")
        self.mu_floor = g("mu_floor")
        self.n = float(cl.n_pairs)
        self.area = cl.area_m2
        self.rm = cl.mean_radius_m
        self.lever = cl.lever_ratio
        self.kiss0 = cl.touch_point_m + g("touch_offset_m")
        self.kiss_drift = g("touch_drift_m_per_k")
        self.kiss_ref = cl.touch_ref_temp_k
        self.d_closed = cu.closed_deflection_m
        self.f_closed = g("closed_force_n")
        self.c1, self.c2, self.c3 = cu.shape_c1, cu.shape_c2, cu.shape_c3
        self.k_soft = g("softening_per_k")
        self.soft_ref = cu.softening_ref_temp_k
        self.soft_min = cu.softening_min

    # --- eq. (1)-(2) ----------------------------------------------------------------
    def f_theta(self, temp_k):
        f = np.interp(temp_k, self.table_t, self.table_f)
        return f - self.fade_per_k * np.maximum(temp_k - self.fade_onset, 0.0)

    def mu_inf(self, pressure_pa, temp_k):
        return np.maximum(self.alpha + self.beta * pressure_pa / self.p0 + self.f_theta(temp_k), self.mu_floor)

    def mu(self, sliding_speed_m_s, pressure_pa, temp_k):
        v = np.abs(sliding_speed_m_s)
        mu = (self.alpha + self.beta * pressure_pa / self.p0 + self.f_theta(temp_k)
              + self.mu_delta * (np.tanh(v / self.v_star) - 1.0))
        return np.maximum(mu, self.mu_floor)

    # --- section 2.2: lever, kiss point, cushion ----------------------------------------
    def kiss(self, cushion_temp_k):
        return self.kiss0 + self.kiss_drift * (cushion_temp_k - self.kiss_ref)

    def deflection(self, y_m, cushion_temp_k):
        return np.clip(y_m / self.lever - self.kiss(cushion_temp_k), 0.0, self.d_closed)

    def softening(self, cushion_temp_k):
        return np.maximum(1.0 - self.k_soft * (cushion_temp_k - self.soft_ref), self.soft_min)

    def cushion_force(self, deflection_m, cushion_temp_k):
        u = np.clip(deflection_m / self.d_closed, 0.0, 1.0)
        return self.f_closed * self.softening(cushion_temp_k) * u * (self.c1 + u * (self.c2 + u * self.c3))

    def force(self, y_m, cushion_temp_k):
        return self.cushion_force(self.deflection(y_m, cushion_temp_k), cushion_temp_k)

    # --- eq. (3) ------------------------------------------------------------------
    def capacity(self, y_m, cushion_temp_k, facing_temp_k, slip_rad_s):
        f = self.force(y_m, cushion_temp_k)
        return np.where(f > 0.0, self.n * self.mu(self.rm * slip_rad_s, f / self.area, facing_temp_k) * self.rm * f,
                        0.0)

    def static_capacity(self, y_m, cushion_temp_k, facing_temp_k):
        f = self.force(y_m, cushion_temp_k)
        return np.where(f > 0.0, self.n * self.mu_inf(f / self.area, facing_temp_k) * self.rm * f, 0.0)

    def capacity_and_slope(self, y_m, cushion_temp_k, facing_temp_k, slip_rad_s):
        """(T_cap, dT_cap/d|slip|), as :meth:`ClutchModel.capacity_and_slope`."""
        cap, slope, _ = self.capacity_slope_static(y_m, cushion_temp_k, facing_temp_k, slip_rad_s)
        return cap, slope

    def capacity_slope_static(self, y_m, cushion_temp_k, facing_temp_k, slip_rad_s):
        """(kinetic capacity T_fc(|slip|) [N m], dT_fc/d|slip| [N m s/rad], static capacity [N m])."""
        return self.fast(y_m, self.prep(cushion_temp_k, facing_temp_k), np.abs(slip_rad_s))

    def prep(self, cushion_temp_k, facing_temp_k):
        """Temperature terms, constant over a control period: (kiss point, F_closed s(theta_cs), alpha + f)."""
        return (self.kiss(cushion_temp_k), self.f_closed * self.softening(cushion_temp_k),
                self.alpha + self.f_theta(facing_temp_k))

    def fast(self, y_m, prep, abs_slip_rad_s):
        """:meth:`capacity_slope_static` with the period terms of :meth:`prep` precomputed."""
        kiss, soft, base = prep
        d = np.clip(y_m / self.lever - kiss, 0.0, self.d_closed)
        u = d / self.d_closed
        f = soft * u * (self.c1 + u * (self.c2 + u * self.c3))
        th = np.tanh(self.rm / self.v_star * abs_slip_rad_s)
        mu_s = base + self.beta / (self.area * self.p0) * f
        mu = mu_s + self.mu_delta * (th - 1.0)
        k = self.n * self.rm * f
        cap = k * np.maximum(mu, self.mu_floor)
        slope = np.where(mu <= self.mu_floor, 0.0, k * self.mu_delta * self.rm / self.v_star * (1.0 - th * th))
        stat = k * np.maximum(mu_s, self.mu_floor)
        return cap, slope, stat
