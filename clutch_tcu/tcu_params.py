"""mMPC parameters: schema of ``config/tcu.yaml`` (section ``tcu_node``).

Values and sources live only in the YAML; units, meaning and ranges here.  The plant's
own limits (stroke, bearing speed, engine torque curves, idle speed, inertias) are *not*
repeated: the controller reads them from :class:`clutch_plant.params.PlantParams`.

Weights are given as tolerances: a cost term is ``(error / tolerance)^2``, so every
weight has the unit of the quantity it weighs (``1e6`` of that unit = practically off).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from clutch_core.config import config_dir, load_section, param
from clutch_core.interface import ClutchTemps

__all__ = ["OsqpParams", "PhaseTuning", "PhaseBank", "IdleSoftParams", "SchedulerParams",
           "ModelParams", "BaselineParams", "TcuParams", "load_tcu_params", "default_tcu_path", "conservative_temps"]


@dataclass(frozen=True)
class OsqpParams:
    eps_abs: float = param("-", "OSQP absolute tolerance (scaled variables); issue #4: <= 1e-4", 1e-12, 1e-4)
    eps_rel: float = param("-", "OSQP relative tolerance; issue #4: <= 1e-4", 1e-12, 1e-4)
    max_iter: int = param("-", "OSQP iteration cap per solve (real-time bound)", 10, 1000000)
    polishing: bool = param("-", "OSQP solution polishing")
    rho: float = param("-", "OSQP initial ADMM step", 1e-6, 1e6)
    adaptive_rho_interval: int = param("-", "iterations between rho updates (fixed: reproducible runs)", 1, 10000)
    check_termination: int = param("-", "iterations between termination checks", 1, 1000)
    backend: str = param("-", "solver code: auto (generated C where a compiler exists, else python), codegen, python")

    def _validate(self) -> None:
        if self.backend not in ("auto", "codegen", "python"):
            raise ValueError(f"backend: {self.backend!r} is not one of auto, codegen, python")


@dataclass(frozen=True)
class PhaseTuning:
    """Cost tolerances of one bank member."""

    omega_engine_rad_s: float = param("rad/s", "engine speed tracking tolerance", 1e-3, 1e6, lo_open=True)
    omega_clutch_rad_s: float = param("rad/s", "clutch speed tracking tolerance", 1e-3, 1e6, lo_open=True)
    slip_rad_s: float = param("rad/s", "slip (omega_e - omega_c) tracking tolerance", 1e-3, 1e6, lo_open=True)
    position_m: float = param("m", "bearing position vs operating point tolerance", 1e-6, 1e6, lo_open=True)
    engine_torque_nm: float = param("N m", "engine torque vs operating point tolerance", 1e-3, 1e6, lo_open=True)
    position_cmd_m: float = param("m", "position command vs operating point tolerance", 1e-6, 1e6, lo_open=True)
    engine_torque_cmd_nm: float = param("N m", "torque request vs operating point tolerance", 1e-3, 1e6, lo_open=True)
    position_step_m: float = param("m", "position command change per step tolerance", 1e-7, 1e6, lo_open=True)
    engine_torque_step_nm: float = param("N m", "torque request change per step tolerance", 1e-4, 1e6, lo_open=True)
    terminal_factor: float = param("-", "terminal weight P_N = factor * Q", 0.0, 1e4)
    clutch_jerk_rad_s3: float = param("rad/s^3", "second derivative of the disc speed tolerance (lock-up jerk)", 1e-3, 1e9, lo_open=True)


@dataclass(frozen=True)
class PhaseBank:
    """One tuning per bank member (engagement phase)."""

    closing: PhaseTuning      # slipping, clutch closing (launch, re-engagement)
    lockup: PhaseTuning       # approach to lock-up (small slip)
    engaged: PhaseTuning      # locked
    opening: PhaseTuning      # slipping, clutch opening (shift)
    sync: PhaseTuning         # clutch open, synchronisation / waiting


@dataclass(frozen=True)
class IdleSoftParams:
    margin_rad_s: float = param("rad/s", "soft lower bound = idle speed + margin", 0.0, 200.0)
    linear_weight_per_rad_s: float = param("1/(rad/s)", "exact-penalty weight on the idle slack", 0.0, 1e8)
    quadratic_tol_rad_s: float = param("rad/s", "quadratic slack tolerance (cost (s/tol)^2)", 1e-3, 1e6, lo_open=True)


@dataclass(frozen=True)
class SchedulerParams:
    lockup_slip_rad_s: float = param("rad/s", "|slip| below which the lock-up member takes over", 0.1, 500.0)
    locked_slip_rad_s: float = param("rad/s", "|slip| below which the clutch is declared locked", 1e-3, 50.0)
    locked_hold_steps: int = param("-", "consecutive steps below locked_slip_rad_s before 'engaged'", 1, 1000)
    handover_torque_nm: float = param("N m", "shift: the clutch opens once the engine torque is below this (no flare)", 0.0, 500.0)
    engine_torque_rate_nm_s: float = param("N m/s", "engine torque request rate limit", 1.0, 1e6)
    accel_blend_s: float = param("s", "smooth onset of the engaged-phase speed ramp", 1e-3, 10.0)
    accel_lead_s: float = param("s", "the engaged-phase ramp starts this long before the reference lock-up", 0.0, 10.0)
    sync_position_kiss_fraction: float = param("-", "bearing position during synchronisation / kiss-point position "
                                               "(both controllers)", 0.0, 1.0)
    safe_idle_time_s: float = param("s", "safe mode: engine speed pulled to idle with this time constant", 0.01, 10.0)


@dataclass(frozen=True)
class ModelParams:
    position_step_m: float = param("m", "finite-difference step of dT_fc/dy", 1e-8, 1e-3)
    relinearise_rel_tol: float = param("-", "update the QP matrix (refactor) only if [A B] moved by more than this x max|entry|", 0.0, 0.5)
    min_slip_rad_s: float = param("rad/s", "slip floor of the linearisation (eq. (2) is for v_s > 0)", 0.0, 50.0)
    accel_window_steps: int = param("-", "reference steps averaged for the feed-forward accelerations", 1, 100)
    conservative_facing_temp_k: float = param("K", "assumed facing temperature without an observer (low friction)", 250.0, 900.0)
    conservative_cushion_temp_k: float = param("K", "assumed cushion temperature without an observer", 250.0, 900.0)
    ambient_temp_k: float = param("K", "temperature of the 'ambient' (temperature-blind) model", 200.0, 400.0)
    speed_scale_rad_s: float = param("rad/s", "typical engine / disc speed: the QP's speed variables are divided "
                                     "by it", 1e-3, 1e4, lo_open=True)


@dataclass(frozen=True)
class BaselineParams:
    """Limits of the baseline PI controller (its gains are the scenario's ``baseline``)."""

    engine_integrator_limit_nm: float = param("N m", "anti-windup: |engine-speed PI integrator| <= this", 0.0, 1e4)
    clutch_integrator_limit_nm: float = param("N m", "anti-windup: |clutch-speed PI integrator| <= this (launch)",
                                              0.0, 1e4)
    clutch_torque_max_factor: float = param("-", "clutch torque demand <= this x the engine's full-load maximum",
                                            0.1, 10.0)
    lock_hold_steps: int = param("-", "consecutive steps below the scenario's lock slip before the lock", 1, 1000)


@dataclass(frozen=True)
class TcuParams:
    horizon: int = param("-", "MPC prediction horizon N (issue #4: >= 20 at 10 ms)", 1, 500)
    osqp: OsqpParams
    phases: PhaseBank
    idle: IdleSoftParams
    scheduler: SchedulerParams
    model: ModelParams
    baseline: BaselineParams


def default_tcu_path() -> Path:
    return config_dir() / "tcu.yaml"


def conservative_temps(tcu_params: TcuParams) -> ClutchTemps:
    """The temperatures the TCU assumes without an observer (``model.conservative_*``): the
    mMPC's 'conservative' model and the supervisor's fallback for any controller."""
    m = tcu_params.model
    return ClutchTemps(m.conservative_facing_temp_k, m.conservative_cushion_temp_k)


def load_tcu_params(path=None) -> TcuParams:
    """Load and validate ``tcu_node`` of ``path`` (default ``config/tcu.yaml``)."""
    return load_section(default_tcu_path() if path is None else path, "tcu_node", TcuParams)
