"""Manoeuvres (load cycles) of the paper's sections 3 and 5: schema of ``config/scenarios/*.yaml``.

A scenario is one load cycle of ``cycle_s`` seconds, repeated N times by the simulator
(section 5; ``load_cycles`` of them unless the run says otherwise): each cycle is a launch from rest (engine at idle, clutch open, gear
``launch.gear``), the slip phase up to lock-up near ``launch.lock_s``, the engaged phase,
and optionally a 1st-2nd up-shift.  After the cycle the vehicle is returned to rest:
the braking energy does not pass the clutch, the thermal state carries over.

``load_scenario(name_or_path)``: a shipped name (``launch1``, ``launch2``,
``launch_upshift``) or a path to a YAML file.  ``plant_params_file`` may name a plant
parameter file relative to the scenario file ("" = ``config/plant.yaml``); the loader
returns it as an absolute path.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from clutch_core.config import ConfigError, config_dir, load_section, param
from clutch_plant.params import load_plant_params

__all__ = ["EngineReferenceSpec", "LaunchSpec", "EngagedSpec", "UpshiftSpec", "BaselineGains",
           "Scenario", "load_scenario", "shipped_scenarios", "scenario_plant_params"]


@dataclass(frozen=True)
class EngineReferenceSpec:
    """Engine speed reference: smoothstep segments between knots, last value held."""

    knot_t_s: tuple[float, ...] = param("s", "cycle times of the knots (first 0)", 0.0, 100.0)
    knot_speed_rad_s: tuple[float, ...] = param("rad/s", "engine speed reference at the knots", 0.0, 800.0)

    def _validate(self) -> None:
        if len(self.knot_t_s) != len(self.knot_speed_rad_s):
            raise ValueError("knot_speed_rad_s: needs as many entries as knot_t_s")
        if self.knot_t_s[0] != 0.0:
            raise ValueError("knot_t_s: first knot must be at 0 s")
        for a, b in zip(self.knot_t_s, self.knot_t_s[1:]):
            if not b > a:
                raise ValueError("knot_t_s: must be strictly increasing")


@dataclass(frozen=True)
class LaunchSpec:
    gear: int = param("-", "launch gear", 1, 10)
    clutch_ref_start_s: float = param("s", "cycle time at which the clutch speed reference starts to rise", 0.0, 10.0)
    lock_s: float = param("s", "cycle time of lock-up in the reference (end of the slip phase)", 0.1, 20.0)

    def _validate(self) -> None:
        if not self.lock_s > self.clutch_ref_start_s:
            raise ValueError("lock_s: must be after clutch_ref_start_s")


@dataclass(frozen=True)
class EngagedSpec:
    accel_rad_s2: float = param("rad/s^2", "engine speed ramp after lock-up (0: hold the lock-up speed)", 0.0, 500.0)
    max_speed_rad_s: float = param("rad/s", "engine speed at which the ramp stops", 50.0, 800.0)
    close_time_s: float = param("s", "bearing ramp from lock-up to fully closed", 0.0, 5.0)


@dataclass(frozen=True)
class UpshiftSpec:
    enabled: bool = param("-", "do an up-shift after the launch")
    gear: int = param("-", "target gear of the up-shift", 1, 10)
    trigger_speed_rad_s: float = param("rad/s", "engine speed that starts the up-shift", 50.0, 800.0)
    reengage_slip_rad_s: float = param("rad/s", "re-engage when the slip is below this", 0.0, 500.0)
    reengage_s: float = param("s", "slip ramp duration of the re-engagement", 0.01, 5.0)
    sync_timeout_s: float = param("s", "re-engage anyway after this time in the new gear", 0.0, 5.0)


@dataclass(frozen=True)
class BaselineGains:
    """Gains of the baseline PI controller (clutch_tcu/baseline.py)."""

    engine_kp_nm_s_rad: float = param("N m s/rad", "engine speed PI, slipping", 0.0, 1000.0)
    engine_ki_nm_rad: float = param("N m/rad", "engine speed PI, slipping", 0.0, 1e4)
    engaged_kp_nm_s_rad: float = param("N m s/rad", "engine speed PI, engaged", 0.0, 1000.0)
    engaged_ki_nm_rad: float = param("N m/rad", "engine speed PI, engaged", 0.0, 1e4)
    clutch_kp_nm_s_rad: float = param("N m s/rad", "clutch speed PI (torque demand)", 0.0, 1000.0)
    clutch_ki_nm_rad: float = param("N m/rad", "clutch speed PI (torque demand)", 0.0, 1e4)
    lock_slip_rad_s: float = param("rad/s", "slip below which the TCU declares lock-up", 0.01, 50.0)


@dataclass(frozen=True)
class Scenario:
    name: str = param("-", "scenario name")
    description: str = param("-", "what the manoeuvre is")
    plant_params_file: str = param("-", "plant parameter file relative to this file ('' = config/plant.yaml)")
    cycle_s: float = param("s", "duration of one load cycle (launch + engaged phase)", 0.1, 1000.0)
    load_cycles: int = param("-", "load cycles of a run when none is given (clutch simulate/run -n, the "
                             "launch file's engagements)", 1, 1000)
    road_grade_rad: float = param("rad", "road grade, positive uphill", -0.3, 0.3)
    engine_ref: EngineReferenceSpec
    launch: LaunchSpec
    engaged: EngagedSpec
    upshift: UpshiftSpec
    baseline: BaselineGains

    def _validate(self) -> None:
        if not self.cycle_s > self.launch.lock_s:
            raise ValueError("cycle_s: must be longer than launch.lock_s")
        if self.upshift.enabled and self.upshift.gear == self.launch.gear:
            raise ValueError("upshift.gear: must differ from launch.gear")


def shipped_scenarios() -> list[str]:
    return sorted(p.stem for p in (config_dir() / "scenarios").glob("*.yaml"))


def _resolve(name_or_path: str) -> Path:
    s = str(name_or_path)
    looks_like_path = "/" in s or s.endswith((".yaml", ".yml")) or Path(s).is_file()
    if looks_like_path:
        return Path(s)
    path = config_dir() / "scenarios" / f"{s}.yaml"
    if not path.is_file():
        raise ConfigError(f"{s}: unknown scenario (shipped: {', '.join(shipped_scenarios())}; or give a path)")
    return path


def load_scenario(name_or_path) -> Scenario:
    """Load and validate a scenario (a shipped name or a path)."""
    path = _resolve(name_or_path)
    sc = load_section(path, "scenario", Scenario)
    if sc.plant_params_file:
        pp = Path(sc.plant_params_file)
        if not pp.is_absolute():
            pp = (path.parent / pp).resolve()
        sc = dataclasses.replace(sc, plant_params_file=str(pp))
    return sc


def scenario_plant_params(scenario: Scenario):
    """The plant parameters the scenario points to (default ``config/plant.yaml``)."""
    params = load_plant_params(scenario.plant_params_file or None)
    if scenario.launch.gear > params.n_gears or (scenario.upshift.enabled and scenario.upshift.gear > params.n_gears):
        raise ConfigError(f"{scenario.name}: launch.gear/upshift.gear: gearbox has {params.n_gears} gears")
    return params
