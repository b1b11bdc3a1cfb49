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

__all__ = ["MECHANICAL_CHANNELS", "unit", "Comparison", "where_table", "fit_initial_temperature",
           "THERMAL_CANDIDATES"]

#: candidates that act through the temperatures (weakly identifiable without a thermocouple)
THERMAL_CANDIDATES = ("friction_fade", "cushion_softening", "touch_point_drift", "convection", "heat_partition")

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
            floor = getattr(ds.sigma_floor, kind)
            hint = (getattr(data, "noise_hint", None) or {}).get(c)
            # a decimated log: the noise of the log as it came through the anti-alias filter
            self.sigma[c] = max(hint, floor) if hint is not None else noise_sigma(data.channels[c], floor)
            self.accuracy[c] = float(getattr(ds.replay_accuracy, kind))
            self.y[c] = np.interp(tg, data.t_s, data.channels[c])
            if c in MECHANICAL_CHANNELS:
                self.idx[c] = np.flatnonzero(mech_mask)
            else:
                self.idx[c] = replay.thermo_idx[replay.on_sample[replay.thermo_idx]]
        self.step_error = {c: 0.0 for c in self.channels}
        self.thermal_error = {c: 0.0 for c in self.channels}
        self.input_error = {c: 0.0 for c in self.channels}
        self.chan_of = np.concatenate([np.full(self.idx[c].size, i) for i, c in enumerate(self.channels)])
        self.t_idx = np.concatenate([self.idx[c] for c in self.channels])
        self.group = replay.engagement[self.t_idx]
        self.m = self.t_idx.size

    def add_step_error(self, err: dict[str, np.ndarray], kind: str = "step_error") -> None:
        """Carry an estimated error of the replay in the verdict budget.

        ``err``: per channel the replay's error on the grid: ``kind`` 'step_error', the
        step-halving estimate (:meth:`clutch_analysis.candidates.BatchReplay.step_error`), or
        'thermal_error', the effect of the thermal model's temperature error
        (:meth:`~clutch_analysis.candidates.BatchReplay.thermal_error`), or 'input_error', where a
        slow log's inputs run between its samples (:meth:`~clutch_analysis.candidates.BatchReplay.input_error`); its RMS over the compared
        samples joins the replay accuracy in quadrature, ``accuracy = sqrt(a_config^2 + e_dt^2 + e_T^2)``.
        """
        store = getattr(self, kind)
        for c in self.channels:
            e = np.asarray(err[c])[self.idx[c]]
            e = e[np.isfinite(e)]
            store[c] = float(np.sqrt(np.mean(e ** 2))) if e.size else 0.0
            self.accuracy[c] = float(np.hypot(self.accuracy[c], store[c]))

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


def fit_initial_temperature(replay, comp: Comparison, settings, points: int = 9) -> dict:
    """Fit the unknown uniform clutch temperature at the log start as a nuisance parameter.

    With a thermocouple the log starts warm when its first reading (mean over the samples
    before the first replay window, at most 0.5 s) is ``warm_start_k`` above the nominal
    initial temperature; without one the temperature is not observed: it stays nominal (only a
    log that starts mid-engagement is searched, nominal to ``initial_temp_span_k`` above).  The search is a batch of ``points`` rows
    (one replay call) at the nominal parameters, the residual sum of squares of every compared
    channel, then a second batch on the bracket of the best row, and the vertex of the
    parabola through the best three.  Sets ``replay.initial_temp_k``; returns the result and notes.
    """
    nominal = replay.initial_temp_k
    out = {"nominal_k": nominal, "fitted_k": None, "thermocouple": bool(replay.tc_names), "notes": []}
    if replay.tc_names:
        first = replay.windows[0][0] if replay.windows else replay.n
        n0 = max(1, min(first, int(round(0.5 / replay.dt))))
        tc0 = float(np.mean([np.mean(comp.y[c][:n0]) for c in replay.tc_names]))
        out["thermocouple_start_k"] = tc0
        if tc0 - nominal < settings.warm_start_k:
            return out
        lo, hi = max(nominal, tc0 - 0.5 * settings.initial_temp_span_k), tc0 + 0.5 * settings.initial_temp_span_k
    else:
        # not observed: the initial temperature stays nominal.  Fitted from the speeds alone it
        # absorbed a mild cushion softening (0.0012 1/K, heavy*3, noise x2: no cause named)
        out["notes"].append("no thermocouple: the clutch temperature is not observed; the initial temperature is "
                            "taken as nominal (a warm start cannot be detected) and the thermal candidates ("
                            + ", ".join(THERMAL_CANDIDATES) + ") are only weakly identifiable (a pressure-plate "
                            "thermocouple separates them)")
        if not replay.starts_mid_engagement:
            return out
        lo, hi = nominal, nominal + settings.initial_temp_span_k
    if replay.starts_mid_engagement:
        _fit_mid_engagement(replay, comp, lo, hi, settings, out)
        return out
    Theta = np.repeat(replay.theta0[None], points, axis=0)
    grid = np.linspace(lo, hi, points)
    for _ in range(2):
        r = comp.residuals(replay.run(Theta, initial_temp_k=grid))
        rss = np.sum(r * r, axis=1)
        k = int(np.argmin(rss))
        kk = min(max(k, 1), points - 2)
        if k == kk:
            x0, x1, x2 = grid[k - 1:k + 2]
            c0, c1, c2 = rss[k - 1:k + 2]
            den = (x1 - x0) * (c2 - c1) - (x2 - x1) * (c1 - c0)        # parabola through three points
            num = (x1 - x0) ** 2 * (c2 - c1) + (x2 - x1) ** 2 * (c1 - c0)
            best = x1 - 0.5 * num / den if den > 0.0 else grid[k]
            best = float(np.clip(best, x0, x2))
        else:
            best = float(grid[k])
        step = grid[1] - grid[0]
        grid = np.linspace(max(nominal, best - step), best + step, points)
    replay.initial_temp_k = best
    out["fitted_k"] = best
    out["notes"].append(f"initial temperature fitted as a nuisance parameter: {best:.1f} K (nominal {nominal:.1f} K)"
                        + (" - the log starts warm" if best - nominal >= settings.warm_start_k else ""))
    return out


def _fit_mid_engagement(replay, comp, lo, hi, settings, out, points: int = 7) -> None:
    """A log that starts mid-engagement: the start field is a uniform temperature plus the
    response to a constant flux over ``replay.pre_heat_s`` (a hot facing over a cooler plate);
    both fitted on a grid (one batch of ``points`` x ``points`` rows), then once more on the
    bracket of the best row."""
    nominal = replay.initial_temp_k
    tgrid = np.linspace(nominal if not replay.tc_names else max(nominal, lo - 0.5 * (hi - lo)), hi, points)
    qgrid = np.linspace(0.0, settings.pre_heat_max_w_m2, points)
    best = (nominal, 0.0)
    for _ in range(2):
        T, Q = np.meshgrid(tgrid, qgrid, indexing="ij")
        Theta = np.repeat(replay.theta0[None], T.size, axis=0)
        r = comp.residuals(replay.run(Theta, initial_temp_k=T.ravel(), pre_heat_w_m2=Q.ravel()))
        k = int(np.argmin(np.sum(r * r, axis=1)))
        best = (float(T.ravel()[k]), float(Q.ravel()[k]))
        dT, dQ = tgrid[1] - tgrid[0], qgrid[1] - qgrid[0]
        tgrid = np.linspace(max(nominal, best[0] - dT), best[0] + dT, points)
        qgrid = np.linspace(max(0.0, best[1] - dQ), best[1] + dQ, points)
    replay.initial_temp_k, replay.pre_heat_w_m2 = best
    out["fitted_k"], out["pre_heat_w_m2"] = best
    out["notes"].append(f"the log starts mid-engagement: the first window is replayed for its heat, not compared; "
                        f"start field fitted as a nuisance: {best[0]:.1f} K uniform plus {best[1]:.3g} W/m^2 over "
                        f"the {replay.s.pre_heat_s:g} s before the start")
