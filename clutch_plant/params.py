"""Plant parameters: schema of ``config/plant.yaml`` (section ``plant_node``).

Values and their sources live only in the YAML file; this module gives every field
its unit, meaning and admissible range (:func:`clutch_core.config.param`) and the
cross-field checks (``_validate``).  Load with :func:`load_plant_params`; make a
perturbed copy (diagnosis, tests) with ``dataclasses.replace``.

Conventions
-----------
* ``actuator_pos_m`` (throwout bearing position ``y`` of eq. (3)) is measured from the
  *released* end of its stroke: ``y = 0`` is the clutch fully open, increasing ``y``
  lets the diaphragm spring move the pressure plate towards the disc.
* Gear ``0`` is neutral; ``driveline.gear_ratios[g - 1]`` is the ratio of gear ``g``.
* Temperature tables given in degC in their source are stored in degC in the YAML
  (field names end in ``_c``) and converted to kelvin by the properties below.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from clutch_core.config import config_dir, load_section, param
from clutch_core.jit import KERNEL_CHOICES
from clutch_core.geometry import FacingRadii, annulus_area_m2, uniform_pressure_mean_radius_m
from clutch_core.units import c_to_k

__all__ = [
    "SimParams", "FrictionParams", "ClutchGeometry", "CushionParams", "ActuatorParams",
    "EngineParams", "DrivelineParams", "VehicleParams", "LumpedThermalParams",
    "PlantParams", "load_plant_params", "default_plant_path", "facing_radii",
]

def _increasing(name: str, xs) -> None:
    for a, b in zip(xs, xs[1:]):
        if not b > a:
            raise ValueError(f"{name}: must be strictly increasing")


def _curve(prefix: str, temps, values) -> None:
    """A correction curve (diagnosis hook): >= 2 increasing knots, one value per knot."""
    if len(temps) < 2:
        raise ValueError(f"{prefix}_temp_c: needs >= 2 knots")
    _increasing(f"{prefix}_temp_c", temps)
    if len(values) != len(temps):
        raise ValueError(f"{prefix}_{'m' if prefix == 'touch_corr' else 'value'}: needs one entry per knot of "
                         f"{prefix}_temp_c")


@dataclass(frozen=True)
class SimParams:
    substep_s: float = param("s", "plant integration sub-step (fixed)", 1e-4, 0.01)
    control_period_s: float = param("s", "controller / thermal observer period (MPC sample time)", 1e-3, 0.1)
    kernel: str = param("-", "the plant's sub-step kernel: auto | python | numba (clutch_core.jit)")

    def _validate(self) -> None:
        if self.kernel not in KERNEL_CHOICES:
            raise ValueError(f"kernel: must be one of {', '.join(KERNEL_CHOICES)}, got {self.kernel!r}")
        n = self.control_period_s / self.substep_s
        if abs(n - round(n)) > 1e-9 or round(n) < 1:
            raise ValueError("substep_s: control_period_s must be an integer multiple of substep_s")

    @property
    def substeps_per_period(self) -> int:
        return int(round(self.control_period_s / self.substep_s))


@dataclass(frozen=True)
class FrictionParams:
    """Eq. (1)-(2) of the paper and the table f(theta) of its Figure 2."""

    alpha: float = param("-", "eq. (1) constant term alpha", -1.0, 1.0)
    beta: float = param("-", "eq. (1) pressure coefficient beta", -1.0, 1.0)
    p0_pa: float = param("Pa", "eq. (1) reference contact pressure p0", 1e3, 1e8, lo_open=True)
    mu_delta: float = param("-", "eq. (2) drop of mu at vanishing sliding speed", 0.0, 0.5)
    v_star_m_s: float = param("m/s", "eq. (2) sliding-speed scale v*", 1e-3, 100.0)
    f_table_temp_c: tuple[float, ...] = param("degC", "Figure 2: facing temperatures of the f(theta) table", -50.0, 600.0)
    f_table_value: tuple[float, ...] = param("-", "Figure 2: f(theta) = mu_inf at p = p0", 0.0, 1.0)
    fade_onset_k: float = param("K", "friction-fade onset: start of the extra fade term (diagnosis hook) and the "
                                "sweep's thermal-protection threshold", 200.0, 900.0)
    critical_temp_k: float = param("K", "critical facing temperature (the sweep's second thermal-protection "
                                   "threshold)", 200.0, 900.0)
    fade_per_k: float = param("1/K", "extra linear fade of f above fade_onset_k (nominal 0)", 0.0, 0.05)
    mu_floor: float = param("-", "lower bound of mu (eq. (2) is kept non-negative)", 0.0, 0.2)
    f_corr_temp_c: tuple[float, ...] = param("degC", "knots of the correction curve of f(theta) (diagnosis hook)",
                                             -50.0, 600.0)
    f_corr_value: tuple[float, ...] = param("-", "correction added to f(theta) at the knots (nominal 0: none)",
                                            -1.0, 1.0)

    def _validate(self) -> None:
        if len(self.f_table_temp_c) != len(self.f_table_value) or len(self.f_table_temp_c) < 2:
            raise ValueError("f_table_value: needs as many (>= 2) entries as f_table_temp_c")
        _increasing("f_table_temp_c", self.f_table_temp_c)
        _curve("f_corr", self.f_corr_temp_c, self.f_corr_value)
        if not self.critical_temp_k > self.fade_onset_k:
            raise ValueError("critical_temp_k: must be above fade_onset_k")

    @property
    def f_table_temp_k(self) -> tuple[float, ...]:
        return tuple(c_to_k(t) for t in self.f_table_temp_c)

    @property
    def f_corr_temp_k(self) -> tuple[float, ...]:
        return tuple(c_to_k(t) for t in self.f_corr_temp_c)



@dataclass(frozen=True)
class ClutchGeometry:
    n_pairs: int = param("-", "number of friction contact pairs n of eq. (3)", 1, 4)
    r_inner_m: float = param("m", "facing inner radius R_i", 0.01, 0.5, lo_open=True)
    r_outer_m: float = param("m", "facing outer radius R_e", 0.01, 0.5, lo_open=True)
    lever_ratio: float = param("-", "diaphragm spring lever: bearing travel / pressure-plate travel", 1.0, 10.0)
    touch_point_m: float = param("m", "pressure-plate travel from the open end to the kiss point", 0.0, 0.01)
    touch_offset_m: float = param("m", "kiss-point offset (wear / diagnosis hook, nominal 0)", -0.005, 0.005)
    touch_drift_m_per_k: float = param("m/K", "kiss-point drift with cushion temperature (thermal expansion)", -1e-5, 1e-5)
    touch_ref_temp_k: float = param("K", "temperature at which the kiss point is touch_point_m + offset", 200.0, 400.0)
    touch_corr_temp_c: tuple[float, ...] = param("degC", "knots of the kiss-point correction curve over the cushion "
                                                 "temperature (diagnosis hook)", -50.0, 600.0)
    touch_corr_m: tuple[float, ...] = param("m", "kiss-point offset at the knots (nominal 0: none)", -0.005, 0.005)

    def _validate(self) -> None:
        if not self.r_outer_m > self.r_inner_m:
            raise ValueError("r_outer_m: must be larger than r_inner_m (inverted radii?)")
        _curve("touch_corr", self.touch_corr_temp_c, self.touch_corr_m)

    @property
    def touch_corr_temp_k(self) -> tuple[float, ...]:
        return tuple(c_to_k(t) for t in self.touch_corr_temp_c)

    @property
    def area_m2(self) -> float:
        """Facing area of one contact pair A = pi (R_e^2 - R_i^2)."""
        return annulus_area_m2(self.r_inner_m, self.r_outer_m)

    @property
    def mean_radius_m(self) -> float:
        """R_m = 2/3 (R_e^3 - R_i^3) / (R_e^2 - R_i^2), uniform pressure (text after eq. (3))."""
        return uniform_pressure_mean_radius_m(self.r_inner_m, self.r_outer_m)


@dataclass(frozen=True)
class CushionParams:
    """Cushion spring F_fc(delta, theta_cs) (section 2.2, Figure 4 trend)."""

    closed_deflection_m: float = param("m", "deflection at which the cushion is fully compressed (clutch closed)", 1e-4, 0.005)
    closed_force_n: float = param("N", "clamp load with the clutch closed, at the reference temperature", 100.0, 20000.0)
    shape_c1: float = param("-", "F/F_closed = c1 u + c2 u^2 + c3 u^3, u = delta/delta_closed", 0.0, 1.0)
    shape_c2: float = param("-", "second-order coefficient of the load-deflection curve", 0.0, 1.0)
    shape_c3: float = param("-", "third-order coefficient of the load-deflection curve", 0.0, 1.0)
    softening_per_k: float = param("1/K", "relative load loss per K of cushion temperature (Figure 4)", 0.0, 0.01)
    softening_ref_temp_k: float = param("K", "temperature of the nominal characteristic", 200.0, 400.0)
    softening_min: float = param("-", "lowest load factor (softening saturates)", 0.05, 1.0)
    load_corr_temp_c: tuple[float, ...] = param("degC", "knots of the clamp-load correction curve over the cushion "
                                                "temperature (diagnosis hook)", -50.0, 600.0)
    load_corr_value: tuple[float, ...] = param("-", "relative clamp-load correction at the knots: load x (1 + c) "
                                               "(nominal 0: none)", -0.95, 1.0)

    @property
    def load_corr_temp_k(self) -> tuple[float, ...]:
        return tuple(c_to_k(t) for t in self.load_corr_temp_c)

    def _validate(self) -> None:
        _curve("load_corr", self.load_corr_temp_c, self.load_corr_value)
        s = self.shape_c1 + self.shape_c2 + self.shape_c3
        if abs(s - 1.0) > 1e-6:
            raise ValueError(f"shape_c3: shape_c1 + shape_c2 + shape_c3 must be 1 (is {s:g})")
        if self.shape_c1 <= 0.0:
            raise ValueError("shape_c1: must be > 0 (the characteristic must be invertible)")


@dataclass(frozen=True)
class ActuatorParams:
    stroke_m: float = param("m", "throwout bearing stroke (y in [0, stroke])", 1e-3, 0.05)
    tau_s: float = param("s", "position servo time constant", 1e-4, 1.0)
    rate_max_m_s: float = param("m/s", "bearing speed limit", 1e-3, 10.0)
    tob_lag_s: float = param("s", "extra lag measured -> effective bearing position (replay hook, nominal 0)", 0.0, 1.0)


@dataclass(frozen=True)
class EngineParams:
    inertia_kg_m2: float = param("kg m^2", "engine + flywheel + clutch cover/pressure plate", 0.01, 2.0)
    tau_s: float = param("s", "first-order torque response time constant", 1e-3, 1.0)
    idle_speed_rad_s: float = param("rad/s", "idle speed", 10.0, 300.0)
    stall_speed_rad_s: float = param("rad/s", "below this speed the engine stalls", 1.0, 300.0)
    curve_speed_rad_s: tuple[float, ...] = param("rad/s", "speeds of the torque limit curves", 0.0, 1500.0)
    curve_max_torque_nm: tuple[float, ...] = param("N m", "full-load torque at curve_speed_rad_s", 0.0, 2000.0)
    curve_drag_torque_nm: tuple[float, ...] = param("N m", "closed-throttle (motoring) torque, <= 0", -500.0, 0.0)

    def _validate(self) -> None:
        n = len(self.curve_speed_rad_s)
        if len(self.curve_max_torque_nm) != n or len(self.curve_drag_torque_nm) != n or n < 2:
            raise ValueError("curve_max_torque_nm: curve_* lists must have the same length (>= 2)")
        _increasing("curve_speed_rad_s", self.curve_speed_rad_s)
        if not self.stall_speed_rad_s < self.idle_speed_rad_s:
            raise ValueError("stall_speed_rad_s: must be below idle_speed_rad_s")


@dataclass(frozen=True)
class DrivelineParams:
    disc_inertia_kg_m2: float = param("kg m^2", "clutch disc (hub, cushion, facings)", 1e-4, 0.5)
    gearbox_input_inertia_kg_m2: float = param("kg m^2", "primary shaft and gears, referred to the input", 0.0, 0.5)
    gear_ratios: tuple[float, ...] = param("-", "gear ratios, gear 1 first", 0.3, 10.0)
    final_drive_ratio: float = param("-", "final drive ratio", 1.0, 10.0)
    shaft_stiffness_nm_rad: float = param("N m/rad", "torsional stiffness of the drive shafts, at the wheels", 100.0, 1e6)
    shaft_damping_nm_s_rad: float = param("N m s/rad", "torsional damping of the drive shafts, at the wheels", 0.0, 1e4)
    sync_torque_nm: float = param("N m", "synchronizer torque at the gearbox input during a shift", 0.1, 500.0)
    shift_open_capacity_nm: float = param("N m", "a gear leaves only while the clutch's static capacity is below "
                                          "this (clutch open)", 0.0, 100.0, lo_open=True)


@dataclass(frozen=True)
class VehicleParams:
    mass_kg: float = param("kg", "vehicle mass including driver", 500.0, 4000.0)
    wheel_inertia_kg_m2: float = param("kg m^2", "all wheels, brake discs and drive shafts", 0.0, 50.0)
    tyre_radius_m: float = param("m", "dynamic rolling radius", 0.1, 1.0)
    rolling_coeff: float = param("-", "rolling resistance coefficient", 0.0, 0.1)
    rolling_speed_eps_m_s: float = param("m/s", "rolling resistance = c_rr m g tanh(v / eps): regularised at rest", 1e-3, 1.0)
    air_density_kg_m3: float = param("kg/m^3", "air density", 0.5, 2.0)
    drag_area_m2: float = param("m^2", "c_d A", 0.0, 5.0)
    gravity_m_s2: float = param("m/s^2", "gravity", 9.0, 10.0)


@dataclass(frozen=True)
class LumpedThermalParams:
    """Three-node lumped thermal capacitance network of one contact pair.

    Nodes: interface (friction surface layer), pressure-plate bulk, cushion side of
    the facing.  Replaced by the FE model of ``clutch_thermal`` when available.
    """

    ambient_k: float = param("K", "ambient / bulk air temperature", 200.0, 400.0)
    initial_k: float = param("K", "initial temperature of all nodes", 200.0, 500.0)
    interface_capacity_j_k: float = param("J/K", "heat capacity of the interface node", 1.0, 1e5)
    bulk_capacity_j_k: float = param("J/K", "heat capacity of the pressure-plate bulk node", 1.0, 1e5)
    cushion_capacity_j_k: float = param("J/K", "heat capacity of the cushion-side node", 1.0, 1e5)
    interface_bulk_conductance_w_k: float = param("W/K", "conductance interface -> bulk", 0.0, 1e5)
    interface_cushion_conductance_w_k: float = param("W/K", "conductance interface -> cushion side (through the facing)", 0.0, 1e5)
    bulk_convection_w_k: float = param("W/K", "h A of the bulk node to ambient", 0.0, 1e4)
    cushion_convection_w_k: float = param("W/K", "h A of the cushion node to ambient", 0.0, 1e4)


@dataclass(frozen=True)
class PlantParams:
    sim: SimParams
    friction: FrictionParams
    clutch: ClutchGeometry
    cushion: CushionParams
    actuator: ActuatorParams
    engine: EngineParams
    driveline: DrivelineParams
    vehicle: VehicleParams
    lumped_thermal: LumpedThermalParams

    def _validate(self) -> None:
        c, a = self.clutch, self.actuator
        closed_y = c.lever_ratio * (c.touch_point_m + c.touch_offset_m + self.cushion.closed_deflection_m)
        if closed_y > a.stroke_m:
            raise ValueError(
                f"actuator.stroke_m: {a.stroke_m:g} m cannot close the clutch (needs {closed_y:g} m)")
        if c.touch_point_m + c.touch_offset_m < 0.0:
            raise ValueError("clutch.touch_offset_m: kiss point before the open end of the stroke")

    def gear_ratio(self, gear: int) -> float:
        """Overall ratio engine -> wheel of ``gear`` (0 for neutral)."""
        if gear == 0:
            return 0.0
        return self.driveline.gear_ratios[gear - 1] * self.driveline.final_drive_ratio

    @property
    def n_gears(self) -> int:
        return len(self.driveline.gear_ratios)


def default_plant_path() -> Path:
    return config_dir() / "plant.yaml"


def load_plant_params(path=None) -> PlantParams:
    """Load and validate ``plant_node`` of ``path`` (default ``config/plant.yaml``)."""
    return load_section(default_plant_path() if path is None else path, "plant_node", PlantParams)


@dataclass(frozen=True)
class InputLimits:
    """The physical range of the plant's inputs (and of what a TCU measures of them)."""

    stroke_m: float          # bearing position / command in [0, stroke]
    torque_min_nm: float     # engine torque in [min of the drag curve, max of the full-load curve]
    torque_max_nm: float
    n_gears: int             # gear 0 (neutral) .. n_gears


def input_limits(plant_params: PlantParams) -> InputLimits:
    """The limits of ``plant_params`` (the one definition: the plant nodes' input checks)."""
    e = plant_params.engine
    return InputLimits(float(plant_params.actuator.stroke_m), float(min(e.curve_drag_torque_nm)),
                       float(max(e.curve_max_torque_nm)), plant_params.n_gears)


def facing_radii(plant_params: PlantParams) -> FacingRadii:
    """The facing radii of ``plant_params`` as the thermal models take them (the one definition)."""
    clutch = plant_params.clutch
    # the loader has already checked 0 < r_inner_m < r_outer_m
    return FacingRadii(float(clutch.r_inner_m), float(clutch.r_outer_m))
