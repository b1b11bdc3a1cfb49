"""Measured data: the schema, reading (CSV or rosbag2) and validation.

A *measured data set* is one continuous log (a test rig or a vehicle) holding one or
more engagements.  It is read into :class:`MeasuredData`: a strictly increasing time
vector ``t_s`` [s], a dict of channels (1-D float arrays of the same length, SI units,
the name carries the unit), the engagement index of every sample and the (r, z)
positions of the thermocouples.

CSV schema (``docs/diagnose.md`` is the user documentation)::

    # clutch-measured: 1
    # thermocouple: tc_pp_mid_k r_m=0.0975 z_m=0.004
    t_s,omega_engine_rad_s,omega_clutch_rad_s,actuator_pos_m,engine_torque_nm,...

* required columns: ``t_s`` [s], ``omega_engine_rad_s``, ``omega_clutch_rad_s``
  [rad/s], ``actuator_pos_m`` [m] (throwout bearing position), ``engine_torque_nm``
  [N m] (ECU estimate);
* optional columns: ``engagement`` (integer index, non-decreasing; segmented from
  the slip when absent), ``clutch_torque_nm`` [N m] (bench torque sensor),
  ``vehicle_speed_m_s`` [m/s], ``gear`` (integer, 0 neutral), ``road_grade_rad``
  [rad], ``vehicle_mass_kg`` [kg], and thermocouples ``tc_<name>_k`` [K] each
  declared on a ``# thermocouple:`` line with its radius ``r_m`` and axial depth
  ``z_m`` below the friction surface of the pressure plate.

Validation turns every defect into a one-line :class:`~clutch_core.errors.MeasuredDataError` naming the file and
the problem: a missing required channel, an unknown column, a non-numeric cell, time
not strictly increasing (unsorted or duplicate), NaN runs longer than the configured
limit (shorter dropouts are linearly interpolated and listed in ``notes``), values
outside the plausible range of the channel's SI unit (the usual cause is a unit off
by a factor: rpm for rad/s, mm for m, degC for K; the message names the likely
unit), a truncated or corrupt bag.  The limits live in ``config/diagnose.yaml``
(``diagnose_node.ros__parameters.measured``).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from clutch_core.config import config_dir, load_section, param, read_text
from clutch_core.errors import MeasuredDataError
from clutch_core.units import KELVIN_OFFSET
from clutch_analysis.diagnose_stats import noise_sigma

__all__ = [
    "REQUIRED", "OPTIONAL", "UNIT_HINTS", "MeasuredLimits", "ChannelLimits", "MeasuredData",
    "load_limits", "load_measured", "read_csv", "write_csv", "validate", "segment_engagements",
    "InputSettings", "load_input_settings", "resample_uniform", "lowpass_fir",
]

SCHEMA_VERSION = 1

#: required channel -> meaning
REQUIRED = {
    "t_s": "time [s], strictly increasing",
    "omega_engine_rad_s": "engine (flywheel) speed [rad/s]",
    "omega_clutch_rad_s": "clutch-disc (primary shaft) speed [rad/s]",
    "actuator_pos_m": "throwout bearing position [m]",
    "engine_torque_nm": "engine torque, ECU estimate [N m]",
}
#: optional channel -> meaning (thermocouples ``tc_<name>_k`` come in addition)
OPTIONAL = {
    "engagement": "engagement index (integer, non-decreasing); segmented from the slip when absent",
    "clutch_torque_nm": "transmitted clutch torque, bench torque sensor [N m]",
    "vehicle_speed_m_s": "vehicle speed [m/s]",
    "gear": "engaged gear (integer, 0 = neutral); gear 1 throughout when absent",
    "road_grade_rad": "road grade [rad] (positive uphill); flat road when absent",
    "vehicle_mass_kg": "vehicle test mass [kg]; the nominal mass when absent",
}
#: what a wrong unit usually is, by channel kind (used in the range error message)
UNIT_HINTS = {
    "omega": ("rpm instead of rad/s?", "mrad/s or krpm instead of rad/s?"),
    "pos": ("mm instead of m?", "km instead of m?"),
    "torque": ("N mm instead of N m?", "kN m instead of N m?"),
    "temp": ("mK instead of K?", "degC instead of K?"),
    "speed": ("km/h or mm/s instead of m/s?", "km/s instead of m/s?"),
    "grade": ("percent or degrees instead of rad?", ""),
    "mass": ("g instead of kg?", "t instead of kg?"),
}
_KIND = {
    "omega_engine_rad_s": "omega", "omega_clutch_rad_s": "omega", "actuator_pos_m": "pos",
    "engine_torque_nm": "torque", "clutch_torque_nm": "torque", "vehicle_speed_m_s": "speed",
    "road_grade_rad": "grade", "vehicle_mass_kg": "mass",
}
_TC_RE = re.compile(r"^tc_[a-z0-9_]+_k$")


@dataclass(frozen=True)
class ChannelLimits:
    """Plausible range of one channel kind in SI units."""

    max_abs: float = param("SI", "largest plausible |value|; above it the unit is likely too small", 0.0,
                           lo_open=True)
    min_peak: float = param("SI", "smallest plausible max|value| over a data set; below it the unit is "
                            "likely too large", 0.0)


@dataclass(frozen=True)
class MeasuredLimits:
    """Validation limits of measured data (``config/diagnose.yaml``)."""

    omega: ChannelLimits
    pos: ChannelLimits
    torque: ChannelLimits
    speed: ChannelLimits
    grade: ChannelLimits
    mass: ChannelLimits
    temp_min_k: float = param("K", "lowest plausible temperature (below: degC?)", 0.0)
    temp_max_k: float = param("K", "highest plausible temperature", 0.0, lo_open=True)
    max_dt_s: float = param("s", "largest plausible median sample period (above: ms?)", 0.0, lo_open=True)
    min_dt_s: float = param("s", "smallest plausible median sample period (below: us or ns?)", 0.0,
                            lo_open=True)
    max_gap_factor: float = param("1", "largest allowed time gap / median sample period", 1.0)
    max_nan_run_samples: int = param("samples", "longest NaN run that is interpolated; longer is an error",
                                     0)
    min_samples: int = param("samples", "fewest samples of a data set", 2)
    lock_slip_rad_s: float = param("rad/s", "|slip| below which the clutch counts as locked (segmentation)",
                                   0.0, lo_open=True)
    lock_min_s: float = param("s", "shortest locked interval that ends an engagement (segmentation)",
                              0.0)

    def _validate(self) -> None:
        if self.temp_min_k >= self.temp_max_k:
            raise ValueError("temp_min_k: must be below temp_max_k")
        if self.min_dt_s >= self.max_dt_s:
            raise ValueError("min_dt_s: must be below max_dt_s")


def default_config_path() -> Path:
    return config_dir() / "diagnose.yaml"


def load_limits(path: str | Path | None = None) -> MeasuredLimits:
    """The validation limits from ``config/diagnose.yaml`` (or ``path``)."""
    return load_section(path or default_config_path(), "diagnose_node", MeasuredLimits, key="measured")


@dataclass
class MeasuredData:
    """One measured data set, validated.

    ``channels`` holds every column but ``t_s`` as float arrays of shape ``(n,)``;
    ``engagement`` (int, shape ``(n,)``) numbers the engagements from 0;
    ``thermocouples`` maps a ``tc_<name>_k`` channel to its ``(r_m, z_m)`` position;
    ``notes`` lists what validation repaired (interpolated dropouts, segmentation).
    """

    source: str
    t_s: np.ndarray
    channels: dict[str, np.ndarray]
    engagement: np.ndarray
    thermocouples: dict[str, tuple[float, float]] = field(default_factory=dict)
    meta: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    #: a decimated log keeps its inputs at the logged rate (``t_s``, ``actuator_pos_m``,
    #: ``engine_torque_nm``): the replay evaluates them at its sub-step centres
    inputs_hr: dict[str, np.ndarray] | None = None
    #: sensor noise of a channel of a decimated log [SI]: the noise of the log as it came (MAD of
    #: second differences) times the anti-alias filter's noise gain sqrt(sum h^2); the estimate on
    #: the decimated samples is biased low by the filter's correlation (0.083 for 0.095 K)
    noise_hint: dict[str, float] | None = None

    @property
    def n(self) -> int:
        return int(self.t_s.size)

    @property
    def n_engagements(self) -> int:
        return int(self.engagement.max()) + 1 if self.engagement.size else 0

    def has(self, name: str) -> bool:
        return name in self.channels

    def output_channels(self) -> list[str]:
        """Measured outputs a replay is compared with (the inputs are excluded)."""
        outs = ["omega_engine_rad_s", "omega_clutch_rad_s"]
        outs += [c for c in ("clutch_torque_nm", "vehicle_speed_m_s") if c in self.channels]
        outs += sorted(self.thermocouples)
        return outs

    def select(self, mask: np.ndarray) -> "MeasuredData":
        """A copy restricted to the samples of a boolean ``mask``."""
        return dataclasses.replace(
            self, t_s=self.t_s[mask], channels={k: v[mask] for k, v in self.channels.items()},
            engagement=self.engagement[mask], notes=list(self.notes))


# --------------------------------------------------------------------------- CSV

def _parse_header(lines: Iterable[str], src: str) -> tuple[dict[str, tuple[float, float]], dict[str, float]]:
    tcs: dict[str, tuple[float, float]] = {}
    meta: dict[str, float] = {}
    for raw in lines:
        body = raw.lstrip("#").strip()
        if not body or ":" not in body:
            continue
        key, _, val = body.partition(":")
        key = key.strip()
        val = val.strip()
        if key == "clutch-measured":
            if val != str(SCHEMA_VERSION):
                raise MeasuredDataError(f"{src}: schema version {val!r} not supported (expected {SCHEMA_VERSION})")
        elif key == "thermocouple":
            parts = val.split()
            if not parts or not _TC_RE.match(parts[0]):
                raise MeasuredDataError(f"{src}: thermocouple line {val!r}: name must look like tc_<name>_k")
            kv = dict(p.split("=", 1) for p in parts[1:] if "=" in p)
            try:
                r_m, z_m = float(kv["r_m"]), float(kv["z_m"])
            except (KeyError, ValueError):
                raise MeasuredDataError(f"{src}: thermocouple {parts[0]}: needs numeric r_m=... z_m=...") from None
            if not (0.0 < r_m < 1.0 and 0.0 <= z_m < 0.1):
                raise MeasuredDataError(f"{src}: thermocouple {parts[0]}: position r_m={r_m:g} z_m={z_m:g} "
                                  "implausible (metres expected)")
            tcs[parts[0]] = (r_m, z_m)
        else:
            try:
                meta[key] = float(val)
            except ValueError:
                pass  # free-text header lines (e.g. a description) are kept out of the data
    return tcs, meta


def read_csv(path: str | Path, limits: MeasuredLimits | None = None) -> MeasuredData:
    """Read and validate a measured-data CSV file."""
    path = Path(path)
    src = str(path)
    text = read_text(path)
    lines = text.splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if ln.strip() and not ln.startswith("#")]
    if not body:
        raise MeasuredDataError(f"{src}: no header row (empty file?)")
    tcs, meta = _parse_header(comments, src)
    reader = csv.reader(io.StringIO("\n".join(body)))
    header = [h.strip() for h in next(reader)]
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise MeasuredDataError(f"{src}: column {dup!r} appears twice")
    rows = list(reader)
    cols: dict[str, np.ndarray] = {}
    data = np.full((len(rows), len(header)), np.nan)
    for i, row in enumerate(rows):
        if len(row) != len(header):
            raise MeasuredDataError(f"{src}: row {i + 2}: {len(row)} fields, header has {len(header)} (truncated?)")
        for j, cell in enumerate(row):
            cell = cell.strip()
            if cell == "" or cell.lower() in ("nan", "na", "null"):
                continue
            try:
                data[i, j] = float(cell)
            except ValueError:
                raise MeasuredDataError(f"{src}: row {i + 2}, column {header[j]}: not a number ({cell!r})") from None
    for j, h in enumerate(header):
        cols[h] = data[:, j]
    return validate(cols, source=src, thermocouples=tcs, meta=meta, limits=limits)


def write_csv(data: MeasuredData, path: str | Path, *, comment: str | None = None) -> None:
    """Write ``data`` in the CSV schema (refuses to overwrite an existing file)."""
    path = Path(path)
    if path.exists():
        raise MeasuredDataError(f"{path}: already exists (refusing to overwrite)")
    names = ["t_s"] + (["engagement"]) + [c for c in data.channels if c != "engagement"]
    cols = [data.t_s, data.engagement.astype(float)] + [data.channels[c] for c in names[2:]]
    out = io.StringIO()
    out.write(f"# clutch-measured: {SCHEMA_VERSION}\n")
    if comment:
        for ln in comment.splitlines():
            out.write(f"# {ln}\n")
    for k, v in data.meta.items():
        out.write(f"# {k}: {v!r}\n")
    for name, (r_m, z_m) in data.thermocouples.items():
        out.write(f"# thermocouple: {name} r_m={r_m!r} z_m={z_m!r}\n")
    out.write(",".join(names) + "\n")
    ints = {"engagement", "gear"}
    fmt = ["%.6f"] + ["%d" if n in ints else "%.7g" for n in names[1:]]
    arr = np.column_stack(cols)
    for row in arr:
        out.write(",".join("" if not math.isfinite(v) else (f % v) for f, v in zip(fmt, row)) + "\n")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(out.getvalue())


# --------------------------------------------------------------------------- validation

def _nan_runs(x: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of every run of NaN in ``x``."""
    bad = np.isnan(x)
    if not bad.any():
        return []
    d = np.diff(np.concatenate(([0], bad.astype(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), (ends - starts).tolist()))


def _check_range(name: str, x: np.ndarray, lim: ChannelLimits, kind: str, src: str) -> None:
    peak = float(np.nanmax(np.abs(x))) if x.size else 0.0
    small, large = UNIT_HINTS[kind]
    if peak > lim.max_abs:
        i = int(np.nanargmax(np.abs(x)))
        raise MeasuredDataError(f"{src}: {name}: |value| {peak:.4g} at sample {i} exceeds plausible {lim.max_abs:g} "
                          f"(unit off? {small})")
    if peak < lim.min_peak:
        raise MeasuredDataError(f"{src}: {name}: largest |value| {peak:.4g} below plausible {lim.min_peak:g} "
                          f"(unit off? {large})")


def validate(cols: dict[str, np.ndarray], *, source: str, thermocouples: dict[str, tuple[float, float]] | None
             = None, meta: dict[str, float] | None = None, limits: MeasuredLimits | None = None
             ) -> MeasuredData:
    """Check raw columns against the schema and return :class:`MeasuredData`.

    ``cols`` maps column names to float arrays (NaN for empty cells).
    """
    src = source
    lim = limits or load_limits()
    tcs = dict(thermocouples or {})
    notes: list[str] = []
    for name in REQUIRED:
        if name not in cols:
            raise MeasuredDataError(f"{src}: missing required channel {name} ({REQUIRED[name]})")
    for name in cols:
        if name in REQUIRED or name in OPTIONAL:
            continue
        if _TC_RE.match(name):
            if name not in tcs:
                raise MeasuredDataError(f"{src}: thermocouple column {name}: no '# thermocouple: {name} r_m=.. z_m=..' "
                                  "line gives its position")
            continue
        raise MeasuredDataError(f"{src}: unknown column {name!r} (schema: {', '.join(REQUIRED)}, optional "
                          f"{', '.join(OPTIONAL)}, tc_<name>_k)")
    for name in tcs:
        if name not in cols:
            raise MeasuredDataError(f"{src}: thermocouple {name} declared but no column {name}")
    n = int(np.asarray(cols["t_s"]).size)
    if n < lim.min_samples:
        raise MeasuredDataError(f"{src}: only {n} samples (need at least {lim.min_samples})")
    t = np.asarray(cols["t_s"], dtype=float)
    if np.isnan(t).any():
        i = int(np.flatnonzero(np.isnan(t))[0])
        raise MeasuredDataError(f"{src}: t_s: missing time at sample {i}")
    dt = np.diff(t)
    if (dt == 0).any():
        i = int(np.flatnonzero(dt == 0)[0]) + 1
        raise MeasuredDataError(f"{src}: t_s: duplicate time {t[i]:.6g} s at sample {i}")
    if (dt < 0).any():
        i = int(np.flatnonzero(dt < 0)[0]) + 1
        raise MeasuredDataError(f"{src}: t_s: not sorted, time goes back from {t[i - 1]:.6g} to {t[i]:.6g} s "
                          f"at sample {i}")
    med = float(np.median(dt))
    if med > lim.max_dt_s:
        raise MeasuredDataError(f"{src}: t_s: median sample period {med:.4g} s exceeds plausible {lim.max_dt_s:g} s "
                          "(unit off? ms instead of s?)")
    if med < lim.min_dt_s:
        raise MeasuredDataError(f"{src}: t_s: median sample period {med:.4g} s below plausible {lim.min_dt_s:g} s "
                          "(unit off? us or ns instead of s?)")
    if dt.max() > lim.max_gap_factor * med:
        i = int(np.argmax(dt)) + 1
        raise MeasuredDataError(f"{src}: t_s: gap of {dt.max():.4g} s before sample {i} (t={t[i]:.6g} s) is more than "
                          f"{lim.max_gap_factor:g} sample periods (truncated or spliced log?)")
    out: dict[str, np.ndarray] = {}
    for name, raw in cols.items():
        if name == "t_s":
            continue
        x = np.asarray(raw, dtype=float).copy()
        if x.size != n:
            raise MeasuredDataError(f"{src}: {name}: {x.size} samples, t_s has {n}")
        runs = _nan_runs(x)
        if runs and len(runs) == 1 and runs[0][1] == n and name not in REQUIRED:
            continue  # an empty optional column is an absent channel
        for start, length in runs:
            if length > lim.max_nan_run_samples:
                raise MeasuredDataError(f"{src}: {name}: NaN run of {length} samples from t={t[start]:.6g} s "
                                  f"(limit {lim.max_nan_run_samples})")
            if start == 0 or start + length == n:
                raise MeasuredDataError(f"{src}: {name}: NaN at the {'start' if start == 0 else 'end'} of the data "
                                  "cannot be interpolated")
        if runs:
            bad = np.isnan(x)
            x[bad] = np.interp(t[bad], t[~bad], x[~bad])
            notes.append(f"{name}: {int(bad.sum())} NaN samples in {len(runs)} dropouts interpolated")
        if name in ("engagement", "gear"):
            if not np.all(x == np.round(x)):
                i = int(np.flatnonzero(x != np.round(x))[0])
                raise MeasuredDataError(f"{src}: {name}: not an integer at sample {i} ({x[i]!r})")
        out[name] = x
    for name, kind in _KIND.items():
        if name in out:
            _check_range(name, out[name], getattr(lim, kind), kind, src)
    for name in tcs:
        x = out[name]
        lo, hi = float(x.min()), float(x.max())
        if lo < lim.temp_min_k:
            raise MeasuredDataError(f"{src}: {name}: {lo:.4g} below plausible {lim.temp_min_k:g} K (unit off? "
                              f"{UNIT_HINTS['temp'][1]})")
        if hi > lim.temp_max_k:
            raise MeasuredDataError(f"{src}: {name}: {hi:.4g} above plausible {lim.temp_max_k:g} K (unit off? "
                              f"{UNIT_HINTS['temp'][0]})")
    if "gear" in out and (out["gear"].min() < -1 or out["gear"].max() > 16):
        raise MeasuredDataError(f"{src}: gear: values outside -1..16")
    if "vehicle_mass_kg" in out and out["vehicle_mass_kg"].min() <= 0:
        raise MeasuredDataError(f"{src}: vehicle_mass_kg: must be positive")
    if "engagement" in out:
        e = out.pop("engagement")
        if (np.diff(e) < 0).any():
            i = int(np.flatnonzero(np.diff(e) < 0)[0]) + 1
            raise MeasuredDataError(f"{src}: engagement: index decreases at sample {i}")
        _, eng = np.unique(e, return_inverse=True)
        eng = eng.astype(int)
    else:
        eng = segment_engagements(t, out["omega_engine_rad_s"] - out["omega_clutch_rad_s"], lim)
        notes.append(f"engagement: no column, {int(eng.max()) + 1} engagements segmented from the slip")
    return MeasuredData(source=src, t_s=t, channels=out, engagement=eng, thermocouples=tcs,
                        meta=dict(meta or {}), notes=notes)


def segment_engagements(t_s: np.ndarray, slip_rad_s: np.ndarray, lim: MeasuredLimits) -> np.ndarray:
    """Engagement index per sample: a new engagement starts where a locked interval
    (``|slip| < lock_slip_rad_s`` for at least ``lock_min_s``) ends."""
    locked = np.abs(slip_rad_s) < lim.lock_slip_rad_s
    eng = np.zeros(t_s.size, dtype=int)
    k = 0
    i = 0
    n = t_s.size
    while i < n:
        if locked[i]:
            j = i
            while j < n and locked[j]:
                j += 1
            if t_s[j - 1] - t_s[i] >= lim.lock_min_s and j < n:
                k += 1
                eng[j:] = k
            i = j
        else:
            i += 1
    return eng


# --------------------------------------------------------------------------- entry point

def load_measured(path: str | Path, limits: MeasuredLimits | None = None) -> MeasuredData:
    """Read a measured data set: a ``.csv`` file or a rosbag2 (directory, ``.mcap`` or ``.db3``)."""
    path = Path(path)
    if not path.exists():
        raise MeasuredDataError(f"{path}: not found")
    if path.is_file() and path.suffix.lower() == ".csv":
        return read_csv(path, limits)
    cols, tcs, meta = read_bag_columns(path)
    return validate(cols, source=str(path), thermocouples=tcs, meta=meta, limits=limits)


# --------------------------------------------------------------------------- rosbag2

#: topic -> channel.  Scalar topics are ``std_msgs/msg/Float64`` (value in the channel's
#: SI unit) timed by the bag's log (receive) time [ns]; a ``tc_<name>_k`` topic may also be
#: ``sensor_msgs/msg/Temperature`` (degC by that message's definition, converted to K),
#: timed like ``measurements`` by its header stamp.  Topic names may be relative or fully
#: qualified (``/measurements``, ``/car1/measurements``).
BAG_TOPICS = {
    "omega_engine_rad_s": ("engine_speed", "measured/omega_engine_rad_s"),
    "omega_clutch_rad_s": ("clutch_speed", "measured/omega_clutch_rad_s"),
    "actuator_pos_m": ("actuator_position", "measured/actuator_pos_m"),
    "engine_torque_nm": ("engine_torque", "measured/engine_torque_nm"),
    "clutch_torque_nm": ("clutch_torque", "measured/clutch_torque_nm"),
    "vehicle_speed_m_s": ("vehicle_speed", "measured/vehicle_speed_m_s"),
    "gear": ("gear", "measured/gear"),
}


#: the project's graph (clutch_tcu/ros/topics.py): ``measurements`` is a
#: ``sensor_msgs/msg/JointState`` with rows (name, field) -> channel
JOINTSTATE_TOPIC = "measurements"
JOINTSTATE_ROWS = (
    ("engine", "velocity", "omega_engine_rad_s"),
    ("engine", "effort", "engine_torque_nm"),
    ("clutch_disc", "velocity", "omega_clutch_rad_s"),
    ("actuator", "position", "actuator_pos_m"),
    ("gearbox", "position", "gear"),
)


def _bag_dir(path: Path) -> Path:
    if path.is_dir():
        return path
    if (path.parent / "metadata.yaml").exists():
        return path.parent
    raise MeasuredDataError(f"{path}: not a rosbag2 (no metadata.yaml next to it) and not a .csv file")


def read_bag_columns(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, tuple[float, float]],
                                                  dict[str, float]]:
    """Channels of a rosbag2 resampled on the time base of ``omega_engine_rad_s``.

    Returns raw columns for :func:`validate`.  A truncated or corrupt bag, a bag with
    no known topic, or a channel topic without messages is a one-line ``MeasuredDataError``.
    """
    path = Path(path)
    bagdir = _bag_dir(path)
    try:
        from rosbags.highlevel import AnyReader
    except ImportError:  # pragma: no cover - pinned dependency
        raise MeasuredDataError(f"{path}: reading bags needs the 'rosbags' package") from None
    lookup = {}
    for ch, topics in BAG_TOPICS.items():
        for tp in topics:
            lookup[tp.strip("/")] = ch
    series: dict[str, tuple[list[int], list[float]]] = {}
    tcs: dict[str, tuple[float, float]] = {}
    try:
        with AnyReader([bagdir]) as reader:
            conns = []
            for c in reader.connections:
                name = c.topic.strip("/")
                base = name.rsplit("/", 1)[-1]
                if base == JOINTSTATE_TOPIC and c.msgtype.endswith("JointState"):
                    conns.append((c, JOINTSTATE_TOPIC))
                    continue
                ch = lookup.get(name) or (base if _TC_RE.match(base) else None)
                if ch is not None:
                    conns.append((c, ch))
            if not conns:
                raise MeasuredDataError(f"{path}: bag has none of the measured-data topics ({JOINTSTATE_TOPIC}, "
                                  f"{', '.join(t[0] for t in BAG_TOPICS.values())})")
            chan_of = {c.id: ch for c, ch in conns}
            # per connection: (log time, header stamp or None, channel, value)
            samples: dict[int, list[tuple[int, int | None, str, float]]] = {}
            for c, ts, raw in reader.messages(connections=[c for c, _ in conns]):
                msg = reader.deserialize(raw, c.msgtype)
                ch = chan_of[c.id]
                rows = samples.setdefault(c.id, [])
                header = getattr(msg, "header", None)
                st = (int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)) if header else None
                if ch == JOINTSTATE_TOPIC:
                    for row, field_name, chan in JOINTSTATE_ROWS:
                        if row in msg.name:
                            k = list(msg.name).index(row)
                            arr = getattr(msg, field_name)
                            if k < len(arr):
                                rows.append((int(ts), st, chan, float(arr[k])))
                    continue
                if hasattr(msg, "temperature"):
                    val = float(msg.temperature) + KELVIN_OFFSET
                else:
                    val = float(msg.data)
                rows.append((int(ts), st, ch, val))
            # the sample time is the header stamp where the messages carry one (the log time
            # is the recorder's receive time), the log time for headerless ones (Float64) or
            # a writer that left every stamp at zero
            for rows in samples.values():
                stamped = any(st for _, st, _, _ in rows)
                for ts, st, chan, val in rows:
                    s_ = series.setdefault(chan, ([], []))
                    s_[0].append(st if stamped else ts)
                    s_[1].append(val)
    except MeasuredDataError:
        raise
    except Exception as exc:  # rosbags raises several types for truncated/corrupt storage
        msg = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
        raise MeasuredDataError(f"{path}: truncated or corrupt bag ({msg})") from None
    if "omega_engine_rad_s" not in series:
        raise MeasuredDataError(f"{path}: missing required channel omega_engine_rad_s (topic "
                          f"{JOINTSTATE_TOPIC} row engine, or {BAG_TOPICS['omega_engine_rad_s'][0]})")
    t_ns = np.asarray(series["omega_engine_rad_s"][0], dtype=np.int64)
    cols: dict[str, np.ndarray] = {"t_s": (t_ns - t_ns[0]) * 1e-9}
    for ch, (ts, vals) in series.items():
        ts_a = np.asarray(ts, dtype=np.int64)
        v = np.asarray(vals, dtype=float)
        order = np.argsort(ts_a, kind="stable")
        ts_a, v = ts_a[order], v[order]
        if ch == "gear":
            idx = np.clip(np.searchsorted(ts_a, t_ns, side="right") - 1, 0, v.size - 1)
            cols[ch] = v[idx]
        else:
            cols[ch] = np.interp(t_ns.astype(float), ts_a.astype(float), v)
    # a bag stamps the first engine-speed message at t=0; thermocouple positions come from
    # the bag's metadata.yaml custom data when present ("tc_<name>_k": "r_m z_m")
    meta: dict[str, float] = {}
    try:
        import yaml
        info = yaml.safe_load((bagdir / "metadata.yaml").read_text()) or {}
        custom = (info.get("rosbag2_bagfile_information") or {}).get("custom_data") or {}
        for k, v in custom.items():
            if _TC_RE.match(str(k)):
                r_m, z_m = (float(x) for x in str(v).split())
                tcs[str(k)] = (r_m, z_m)
    except (OSError, ValueError, TypeError, AttributeError):
        pass
    for ch in list(cols):
        if _TC_RE.match(ch) and ch not in tcs:
            raise MeasuredDataError(f"{path}: thermocouple topic {ch}: no position in metadata.yaml custom_data")
    return cols, tcs, meta


# --------------------------------------------------------------------------- data as it comes

#: channels that hold a value until the next sample (resampled by the previous sample, never filtered)
STEP_CHANNELS = ("gear", "road_grade_rad", "vehicle_mass_kg")


@dataclass(frozen=True)
class InputSettings:
    """How the diagnosis takes data as it comes (``config/diagnose.yaml`` ``input``)."""

    jitter_tol: float = param("-", "largest |period - median period| / median period still taken as uniform "
                              "sampling", 0.0, 0.5)
    decimate_min_ratio: float = param("-", "replay period / sample period from which a log is low-pass filtered "
                                      "and decimated to the replay period", 1.0)
    fir_periods: float = param("-", "half length of the anti-alias FIR filter in replay periods", 1.0, 20.0)
    max_delay_s: float = param("s", "largest channel delay searched", 0.0, 1.0, lo_open=True)
    min_delay_s: float = param("s", "smallest channel delay corrected", 0.0)
    warm_start_k: float = param("K", "a log whose thermocouple starts this far above the nominal initial "
                                "temperature starts warm (its initial temperature is fitted)", 0.0)
    pre_heat_max_w_m2: float = param("W/m^2", "largest pre-start flux searched for a log that starts "
                                     "mid-engagement", 0.0, lo_open=True)
    initial_temp_span_k: float = param("K", "initial-temperature search range (around a warm thermocouple start; "
                                       "above nominal for a log without thermocouple that starts mid-engagement)",
                                       0.0)


def load_input_settings(path: str | Path | None = None) -> InputSettings:
    return load_section(path or default_config_path(), "diagnose_node", InputSettings, key="input")


def lowpass_fir(x: np.ndarray, cutoff_ratio: float, half_taps: int) -> np.ndarray:
    """Zero-phase low-pass of uniformly sampled ``x``: a Hamming-windowed sinc with cutoff
    ``cutoff_ratio`` x the sample rate, ``2 half_taps + 1`` taps, unit DC gain, centred (no delay:
    a delay would read as an actuator lag), ends padded with the end values."""
    h = _fir(cutoff_ratio, half_taps)
    xp = np.pad(np.asarray(x, float), half_taps, mode="edge")
    return np.convolve(xp, h, mode="valid")


def _fir(cutoff_ratio: float, half_taps: int) -> np.ndarray:
    n = np.arange(-half_taps, half_taps + 1)
    h = 2.0 * cutoff_ratio * np.sinc(2.0 * cutoff_ratio * n) * np.hamming(n.size)
    return h / h.sum()


def resample_uniform(data: MeasuredData, period_s: float, settings: InputSettings) -> tuple[MeasuredData, list[str]]:
    """``data`` on a uniform grid for a replay at ``period_s``, with what was done as notes.

    * non-uniform stamps (jitter beyond ``jitter_tol`` of the median period): linear
      interpolation onto a uniform grid at the median period;
    * a log faster than the replay by at least ``decimate_min_ratio`` (1 kHz for a 100 Hz
      replay): anti-alias low-pass (:func:`lowpass_fir`, cutoff at the Nyquist rate of the
      replay, so the decimated sensor noise stays white) and samples every ``period_s``.  The
      replay interpolates its inputs linearly over a period and compares at its grid, so
      content above that Nyquist rate is not modelled; the filter passes the driveline modes
      (shuffle ~2.7 Hz, disc ~9 Hz) within 0.4 % (81 taps for 1 kHz -> 100 Hz: gain 1.0005 at
      2.7 Hz, 1.004 at 9 Hz, 0.998 at 30 Hz, 0.50 at 50 Hz);
    * a slower log (50 Hz) is left as it is (the replay interpolates it).
    Step channels (:data:`STEP_CHANNELS`) and the engagement index take the previous sample.
    """
    t = data.t_s
    dt = np.diff(t)
    med = float(np.median(dt))
    notes: list[str] = []
    jit = float(np.max(np.abs(dt - med))) / med
    decimate = period_s / med >= settings.decimate_min_ratio
    if jit <= settings.jitter_tol and not decimate:
        return data, notes
    ch = data.channels
    eng = data.engagement
    hint = None
    if jit > settings.jitter_tol:
        # the grid period: the mean period (the median of jittered periods is off by ~1 %), the
        # replay's when within the tolerance of it (no second interpolation in the replay)
        med = (t[-1] - t[0]) / (t.size - 1)
        if abs(med - period_s) <= settings.jitter_tol * period_s:
            med = period_s
        decimate = period_s / med >= settings.decimate_min_ratio
        tu = t[0] + med * np.arange(int(np.floor((t[-1] - t[0]) / med + 1e-9)) + 1)
        # white noise interpolated at fraction f between two stamps has the variance
        # (1 - f)^2 + f^2 of one sample: the resampled noise is the log's times its RMS gain (the
        # estimate on the resampled trace read 0.09 for 0.15 rad/s with +-3 ms jitter at 100 Hz)
        j = np.clip(np.searchsorted(t, tu, side="right") - 1, 0, t.size - 2)
        f = np.clip((tu - t[j]) / (t[j + 1] - t[j]), 0.0, 1.0)
        g_int = float(np.sqrt(np.mean((1.0 - f) ** 2 + f ** 2)))
        hint = {k: noise_sigma(v) * g_int for k, v in ch.items() if k not in STEP_CHANNELS}
        ch, eng = _on_grid(t, ch, eng, tu, lambda x: x)
        notes.append(f"t_s: non-uniform stamps (periods {dt.min() * 1e3:.3g}-{dt.max() * 1e3:.3g} ms): resampled "
                     f"onto a uniform {med * 1e3:.3g} ms grid")
        t = tu
    if decimate:
        ratio = period_s / med
        half = int(np.ceil(settings.fir_periods * ratio))
        tg = t[0] + period_s * np.arange(int(np.floor((t[-1] - t[0]) / period_s + 1e-9)) + 1)
        inputs_hr = {"t_s": t, "actuator_pos_m": ch["actuator_pos_m"], "engine_torque_nm": ch["engine_torque_nm"]}
        gain = float(np.sqrt(np.sum(_fir(0.5 / ratio, half) ** 2)))
        hint = {k: (hint[k] if hint else noise_sigma(v)) * gain for k, v in ch.items() if k not in STEP_CHANNELS}
        ch, eng = _on_grid(t, ch, eng, tg, lambda x: lowpass_fir(x, 0.5 / ratio, half))
        notes.append(f"t_s: {1.0 / med:.4g} Hz log low-pass filtered (zero-phase FIR, {2 * half + 1} taps, cutoff "
                     f"{0.5 / period_s:.4g} Hz) and decimated to the replay's {1.0 / period_s:.4g} Hz")
        t = tg
    return dataclasses.replace(data, t_s=t, channels=ch, engagement=eng, notes=list(data.notes) + notes,
                               inputs_hr=inputs_hr if decimate else data.inputs_hr,
                               noise_hint=hint if hint is not None else data.noise_hint), notes


def _on_grid(t, ch, eng, tg, filt):
    prev = np.clip(np.searchsorted(t, tg + 1e-12, side="right") - 1, 0, t.size - 1)
    out = {}
    for k, v in ch.items():
        out[k] = v[prev] if k in STEP_CHANNELS else np.interp(tg, t, filt(v))
    return out, eng[prev]
