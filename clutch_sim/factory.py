"""Builders of the closed loop's parts by name: the thermal model and the controller.

One place decides what ``--thermal full|rom|lumped``, ``--controller NAME`` and the TCU's
thermal observer mean, for
``clutch simulate``, the ROS nodes, the measured-data generator and the tests alike.
"""

from __future__ import annotations

from clutch_core.config import ConfigError
from clutch_plant.lumped_thermal import LumpedThermalModel
from clutch_plant.params import facing_radii
from clutch_tcu.controllers import DEFAULT_CONTROLLER, make_controller
from clutch_sim.loop import ThermalObserver
from clutch_thermal import MODEL_KINDS, make_model

__all__ = ["THERMAL_KINDS", "DEFAULT_THERMAL", "make_thermal", "make_observer", "make_controller",
           "DEFAULT_CONTROLLER"]

#: the thermal models of the closed loop: the FE model and its ROM (clutch_thermal) and the
#: plant's own 3-node lumped model
THERMAL_KINDS = ("lumped",) + MODEL_KINDS

#: the truth thermal model when none is named: the full FE model
DEFAULT_THERMAL = "full"


def make_thermal(kind: str | None, plant_params, thermal_params=None, dt_s: float | None = None):
    """(model, kind) for ``kind`` in :data:`THERMAL_KINDS` (``None`` = :data:`DEFAULT_THERMAL`).

    ``dt_s``: the model step (``None``: the control period); the FE/ROM models take
    ``thermal_params`` (``None``: ``config/thermal.yaml``) and the plant's facing radii.
    """
    kind = DEFAULT_THERMAL if kind is None else kind
    dt = plant_params.sim.control_period_s if dt_s is None else dt_s
    if kind == "lumped":
        return LumpedThermalModel(plant_params, dt), kind
    if kind not in MODEL_KINDS:
        raise ConfigError(f"--thermal: unknown thermal model {kind!r} (available: {', '.join(THERMAL_KINDS)})")
    return make_model(kind, facing_radii(plant_params), thermal_params, dt_s=dt), kind


def make_observer(plant_params, thermal_params=None) -> ThermalObserver:
    """The TCU's thermal observer: the ROM (``thermal_params``; ``None``: ``config/thermal.yaml``,
    its own step) on the plant's facing radii, as ``thermal_node`` runs it."""
    return ThermalObserver(make_model("rom", facing_radii(plant_params), thermal_params), plant_params)
