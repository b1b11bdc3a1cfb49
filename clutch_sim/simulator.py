"""Batch simulator: scenario x N load cycles, closed loop, in-process (no DDS).

Loop (the same public calls a ROS node makes, docs/architecture.md)::

    thermal.reset()                                          once: heat carries over
    for each engagement e (load cycle, section 5):
        plant.reset(t_s=t, gear=launch gear); controller.reset()   vehicle back at rest
        every control period (plant_params.sim.control_period_s):
            cmd = controller.step(plant.measure(), temps)
            plant.step(PlantCommand(cmd...), temps, substep_s)   x substeps_per_period
            every thermal period: temps = thermal.step(mean flux of the period).clutch_temps()

Returning the vehicle to rest between cycles models braking to a stop: the braking
energy goes through the brakes, not the clutch.  The mean flux per contact pair fed to
the thermal model is the plant's clutch heat over the thermal period / (n A dt), so the
thermal model receives exactly the dissipated energy.

Controllers may expose ``last_reference`` ((omega_e_ref, omega_c_ref) of their last step,
rad/s) and ``last_step_time_s``; they are recorded (NaN when absent).

Series (one sample per control period, at its end) are numpy arrays in
``SimResult.series``; per-engagement metrics come from :mod:`clutch_analysis.metrics` (the caller's).
"""

from __future__ import annotations

from dataclasses import dataclass
from math import nan

import numpy as np

from clutch_core.interface import MODE_CODES, PlantCommand
from clutch_plant.plant import Plant

__all__ = ["SimResult", "simulate", "SERIES_KEYS"]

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

@dataclass
class SimResult:
    """One closed-loop run: the series (one sample per control period) and the energy balance.

    Per-engagement metrics: :func:`clutch_analysis.metrics.engagement_metrics` of ``series``.
    """

    series: dict
    energy: list           # per engagement: Plant.energy() at the end of the cycle


def simulate(scenario, plant_params, controller, thermal, engagements: int = 1) -> SimResult:
    """Run ``engagements`` load cycles of ``scenario`` closed loop.

    ``thermal``: any model with the thermal shape (``dt_s``, ``reset()``, ``step(flux)``,
    ``state()``); its ``dt_s`` must be a multiple of the control period.
    """
    if engagements < 1:
        raise ValueError("engagements must be >= 1")
    sim = plant_params.sim
    dt = sim.substep_s
    n_sub = sim.substeps_per_period
    tc = sim.control_period_s
    n_th = int(round(thermal.dt_s / tc))
    if n_th < 1 or abs(n_th * tc - thermal.dt_s) > 1e-9:
        raise ValueError(f"thermal dt_s {thermal.dt_s} is not a multiple of the control period {tc}")
    n_ctrl = int(round(scenario.cycle_s / tc))
    two_a = plant_params.clutch.n_pairs * plant_params.clutch.area_m2

    plant = Plant(plant_params)
    plant.set_road_grade(scenario.road_grade_rad)
    thermal.reset()
    th = thermal.state()
    temps = th.clutch_temps()
    cols = {k: [] for k in SERIES_KEYS}
    ap = {k: cols[k].append for k in SERIES_KEYS}
    energies = []
    t = 0.0
    heat_th = 0.0
    k_th = 0
    for e in range(engagements):
        plant.reset(t_s=t, gear=scenario.launch.gear)
        controller.reset()
        for _ in range(n_ctrl):
            meas = plant.measure()
            cmd = controller.step(meas, temps)
            step_time = getattr(controller, "last_step_time_s", nan)
            ref = getattr(controller, "last_reference", None) or (nan, nan)
            pc = PlantCommand(cmd.actuator_pos_cmd_m, cmd.engine_torque_cmd_nm, cmd.gear_cmd)
            q0 = plant.clutch_heat_j
            for _ in range(n_sub):
                out = plant.step(pc, temps, dt)
            dq = plant.clutch_heat_j - q0
            heat_th += dq
            k_th += 1
            if k_th == n_th:
                th = thermal.step(heat_th / (two_a * thermal.dt_s))
                temps = th.clutch_temps()
                heat_th = 0.0
                k_th = 0
            p = dq / tc
            ap["t_s"](out.t_s)
            ap["engagement"](e)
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
            ap["heat_power_w"](p)
            ap["heat_flux_w_m2"](p / two_a)
            ap["gear"](out.gear)
            ap["mode"](MODE_CODES.get(cmd.mode, -1))
            ap["clutch_energy_j"](plant.clutch_heat_j)
            ap["engine_work_j"](plant.engine_work_j)
            ap["interface_inner_k"](th.interface_inner_k)
            ap["interface_mean_k"](th.interface_mean_k)
            ap["interface_outer_k"](th.interface_outer_k)
            ap["cushion_inner_k"](th.cushion_inner_k)
            ap["cushion_mean_k"](th.cushion_mean_k)
            ap["cushion_outer_k"](th.cushion_outer_k)
            ap["omega_engine_ref_rad_s"](ref[0])
            ap["omega_clutch_ref_rad_s"](ref[1])
            ap["mpc_step_time_s"](step_time)
        t = plant.t_s
        energies.append(plant.energy())
    series = {k: np.asarray(v, dtype=bool if k == "locked" else (int if k in ("engagement", "gear", "mode") else float))
              for k, v in cols.items()}
    return SimResult(series=series, energy=energies)
