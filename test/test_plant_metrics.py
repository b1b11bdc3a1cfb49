"""Per-engagement metrics on synthetic series with known answers."""

import math

import numpy as np
import pytest

from clutch_analysis.metrics import engagement_metrics


def _series():
    dt = 0.01
    t = np.arange(1, 601) * dt                       # 6 s, one engagement
    q = np.where(t < 1.0, 0.0, np.where(t < 3.0, 1e4 * (t - 1.0), 0.0))   # ramp 1..3 s, then 0
    locked = t >= 3.0
    acc = np.where(t < 3.0, 2.0, 2.0 - 1.0 * np.clip((t - 3.0) / 0.2, 0.0, 1.0))   # -5 m/s^3 ramp
    t_if = 300.0 + np.where(t < 3.0, 10.0 * np.clip(t - 1.0, 0.0, None), 20.0 - (t - 3.0))
    return {
        "t_s": t, "engagement": np.zeros(t.size, int), "omega_engine_rad_s": 200.0 + 0 * t,
        "omega_clutch_rad_s": 100.0 + 0 * t, "clutch_torque_nm": 50.0 + 0 * t, "heat_power_w": q,
        "heat_flux_w_m2": q / 0.045, "vehicle_accel_m_s2": acc, "locked": locked,
        "interface_mean_k": t_if, "cushion_mean_k": 300.0 + 0.5 * (t_if - 300.0),
    }


def test_metrics_of_a_known_triangle_of_heat():
    (m,) = engagement_metrics(_series())
    # heat from t = 1.01 s (first sample > 1 W) to lock-up at 3.00 s
    assert m["slip_time_s"] == pytest.approx(1.99, abs=1e-9)
    # integral of 1e4 (t - 1) over 1..2.99 s, trapezoid exact for a linear ramp (+ the drop to 0)
    assert m["energy_j"] == pytest.approx(0.5 * 1e4 * 1.99 ** 2 + 0.5 * 1e4 * 1.99 * 0.01, rel=1e-9)
    assert m["peak_power_w"] == pytest.approx(1.99e4)
    assert m["peak_heat_flux_w_m2"] == pytest.approx(1.99e4 / 0.045)
    assert m["lockup_jerk_m_s3"] == pytest.approx(5.0, rel=1e-9)
    assert m["lockups"] == 1
    # rise over the slip phase, lock-up sample included: 320 K at 3.00 s vs 300.1 K at 1.01 s
    assert m["interface_rise_k"] == pytest.approx(19.9, abs=1e-9)
    assert m["interface_peak_k"] == pytest.approx(320.0)
    assert m["cushion_peak_k"] == pytest.approx(310.0)


def test_never_locking_engagement_has_nan_slip_time_and_jerk():
    s = _series()
    s["locked"] = np.zeros_like(s["locked"])
    (m,) = engagement_metrics(s)
    assert math.isnan(m["slip_time_s"]) and math.isnan(m["lockup_jerk_m_s3"])
    assert m["lockups"] == 0
    assert m["shift_energy_j"] == 0.0


def test_lockup_jerk_covers_every_lockup_of_the_engagement():
    """An up-shift re-engagement is a lock-up too: its jerk (here 10 m/s^3 at t = 5 s) counts."""
    s = _series()
    t = s["t_s"]
    s["locked"] = (t >= 3.0) & ~((t >= 4.0) & (t < 5.0))          # open for the shift 4..5 s
    s["vehicle_accel_m_s2"] = s["vehicle_accel_m_s2"] - 2.0 * np.clip((t - 5.0) / 0.2, 0.0, 1.0)
    (m,) = engagement_metrics(s)
    assert m["lockups"] == 2
    assert m["lockup_jerk_m_s3"] == pytest.approx(10.0, rel=1e-9)    # slope 2 m/s^2 over 0.2 s


def test_missing_required_series_is_named():
    s = _series()
    del s["heat_power_w"]
    with pytest.raises(KeyError, match="heat_power_w"):
        engagement_metrics(s)
