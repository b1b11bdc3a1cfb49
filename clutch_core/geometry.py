"""Facing annulus geometry shared by the plant (eq. (3)'s R_m) and the thermal model (q = Q/(n A)).

* ``A = pi (R_e^2 - R_i^2)``: area of one friction surface (paper, section 4: q = Q / 2 / A);
* ``R_m = 2/3 (R_e^3 - R_i^3) / (R_e^2 - R_i^2)``: mean friction radius under a uniform contact
  pressure (paper, text after eq. (3));
* ``q = Q / (n A)``: heat flux generated at the friction surface of one of the ``n`` contact
  pairs [W/m^2] (eq. (4) over section 4's contact area), before the partition of eq. (5).

The radii themselves are the plant's (``config/plant.yaml`` ``clutch.r_inner_m``/``r_outer_m``):
:class:`FacingRadii` is how they travel to a thermal model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["annulus_area_m2", "uniform_pressure_mean_radius_m", "heat_flux_per_pair_w_m2", "FacingRadii"]


def annulus_area_m2(r_inner_m: float, r_outer_m: float) -> float:
    """Area of one friction surface A = pi (R_e^2 - R_i^2) [m^2] (section 4: q = Q / 2 / A)."""
    return math.pi * (r_outer_m ** 2 - r_inner_m ** 2)


def uniform_pressure_mean_radius_m(r_inner_m: float, r_outer_m: float) -> float:
    """R_m = 2/3 (R_e^3 - R_i^3) / (R_e^2 - R_i^2) [m]: the mean friction radius under a
    uniform contact pressure (paper, text after eq. (3))."""
    ri, re = r_inner_m, r_outer_m
    return 2.0 / 3.0 * (re ** 3 - ri ** 3) / (re ** 2 - ri ** 2)


def heat_flux_per_pair_w_m2(heat_power_w, n_pairs: int, area_m2: float):
    """q = Q / (n A) [W/m^2]: the flux at the friction surface of one contact pair (eq. (4), section 4).

    ``heat_power_w`` may be a scalar or an array (same expression, same rounding).
    """
    return heat_power_w / (n_pairs * area_m2)


@dataclass(frozen=True)
class FacingRadii:
    """Facing inner/outer radius [m] (the plant's definition) and the derived R_m and A."""

    inner_m: float
    outer_m: float

    @property
    def mean_m(self) -> float:
        """R_m, uniform pressure (:func:`uniform_pressure_mean_radius_m`)."""
        return uniform_pressure_mean_radius_m(self.inner_m, self.outer_m)

    @property
    def area_m2(self) -> float:
        """A of one friction surface (:func:`annulus_area_m2`)."""
        return annulus_area_m2(self.inner_m, self.outer_m)
