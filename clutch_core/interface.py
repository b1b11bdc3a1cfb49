"""Interface dataclasses, the TCU mode and the Protocols shared by every layer.

Plain frozen dataclasses of floats: they are what a ROS node converts a message into
before calling a pure ``step()``, and back.  SI units (REP 103); see docs/architecture.md.
:class:`ThermalModel` and :class:`Controller` are the contracts the closed-loop stepper
(:mod:`clutch_sim.loop`) takes its parts through.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

__all__ = ["ClutchTemps", "PlantCommand", "PlantOutput", "TcuMeasurement", "TcuCommand", "ThermalState",
           "Mode", "MODE_CODES", "ThermalModel", "Controller"]


class Mode(enum.StrEnum):
    """What the TCU is doing (``TcuCommand.mode``); the integer code is its :data:`MODE_CODES` entry."""

    LAUNCH = "launch"            # slipping launch from rest
    LOCKUP = "lockup"            # closing the last slip, towards lock-up
    ENGAGED = "engaged"          # locked, clutch closed
    SHIFT_OPEN = "shift_open"    # up-shift: torque hand-over, clutch opening
    SHIFT_SYNC = "shift_sync"    # up-shift: gear change, synchronizer
    SHIFT_CLOSE = "shift_close"  # up-shift: clutch re-closing in the new gear
    IDLE = "idle"                # before the launch, clutch open
    SAFE = "safe"                # supervisor's safe state: clutch open, engine to idle


#: mode -> integer code (the ``mode`` series of ``clutch simulate``, the ``mode`` row of ``commands``);
#: keyed by the mode's string value, so a plain string and a :class:`Mode` find the same code
MODE_CODES = {m.value: i for i, m in enumerate(Mode)}


@dataclass(frozen=True)
class ClutchTemps:
    """Temperatures the clutch torque model of eq. (3) needs [K]."""

    facing_temp_k: float   # theta_cm: clutch (facing) material temperature, eq. (1)
    cushion_temp_k: float  # theta_cs: cushion spring temperature, section 2.2


@dataclass(frozen=True)
class PlantCommand:
    """Inputs of the plant: what the TCU commands."""

    actuator_pos_cmd_m: float     # throwout bearing position command [m]
    engine_torque_cmd_nm: float   # engine torque request [N m]
    gear: int                     # engaged gear (0 = neutral)


@dataclass(frozen=True)
class PlantOutput:
    """Everything the plant computes in one step (truth, for analysis and bags)."""

    t_s: float
    omega_engine_rad_s: float
    omega_clutch_rad_s: float
    slip_rad_s: float              # omega_engine - omega_clutch
    actuator_pos_m: float
    engine_torque_nm: float
    clutch_torque_nm: float        # transmitted torque T_fc (signed, engine -> disc positive)
    clutch_capacity_nm: float      # eq. (3) at the current state (>= 0)
    locked: bool
    vehicle_speed_m_s: float
    vehicle_accel_m_s2: float
    heat_power_w: float            # Q = T_fc * omega_sl, eq. (4)
    heat_flux_w_m2: float          # per contact pair: Q / 2 / A_facing (section 4)
    gear: int


@dataclass(frozen=True)
class TcuMeasurement:
    """What a real TCU measures."""

    t_s: float
    omega_engine_rad_s: float
    omega_clutch_rad_s: float
    actuator_pos_m: float
    engine_torque_nm: float        # ECU estimate
    gear: int


@dataclass(frozen=True)
class TcuCommand:
    """What the TCU sends: commands plus its own clutch torque estimate."""

    actuator_pos_cmd_m: float
    engine_torque_cmd_nm: float
    gear_cmd: int
    clutch_torque_est_nm: float
    mode: str                      # a :class:`Mode` value


@dataclass(frozen=True)
class ThermalState:
    """Interface and cushion-spring-side temperatures at three radii [K]."""

    interface_inner_k: float
    interface_mean_k: float
    interface_outer_k: float
    cushion_inner_k: float
    cushion_mean_k: float
    cushion_outer_k: float

    @property
    def facing_temp_k(self) -> float:
        """theta_cm for eq. (1): the interface temperature at the mean radius."""
        return self.interface_mean_k

    @property
    def cushion_temp_k(self) -> float:
        """theta_cs for the cushion spring: the cushion-side temperature at the mean radius."""
        return self.cushion_mean_k

    def clutch_temps(self) -> ClutchTemps:
        return ClutchTemps(self.facing_temp_k, self.cushion_temp_k)


@runtime_checkable
class ThermalModel(Protocol):
    """A thermal model of one contact pair (FE, ROM or lumped): factored once for its ``dt_s``."""

    dt_s: float

    def reset(self) -> None:
        """Back to the initial temperature field."""

    def step(self, heat_flux_w_m2: float) -> ThermalState:
        """Advance ``dt_s`` with the mean flux per contact pair over the step [W/m^2]."""

    def state(self) -> ThermalState:
        """The current temperatures."""


@runtime_checkable
class Controller(Protocol):
    """A TCU control law for one manoeuvre (given at construction): baseline PI or mMPC."""

    def reset(self) -> None:
        """Start of a load cycle: the manoeuvre starts again."""

    def step(self, meas: TcuMeasurement, temps: ClutchTemps) -> TcuCommand:
        """Command for the control period that starts with ``meas``."""
