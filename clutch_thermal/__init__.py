"""clutch_thermal: axisymmetric (r, z) FE model of facing and pressure plate, and its ROM.

Pure numpy/scipy/scikit-fem; no rclpy (only ``*_node`` modules may import it).

    from clutch_thermal import make_model
    th = make_model("full")            # or "rom"; params from config/thermal.yaml
    th.reset(); st = th.step(heat_flux_w_m2)   # -> clutch_tcu.interface.ThermalState
"""

from __future__ import annotations

__all__ = ["make_model"]


def make_model(kind: str = "full", params=None, dt_s: float | None = None, *, radii=None,
               plant_params=None, interface_model: str | None = None, refine: float = 1.0,
               probes_rz=None):
    """Build a thermal model with the shape of docs/architecture.md.

    ``kind``: ``'full'`` (FE, :class:`clutch_thermal.fe.FullThermalModel`) or ``'rom'``
    (:class:`clutch_thermal.rom.ReducedThermalModel`, built from the same FE matrices).
    ``params``: :class:`clutch_thermal.params.ThermalParams` (``None``: config/thermal.yaml).
    ``dt_s``: model step [s] (``None``: ``params.dt_s``).  ``radii``: a
    :class:`clutch_thermal.params.FacingRadii`; ``None`` takes them from ``plant_params``
    (``None``: config/plant.yaml), the one definition of the facing radii.
    ``probes_rz``: extra (r, z) points the ROM must reproduce accurately (thermocouples).
    """
    from .params import facing_radii_from_plant, load_thermal_params

    if params is None:
        params = load_thermal_params()
    if radii is None:
        radii = facing_radii_from_plant(plant_params)
    if kind == "full":
        from .fe import FullThermalModel
        return FullThermalModel(params, radii, dt_s, refine=refine, interface_model=interface_model)
    if kind == "rom":
        from .rom import ReducedThermalModel
        return ReducedThermalModel.build(params, radii, dt_s, refine=refine,
                                         interface_model=interface_model, probes_rz=probes_rz)
    raise ValueError(f"kind: must be 'full' or 'rom', got {kind!r}")
