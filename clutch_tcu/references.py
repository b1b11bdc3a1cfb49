"""Reference trajectories of a launch: engine speed and clutch (disc) speed.

Engine speed: smoothstep segments between the scenario's knots
``omega_e_ref(t) = w_k + (w_{k+1} - w_k) h((t - t_k) / (t_{k+1} - t_k))``, last value held,
with ``h(u) = 3u^2 - 2u^3`` (zero slope at both ends).

Clutch speed during the slip phase ``t in [t_0, t_lock]``:
``omega_c_ref(t) = omega_e_ref(t) h((t - t_0) / (t_lock - t_0))``: it starts from rest,
meets the engine reference at ``t_lock`` and, because ``h'(1) = 0``, with the engine's
slope (the "no-lurch" lock-up condition of Garofalo, Glielmo et al., the paper's refs
[16-18]).  For constant engine speed the slip heat of this profile is (1/2) J_eq omega^2,
independent of h.  Time ``t`` is the time since the start of the load cycle [s].
"""

from __future__ import annotations

import bisect

import numpy as np

__all__ = ["smoothstep", "engine_speed_reference", "clutch_speed_reference", "slip_ramp",
           "engine_speed_reference_values", "clutch_speed_reference_values", "smoothstep_values"]


def smoothstep(u: float) -> tuple[float, float]:
    """(h(u), h'(u)) of h = 3u^2 - 2u^3, clipped to [0, 1]."""
    if u <= 0.0:
        return 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0
    return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u)


def engine_speed_reference(spec, t_s: float) -> tuple[float, float]:
    """(omega_e_ref [rad/s], d omega_e_ref / dt [rad/s^2]) of an ``EngineReferenceSpec``."""
    ts, ws = spec.knot_t_s, spec.knot_speed_rad_s
    if t_s >= ts[-1]:
        return ws[-1], 0.0
    if t_s <= 0.0:
        return ws[0], 0.0
    i = bisect.bisect_right(ts, t_s)
    t0, t1 = ts[i - 1], ts[i]
    h, dh = smoothstep((t_s - t0) / (t1 - t0))
    dw = ws[i] - ws[i - 1]
    return ws[i - 1] + dw * h, dw * dh / (t1 - t0)


def clutch_speed_reference(scenario, t_s: float) -> tuple[float, float]:
    """(omega_c_ref [rad/s], d omega_c_ref / dt [rad/s^2]) of the launch slip phase."""
    t0, t1 = scenario.launch.clutch_ref_start_s, scenario.launch.lock_s
    we, dwe = engine_speed_reference(scenario.engine_ref, t_s)
    h, dh = smoothstep((t_s - t0) / (t1 - t0))
    return we * h, dwe * h + we * dh / (t1 - t0)


def smoothstep_values(u: np.ndarray) -> np.ndarray:
    """h(u) of :func:`smoothstep` for an array (same operations, so bit-identical values).

    ``u`` is clipped to [0, 1] first: h(0) = 0 and h(1) = 1 exactly in floating point
    (``0*0*3``, ``1*1*1``), so this equals :func:`smoothstep`'s branches (NaN stays NaN)."""
    u = np.minimum(np.maximum(np.asarray(u, float), 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


_KNOTS: dict[int, tuple] = {}


def _knot_arrays(spec):
    """``(ts, ws)`` knot arrays of ``spec`` (converted once per spec object; the cache
    holds the spec, so its id is not reused while cached)."""
    c = _KNOTS.get(id(spec))
    if c is None or c[0] is not spec:
        if len(_KNOTS) > 64:
            _KNOTS.clear()
        c = _KNOTS[id(spec)] = (spec, np.asarray(spec.knot_t_s, float), np.asarray(spec.knot_speed_rad_s, float))
    return c[1], c[2]


def engine_speed_reference_values(spec, t_s: np.ndarray) -> np.ndarray:
    """omega_e_ref [rad/s] of :func:`engine_speed_reference` at every time of ``t_s``
    (vectorised for the MPC horizon; bit-identical to the scalar function)."""
    t = np.asarray(t_s, float)
    ts, ws = _knot_arrays(spec)
    # integer clip to [1, len - 1] (np.minimum/np.maximum: much cheaper than np.clip here)
    i = np.minimum(np.maximum(np.searchsorted(ts, t, side="right"), 1), len(ts) - 1)
    t0, t1 = ts[i - 1], ts[i]
    h = smoothstep_values((t - t0) / (t1 - t0))
    w = ws[i - 1] + (ws[i] - ws[i - 1]) * h
    return np.where(t >= ts[-1], ws[-1], np.where(t <= 0.0, ws[0], w))


def clutch_speed_reference_values(scenario, t_s: np.ndarray) -> np.ndarray:
    """omega_c_ref [rad/s] of :func:`clutch_speed_reference` at every time of ``t_s``."""
    t0, t1 = scenario.launch.clutch_ref_start_s, scenario.launch.lock_s
    t = np.asarray(t_s, float)
    return engine_speed_reference_values(scenario.engine_ref, t) * smoothstep_values((t - t0) / (t1 - t0))


def slip_ramp(slip0_rad_s: float, t_s: float, duration_s: float) -> tuple[float, float]:
    """Re-engagement slip reference s0 (1 - h(t / T)) and its derivative."""
    h, dh = smoothstep(t_s / duration_s)
    return slip0_rad_s * (1.0 - h), -slip0_rad_s * dh / duration_s
