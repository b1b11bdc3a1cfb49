"""One closed-loop run by name: what ``clutch simulate`` does and what every case of a sweep does.

:func:`run_closed_loop` builds the controller and the truth thermal model with the factories of
:mod:`clutch_sim.factory` (``--controller``, ``--thermal``), runs :func:`clutch_sim.simulator.simulate`
and times it.  ``clutch simulate`` and :mod:`clutch_fleet.case` both call it, so a sweep case is the
same closed loop as ``clutch simulate`` with the same inputs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from clutch_core.config import ConfigError
from clutch_sim.factory import DEFAULT_CONTROLLER, make_controller, make_observer, make_thermal
from clutch_sim.simulator import DEFAULT_TEMPS, SimResult, simulate

__all__ = ["RunOutcome", "run_closed_loop"]


@dataclass(frozen=True)
class RunOutcome:
    """A timed closed-loop run: the result and the names of what ran."""

    result: SimResult
    controller: str        # controller name (clutch_tcu.controllers.CONTROLLERS)
    thermal: str           # truth thermal model kind (clutch_sim.factory.THERMAL_KINDS)
    wall_s: float          # wall-clock time of simulate()


def run_closed_loop(scenario, plant_params, engagements: int | None = None, *, controller: str = DEFAULT_CONTROLLER,
                    thermal: str | None = None, temps: str = DEFAULT_TEMPS, thermal_params=None,
                    tcu_params=None) -> RunOutcome:
    """Run ``engagements`` load cycles (``None``: the scenario's ``load_cycles``) of ``scenario``.

    ``thermal_params`` / ``tcu_params``: ``None`` = ``config/thermal.yaml`` / ``config/tcu.yaml``;
    the thermal parameters serve the FE/ROM truth model and the observer alike.
    """
    n = scenario.load_cycles if engagements is None else engagements
    if n < 1:
        raise ConfigError(f"--engagements: must be >= 1 (got {n})")
    ctrl = make_controller(controller, scenario, plant_params, tcu_params)
    model, kind = make_thermal(thermal, plant_params, thermal_params)
    observer = make_observer(plant_params, thermal_params) if temps == "estimate" else None
    t0 = time.perf_counter()
    result = simulate(scenario, plant_params, ctrl, model, n, temps=temps, observer=observer)
    return RunOutcome(result=result, controller=controller, thermal=kind, wall_s=time.perf_counter() - t0)
