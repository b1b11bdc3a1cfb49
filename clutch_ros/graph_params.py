"""Schema of the ROS-layer parameters (``config/graph.yaml``, key ``graph`` of each node).

Only what the message layer needs: QoS depth, lockstep timeouts, start-up gate, fault
detection thresholds and the TCU's safe state and conservative-friction fallback.  The
physics parameters stay in ``plant.yaml`` / ``thermal.yaml`` / ``tcu.yaml``.  Values live
only in YAML (``clutch_core.config`` conventions); no field has a default.
"""

from __future__ import annotations

from dataclasses import dataclass

from clutch_core.config import param
from clutch_tcu.controllers import CONTROLLERS, DEFAULT_CONTROLLER

__all__ = ["RunParams", "PlantGraphParams", "TcuGraphParams", "ThermalGraphParams", "GRAPH_KEY",
           "NODE_GRAPH_PARAMS", "CONTROLLER_DEFAULT_NAME"]

#: ``graph.controller`` value that names :data:`clutch_tcu.controllers.DEFAULT_CONTROLLER`
CONTROLLER_DEFAULT_NAME = "default"

#: key of the ROS-layer block inside each node's ``ros__parameters``
GRAPH_KEY = "graph"


_PEERS = ("node names (relative to this node's namespace, or absolute) whose endpoints on the topic must be "
          "matched before ")


@dataclass(frozen=True)
class RunParams:
    """What one run is (not physics): the top-level ``scenario`` and ``engagements`` of every node
    (``/**`` of ``config/graph.yaml``; ``clutch run`` and the launch file set them with ``-p``)."""

    scenario: str = param("-", "scenario name (config/scenarios) or path to a scenario YAML")
    engagements: int = param("-", "number of load cycles; 0: the scenario's load_cycles (paper section 5: 5)",
                             0, 1000)
    autostart: bool = param("-", "true: the node configures and activates itself at start (a node started "
                            "alone runs); false: a managed node waiting for lifecycle transitions "
                            "(`clutch run`, the launch file)")

    def engagements_of(self, scenario) -> int:
        return self.engagements or scenario.load_cycles


@dataclass(frozen=True)
class PlantGraphParams:
    realtime: bool = param("-", "true: wall-clock 100 Hz HIL mode; false: sim-time lockstep")
    cpu_index: int = param("-", "pin the node process to this CPU (index into the CPUs it may use, modulo "
                           "their number); -1: no pinning", -1, 1023)
    truth_thermal_model: str = param("-", "thermal model of the plant's true temperatures: full | rom | lumped")
    qos_depth: int = param("messages", "reliable KEEP_LAST depth of every published topic", 1, 100000)
    measurement_readers: tuple[str, ...] = param("-", "start gate: " + _PEERS + "the first measurement (readers of "
                                                 "`measurements`)")
    command_writers: tuple[str, ...] = param("-", "start gate: " + _PEERS + "the first measurement (writers of `commands`)")
    start_timeout_s: float = param("s", "wall time to wait for the graph before giving up", 0.0, 600.0, lo_open=True)
    start_settle_s: float = param("s", "wall time between discovery complete and the first measurement "
                                  "(lets every reader match the writers)", 0.0, 60.0)
    lockstep_timeout_s: float = param("s", "wall time the plant waits for command k before holding the last one",
                                      0.0, 60.0, lo_open=True)
    absent_after_misses: int = param("-", "consecutive missed commands after which the plant stops waiting "
                                     "(free-runs on the held command) until a command arrives", 1, 100000)
    radial_every_steps: int = param("steps", "inner/outer radius temperatures are published every N steps", 1, 100000)
    clock_every_steps: int = param("steps", "/clock is published every N control steps (and at the end of the run)",
                                   1, 100000)
    diagnostics_every_steps: int = param("steps", "diagnostics period in control periods", 1, 100000)
    finish_timeout_s: float = param("s", "wall time to wait for every subscriber to acknowledge the last step",
                                    0.0, 600.0)
    input_range_margin: float = param("-", "input checks: fraction of each physical range (stroke, engine torque) "
                                      "a value may lie beyond it before the message is rejected", 0.0, 1.0)
    stamp_window_s: float = param("s", "input checks: how far a message may be stamped ahead of the node's "
                                  "reference (docs/ros.md, input validation)", 0.0, 10.0)

    def _validate(self) -> None:
        if self.truth_thermal_model not in ("full", "rom", "lumped"):
            raise ValueError(f"truth_thermal_model: must be full, rom or lumped, got {self.truth_thermal_model!r}")


@dataclass(frozen=True)
class TcuGraphParams:
    realtime: bool = param("-", "true: wall-clock HIL mode; false: sim-time lockstep")
    cpu_index: int = param("-", "pin the node process to this CPU (index into the CPUs it may use, modulo "
                           "their number); -1: no pinning", -1, 1023)
    controller: str = param("-", "controller (clutch_tcu.controllers): mmpc | baseline | mmpc_ambient | "
                            "default (= clutch_tcu.controllers.DEFAULT_CONTROLLER)")
    qos_depth: int = param("messages", "reliable KEEP_LAST depth of every published topic", 1, 100000)
    command_readers: tuple[str, ...] = param("-", "start gate: " + _PEERS + "the TCU reads `measurements` "
                                             "(readers of `commands`)")
    estimate_writers: tuple[str, ...] = param("-", "start gate: " + _PEERS + "the TCU reads `measurements` "
                                              "(writers of `observer/estimate`)")
    lockstep_timeout_s: float = param("s", "wall time the TCU waits for the observer's estimate k in lockstep",
                                      0.0, 60.0, lo_open=True)
    stale_measurement_periods: int = param("periods", "measurements older than this many control periods are "
                                           "stale: safe state", 1, 5)
    observer_stale_periods: int = param("periods", "observer estimates older than this are stale: conservative "
                                        "friction fallback", 1, 100000)
    observer_rejoin_waits: int = param("steps", "lockstep: once a lost observer's estimate writers reappear, wait "
                                       "up to lockstep_timeout_s for its estimate on this many steps before "
                                       "running on without it again", 0, 1000)
    lockstep_watchdog_s: float = param("s", "lockstep mode: wall time without measurements after which the "
                                       "plant is declared lost (sim time stops with it)", 0.0, 600.0, lo_open=True)
    safe_actuator_pos_m: float = param("m", "safe state: actuator position command (clutch open)", -1.0, 1.0)
    safe_engine_torque_nm: float = param("N m", "safe state: engine torque request", -1000.0, 1000.0)
    drop_command_fraction: float = param("-", "fault injection: fraction of command messages not sent", 0.0, 1.0)
    drop_seed: int = param("-", "seed of the command-drop fault injection", 0, 2**31 - 1)
    diagnostics_every_steps: int = param("steps", "diagnostics period in control periods", 1, 100000)
    estimate_keep_periods: int = param("periods", "observer estimates older than this many control periods "
                                       "(behind the newest) are forgotten", 1, 100000)
    timing_window_steps: int = param("steps", "controller step times over the last N steps on `timing` (p50, p99)",
                                     1, 1000000)
    lockstep_tick_max_s: float = param("s", "lockstep: wall-clock tick of the timeout / watchdog checks, at most "
                                       "this", 1e-4, 10.0)
    lockstep_ticks_per_timeout: int = param("-", "lockstep: at least this many ticks per lockstep_timeout_s",
                                            1, 1000)
    input_range_margin: float = param("-", "input checks: fraction of each physical range (stroke, engine torque) "
                                      "a value may lie beyond it before the message is rejected", 0.0, 1.0)
    stamp_window_s: float = param("s", "input checks: how far a message may be stamped ahead of the node's "
                                  "reference (docs/ros.md, input validation)", 0.0, 10.0)

    def __post_init__(self) -> None:
        # 'default': the project's one default controller (clutch_tcu.controllers.DEFAULT_CONTROLLER)
        if self.controller == CONTROLLER_DEFAULT_NAME:
            object.__setattr__(self, "controller", DEFAULT_CONTROLLER)

    def _validate(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller: unknown controller {self.controller!r} "
                             f"(available: {', '.join(sorted(CONTROLLERS))})")


@dataclass(frozen=True)
class ThermalGraphParams:
    qos_depth: int = param("messages", "reliable KEEP_LAST depth of every published topic", 1, 100000)
    cpu_index: int = param("-", "pin the node process to this CPU (index into the CPUs it may use, modulo "
                           "their number); -1: no pinning", -1, 1023)
    radial_every_steps: int = param("steps", "inner/outer radius temperatures are published every N steps", 1, 100000)
    diagnostics_every_steps: int = param("steps", "diagnostics period in control periods", 1, 100000)
    estimate_readers: tuple[str, ...] = param("-", "start gate: " + _PEERS + "the observer reads `measurements` "
                                              "(readers of `observer/estimate`)")
    command_writers: tuple[str, ...] = param("-", "start gate: " + _PEERS + "the observer reads `measurements` "
                                             "(writers of `commands`)")
    input_range_margin: float = param("-", "input checks: fraction of each physical range (stroke, engine torque) "
                                      "a value may lie beyond it before the message is rejected", 0.0, 1.0)
    stamp_window_s: float = param("s", "input checks: how far a message may be stamped ahead of the node's "
                                  "reference (docs/ros.md, input validation)", 0.0, 10.0)


NODE_GRAPH_PARAMS = {
    "plant_node": PlantGraphParams,
    "tcu_node": TcuGraphParams,
    "thermal_node": ThermalGraphParams,
}
