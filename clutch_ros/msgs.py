"""Message <-> dataclass conversion and the QoS profiles of the graph (rclpy side).

The layout of each message is documented in :mod:`clutch_core.topics`.  The per-step
builders take ``raw=True`` to return the serialized (CDR) bytes directly
(:mod:`clutch_ros.cdr`: same message, ~20x cheaper to publish than the object).  Times are
integer nanoseconds (``stamp_ns``); the control step ``k`` is stamped ``k * dt_ns``, so
stamps are exact and two runs give identical bytes.  ``sensor_msgs/Temperature`` holds
degrees Celsius by its definition: ``temp_c = temp_k - 273.15`` at this boundary only.
"""

from __future__ import annotations

import math
import struct

from builtin_interfaces.msg import Time
from rclpy.duration import Duration  # noqa: F401  (re-exported for the nodes)
from std_msgs.msg import String  # noqa: F401
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from lifecycle_msgs.msg import State, TransitionEvent
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Temperature

from clutch_core.interface import PlantOutput, TcuCommand, TcuMeasurement, ThermalState
from clutch_ros import cdr
from clutch_ros.validate import Rejected, check_gear, check_measurement, joint_rows
from clutch_core import topics
from clutch_core.units import KELVIN_OFFSET

NAN = math.nan


def stream_qos(depth: int) -> QoSProfile:
    """Every stream (measurements, commands, truth/*, observer/*, /clock, diagnostics, timing),
    publishers and subscriptions alike: reliable, KEEP_LAST ``depth`` (``graph.qos_depth``:
    holds a burst, e.g. the recorder taking its messages in batches), volatile - a reader
    gets live data only (``ros2 topic echo`` prints the current sample, a restarted node takes
    no history) and any volatile writer (``ros2 topic pub``) is compatible.  Lockstep loses
    nothing all the same: the plant's first step waits until the recorder's readers are matched
    (start gate, :mod:`clutch_ros.plant_node`)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


#: the names the nodes used before QoS by kind (same profile)
publisher_qos = subscriber_qos = stream_qos


def recorder_qos(depth: int) -> QoSProfile:
    """The recorder's readers: volatile (a transient-local reader would be incompatible with
    the volatile streams); the latched ``graph/parameters`` is published after the start
    gate, i.e. after the recorder's readers are matched."""
    return stream_qos(depth)


def latched_qos() -> QoSProfile:
    """Latched state (``graph/parameters``): reliable, KEEP_LAST 1, transient-local - a reader
    joining late still gets the one sample."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def lifecycle_event_qos() -> QoSProfile:
    """A reader of a managed node's ``<node>/transition_event`` (rcl_lifecycle publishes it with
    rcl's default profile: reliable, volatile, KEEP_LAST 10)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def lifecycle_active_from_cdr(data: bytes) -> bool:
    """A serialized ``lifecycle_msgs/TransitionEvent``: True if its goal state is ``active``;
    :class:`Rejected` (``bad_shape``) if it does not decode."""
    try:
        event = deserialize_message(data, TransitionEvent)
    except Exception as exc:  # noqa: BLE001 - any decode failure is a bad message
        raise Rejected("bad_shape", f"not a TransitionEvent: {exc}") from None
    return event.goal_state.id == State.PRIMARY_STATE_ACTIVE


# -- time --------------------------------------------------------------------------------

def stamp(stamp_ns: int) -> Time:
    return Time(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def clock(stamp_ns_: int, raw: bool = False):
    if raw:
        return cdr.clock(stamp_ns_)
    return Clock(clock=stamp(stamp_ns_))


# -- joint-state helpers --------------------------------------------------------------------

_TABLES: dict = {}


def _joint_state(stamp_ns_: int, rows, position, velocity, effort, raw: bool = False):
    if raw:
        table = _TABLES.get(rows)
        if table is None:
            table = _TABLES[rows] = cdr.StringTable(rows)
        return cdr.joint_state(table, stamp_ns_, position, velocity, effort)
    m = JointState()
    m.header.stamp = stamp(stamp_ns_)
    m.name = list(rows)
    m.position = [float(v) for v in position]
    m.velocity = [float(v) for v in velocity]
    m.effort = [float(v) for v in effort]
    return m


def _rows(msg: JointState, expected) -> dict[str, int]:
    idx = {n: i for i, n in enumerate(msg.name)}
    missing = [r for r in expected if r not in idx]
    if missing:
        raise ValueError(f"JointState lacks row {missing[0]!r}")
    return idx


# -- measurements ---------------------------------------------------------------------------

def measurement_msg(meas: TcuMeasurement, stamp_ns_: int, raw: bool = False):
    return _joint_state(
        stamp_ns_, topics.MEASUREMENT_ROWS, raw=raw,
        position=[NAN, NAN, meas.actuator_pos_m, meas.gear],
        velocity=[meas.omega_engine_rad_s, meas.omega_clutch_rad_s, NAN, NAN],
        effort=[meas.engine_torque_nm, NAN, NAN, NAN])


def measurement_from_msg(msg: JointState) -> TcuMeasurement:
    i = _rows(msg, topics.MEASUREMENT_ROWS)
    return TcuMeasurement(
        t_s=stamp_ns(msg.header.stamp) * 1e-9,
        omega_engine_rad_s=msg.velocity[i["engine"]],
        omega_clutch_rad_s=msg.velocity[i["clutch_disc"]],
        actuator_pos_m=msg.position[i["actuator"]],
        engine_torque_nm=msg.effort[i["engine"]],
        gear=int(round(msg.position[i["gearbox"]])))


def measurement_from_cdr(data: bytes) -> tuple[int, TcuMeasurement]:
    """Raw subscription: CDR bytes -> (stamp_ns, measurement), the same values as
    :func:`measurement_from_msg` of the decoded message.

    The raw decoders raise :class:`clutch_ros.validate.Rejected` (never another error) for
    bytes that are not CDR, arrays not one entry per row, missing or unknown rows, or a
    gear that is not a whole number; the values are checked by the node (``validate``)."""
    ns, i, pos, vel, eff = _parse(data, topics.MEASUREMENT_ROWS)
    return ns, TcuMeasurement(t_s=ns * 1e-9, omega_engine_rad_s=vel[i["engine"]],
                              omega_clutch_rad_s=vel[i["clutch_disc"]], actuator_pos_m=pos[i["actuator"]],
                              engine_torque_nm=eff[i["engine"]], gear=check_gear(pos[i["gearbox"]]))


def checked_measurement(data: bytes, gid, limits, margin: float, gate, counter) -> tuple[int, TcuMeasurement] | None:
    """A node's ``measurements`` input: decoded, checked (values, stamp, writer: ``gate``, a
    :class:`clutch_ros.validate.TopicGate`); None if rejected (counted in ``counter``)."""
    try:
        ns, meas = measurement_from_cdr(data)
        check_measurement(meas, limits, margin)
        gate.admit(ns, gid)
    except Rejected as exc:
        counter.reject(exc, topics.MEASUREMENTS)
        return None
    return ns, meas


def _parse(data: bytes, expected):
    """CDR JointState -> (stamp_ns, row index, position, velocity, effort), rows checked."""
    try:
        ns, names, pos, vel, eff = cdr.parse_joint_state(data)
    except (struct.error, IndexError, ValueError) as exc:       # truncated / not CDR / not UTF-8
        raise Rejected("bad_shape", f"not a CDR JointState ({exc})") from None
    return ns, joint_rows(names, (pos, vel, eff), expected), pos, vel, eff


# -- truth ----------------------------------------------------------------------------------

def truth_driveline_msg(out: PlantOutput, stamp_ns_: int, raw: bool = False):
    return _joint_state(
        stamp_ns_, topics.TRUTH_ROWS, raw=raw,
        position=[NAN, NAN, NAN, out.actuator_pos_m, NAN, out.gear],
        velocity=[out.omega_engine_rad_s, out.omega_clutch_rad_s, out.slip_rad_s, NAN,
                  out.vehicle_speed_m_s, NAN],
        effort=[out.engine_torque_nm, NAN, out.clutch_torque_nm, NAN, NAN, NAN])


def truth_clutch_state_msg(sample, stamp_ns_: int, missed_deadlines: int, raw: bool = False):
    """``sample``: :class:`clutch_sim.loop.PlantSample` (period means, counters)."""
    out = sample.out
    vals = [out.clutch_capacity_nm, sample.heat_power_w, sample.heat_flux_w_m2,
            1.0 if out.locked else 0.0, out.vehicle_accel_m_s2, sample.engagement,
            sample.clutch_energy_j, sample.engine_work_j, missed_deadlines,
            sample.thermal.interface_mean_k, sample.thermal.cushion_mean_k]
    n = len(vals)
    return _joint_state(stamp_ns_, topics.CLUTCH_STATE_ROWS, vals, [NAN] * n, [NAN] * n, raw=raw)


# -- commands -------------------------------------------------------------------------------

def command_msg(cmd: TcuCommand, slip_meas_rad_s: float, stamp_ns_: int,
                refs: tuple[float, float] = (NAN, NAN), mode_code: int = -1, raw: bool = False):
    return _joint_state(
        stamp_ns_, topics.COMMAND_ROWS, raw=raw,
        position=[cmd.actuator_pos_cmd_m, NAN, cmd.gear_cmd, NAN, NAN, NAN, mode_code],
        velocity=[NAN, NAN, NAN, slip_meas_rad_s, refs[0], refs[1], NAN],
        effort=[NAN, cmd.engine_torque_cmd_nm, NAN, cmd.clutch_torque_est_nm, NAN, NAN, NAN])


def command_from_msg(msg: JointState) -> tuple[int, float, float, int, float, float]:
    """-> (stamp_ns, actuator_pos_cmd_m, engine_torque_cmd_nm, gear_cmd, torque_est_nm, slip_rad_s)."""
    i = _rows(msg, topics.COMMAND_ROWS)
    return (stamp_ns(msg.header.stamp), msg.position[i["actuator"]], msg.effort[i["engine"]],
            int(round(msg.position[i["gearbox"]])), msg.effort[i["clutch"]], msg.velocity[i["clutch"]])


def command_from_cdr(data: bytes) -> tuple[int, float, float, int, float, float]:
    """Raw subscription: CDR bytes -> the tuple of :func:`command_from_msg`."""
    ns, i, pos, vel, eff = _parse(data, topics.COMMAND_ROWS)
    return (ns, pos[i["actuator"]], eff[i["engine"]], check_gear(pos[i["gearbox"]], name="gear command"),
            eff[i["clutch"]], vel[i["clutch"]])


def estimate_msg(state: ThermalState, stamp_ns_: int, raw: bool = False):
    """``observer/estimate``: the mean-radius interface and cushion-side estimates [K]."""
    return _joint_state(stamp_ns_, topics.ESTIMATE_ROWS, raw=raw,
                        position=[state.interface_mean_k, state.cushion_mean_k],
                        velocity=[NAN, NAN], effort=[NAN, NAN])


def estimate_from_cdr(data: bytes) -> tuple[int, float, float]:
    """Raw subscription: ``observer/estimate`` CDR -> (stamp_ns, interface [K], cushion [K])."""
    ns, i, pos, _, _ = _parse(data, topics.ESTIMATE_ROWS)
    return ns, pos[i["interface_mean_k"]], pos[i["cushion_mean_k"]]


def publishers(node, topic: str) -> list[tuple[str, bytes]]:
    """(node name, DDS gid) of every writer of ``topic`` (the input checks' publisher lookup)."""
    return [(i.node_name, bytes(i.endpoint_gid)) for i in node.get_publishers_info_by_topic(topic)]


# -- temperatures ---------------------------------------------------------------------------

def temperature_msg(temp_k: float, stamp_ns_: int, frame_id: str) -> Temperature:
    m = Temperature()
    m.header.stamp = stamp(stamp_ns_)
    m.header.frame_id = frame_id
    m.temperature = float(temp_k) - KELVIN_OFFSET
    m.variance = 0.0
    return m


def temperature_k(msg: Temperature) -> float:
    return float(msg.temperature) + KELVIN_OFFSET


def thermal_msgs(state: ThermalState, stamp_ns_: int, side: str, raw: bool = False):
    """-> list of (topic, Temperature) for ``state``: both surfaces at the three radii.

    ``raw``: the messages as CDR bytes (:mod:`clutch_ros.cdr`)."""
    out = []
    for s in topics.SURFACES:
        for r in topics.RADII:
            value = getattr(state, topics.THERMAL_FIELDS[(s, r)])
            frame = f"clutch_{s}_{r}"
            msg = (cdr.temperature(float(value) - KELVIN_OFFSET, stamp_ns_, frame) if raw
                   else temperature_msg(value, stamp_ns_, frame))
            out.append((topics.temp_topic(side, s, r), msg))
    return out


# -- diagnostics ----------------------------------------------------------------------------

LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN,
          "error": DiagnosticStatus.ERROR, "stale": DiagnosticStatus.STALE}


def diagnostics_msg(stamp_ns_: int, name: str, level: str, message: str, values: dict) -> DiagnosticArray:
    st = DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id="clutch_tcu")
    st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = stamp(stamp_ns_)
    arr.status = [st]
    return arr


def diagnostics_cdr(stamp_ns_: int, name: str, level: str, message: str, values: dict) -> bytes:
    """:func:`diagnostics_msg` as CDR bytes (:func:`clutch_ros.cdr.diagnostic_array`: zero
    padding, so a run's diagnostics are the same bytes every time)."""
    return cdr.diagnostic_array(stamp_ns_, int.from_bytes(LEVELS[level], "little") if isinstance(LEVELS[level], bytes)
                                else int(LEVELS[level]), name, message, "clutch_tcu",
                                [(str(k), _fmt(v)) for k, v in values.items()])


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)
