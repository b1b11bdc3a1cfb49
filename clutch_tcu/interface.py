"""Interface dataclasses shared by plant, controllers, thermal models and ROS adapters.

Plain frozen dataclasses of floats: they are what a ROS node converts a message into
before calling a pure ``step()``, and back.  SI units (REP 103); see docs/architecture.md.
"""

from __future__ import annotations

from dataclasses import dataclass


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
    mode: str                      # e.g. 'idle', 'launch', 'lockup', 'engaged', 'shift', 'safe'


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
