"""Read a graph run's rosbag2 back into the simulator's series (bag playback analysis).

Only the bag is read (``rosbags``; no simulation, no ROS installation needed).  The
series has one sample per control period ``j`` at the END of the period, like
:func:`clutch_sim.simulator.simulate` (layout of the topics:
:mod:`clutch_core.topics`):

* truth samples (``truth/*``) stamped ``t_{j+1} = (j+1) dt``;
* the command of period ``j`` (``commands``) stamped ``t_j``;
* the observer's estimate at the end of period ``j`` stamped ``t_{j+1}``
  (series keys ``est_interface_mean_k`` ...).

Inner/outer radius temperatures published every N steps are linearly interpolated onto
the control-period grid.  Per-engagement figures come from
:func:`clutch_analysis.metrics.engagement_metrics` (the same code as ``clutch simulate``);
this module adds what only a graph run has: the observer's error, missed deadlines,
commands that never arrived and the nodes' fault reports on ``diagnostics``.

Topic names: a bag of ``clutch run`` holds fully qualified names (``/truth/driveline``, or
``/car1/truth/driveline`` for a graph in a namespace; bags written before held the relative
names beside ``/clock``).  The reader finds the graph's namespace from the
``truth/driveline`` topic and maps every name back to the graph's own
(:mod:`clutch_core.topics` spelling: relative, ``/clock`` absolute), so either kind reads the
same.  Times: every table is keyed by the header stamp; the series' ``t_s`` (and the faults'
times) count from the run's ``t0`` (``graph/parameters`` ``stamp_epoch_ns``: 0 in lockstep,
the plant's ROS time at step 0 in real time), so both modes give the same figures (the bag's log time is the
recorder's receive time, :mod:`clutch_ros.recorder`, which in lockstep follows the last
``/clock`` and is no sample time).

A bag that cannot be read (missing, truncated, corrupt, not a graph run) raises
:class:`clutch_core.errors.BagError` with one line.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from clutch_core.errors import BagError
from clutch_core import topics as T
from clutch_analysis.metrics import engagement_metrics
from clutch_core.units import KELVIN_OFFSET

__all__ = ["BagData", "read_bag", "bag_series", "analyze_bag", "stamp_epoch_ns", "raw_messages", "graph_names", "cdr_stamp_ns",
           "STAMPED_TYPES"]

_MEAS_ROWS = ("engine", "clutch_disc", "actuator", "gearbox")


@dataclass
class BagData:
    path: Path
    control_period_ns: int
    parameters: dict
    series: dict
    counts: dict
    diagnostics: list = field(default_factory=list)   # (stamp_ns, node, level, message, values)
    timing: list = field(default_factory=list)


def _open_reader(path: Path):
    from rosbags.rosbag2 import Reader
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: bag not found")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises several types for a bad bag
        raise BagError(f"{path}: not a readable rosbag2 ({_one_line(exc)})") from None
    return reader


def _one_line(exc) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


#: message types whose first field is a builtin_interfaces/Time (header.stamp or clock)
STAMPED_TYPES = frozenset({
    "rosgraph_msgs/msg/Clock", "sensor_msgs/msg/JointState", "sensor_msgs/msg/Temperature",
    "diagnostic_msgs/msg/DiagnosticArray",
})


def cdr_stamp_ns(data: bytes) -> int:
    """The builtin_interfaces/Time at the start of a CDR payload (after the 4-byte
    encapsulation header) [ns]: ``header.stamp`` (``clock`` of a Clock) of a
    :data:`STAMPED_TYPES` message."""
    endian = "<" if data[1] == 1 else ">"
    sec, nsec = struct.unpack_from(endian + "iI", data, 4)
    return sec * 1_000_000_000 + nsec


def graph_names(bag_topics) -> dict[str, str]:
    """Bag topic name -> the graph's name (:mod:`clutch_core.topics`): the namespace of the
    ``truth/driveline`` topic taken off (``/car1/commands`` -> ``commands``), the graph's
    absolute names (``/clock``) kept; names outside the namespace are kept as they are."""
    bag_topics = list(bag_topics)
    absolute = {t for t in T.TOPIC_TYPES if t.startswith("/")}
    prefix = None
    for name in bag_topics:
        if name == T.TRUTH_DRIVELINE or name.endswith("/" + T.TRUTH_DRIVELINE):
            prefix = name[: len(name) - len(T.TRUTH_DRIVELINE)]
            break
    out = {}
    for name in bag_topics:
        if name in absolute or prefix is None or not name.startswith(prefix) or not prefix:
            out[name] = name
        else:
            out[name] = name[len(prefix):]
    return out


def raw_messages(path, bag_names: bool = False):
    """Every (topic, msgtype, log_time_ns, raw CDR bytes) of the bag, in log-time order (a
    tie in the order written).  ``topic``: the graph's name (:func:`graph_names`), or the
    bag's own with ``bag_names``.  The log time is the recorder's receive time; the sample
    time is the payload's header stamp (:func:`cdr_stamp_ns`)."""
    reader = _open_reader(Path(path))
    try:
        names = graph_names(c.topic for c in reader.connections)
        for conn, t, raw in reader.messages():
            yield (conn.topic if bag_names else names[conn.topic]), conn.msgtype, t, bytes(raw)
    except Exception as exc:  # noqa: BLE001
        raise BagError(f"{path}: bag is truncated or corrupt ({_one_line(exc)})") from None
    finally:
        reader.close()


def _stamp(msg) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def read_bag(path) -> BagData:
    """Deserialize the graph's topics of the bag at ``path`` into per-stamp tables."""
    import yaml
    from rosbags.typesys import Stores, get_typestore


    path = Path(path)
    store = get_typestore(Stores.ROS2_JAZZY)
    reader = _open_reader(path)
    tables: dict[str, dict[int, object]] = {}
    params = None
    diags, timing = [], []
    counts: dict[str, int] = {}
    try:
        conns = [c for c in reader.connections]
        names = graph_names(c.topic for c in conns)
        for conn, _t, raw in reader.messages(connections=conns):
            topic = names[conn.topic]
            counts[topic] = counts.get(topic, 0) + 1
            try:
                msg = store.deserialize_cdr(raw, conn.msgtype)
            except Exception:  # noqa: BLE001 - one undecodable message (a foreign writer's): skipped, counted
                key = f"{topic} (undecodable)"
                counts[key] = counts.get(key, 0) + 1
                continue
            if topic == T.PARAMETERS:
                params = yaml.safe_load(msg.data)
            elif topic in (T.DIAGNOSTICS, T.TIMING):
                for st in msg.status:
                    rec = (_stamp(msg), st.name, int(st.level), st.message, {kv.key: kv.value for kv in st.values})
                    (diags if topic == T.DIAGNOSTICS else timing).append(rec)
            elif topic == T.CLOCK:
                continue
            else:
                tables.setdefault(topic, {})[_stamp(msg)] = msg   # a repeated stamp: last wins
    except BagError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise BagError(f"{path}: bag is truncated or corrupt ({_one_line(exc)})") from None
    finally:
        reader.close()
    if params is None or T.TRUTH_DRIVELINE not in tables:
        raise BagError(f"{path}: not a clutch graph run (no {T.PARAMETERS} or {T.TRUTH_DRIVELINE} messages)")
    dt_ns = int(params["control_period_ns"])
    t0 = stamp_epoch_ns(params)
    series = bag_series(tables, dt_ns, int(params.get("graph", {}).get("radial_every_steps", 1)), t0)
    return BagData(path=path, control_period_ns=dt_ns, parameters=params, series=series, counts=counts,
                   diagnostics=sorted(diags, key=lambda r: r[0]), timing=sorted(timing, key=lambda r: r[0]))


def stamp_epoch_ns(params: dict) -> int:
    """``t0`` of a run's stamps (``graph/parameters`` ``stamp_epoch_ns``): 0 in lockstep (sim
    time ``k*dt``), the plant's ROS time at step 0 in real time; 0 for bags without it."""
    return int(params.get("stamp_epoch_ns") or 0)


def _rows(msg):
    return {n: i for i, n in enumerate(msg.name)}


def bag_series(tables: dict, dt_ns: int, radial_every: int = 1, t0_ns: int = 0) -> dict:
    """Tables (topic -> {stamp_ns: message}) -> the simulator's series layout.

    ``t_s`` is the time since the run's ``t0_ns`` (:func:`stamp_epoch_ns`), so a real-time
    bag (ROS-time stamps ~1.8e9 s) gives the same series as a lockstep one (sim time).

    ``radial_every``: the inner/outer radius temperatures come every N steps
    (``graph.radial_every_steps``); they are interpolated, but not across a gap of more
    than 2 N steps (a lost observer), which stays NaN like a missing mean-radius sample.
    """

    drive = tables[T.TRUTH_DRIVELINE]
    stamps = np.array(sorted(drive), dtype=np.int64)
    n = stamps.size
    s: dict[str, np.ndarray] = {"t_s": (stamps - np.int64(t0_ns)) * 1e-9}
    nan = np.full(n, np.nan)

    def col(topic, row, fld, shift_ns=0):
        tab = tables.get(topic, {})
        out = nan.copy()
        for i, st in enumerate(stamps):
            m = tab.get(int(st) + shift_ns)
            if m is not None:
                r = _rows(m)
                if row in r:
                    out[i] = getattr(m, fld)[r[row]]
        return out

    s["omega_engine_rad_s"] = col(T.TRUTH_DRIVELINE, "engine", "velocity")
    s["omega_clutch_rad_s"] = col(T.TRUTH_DRIVELINE, "clutch_disc", "velocity")
    s["slip_rad_s"] = col(T.TRUTH_DRIVELINE, "clutch", "velocity")
    s["actuator_pos_m"] = col(T.TRUTH_DRIVELINE, "actuator", "position")
    s["engine_torque_nm"] = col(T.TRUTH_DRIVELINE, "engine", "effort")
    s["clutch_torque_nm"] = col(T.TRUTH_DRIVELINE, "clutch", "effort")
    s["vehicle_speed_m_s"] = col(T.TRUTH_DRIVELINE, "vehicle", "velocity")
    s["gear"] = np.nan_to_num(col(T.TRUTH_DRIVELINE, "gearbox", "position")).round().astype(int)
    for row in T.CLUTCH_STATE_ROWS:
        s[row] = col(T.TRUTH_CLUTCH_STATE, row, "position")
    s["locked"] = s["locked"] > 0.5
    s["engagement"] = np.nan_to_num(s["engagement"], nan=-1).round().astype(int)
    # command of period j is stamped t_j = t_{j+1} - dt
    s["actuator_pos_cmd_m"] = col(T.COMMANDS, "actuator", "position", -dt_ns)
    s["engine_torque_cmd_nm"] = col(T.COMMANDS, "engine", "effort", -dt_ns)
    s["clutch_torque_est_nm"] = col(T.COMMANDS, "clutch", "effort", -dt_ns)
    s["slip_meas_rad_s"] = col(T.COMMANDS, "clutch", "velocity", -dt_ns)
    s["omega_engine_ref_rad_s"] = col(T.COMMANDS, "engine_ref", "velocity", -dt_ns)
    s["omega_clutch_ref_rad_s"] = col(T.COMMANDS, "clutch_ref", "velocity", -dt_ns)
    mode = col(T.COMMANDS, "mode", "position", -dt_ns)
    s["command_received"] = np.isfinite(mode)
    s["mode"] = np.nan_to_num(mode, nan=-1).round().astype(int)
    # mean radius: every step from truth/clutch_state (set above) and observer/estimate; the
    # other radii from the Temperature topics (every radial_every steps).  Bags of the
    # earlier layout carried the mean radius every step on the Temperature topics instead.
    for surf in T.SURFACES:
        s[f"est_{surf}_mean_k"] = col(T.OBSERVER_ESTIMATE, f"{surf}_mean_k", "position")
    for side, prefix in (("truth", ""), ("observer", "est_")):
        per_step = T.TRUTH_CLUTCH_STATE if side == "truth" else T.OBSERVER_ESTIMATE
        for surf in T.SURFACES:
            for rad in T.RADII:
                key = f"{prefix}{surf}_{rad}_k"
                if rad == "mean" and per_step in tables and _has_row(tables[per_step], f"{surf}_mean_k"):
                    continue
                s[key] = _temps_on_grid(tables.get(T.temp_topic(side, surf, rad), {}), stamps,
                                        dt_ns, exact=(rad == "mean"), every=radial_every)
    return s


def _has_row(tab: dict, row: str) -> bool:
    m = next(iter(tab.values()), None)
    return m is not None and row in m.name


def _temps_on_grid(tab: dict, stamps: np.ndarray, dt_ns: int, exact: bool, every: int) -> np.ndarray:
    """Temperature topic (degC per sensor_msgs/Temperature) -> K on the grid."""
    if not tab:
        return np.full(stamps.size, np.nan)
    if exact:
        return np.array([tab[int(t)].temperature + KELVIN_OFFSET if int(t) in tab else np.nan for t in stamps])
    ts = np.array(sorted(tab), dtype=np.int64)
    vals = np.array([tab[t].temperature + KELVIN_OFFSET for t in ts])
    # linear between samples (temperatures change on a seconds scale), the first/last held
    # for up to N steps outside them; NaN across a gap of more than 2 N steps
    out = np.interp(stamps.astype(float), ts.astype(float), vals)
    idx = np.searchsorted(ts, stamps)
    lo = ts[np.clip(idx - 1, 0, ts.size - 1)]
    hi = ts[np.clip(idx, 0, ts.size - 1)]
    gap = np.minimum(np.abs(stamps - lo), np.abs(hi - stamps))
    span = np.where((idx > 0) & (idx < ts.size), hi - lo, 0)
    bad = (span > 2 * every * dt_ns) | (gap > every * dt_ns)
    out[bad] = np.nan
    return out


def _clean(v):
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return None if not math.isfinite(v) else v
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


def analyze_bag(path) -> dict:
    """Per-engagement report of a graph run's bag (JSON-ready dict)."""

    data = read_bag(path)
    s = data.series
    valid = s["engagement"] >= 0
    if not np.any(valid):
        raise BagError(f"{path}: bag holds no complete control period")
    sv = {k: np.asarray(v)[valid] for k, v in s.items()}
    truth = engagement_metrics(sv)
    est_series = dict(sv)
    for surf in ("interface", "cushion"):
        for rad in ("inner", "mean", "outer"):
            est_series[f"{surf}_{rad}_k"] = sv[f"est_{surf}_{rad}_k"]
    have_est = np.any(np.isfinite(sv["est_interface_mean_k"]))
    est = engagement_metrics(est_series) if have_est else [{} for _ in truth]
    missed = sv["missed_deadlines"]
    rows = []
    for e_t, e_e in zip(truth, est):
        e = e_t["engagement"]
        m = sv["engagement"] == e
        err = sv["est_interface_mean_k"][m] - sv["interface_mean_k"][m]
        err = err[np.isfinite(err)]
        md = missed[m]
        md = md[np.isfinite(md)]
        prev = missed[(sv["engagement"] < e) & np.isfinite(missed)]
        row = {
            "engagement": e,
            "slip_time_s": e_t["slip_time_s"],
            "energy_j": e_t["energy_j"],
            "peak_heat_flux_w_m2": e_t["peak_heat_flux_w_m2"],
            "interface_peak_truth_k": e_t.get("interface_peak_k"),
            "interface_peak_est_k": e_e.get("interface_peak_k") if have_est else None,
            "interface_rise_truth_k": e_t.get("interface_rise_k"),
            "interface_rise_est_k": e_e.get("interface_rise_k") if have_est else None,
            "observer_error_max_k": float(np.max(np.abs(err))) if err.size else None,
            "observer_error_rms_k": float(np.sqrt(np.mean(err ** 2))) if err.size else None,
            "tracking_rms_rad_s": e_t.get("tracking_rms_rad_s"),
            "lockup_jerk_m_s3": e_t["lockup_jerk_m_s3"],
            "missed_deadlines": int(md[-1] - (prev[-1] if prev.size else 0)) if md.size else None,
            "commands_missing": int(np.sum(~sv["command_received"][m])),
        }
        rows.append({k: _clean(v) for k, v in row.items()})
    t0 = stamp_epoch_ns(data.parameters)         # fault times since the run's t0, as t_s
    faults = [{"t_s": (st - t0) * 1e-9, "node": node, "level": ["ok", "warn", "error", "stale"][min(lv, 3)],
               "message": msg, **{k: v for k, v in vals.items() if k in ("stale_periods", "step")}}
              for st, node, lv, msg, vals in data.diagnostics if lv != 0]
    first_faults = []
    seen = set()
    for f in faults:
        key = (f["node"], f["message"])
        if key not in seen:
            seen.add(key)
            first_faults.append(f)
    p = data.parameters
    return {
        "bag": str(data.path),
        "scenario": p.get("scenario", {}).get("name"),
        "engagements_planned": p.get("engagements"),
        "mode": p.get("graph", {}).get("realtime") and "realtime" or "lockstep",
        "truth_thermal_model": p.get("truth_thermal_model"),
        "control_period_s": data.control_period_ns * 1e-9,
        "steps": int(np.sum(valid)),
        "steps_planned": p.get("total_steps"),
        "simulated_s": float(sv["t_s"][-1]),
        "messages": data.counts,
        "engagements": rows,
        "faults": first_faults,
    }
