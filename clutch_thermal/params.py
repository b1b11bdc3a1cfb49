"""Thermal model parameters: the schema of ``config/thermal.yaml`` (node ``thermal_node``).

Values (with their unit and source) live only in the YAML file; these frozen dataclasses
carry the schema (unit, meaning, range) through :func:`clutch_core.config.param`.

The facing radii are *not* here: they are the plant's (``config/plant.yaml``, one
definition); a thermal model is given them as a :class:`clutch_core.geometry.FacingRadii`
(``clutch_plant.params.facing_radii``), so this package never imports the plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from clutch_core.config import config_dir, load_section, param
from clutch_core.jit import KERNEL_CHOICES

__all__ = [
    "Material", "FacingParams", "PlateParams", "InterfaceParams", "MeshParams", "RomParams",
    "ThermalParams", "load_thermal_params",
    "charron_partition",
]


@dataclass(frozen=True)
class Material:
    """Isotropic, temperature-independent solid (Table 1)."""

    density_kg_m3: float = param("kg/m^3", "density", 1.0, 30000.0, lo_open=True)
    conductivity_w_mk: float = param("W/(m K)", "thermal conductivity", 0.0, 1000.0, lo_open=True)
    specific_heat_j_kgk: float = param("J/(kg K)", "specific heat capacity", 0.0, 10000.0, lo_open=True)

    @property
    def rho_c(self) -> float:
        """Volumetric heat capacity rho*c [J/(m^3 K)]."""
        return self.density_kg_m3 * self.specific_heat_j_kgk

    @property
    def diffusivity_m2_s(self) -> float:
        return self.conductivity_w_mk / self.rho_c

    @property
    def effusivity(self) -> float:
        """sqrt(k rho c) [W s^0.5/(m^2 K)], the weight of Charron's eq. (5)."""
        return math.sqrt(self.conductivity_w_mk * self.rho_c)


@dataclass(frozen=True)
class FacingParams:
    """One clutch facing, from the adiabatic disc mid-plane (Fig. 15) to the friction surface."""

    material: Material
    thickness_m: float = param("m", "facing thickness from the mid-plane of the disc to the friction surface", 0.0005, 0.02)


@dataclass(frozen=True)
class PlateParams:
    """Pressure plate friction ring: an irregular section, stepped in thickness along r.

    The ring spans ``[Ri - inner_overhang_m, Re + outer_overhang_m]``; ``zone_edges_fraction``
    splits that span into radial zones (fractions of the span, increasing), zone ``i`` has the
    axial thickness ``zone_thickness_m[i]`` (section 5.1: thinner inner zone).
    """

    material: Material
    inner_overhang_m: float = param("m", "ring inner radius below the facing inner radius", 0.0, 0.05)
    outer_overhang_m: float = param("m", "ring outer radius beyond the facing outer radius", 0.0, 0.05)
    zone_edges_fraction: tuple[float, ...] = param("-", "radial zone edges as fractions of the ring span", 0.0, 1.0, lo_open=True, hi_open=True)
    zone_thickness_m: tuple[float, ...] = param("m", "axial thickness of each radial zone, inner to outer", 0.001, 0.05)

    def _validate(self) -> None:
        e = self.zone_edges_fraction
        if any(b <= a for a, b in zip(e, e[1:])):
            raise ValueError("zone_edges_fraction: must be strictly increasing")
        if len(self.zone_thickness_m) != len(e) + 1:
            raise ValueError(f"zone_thickness_m: needs {len(e) + 1} values (one more than zone_edges_fraction)")


@dataclass(frozen=True)
class InterfaceParams:
    """How the friction heat enters the two bodies.

    ``model: charron`` - flux split by Charron's eq. (5) (gamma to the facing, 1-gamma to the
    plate), each body heated by its share, bodies coupled only by ``contact_conductance_w_m2k``
    (0 = the paper's decoupled bodies).  ``partition_scale`` multiplies gamma (1 = Charron).
    ``model: conjugate`` - perfect thermal contact (shared nodes): the split is not imposed
    but follows from conduction; ``partition_scale`` and the conductance are then unused.
    """

    model: str = param("-", "charron | conjugate")
    partition_scale: float = param("-", "factor on Charron's gamma (share of the facing); 1 = eq. (5)", 0.0, 16.0)
    contact_conductance_w_m2k: float = param("W/(m^2 K)", "thermal contact conductance facing-plate (charron model)", 0.0, 1.0e6)

    def _validate(self) -> None:
        if self.model not in ("charron", "conjugate"):
            raise ValueError(f"model: must be 'charron' or 'conjugate', got {self.model!r}")


@dataclass(frozen=True)
class MeshParams:
    """Structured quad mesh, graded in z towards the friction surface."""

    radial_size_m: float = param("m", "target element size along r", 1.0e-4, 0.02)
    first_layer_m: float = param("m", "axial size of the element layer at the friction surface", 1.0e-6, 0.005)
    growth_ratio: float = param("-", "axial growth ratio of the layers away from the friction surface", 1.0, 3.0)
    max_layer_m: float = param("m", "largest axial element size", 1.0e-5, 0.01)


@dataclass(frozen=True)
class RomParams:
    """Reduced-order model: rational Krylov Galerkin model + balanced truncation, or POD."""

    method: str = param("-", "krylov | pod")
    shifts_rad_s: tuple[float, ...] = param("1/s", "real Laplace shifts of the rational Krylov basis", 0.0, 1.0e6)
    rel_tol: float = param("-", "relative singular value below which basis directions are dropped", 0.0, 0.1)
    max_order: int = param("-", "largest order of the Krylov (or POD) basis", 2, 1000)
    order: int = param("-", "ROM order after balanced truncation (krylov) or POD truncation", 1, 1000)
    kernel: str = param("-", "the ROM step's mat-vec: auto | python (numpy) | numba (clutch_core.jit)")

    def _validate(self) -> None:
        if self.method not in ("krylov", "pod"):
            raise ValueError(f"method: must be 'krylov' or 'pod', got {self.method!r}")
        if self.kernel not in KERNEL_CHOICES:
            raise ValueError(f"kernel: must be one of {', '.join(KERNEL_CHOICES)}, got {self.kernel!r}")


@dataclass(frozen=True)
class ThermalParams:
    """All of ``thermal_node.ros__parameters`` in config/thermal.yaml."""

    dt_s: float = param("s", "thermal model step (a multiple of the 10 ms control period)", 1.0e-4, 1.0)
    restart_jump_w_m2: float = param("W/m^2", "flux change between steps that restarts CN with two implicit-Euler half steps", 0.0, 1.0e9, lo_open=True)
    initial_temp_k: float = param("K", "uniform initial temperature", 200.0, 700.0)
    ambient_temp_k: float = param("K", "bulk air temperature of the convection", 200.0, 400.0)
    convection_w_m2k: float = param("W/(m^2 K)", "convection coefficient on every air-exposed surface", 0.0, 1000.0)
    facing: FacingParams
    plate: PlateParams
    interface: InterfaceParams
    mesh: MeshParams
    rom: RomParams


def charron_partition(facing: Material, plate: Material) -> float:
    """Share of the heat entering the facing, Charron's eq. (5): e1 / (e1 + e2), e = sqrt(k rho c)."""
    e1, e2 = facing.effusivity, plate.effusivity
    return e1 / (e1 + e2)


def default_path() -> Path:
    return config_dir() / "thermal.yaml"


def load_thermal_params(path: str | Path | None = None) -> ThermalParams:
    """Load ``thermal_node`` of ``path`` (default ``config/thermal.yaml``)."""
    return load_section(default_path() if path is None else path, "thermal_node", ThermalParams)
