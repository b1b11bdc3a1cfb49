"""Batch simulator: scenario x N load cycles, closed loop, in-process (no DDS).

The loop is :class:`clutch_sim.loop.ClosedLoop` (the one stepper; the plant node and
:func:`clutch_sim.cores.run_inprocess` use it too)::

    thermal.reset()                                          once: heat carries over
    for each engagement e (load cycle, section 5):
        plant back at rest (launch gear); controller.reset()
        every control period (plant_params.sim.control_period_s):
            cmd = controller.step(measurement, temps)
            plant sub-steps under cmd (substeps_per_period)
            every thermal period: truth = thermal.step(mean flux per pair of the period)
            temps = the observer's estimate (temps="estimate") or truth (temps="truth")

``temps="estimate"``: the controller sees the thermal observer's estimate (the ROM driven
by its own torque estimate x measured slip, :class:`clutch_sim.loop.ThermalObserver`) on
the exact stamp clock ``k tc``, as the ROS graph's TCU does: the run reproduces
:func:`clutch_sim.cores.run_inprocess` (and hence the sim-time graph) step for step.
``temps="truth"``: the true temperatures on the plant's clock (the simulator's results
before the observer existed, bit for bit).

Controllers may expose ``last_reference`` ((omega_e_ref, omega_c_ref) of their last step,
rad/s) and ``last_step_time_s``; they are recorded (NaN when absent).

Series (one sample per control period, at its end) are numpy arrays in
``SimResult.series``; per-engagement metrics come from :mod:`clutch_analysis.metrics` (the caller's).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import nan

import numpy as np

from clutch_core.interface import MODE_CODES
from clutch_sim.factory import make_observer
from clutch_sim.loop import ClosedLoop, ThermalObserver

__all__ = ["SimResult", "simulate", "SERIES_KEYS", "TEMPS_KINDS", "DEFAULT_TEMPS"]

#: what the controller sees: the thermal observer's estimate (as in the ROS graph) or the truth
TEMPS_KINDS = ("estimate", "truth")

#: the default of :func:`simulate` and ``clutch simulate``: the controller sees what a real TCU has,
#: the observer's estimate
DEFAULT_TEMPS = "estimate"

SERIES_KEYS = (
    "t_s", "engagement", "omega_engine_rad_s", "omega_clutch_rad_s", "slip_rad_s",
    "actuator_pos_m", "actuator_pos_cmd_m", "engine_torque_nm", "engine_torque_cmd_nm",
    "clutch_torque_nm", "clutch_capacity_nm", "clutch_torque_est_nm", "locked",
    "vehicle_speed_m_s", "vehicle_accel_m_s2", "heat_power_w", "heat_flux_w_m2", "gear",
    "mode", "clutch_energy_j", "engine_work_j",
    "interface_inner_k", "interface_mean_k", "interface_outer_k",
    "cushion_inner_k", "cushion_mean_k", "cushion_outer_k",
    "omega_engine_ref_rad_s", "omega_clutch_ref_rad_s", "mpc_step_time_s",
)

@dataclass(frozen=True)
class SimResult:
    """One closed-loop run.

    Per-engagement metrics: :func:`clutch_analysis.metrics.engagement_metrics` of ``series``.
    """

    series: dict           # SERIES_KEYS -> numpy array, one sample per control period
    energy: list           # per engagement: Plant.energy() at the end of the cycle
    temps: str             # what the controller saw: "estimate" (observer) or "truth"


def simulate(scenario, plant_params, controller, thermal, engagements: int = 1, *, temps: str = DEFAULT_TEMPS,
             observer: ThermalObserver | None = None) -> SimResult:
    """Run ``engagements`` load cycles of ``scenario`` closed loop.

    ``thermal``: the truth thermal model (:class:`~clutch_core.interface.ThermalModel`); its
    ``dt_s`` must be a multiple of the control period.  ``temps``: :data:`TEMPS_KINDS`;
    ``"estimate"`` uses ``observer`` (default :func:`clutch_sim.factory.make_observer`).
    """
    if temps not in TEMPS_KINDS:
        raise ValueError(f"temps: {temps!r} not in {TEMPS_KINDS}")
    if temps == "estimate" and observer is None:
        observer = make_observer(plant_params)
    loop = ClosedLoop(scenario, plant_params, thermal, engagements, controller=controller,
                      observer=observer if temps == "estimate" else None,
                      tcu_clock="stamp" if temps == "estimate" else "plant")
    cols = {k: [] for k in SERIES_KEYS}
    ap = {k: cols[k].append for k in SERIES_KEYS}
    while not loop.done:
        r = loop.step()
        step_time = getattr(controller, "last_step_time_s", nan)
        ref = getattr(controller, "last_reference", None) or (nan, nan)
        cmd, smp = r.cmd, r.sample
        out, th = smp.out, smp.thermal
        ap["t_s"](out.t_s)
        ap["engagement"](smp.engagement)
        ap["omega_engine_rad_s"](out.omega_engine_rad_s)
        ap["omega_clutch_rad_s"](out.omega_clutch_rad_s)
        ap["slip_rad_s"](out.slip_rad_s)
        ap["actuator_pos_m"](out.actuator_pos_m)
        ap["actuator_pos_cmd_m"](cmd.actuator_pos_cmd_m)
        ap["engine_torque_nm"](out.engine_torque_nm)
        ap["engine_torque_cmd_nm"](cmd.engine_torque_cmd_nm)
        ap["clutch_torque_nm"](out.clutch_torque_nm)
        ap["clutch_capacity_nm"](out.clutch_capacity_nm)
        ap["clutch_torque_est_nm"](cmd.clutch_torque_est_nm)
        ap["locked"](out.locked)
        ap["vehicle_speed_m_s"](out.vehicle_speed_m_s)
        ap["vehicle_accel_m_s2"](out.vehicle_accel_m_s2)
        ap["heat_power_w"](smp.heat_power_w)
        ap["heat_flux_w_m2"](smp.heat_flux_w_m2)
        ap["gear"](out.gear)
        ap["mode"](MODE_CODES.get(cmd.mode, -1))
        ap["clutch_energy_j"](smp.clutch_energy_j)
        ap["engine_work_j"](smp.engine_work_j)
        ap["interface_inner_k"](th.interface_inner_k)
        ap["interface_mean_k"](th.interface_mean_k)
        ap["interface_outer_k"](th.interface_outer_k)
        ap["cushion_inner_k"](th.cushion_inner_k)
        ap["cushion_mean_k"](th.cushion_mean_k)
        ap["cushion_outer_k"](th.cushion_outer_k)
        ap["omega_engine_ref_rad_s"](ref[0])
        ap["omega_clutch_ref_rad_s"](ref[1])
        ap["mpc_step_time_s"](step_time)
    series = {k: np.asarray(v, dtype=bool if k == "locked" else (int if k in ("engagement", "gear", "mode") else float))
              for k, v in cols.items()}
    return SimResult(series=series, energy=loop.energy, temps=temps)
