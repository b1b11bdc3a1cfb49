"""TCU supervision around a controller, free of ROS (tested without rclpy).

What a real TCU does around its control law (docs/ros.md): the controller is reset at each
load cycle; stale measurements put it in the safe state (clutch open, engine to idle); a
stale thermal-observer estimate switches the controller to conservative friction
(``graph.fallback_*_temp_k``); a seeded fraction of commands can be dropped (fault injection).
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from clutch_core.interface import ClutchTemps, TcuCommand, TcuMeasurement

__all__ = ["TcuCore", "TcuStatus"]


@dataclass(frozen=True)
class TcuStatus:
    level: str               # 'ok' | 'warn' | 'error'
    message: str
    safe: bool
    fallback: bool


class TcuCore:
    """The controller plus the TCU's supervision (reset per cycle, safe state, fallback)."""

    def __init__(self, controller, scenario, plant_params, graph, engagements: int):
        self.controller = controller
        self.g = graph
        self.tc = plant_params.sim.control_period_s
        self.n_ctrl = int(round(scenario.cycle_s / self.tc))
        self.engagements = engagements
        self.fallback_temps = ClutchTemps(graph.fallback_facing_temp_k, graph.fallback_cushion_temp_k)
        self._cycle = -1
        self.fallback = False
        self.safe = False
        self._rng = random.Random(graph.drop_seed)
        self.n_dropped = 0
        self.n_fallback_steps = 0

    def _set_fallback(self, on: bool) -> None:
        if on != self.fallback:
            self.fallback = on
            setm = getattr(self.controller, "set_temperature_model", None)
            if setm is not None:
                setm("conservative" if on else "estimate")

    def step(self, k: int, meas: TcuMeasurement, est: ClutchTemps | None) -> TcuCommand:
        """Command ``k``; ``est`` None (stale) = observer lost: conservative friction."""
        cycle = k // self.n_ctrl
        if cycle != self._cycle:
            self._cycle = cycle
            self.controller.reset()
        self.safe = False
        self._set_fallback(est is None)
        if est is None:
            self.n_fallback_steps += 1
            temps = self.fallback_temps
        else:
            temps = est
        return self.controller.step(meas, temps)

    def safe_command(self, meas: TcuMeasurement | None, gear: int) -> TcuCommand:
        """Safe state: clutch open, engine torque to idle (the controller's own if it has one)."""
        self.safe = True
        sc = getattr(self.controller, "safe_command", None)
        if sc is not None and meas is not None:
            return sc(meas)
        return TcuCommand(actuator_pos_cmd_m=self.g.safe_actuator_pos_m,
                          engine_torque_cmd_nm=self.g.safe_engine_torque_nm,
                          gear_cmd=int(gear), clutch_torque_est_nm=0.0, mode="safe")

    def drop_this_command(self) -> bool:
        """Fault injection: True for a ``drop_command_fraction`` of the commands (seeded)."""
        if self.g.drop_command_fraction <= 0.0:
            return False
        drop = self._rng.random() < self.g.drop_command_fraction
        self.n_dropped += int(drop)
        return drop

    def status(self, meas_age_periods: int | None = None) -> TcuStatus:
        if self.safe:
            age = "" if meas_age_periods is None else f" for {meas_age_periods} control periods"
            return TcuStatus("error", f"measurements stale{age}: safe state (clutch open, engine to idle)",
                             True, self.fallback)
        if self.fallback:
            return TcuStatus("warn", "observer estimate stale: conservative friction "
                             f"(facing {self.fallback_temps.facing_temp_k:.1f} K, cushion "
                             f"{self.fallback_temps.cushion_temp_k:.1f} K)", False, True)
        return TcuStatus("ok", "tracking", False, False)
