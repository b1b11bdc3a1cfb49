"""Per-period logic of the three nodes, free of ROS (numpy only; tested without rclpy).

The nodes are adapters: message -> dataclass -> one of these ``step`` calls -> message.
The same objects run in-process in :func:`run_inprocess`, which is the lockstep protocol
without DDS; a sim-time graph run reproduces it bit for bit (``test_ros_graph``).

Time base: control step ``k`` starts at ``t_k = k * tc`` (``tc`` =
``plant_params.sim.control_period_s``), stamped ``stamp_ns = k * tc_ns``.  Per step:

1. plant: measurement ``k`` (after the cycle reset at a cycle start);
2. TCU: command ``k`` from measurement ``k`` and observer estimate ``k``;
3. plant: integrates period ``k`` with command ``k`` exactly as
   :func:`clutch_sim.simulator.simulate` does (``substeps_per_period`` sub-steps; the
   truth thermal model is fed the plant's clutch heat over its step divided by
   ``n_pairs * A * dt``); its truth sample is stamped ``t_{k+1}`` (end of the period,
   before a cycle reset), like one row of the simulator's series;
4. observer: estimate ``k+1`` from command ``k``: the heat flux per contact pair the TCU
   believes in, ``q = |T_est * omega_sl,meas| / (n_pairs * A)`` (eq. 4 over section 4's
   contact area), averaged over the ROM step.  It never sees plant truth.

The TCU supervisor adds what a real TCU does around the controller: controller reset at
each load cycle, safe state on stale measurements, conservative friction when the
observer's estimate is stale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from clutch_core.interface import PlantCommand, PlantOutput, TcuMeasurement, ThermalState
from clutch_plant.plant import Plant
from clutch_tcu.supervisor import TcuCore

__all__ = ["PlantCore", "PlantSample", "ObserverCore", "run_inprocess", "period_ns"]


def period_ns(control_period_s: float) -> int:
    """Control period in integer ns (exact stamps ``k * period_ns``)."""
    return int(round(control_period_s * 1e9))


@dataclass(frozen=True)
class PlantSample:
    """End of control period ``k`` (stamped ``t_{k+1}``): plant truth and true temperatures."""

    k: int
    stamp_ns: int
    out: PlantOutput
    thermal: ThermalState
    heat_power_w: float          # mean over the period [W] (clutch heat / tc), eq. (4)
    heat_flux_w_m2: float        # per contact pair [W/m^2], section 4
    engagement: int
    clutch_energy_j: float
    engine_work_j: float


class PlantCore:
    """Plant + truth thermal model for ``engagements`` load cycles of ``scenario``."""

    def __init__(self, scenario, plant_params, thermal, engagements: int):
        if engagements < 1:
            raise ValueError("engagements must be >= 1")
        sim = plant_params.sim
        self.scenario = scenario
        self.params = plant_params
        self.tc = sim.control_period_s
        self.dt_ns = period_ns(self.tc)
        self.substep_s = sim.substep_s
        self.n_sub = sim.substeps_per_period
        self.n_th = int(round(thermal.dt_s / self.tc))
        if self.n_th < 1 or abs(self.n_th * self.tc - thermal.dt_s) > 1e-9:
            raise ValueError(f"thermal dt_s {thermal.dt_s} is not a multiple of the control period {self.tc}")
        self.n_ctrl = int(round(scenario.cycle_s / self.tc))
        self.engagements = engagements
        self.total_steps = self.n_ctrl * engagements
        self.two_a = plant_params.clutch.n_pairs * plant_params.clutch.area_m2
        self.thermal = thermal
        self.plant = Plant(plant_params)
        self.plant.set_road_grade(scenario.road_grade_rad)
        thermal.reset()
        self.th = thermal.state()
        self.temps = self.th.clutch_temps()
        self.k = 0
        self._heat_th = 0.0
        self._k_th = 0
        self._pending = None
        self.plant.reset(t_s=0.0, gear=scenario.launch.gear)

    @property
    def done(self) -> bool:
        return self.k >= self.total_steps

    def stamp_ns(self, k: int | None = None) -> int:
        return (self.k if k is None else k) * self.dt_ns

    def engagement_of(self, k: int) -> int:
        return min(k // self.n_ctrl, self.engagements - 1)

    def measure(self) -> TcuMeasurement:
        m = self.plant.measure()
        # the TCU's clock is the stamp (exact k * tc), not the plant's float time
        return TcuMeasurement(t_s=self.stamp_ns() * 1e-9, omega_engine_rad_s=m.omega_engine_rad_s,
                              omega_clutch_rad_s=m.omega_clutch_rad_s, actuator_pos_m=m.actuator_pos_m,
                              engine_torque_nm=m.engine_torque_nm, gear=m.gear)

    def step(self, cmd: PlantCommand) -> PlantSample:
        """Integrate period ``k`` with ``cmd``; returns the sample stamped ``t_{k+1}``."""
        self.advance(cmd)
        return self.complete()

    def advance(self, cmd: PlantCommand) -> None:
        """The mechanical part of period ``k`` (then the next measurement is available).

        :meth:`complete` does the truth thermal step; the node publishes measurement
        ``k+1`` in between, so the FE step is off the TCU's critical path.  The thermal
        state only enters the next period's mechanics, so the split changes nothing.
        """
        plant = self.plant
        q0 = plant.clutch_heat_j
        for _ in range(self.n_sub):
            out = plant.step(cmd, self.temps, self.substep_s)
        dq = plant.clutch_heat_j - q0
        k = self.k
        self._pending = (k, out, dq, plant.clutch_heat_j, plant.engine_work_j)
        self.k += 1
        if self.k % self.n_ctrl == 0 and not self.done:
            # next load cycle: vehicle back at rest, heat carries over (simulator.simulate)
            plant.reset(t_s=plant.t_s, gear=self.scenario.launch.gear)

    def complete(self) -> PlantSample:
        """Truth thermal step of the period :meth:`advance` integrated; its sample."""
        k, out, dq, heat_j, work_j = self._pending
        self._pending = None
        self._heat_th += dq
        self._k_th += 1
        if self._k_th == self.n_th:
            self.th = self.thermal.step(self._heat_th / (self.two_a * self.thermal.dt_s))
            self.temps = self.th.clutch_temps()
            self._heat_th = 0.0
            self._k_th = 0
        p = dq / self.tc
        return PlantSample(k=k, stamp_ns=(k + 1) * self.dt_ns, out=out, thermal=self.th,
                           heat_power_w=p, heat_flux_w_m2=p / self.two_a,
                           engagement=self.engagement_of(k), clutch_energy_j=heat_j,
                           engine_work_j=work_j)


class ObserverCore:
    """Thermal observer: ROM driven by the TCU's torque estimate x measured slip."""

    def __init__(self, rom, plant_params):
        self.rom = rom
        self.tc = plant_params.sim.control_period_s
        self.dt_ns = period_ns(self.tc)
        self.n_th = int(round(rom.dt_s / self.tc))
        if self.n_th < 1 or abs(self.n_th * self.tc - rom.dt_s) > 1e-9:
            raise ValueError(f"observer dt_s {rom.dt_s} is not a multiple of the control period {self.tc}")
        self.two_a = plant_params.clutch.n_pairs * plant_params.clutch.area_m2
        rom.reset()
        self.state = rom.state()
        self.last_k = -1            # last command step integrated
        self._flux_sum = 0.0
        self._n = 0
        self._held = (0.0, 0.0)
        self.n_gap_steps = 0

    def heat_flux_w_m2(self, torque_est_nm: float, slip_rad_s: float) -> float:
        """Estimated flux per contact pair: ``|T_est * omega_sl| / (n_pairs A)`` [W/m^2]."""
        if not (math.isfinite(torque_est_nm) and math.isfinite(slip_rad_s)):
            return 0.0
        return abs(torque_est_nm * slip_rad_s) / self.two_a

    def _advance(self, flux: float) -> None:
        self._flux_sum += flux
        self._n += 1
        if self._n == self.n_th:
            self.state = self.rom.step(self._flux_sum / self.n_th)
            self._flux_sum = 0.0
            self._n = 0

    def on_command(self, k: int, torque_est_nm: float, slip_rad_s: float) -> ThermalState | None:
        """Integrate period ``k``; returns estimate ``k+1`` (None for a stale/duplicate ``k``).

        Missing periods (commands lost) are bridged with the last torque and slip held.
        """
        if k <= self.last_k:
            return None
        for _ in range(self.last_k + 1, k):
            self._advance(self.heat_flux_w_m2(*self._held))
            self.n_gap_steps += 1
        self._held = (torque_est_nm, slip_rad_s)
        self._advance(self.heat_flux_w_m2(torque_est_nm, slip_rad_s))
        self.last_k = k
        return self.state


def run_inprocess(scenario, plant_params, controller, truth_thermal, observer_rom, graph, engagements: int):
    """The lockstep protocol without DDS: list of per-step records (for tests and comparisons).

    Each record: (k, measurement, command, plant sample, estimate used by command k).
    """
    plant = PlantCore(scenario, plant_params, truth_thermal, engagements)
    tcu = TcuCore(controller, scenario, plant_params, graph, engagements)
    obs = ObserverCore(observer_rom, plant_params)
    est = obs.state
    records = []
    while not plant.done:
        k = plant.k
        meas = plant.measure()
        cmd = tcu.step(k, meas, est.clutch_temps())
        sample = plant.step(PlantCommand(cmd.actuator_pos_cmd_m, cmd.engine_torque_cmd_nm, cmd.gear_cmd))
        records.append((k, meas, cmd, sample, est))
        est = obs.on_command(k, cmd.clutch_torque_est_nm, meas.omega_engine_rad_s - meas.omega_clutch_rad_s)
    return records
