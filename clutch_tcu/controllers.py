"""The one controller factory: ``make_controller(name, scenario, plant_params, tcu_params=None)``.

Every controller has the shape of :class:`clutch_core.interface.Controller`: ``reset()`` and
``step(meas: TcuMeasurement, temps: ClutchTemps) -> TcuCommand``, with the manoeuvre given at
construction.  ``tcu_params`` (``config/tcu.yaml``) is loaded here, once, when a controller
needs it and the caller did not pass it; no controller reads a file itself.
"""

from __future__ import annotations

from clutch_core.config import ConfigError
from clutch_tcu.baseline import BaselineController
from clutch_tcu.mmpc import MmpcAmbientController, MmpcController
from clutch_tcu.tcu_params import TcuParams, load_tcu_params

__all__ = ["CONTROLLERS", "DEFAULT_CONTROLLER", "make_controller", "available_controllers"]

#: name -> class; the class is called as Class(scenario, plant_params, tcu_params)
CONTROLLERS = {
    "baseline": BaselineController,
    "mmpc": MmpcController,
    "mmpc_ambient": MmpcAmbientController,
}

#: the controller of ``clutch simulate``, ``clutch run`` and the nodes when none is named
DEFAULT_CONTROLLER = "mmpc"


def available_controllers() -> list[str]:
    return sorted(CONTROLLERS)


def make_controller(name: str, scenario, plant_params, tcu_params: TcuParams | None = None):
    """Build controller ``name`` for ``scenario`` (ConfigError if the name is unknown).

    ``tcu_params``: the TCU's tuning (``None``: ``config/tcu.yaml``).
    """
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ConfigError(f"--controller: unknown controller {name!r} "
                          f"(available: {', '.join(available_controllers())})") from None
    return cls(scenario, plant_params, tcu_params if tcu_params is not None else load_tcu_params())
