"""Topic names, message types and field layout of the node graph (pure; no rclpy).

All names are relative (resolved in the node's namespace) except ``/clock``.  Units are
REP 103 SI, except the ``temperature`` field of ``sensor_msgs/Temperature``, which the
message definition fixes in degrees Celsius (converted at the adapter, :mod:`.msgs`).

``sensor_msgs/JointState`` rows (``name`` entries) and the field each quantity uses:

==================  ===================================================================
topic               rows: field = quantity [unit]
==================  ===================================================================
measurements        engine: velocity = omega_e [rad/s], effort = ECU torque estimate [N m];
                    clutch_disc: velocity = omega_c [rad/s];
                    actuator: position = throwout bearing position y [m];
                    gearbox: position = engaged gear [-]
truth/driveline     engine: velocity, effort = true engine torque; clutch_disc: velocity;
                    clutch: velocity = slip omega_e - omega_c [rad/s], effort = transmitted
                    torque T_fc [N m]; actuator: position; vehicle: velocity [m/s];
                    gearbox: position
truth/clutch_state  named scalars in ``position``: clutch_capacity_nm [N m] (eq. 3),
                    heat_power_w [W] (eq. 4, mean over the period), heat_flux_w_m2
                    [W/m^2] (per contact pair, section 4), locked [0/1],
                    vehicle_accel_m_s2 [m/s^2], engagement [-] (load cycle index),
                    clutch_energy_j, engine_work_j [J] (cumulative), missed_deadlines [-]
                    (cumulative commands not in time), interface_mean_k,
                    cushion_mean_k [K] (true temperatures at the mean radius, every step)
observer/estimate   named scalars in ``position``: interface_mean_k, cushion_mean_k [K]
                    (the estimate the TCU uses for the next step, one message for both)
commands            actuator: position = position command [m]; engine: effort = torque
                    request [N m]; gearbox: position = gear command; clutch: effort = the
                    TCU's clutch torque estimate [N m], velocity = the slip it measured
                    [rad/s] (what the observer's heat flux is built from);
                    engine_ref / clutch_ref: velocity = the controller's speed references
                    [rad/s] (NaN if it has none); mode: position = mode code
                    (``clutch_sim.simulator.MODE_CODES``)
==================  ===================================================================

Unused fields of a row are NaN.  Temperatures (``sensor_msgs/Temperature``):
``truth/<surface>_temp_<radius>`` and ``observer/<surface>_temp_<radius>`` with surface in
(interface, cushion) and radius in (inner, mean, outer), every ``radial_every_steps``
(graph.yaml) and at the last step: the standard-type view of the field at three radii.
The per-step values at the mean radius, the ones eq. (3) and the TCU use, travel in
``truth/clutch_state`` and ``observer/estimate`` (one message per step instead of two:
docs/ros.md, "Per-step cost").  ``diagnostics``
(``diagnostic_msgs/DiagnosticArray``) carries each node's status; ``timing`` (same type)
the wall-clock figures (step time, jitter) - the one topic that differs between two runs;
``graph/parameters``
(``std_msgs/String``, latched) the YAML of every parameter the run used.
"""

from __future__ import annotations

CLOCK = "/clock"
MEASUREMENTS = "measurements"
TRUTH_DRIVELINE = "truth/driveline"
TRUTH_CLUTCH_STATE = "truth/clutch_state"
COMMANDS = "commands"
OBSERVER_ESTIMATE = "observer/estimate"
DIAGNOSTICS = "diagnostics"
TIMING = "timing"
PARAMETERS = "graph/parameters"

SURFACES = ("interface", "cushion")
RADII = ("inner", "mean", "outer")

#: ThermalState field for (surface, radius)
THERMAL_FIELDS = {
    (s, r): f"{s}_{r}_k" for s in SURFACES for r in RADII
}


def temp_topic(side: str, surface: str, radius: str) -> str:
    """``truth/interface_temp_mean`` etc.; ``side`` is 'truth' or 'observer'."""
    if side not in ("truth", "observer") or surface not in SURFACES or radius not in RADII:
        raise ValueError(f"no temperature topic {side}/{surface}_temp_{radius}")
    return f"{side}/{surface}_temp_{radius}"


def temp_topics(side: str) -> list[str]:
    return [temp_topic(side, s, r) for s in SURFACES for r in RADII]


MEASUREMENT_ROWS = ("engine", "clutch_disc", "actuator", "gearbox")
TRUTH_ROWS = ("engine", "clutch_disc", "clutch", "actuator", "vehicle", "gearbox")
CLUTCH_STATE_ROWS = ("clutch_capacity_nm", "heat_power_w", "heat_flux_w_m2", "locked",
                     "vehicle_accel_m_s2", "engagement", "clutch_energy_j", "engine_work_j",
                     "missed_deadlines", "interface_mean_k", "cushion_mean_k")
ESTIMATE_ROWS = ("interface_mean_k", "cushion_mean_k")
COMMAND_ROWS = ("actuator", "engine", "gearbox", "clutch", "engine_ref", "clutch_ref", "mode")

#: topic -> ROS 2 message type name (rosbags spelling), every topic a run records
TOPIC_TYPES: dict[str, str] = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    MEASUREMENTS: "sensor_msgs/msg/JointState",
    TRUTH_DRIVELINE: "sensor_msgs/msg/JointState",
    TRUTH_CLUTCH_STATE: "sensor_msgs/msg/JointState",
    COMMANDS: "sensor_msgs/msg/JointState",
    OBSERVER_ESTIMATE: "sensor_msgs/msg/JointState",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    TIMING: "diagnostic_msgs/msg/DiagnosticArray",
    PARAMETERS: "std_msgs/msg/String",
    **{t: "sensor_msgs/msg/Temperature" for t in temp_topics("truth")},
    **{t: "sensor_msgs/msg/Temperature" for t in temp_topics("observer")},
}

