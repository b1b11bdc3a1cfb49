"""Controller registry: ``make_controller(name, scenario, plant_params)``.

Every controller has the shape of docs/architecture.md: ``reset()`` and
``step(meas: TcuMeasurement, temps: ClutchTemps) -> TcuCommand``, with the manoeuvre
given at construction.  Factories are imported lazily so that adding one (the mMPC
adds ``"mmpc"``) never slows or breaks the others.
"""

from __future__ import annotations

import importlib

from clutch_plant.config import ConfigError

__all__ = ["CONTROLLERS", "make_controller", "available_controllers"]

#: name -> "module:ClassName"; the class is called as Class(scenario, plant_params)
CONTROLLERS = {
    "baseline": "clutch_tcu.baseline:BaselineController",
    "mmpc": "clutch_tcu.mmpc:MmpcController",
    "mmpc_ambient": "clutch_tcu.mmpc:MmpcAmbientController",
}


def available_controllers() -> list[str]:
    return sorted(CONTROLLERS)


def make_controller(name: str, scenario, plant_params):
    """Build controller ``name`` for ``scenario`` (ConfigError if the name is unknown)."""
    try:
        target = CONTROLLERS[name]
    except KeyError:
        raise ConfigError(f"--controller: unknown controller {name!r} "
                          f"(available: {', '.join(available_controllers())})") from None
    modname, clsname = target.split(":")
    cls = getattr(importlib.import_module(modname), clsname)
    return cls(scenario, plant_params)
