"""clutch_thermal: axisymmetric (r, z) FE model of facing and pressure plate, and its ROM.

Pure numpy/scipy/scikit-fem; no rclpy (only ``*_node`` modules may import it).

    from clutch_thermal import make_model
    th = make_model("full", radii)     # or "rom"; params from config/thermal.yaml
    th.reset(); st = th.step(heat_flux_w_m2)   # -> clutch_core.interface.ThermalState
"""

from __future__ import annotations

from clutch_core.geometry import FacingRadii
from clutch_thermal.fe import FullThermalModel
from clutch_thermal.params import ThermalParams, load_thermal_params
from clutch_thermal.rom import ReducedThermalModel

__all__ = ["make_model", "MODEL_KINDS"]

#: the thermal models :func:`make_model` builds
MODEL_KINDS = ("full", "rom")


def make_model(kind: str, radii: FacingRadii, params: ThermalParams | None = None,
               dt_s: float | None = None, *, interface_model: str | None = None, refine: float = 1.0,
               probes_rz=None):
    """Build a thermal model with the shape of docs/architecture.md.

    ``kind``: ``'full'`` (FE, :class:`clutch_thermal.fe.FullThermalModel`) or ``'rom'``
    (:class:`clutch_thermal.rom.ReducedThermalModel`, built from the same FE matrices).
    ``params``: :class:`clutch_thermal.params.ThermalParams` (``None``: config/thermal.yaml).
    ``dt_s``: model step [s] (``None``: ``params.dt_s``).  ``radii``: the facing radii, a
    :class:`clutch_core.geometry.FacingRadii` (the plant's: ``clutch_plant.params.facing_radii``).
    ``probes_rz``: extra (r, z) points the ROM must reproduce accurately (thermocouples).
    """
    if params is None:
        params = load_thermal_params()
    if kind == "full":
        return FullThermalModel(params, radii, dt_s, refine=refine, interface_model=interface_model)
    if kind == "rom":
        return ReducedThermalModel.build(params, radii, dt_s, refine=refine,
                                         interface_model=interface_model, probes_rz=probes_rz)
    raise ValueError(f"kind: must be 'full' or 'rom', got {kind!r}")
