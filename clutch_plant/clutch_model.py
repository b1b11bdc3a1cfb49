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
* Correction curves (diagnosis hooks, nominal zero = none): piecewise-linear tables over
  temperature, end values held (like the Figure 2 table), ``c(theta) = interp(theta, knots,
  values)``: ``friction.f_corr_*`` is added to f(theta_cm), ``cushion.load_corr_*`` scales the
  clamp load by ``1 + c(theta_cs)``, ``clutch.touch_corr_*`` is added to the kiss point
  (over theta_cs).  ``clutch diagnose`` fits them as monotone splines (any shape of a fade,
  a softening or a drift) and writes the fitted tables into the extended parameter file.
  mu is bounded below by ``friction.mu_floor``.
* ``g(u) = c1 u + c2 u^2 + c3 u^3`` (progressive, g(0) = 0, g(1) = 1): *open* at
  ``delta_f = 0`` (cushion uncompressed), *closed* at ``delta_f = delta_closed``
  (fully compressed; further bearing travel does not move the plate, the clamp load is
  the diaphragm spring's).  ``s(theta) = max(s_min, 1 - k_soft (theta - theta_ref))``
  softens the load with temperature (Figure 4 trend); the load is ``F_closed s(theta) (1 + c(theta))``
  with the correction curve above.
* x_pp depends on theta_cs through the kiss point, which drifts with the thermal
  expansion of the cushion/plate stack: ``x_kiss = touch_point + offset + drift (theta_cs - theta_ref)
  + c_touch(theta_cs)``.
* Eq. (2) holds for strictly positive slip.  When locked, the clutch transmits the
  torque the driveline needs up to the *static* capacity, taken as eq. (3) with the
  plateau coefficient ``mu_inf`` of eq. (1) (the v_s -> inf limit of eq. (2), the
  largest value over v_s), so static >= kinetic capacity at the same clamp load; with
  lock-up only at a zero crossing of the slip (:mod:`clutch_plant.plant`) this keeps
  the lock/slip switching free of chattering.

The scalar formulas live in :mod:`clutch_plant.kernels` (plain Python, also compiled by numba
for the plant's sub-step); :class:`ClutchModel` calls them.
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

import numpy as np

from clutch_plant import kernels as K

__all__ = [
    "ClutchModel", "model_for", "mean_radius_m", "facing_area_m2", "f_theta",
    "friction_coefficient", "static_friction_coefficient", "cushion_force_n",
    "cushion_deflection_m", "pressure_plate_position_m", "kiss_point_m",
    "clamp_force_n", "clutch_torque_capacity_nm", "static_torque_capacity_nm",
    "actuator_position_for_torque_m", "touch_point_actuator_m", "closed_actuator_m",
    "ARRAY_OVERRIDES", "ClutchModelArray", "curve_value",
]


def curve_value(temp_k: float, knots, values) -> float:
    """Piecewise-linear correction curve at ``temp_k``, end values held (scalar form: the
    kernels' table rule :func:`clutch_plant.kernels.interp`)."""
    return K.interp(knots, values, temp_k)


def curve_value_array(temp_k, knots, values):
    """Array form of :func:`curve_value`: ``values`` (K,) or (..., K) (one curve per leading index,
    e.g. (B, K) per batch row or (B, 1, K) against states (n,)), broadcast against ``temp_k``.

    The piecewise-linear curve is linear in its knot values, ``sum_k values_k hat_k(temp)``, with
    the hat functions from ``np.interp`` (end values held): a handful of C calls, where gathering
    the two neighbours of every point per row costs several times more (the diagnosis replay
    evaluates three curves per control period and batch)."""
    knots = np.asarray(knots, float)
    values = np.asarray(values, float)
    if values.ndim == 1:
        return np.interp(temp_k, knots, values)
    t = np.asarray(temp_k, float)
    hats = np.stack([np.interp(t, knots, e) for e in np.eye(knots.size)], axis=-1)
    return np.sum(hats * values, axis=-1)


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
        self.f_corr = (tuple(fr.f_corr_temp_k), tuple(fr.f_corr_value))
        self.load_corr = (tuple(cu.load_corr_temp_k), tuple(cu.load_corr_value))
        self.touch_corr = (tuple(cl.touch_corr_temp_k), tuple(cl.touch_corr_m))
        self.f_corr_on = any(v != 0.0 for v in fr.f_corr_value)
        self.load_corr_on = any(v != 0.0 for v in cu.load_corr_value)
        self.touch_corr_on = any(v != 0.0 for v in cl.touch_corr_m)

        self._cp = K.clutch_params(params)
        self._ts, self._fs = self.table_t, self.table_f

    # --- eq. (1)-(2): the formulas live in clutch_plant.kernels (one home, also compiled) ----
    def f_theta(self, temp_k: float) -> float:
        return K.f_theta(self._cp, self._ts, self._fs, temp_k)

    def mu_inf(self, pressure_pa: float, temp_k: float) -> float:
        return K.mu_inf(self._cp, self._ts, self._fs, pressure_pa, temp_k)

    def mu(self, sliding_speed_m_s: float, pressure_pa: float, temp_k: float) -> float:
        return K.mu(self._cp, self._ts, self._fs, sliding_speed_m_s, pressure_pa, temp_k)

    # --- section 2.2: lever, kiss point, cushion ----------------------------------------
    def x_pp(self, y_m: float) -> float:
        return y_m / self.lever

    def kiss(self, cushion_temp_k: float) -> float:
        return K.kiss(self._cp, cushion_temp_k)

    def deflection(self, y_m: float, cushion_temp_k: float) -> float:
        return K.deflection(self._cp, y_m, cushion_temp_k)

    def softening(self, cushion_temp_k: float) -> float:
        return K.softening(self._cp, cushion_temp_k)

    def cushion_force(self, deflection_m: float, cushion_temp_k: float) -> float:
        return K.cushion_force(self._cp, deflection_m, cushion_temp_k)

    def force(self, y_m: float, cushion_temp_k: float) -> float:
        return K.force(self._cp, y_m, cushion_temp_k)

    # --- eq. (3) ------------------------------------------------------------------
    def capacity(self, y_m: float, cushion_temp_k: float, facing_temp_k: float, slip_rad_s: float) -> float:
        return K.capacity(self._cp, self._ts, self._fs, y_m, cushion_temp_k, facing_temp_k, slip_rad_s)

    def static_capacity(self, y_m: float, cushion_temp_k: float, facing_temp_k: float) -> float:
        return K.static_capacity(self._cp, self._ts, self._fs, y_m, cushion_temp_k, facing_temp_k)

    def capacity_and_slope(self, y_m, cushion_temp_k, facing_temp_k, slip_rad_s):
        """(T_cap, dT_cap/d|slip|): the slope is what the plant treats implicitly."""
        return K.capacity_and_slope(self._cp, self._ts, self._fs, y_m, cushion_temp_k, facing_temp_k, slip_rad_s)

    # --- inverse: bearing position for a wanted torque --------------------------------
    def position_for_torque(self, torque_nm: float, cushion_temp_k: float, facing_temp_k: float,
                            slip_rad_s: float) -> float:
        """Smallest y with capacity(y) = torque (clipped to [kiss point, closed])."""
        return K.position_for_torque(self._cp, self._ts, self._fs, torque_nm, cushion_temp_k, facing_temp_k,
                                     slip_rad_s)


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
    # correction curves: knots (K,) shared by the batch, values (K,) or (B, K) one curve per row
    "f_corr_temp_k": "friction", "f_corr_value": "friction", "touch_corr_temp_k": "clutch", "touch_corr_m": "clutch",
    "load_corr_temp_k": "cushion", "load_corr_value": "cushion",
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

        def curve(knots, values):
            k = np.asarray(ov[knots] if knots in ov else getattr(getattr(params, ARRAY_OVERRIDES[knots]), knots),
                           float)
            v = np.asarray(ov[values] if values in ov else getattr(getattr(params, ARRAY_OVERRIDES[values]), values),
                           float)
            return (k, v) if np.any(v != 0.0) else None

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
        self.f_corr = curve("f_corr_temp_k", "f_corr_value")
        self.load_corr = curve("load_corr_temp_k", "load_corr_value")
        self.touch_corr = curve("touch_corr_temp_k", "touch_corr_m")

    # --- eq. (1)-(2) ----------------------------------------------------------------
    def f_theta(self, temp_k):
        f = np.interp(temp_k, self.table_t, self.table_f)
        f = f - self.fade_per_k * np.maximum(temp_k - self.fade_onset, 0.0)
        if self.f_corr is not None:
            f = f + curve_value_array(temp_k, *self.f_corr)
        return f

    def mu_inf(self, pressure_pa, temp_k):
        return np.maximum(self.alpha + self.beta * pressure_pa / self.p0 + self.f_theta(temp_k), self.mu_floor)

    def mu(self, sliding_speed_m_s, pressure_pa, temp_k):
        v = np.abs(sliding_speed_m_s)
        mu = (self.alpha + self.beta * pressure_pa / self.p0 + self.f_theta(temp_k)
              + self.mu_delta * (np.tanh(v / self.v_star) - 1.0))
        return np.maximum(mu, self.mu_floor)

    # --- section 2.2: lever, kiss point, cushion ----------------------------------------
    def kiss(self, cushion_temp_k):
        k = self.kiss0 + self.kiss_drift * (cushion_temp_k - self.kiss_ref)
        if self.touch_corr is not None:
            k = k + curve_value_array(cushion_temp_k, *self.touch_corr)
        return k

    def deflection(self, y_m, cushion_temp_k):
        return np.clip(y_m / self.lever - self.kiss(cushion_temp_k), 0.0, self.d_closed)

    def softening(self, cushion_temp_k):
        s = np.maximum(1.0 - self.k_soft * (cushion_temp_k - self.soft_ref), self.soft_min)
        if self.load_corr is not None:
            s = s * (1.0 + curve_value_array(cushion_temp_k, *self.load_corr))
        return s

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
