"""Comparison stage of ``clutch diagnose``: measured channels against the replay, in noise units.

:class:`Comparison` holds the measured channels on the replay grid, each channel's sensor
noise (estimated from the data, :func:`clutch_analysis.diagnose_stats.noise_sigma`) and the
layout of the normalized residual vector; :func:`where_table` tabulates the nominal residual
by phase and by facing temperature (where and how large the model is wrong).
"""

from __future__ import annotations

import numpy as np

from clutch_analysis.diagnose_settings import DiagnoseSettings
from clutch_analysis.diagnose_stats import ljung_box, noise_sigma, rms
from clutch_core.units import KELVIN_OFFSET, c_to_k

__all__ = ["MECHANICAL_CHANNELS", "unit", "Comparison", "where_table"]

#: channel -> field of :class:`SigmaFloor` / :class:`ReplayAccuracy` (thermocouples: ``temp_k``)
_CHANNEL_KIND = {"omega_engine_rad_s": "omega_rad_s", "omega_clutch_rad_s": "omega_rad_s",
                 "clutch_torque_nm": "torque_nm", "vehicle_speed_m_s": "speed_m_s"}

_UNITS = {"omega_engine_rad_s": "rad/s", "omega_clutch_rad_s": "rad/s", "clutch_torque_nm": "N m",
          "vehicle_speed_m_s": "m/s"}
MECHANICAL_CHANNELS = ("omega_engine_rad_s", "omega_clutch_rad_s", "clutch_torque_nm", "vehicle_speed_m_s")


def unit(ch: str) -> str:
    """Unit of an output channel (thermocouples: K)."""
    return _UNITS.get(ch, "K")


class Comparison:
    """Measured channels on the replay grid, their noise and the residual layout.

    ``residuals(sim) -> (B, m)``: normalized residuals of every compared entry, channel
    after channel; ``chan_of`` (m,) channel index, ``group`` (m,) engagement, ``t_idx``
    (m,) grid index of each entry.
    """

    def __init__(self, data, replay, ds: DiagnoseSettings):
        self.replay = replay
        tg = replay.t_grid
        mech_mask = replay.compared_mask()
        self.channels = [c for c in data.output_channels()]
        self.sigma = {}
        self.accuracy = {}
        self.y = {}
        self.idx = {}
        for c in self.channels:
            kind = _CHANNEL_KIND.get(c, "temp_k")       # thermocouples: any other channel
            self.sigma[c] = noise_sigma(data.channels[c], getattr(ds.sigma_floor, kind))
            self.accuracy[c] = float(getattr(ds.replay_accuracy, kind))
            self.y[c] = np.interp(tg, data.t_s, data.channels[c])
            if c in MECHANICAL_CHANNELS:
                self.idx[c] = np.flatnonzero(mech_mask)
            else:
                self.idx[c] = replay.thermo_idx
        self.chan_of = np.concatenate([np.full(self.idx[c].size, i) for i, c in enumerate(self.channels)])
        self.t_idx = np.concatenate([self.idx[c] for c in self.channels])
        self.group = replay.engagement[self.t_idx]
        self.m = self.t_idx.size

    def residuals(self, sim: dict[str, np.ndarray]) -> np.ndarray:
        parts = [(sim[c][:, self.idx[c]] - self.y[c][None, self.idx[c]]) / self.sigma[c] for c in self.channels]
        R = np.concatenate(parts, axis=1)
        return np.where(np.isfinite(R), R, 0.0)

    def per_channel_ms(self, r: np.ndarray) -> np.ndarray:
        """Mean square of normalized residual per channel (n_ch,)."""
        return np.array([np.mean(r[self.chan_of == i] ** 2) for i in range(len(self.channels))])

    def inflation(self, r: np.ndarray, lags: int) -> float:
        """Variance inflation of correlated residuals: 1 + 2 sum_k rho_k (integrated
        autocorrelation time, positive lags up to ``lags``), averaged over channels (>= 1).
        Parameter standard errors from ``s^2 (J^T J)^-1`` assume white residuals; with
        correlated residuals the effective number of samples is ``m / inflation``."""
        taus, ws = [], []
        for i in range(len(self.channels)):
            x = r[self.chan_of == i]
            x = x - x.mean()
            den = float(x @ x)
            if x.size < lags + 2 or den <= 0:
                continue
            rho = np.array([x[:-k] @ x[k:] / den for k in range(1, lags + 1)])
            taus.append(1.0 + 2.0 * float(np.sum(np.clip(rho, 0.0, None))))
            ws.append(x.size)
        return max(1.0, float(np.average(taus, weights=ws))) if taus else 1.0

    def whiteness(self, r: np.ndarray, lags: int) -> float:
        """Sum of Ljung-Box Q over channels / sum of their lags (about 1 when white)."""
        q, n = 0.0, 0
        for i in range(len(self.channels)):
            ri = r[self.chan_of == i]
            qi, _ = ljung_box(ri, lags)
            q += qi
            n += min(lags, max(ri.size - 2, 1))
        return q / max(n, 1)


def _phase_labels(replay) -> np.ndarray:
    slip = np.abs(replay.we_meas - replay.wc_meas) > replay.s.slip_rad_s
    open_ = replay.y_meas < replay.s.window_min_pos_m
    lab = np.where(open_, 0, np.where(slip, 1, 2))
    return lab


_PHASES = ("open", "slipping", "locked")


def where_table(comp: Comparison, r_nom: np.ndarray, sim_nom: dict, ds: DiagnoseSettings) -> list[dict]:
    """Residual (physical units) per channel x phase and per channel x facing-temperature range."""
    rows = []
    phase = _phase_labels(comp.replay)
    temp = sim_nom["facing_temp_k"][0]
    edges = [-np.inf] + [c_to_k(t) for t in ds.temp_bins_c] + [np.inf]
    for i, c in enumerate(comp.channels):
        sel = comp.chan_of == i
        ri = r_nom[sel] * comp.sigma[c]
        ti = comp.t_idx[sel]
        for pk, pname in enumerate(_PHASES):
            m = phase[ti] == pk
            if m.sum() >= 5:
                rows.append({"channel": c, "unit": unit(c), "by": "phase", "range": pname, "n": int(m.sum()),
                             "rmse": float(rms(ri[m])), "bias": float(np.mean(ri[m])),
                             "max_abs": float(np.max(np.abs(ri[m])))})
        for lo, hi in zip(edges[:-1], edges[1:]):
            m = (temp[ti] >= lo) & (temp[ti] < hi)
            if m.sum() >= 5:
                lab = (f"< {hi - KELVIN_OFFSET:.0f} degC" if not np.isfinite(lo) else
                       f">= {lo - KELVIN_OFFSET:.0f} degC" if not np.isfinite(hi) else
                       f"{lo - KELVIN_OFFSET:.0f}-{hi - KELVIN_OFFSET:.0f} degC")
                rows.append({"channel": c, "unit": unit(c), "by": "facing_temp", "range": lab, "n": int(m.sum()),
                             "rmse": float(rms(ri[m])), "bias": float(np.mean(ri[m])),
                             "max_abs": float(np.max(np.abs(ri[m])))})
    return rows
