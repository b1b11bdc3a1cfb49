"""Time alignment of measured channels: a constant delay of one channel against its partner.

A logger, a CAN gateway or a sensor filter may deliver one channel late by a constant
delay ``d``: the logged ``x_log(t) = x(t - d)``.  Two channels that the physics ties
together reveal it: with the clutch locked the disc turns with the engine
(``omega_c = omega_e``).  While the pair accelerates at ``a``
a delay shows as ``x_log - ref = -a d``; the least-squares shift

    d_hat = argmin_d  sum_{i in mask} (x_log(t_i + d) - ref(t_i))^2

is found on the sample lags (``|d| <= max_lag_s``) and refined by the vertex of the parabola
through the three lowest costs (exact when the cost is quadratic in ``d``, i.e. for a locally
linear trace).  The functions are pure (arrays in, numbers out) so that a sensor candidate
(``channel_delay``) can call them on replayed traces as well; :func:`partner_delays`
applies them to the partner pairs of a :class:`clutch_analysis.measured.MeasuredData` and
:func:`correct_delays` shifts the late channels back.

A delay common to every output (all channels late against the inputs) has no partner: it
shows as an input delay, which the ``actuator_lag`` candidate (a first-order lag ~ a delay
for slow inputs) absorbs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from clutch_analysis.measured import InputSettings, load_input_settings, load_limits, resample_uniform

__all__ = ["DelayEstimate", "estimate_delay", "shift_channel", "locked_mask", "partner_delays",
           "correct_delays", "prepare_data"]


@dataclass(frozen=True)
class DelayEstimate:
    """Delay of ``channel`` behind ``partner`` [s] (positive: ``channel`` is late)."""

    channel: str
    partner: str
    delay_s: float
    n: int                 # samples in the comparison
    rms_before: float      # RMS of channel - partner over the mask, unshifted
    rms_after: float       # ... with the channel shifted back by the delay

    def as_json(self) -> dict:
        return {"channel": self.channel, "partner": self.partner, "delay_s": self.delay_s, "n": self.n,
                "rms_before": self.rms_before, "rms_after": self.rms_after}


def estimate_delay(dt_s: float, x: np.ndarray, ref: np.ndarray, mask: np.ndarray, max_lag_s: float) -> float:
    """Delay [s] of ``x`` behind ``ref`` (uniform samples ``dt_s`` apart) on the samples of ``mask``.

    Least-squares shift over the lags ``|L| <= max_lag_s / dt_s``, refined by a parabola
    through the cost at the best lag and its two neighbours.  NaN when fewer than 10 samples
    of ``mask`` remain comparable at every lag.
    """
    x = np.asarray(x, float)
    ref = np.asarray(ref, float)
    n = x.size
    lmax = max(1, int(np.ceil(max_lag_s / dt_s)))
    idx = np.flatnonzero(mask)
    idx = idx[(idx - lmax - 1 >= 0) & (idx + lmax + 1 < n)]
    if idx.size < 10:
        return float("nan")
    lags = np.arange(-lmax - 1, lmax + 2)
    cost = np.array([np.mean((x[idx + L] - ref[idx]) ** 2) for L in lags])
    k = int(np.argmin(cost[1:-1])) + 1
    c0, c1, c2 = cost[k - 1], cost[k], cost[k + 1]
    den = c0 - 2.0 * c1 + c2
    frac = 0.5 * (c0 - c2) / den if den > 0.0 else 0.0
    return float((lags[k] + np.clip(frac, -1.0, 1.0)) * dt_s)


def shift_channel(t: np.ndarray, x: np.ndarray, delay_s: float) -> np.ndarray:
    """``x`` moved earlier by ``delay_s`` (the value logged at ``t + d`` put at ``t``), linear
    interpolation, the end held."""
    return np.interp(t + delay_s, t, x)


def locked_mask(slip_rad_s: np.ndarray, lock_slip_rad_s: float, erode: int) -> np.ndarray:
    """Samples locked (``|slip| < lock_slip_rad_s``) with ``erode`` locked samples on each side
    (the lock-up and break-away edges, where a delay shows as a slip jump, are left out)."""
    m = np.abs(slip_rad_s) < lock_slip_rad_s
    if erode <= 0:
        return m
    c = np.concatenate([[0], np.cumsum(~m)])
    n = m.size
    lo = np.clip(np.arange(n) - erode, 0, n)
    hi = np.clip(np.arange(n) + erode + 1, 0, n)
    return (c[hi] - c[lo]) == 0


def partner_delays(data, *, dt_s: float, lock_slip_rad_s: float, max_lag_s: float) -> list[DelayEstimate]:
    """Delays of the partner pairs of ``data`` (uniformly sampled ``dt_s``): the disc speed
    against the engine speed on locked samples (the sign says which of the two is late).

    The vehicle speed is not paired with the disc speed: through the drive shafts the two
    differ by the shuffle mode (~2.7 Hz), 0.1 m/s RMS on locked samples of null data (five
    times the sensor noise), and the least-squares shift ran to the end of its search range
    (-120 ms); its delay is left to a sensor candidate on the replayed trace
    (:func:`estimate_delay` on the replay's vehicle speed)."""
    ch = data.channels
    we, wc = ch["omega_engine_rad_s"], ch["omega_clutch_rad_s"]
    erode = max(1, int(np.ceil(max_lag_s / dt_s))) + 2
    m = locked_mask(we - wc, lock_slip_rad_s, erode)
    out = []
    d = estimate_delay(dt_s, wc, we, m, max_lag_s)
    if np.isfinite(d):
        out.append(_estimate("omega_clutch_rad_s", "omega_engine_rad_s", wc, we, m, d, data.t_s))
    return out


def _estimate(name, partner, x, ref, mask, d, t) -> DelayEstimate:
    xs = shift_channel(t, x, d)
    return DelayEstimate(name, partner, d, int(mask.sum()), float(np.sqrt(np.mean((x[mask] - ref[mask]) ** 2))),
                         float(np.sqrt(np.mean((xs[mask] - ref[mask]) ** 2))))


def correct_delays(data, estimates: list[DelayEstimate], min_delay_s: float):
    """``data`` with every channel found late by at least ``min_delay_s`` shifted back, and notes.

    A negative estimate (the partner late) shifts the partner back; one channel is shifted at
    most once (the larger delay wins)."""
    shifts: dict[str, float] = {}
    notes = []
    for e in estimates:
        name, d = (e.channel, e.delay_s) if e.delay_s >= 0.0 else (e.partner, -e.delay_s)
        if d < min_delay_s:
            notes.append(f"{e.channel} against {e.partner}: delay {e.delay_s * 1e3:+.1f} ms (below "
                         f"{min_delay_s * 1e3:g} ms, not corrected)")
            continue
        if d > shifts.get(name, 0.0):
            shifts[name] = d
    if not shifts:
        return data, notes
    ch = dict(data.channels)
    for name, d in shifts.items():
        ch[name] = shift_channel(data.t_s, ch[name], d)
        notes.append(f"{name}: delayed by {d * 1e3:.1f} ms against its partner channel (locked-clutch "
                     "cross-correlation), shifted back before the replay")
    return dataclasses.replace(data, channels=ch, notes=list(data.notes)), notes


def prepare_data(data, plant, config_path=None, settings: InputSettings | None = None):
    """Data as it comes, made ready for the replay at the plant's control period:
    :func:`clutch_analysis.measured.resample_uniform` (jitter, decimation of fast logs), then the
    partner-channel delays estimated and the late channels shifted back (:func:`partner_delays`,
    :func:`correct_delays`).  Returns ``(data, info)``; ``info`` holds the notes, the delay
    estimates and the sample period of the log as it came."""
    st = settings or load_input_settings(config_path)
    period = plant.sim.control_period_s
    rate_in = float(np.median(np.diff(data.t_s)))
    data, notes = resample_uniform(data, period, st)
    dt = float(np.median(np.diff(data.t_s)))
    est = partner_delays(data, dt_s=dt, lock_slip_rad_s=load_limits(config_path).lock_slip_rad_s, max_lag_s=st.max_delay_s)
    data, dnotes = correct_delays(data, est, st.min_delay_s)
    data = dataclasses.replace(data, notes=list(data.notes) + dnotes)
    notes = notes + dnotes
    info = {"sample_period_s": rate_in, "replay_period_s": period, "delays": [e.as_json() for e in est],
            "notes": notes}
    return data, info
