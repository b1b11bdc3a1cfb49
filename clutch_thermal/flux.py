"""Heat-flux histories: CSV input of ``clutch thermal`` and step means for the models.

A flux file has the columns ``time_s,heat_flux_w_m2``: the flux generated at the friction
surface of ONE contact pair (``Q / 2 / A``, before partition), samples joined linearly.
The models take the mean flux of each step (:func:`step_means`, exact integral of the
piecewise-linear history).

:func:`synthetic_launch` is a development/test stand-in of the expected shape (triangle:
linear rise to the peak in ``rise_s``, linear fall to zero at lock-up), parameterised by the
energy per engagement; it is *not* used for the paper reproduction, which takes the plant's
own flux (``clutch simulate``).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from clutch_core.config import ConfigError, read_text

__all__ = ["read_flux_csv", "step_means", "synthetic_launch", "repeat_cycle"]

COLUMNS = ("time_s", "heat_flux_w_m2")


def read_flux_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, heat_flux_w_m2) arrays; bad content raises a one-line :class:`ConfigError`."""
    path = Path(path)
    text = read_text(path)
    rows = list(csv.reader(line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")))
    if not rows:
        raise ConfigError(f"{path}: empty file (need columns {','.join(COLUMNS)})")
    header = [h.strip() for h in rows[0]]
    for col in COLUMNS:
        if col not in header:
            raise ConfigError(f"{path}: missing column '{col}' (header: {','.join(header)})")
    it, iq = header.index(COLUMNS[0]), header.index(COLUMNS[1])
    t, q = [], []
    for n, row in enumerate(rows[1:], start=2):
        try:
            tv, qv = float(row[it]), float(row[iq])
        except (IndexError, ValueError):
            raise ConfigError(f"{path}: line {n}: not a number in {COLUMNS[0]}/{COLUMNS[1]}") from None
        if not math.isfinite(tv):
            raise ConfigError(f"{path}: line {n}: time_s is not finite ({row[it].strip()})")
        if not math.isfinite(qv):
            raise ConfigError(f"{path}: line {n}: heat_flux_w_m2 is not finite ({row[iq].strip()})")
        if qv < 0.0:
            raise ConfigError(f"{path}: line {n}: heat_flux_w_m2 is negative ({qv:g})")
        if t and tv <= t[-1]:
            raise ConfigError(f"{path}: line {n}: time_s not increasing ({tv:g} after {t[-1]:g})")
        t.append(tv)
        q.append(qv)
    if len(t) < 2:
        raise ConfigError(f"{path}: need at least two samples")
    return np.array(t), np.array(q)


def step_means(t_s: np.ndarray, q: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean of the piecewise-linear history over consecutive steps ``dt_s`` from ``t_s[0]``.

    Returns (end time of each step [s], mean flux of the step [W/m^2]); the last partial
    step is dropped.  Exact: differences of the cumulative trapezoidal integral.
    """
    n = int(math.floor((t_s[-1] - t_s[0]) / dt_s + 1e-9))
    edges = t_s[0] + dt_s * np.arange(n + 1)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (q[1:] + q[:-1]) * np.diff(t_s))])
    qe = np.interp(edges, t_s, q)
    k = np.clip(np.searchsorted(t_s, edges, side="right") - 1, 0, len(t_s) - 2)
    integ = cum[k] + 0.5 * (q[k] + qe) * (edges - t_s[k])
    return edges[1:], np.diff(integ) / dt_s


def synthetic_launch(energy_per_pair_j: float, area_m2: float, slip_s: float, rise_s: float,
                     engaged_s: float, dt_s: float) -> np.ndarray:
    """Step-mean flux of one engagement cycle (triangle during slip, then zero) [W/m^2]."""
    q_pk = 2.0 * energy_per_pair_j / (area_m2 * slip_s)
    t = np.array([0.0, rise_s, slip_s, slip_s + engaged_s])
    q = np.array([0.0, q_pk, 0.0, 0.0])
    return step_means(t, q, dt_s)[1]


def repeat_cycle(cycle: np.ndarray, n: int) -> np.ndarray:
    return np.tile(np.asarray(cycle, dtype=float), n)
