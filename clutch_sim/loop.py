"""The closed loop, one control period at a time: the one stepper of plant + thermal model + controller.

:class:`ClosedLoop` owns what every closed loop of the project shares (``clutch simulate``,
the plant node, the in-process lockstep run, the measured-data generator):

* the plant sub-steps of a control period (``plant_params.sim.substeps_per_period`` steps
  of ``substep_s``), driven by a TCU command (:meth:`ClosedLoop.advance`) or by a measured
  bearing-position / engine-torque profile (:meth:`ClosedLoop.advance_replay`);
* the thermal cadence: the thermal model's ``dt_s`` is a multiple of the control period
  (:func:`periods_per_thermal_step`, the one check), the clutch heat of its periods is
  summed (:class:`ThermalCadence`) and fed as the mean flux per contact pair
  ``q = Q / (n A)`` (:func:`clutch_core.geometry.heat_flux_per_pair_w_m2`);
* the load-cycle reset (section 5): after ``scenario.cycle_s`` the vehicle is back at rest
  (braking energy goes through the brakes), the thermal state carries over;
* the per-step records (:class:`PlantSample`, :class:`StepRecord`, frozen).

The controller (:class:`clutch_core.interface.Controller`) sees either the true
temperatures of the thermal model or, with an ``observer`` (:class:`ThermalObserver`: the
ROM driven by the TCU's torque estimate x measured slip, as the ROS graph's
``thermal_node``), the observer's estimate.

Time base: control step ``k`` starts at ``t_k = k tc``, stamped ``k * dt_ns``.  The TCU's
clock (``TcuMeasurement.t_s``) is that stamp (``tcu_clock="stamp"``, as over DDS) or the
plant's own integrated clock (``tcu_clock="plant"``: ``clutch simulate --temps truth``,
kept bit-identical to the simulator before this stepper existed).

The plant node splits a period: :meth:`ClosedLoop.advance` (mechanics of period ``k``;
measurement ``k+1`` is then available), publish, then :meth:`ClosedLoop.complete` (the
truth thermal step).  The thermal state only enters the next period's mechanics, so the
split changes nothing; :meth:`ClosedLoop.step` is the two with the controller in front.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from clutch_core.geometry import heat_flux_per_pair_w_m2
from clutch_core.interface import (ClutchTemps, Controller, PlantCommand, PlantOutput, TcuCommand, TcuMeasurement,
                                   ThermalModel, ThermalState)
from clutch_plant.plant import Plant

__all__ = ["ClosedLoop", "ThermalObserver", "ThermalCadence", "PlantSample", "StepRecord", "period_ns",
           "periods_per_thermal_step", "mean_heat_flux_per_pair_w_m2", "TCU_CLOCKS"]

#: the TCU's clock: the exact stamp ``k * tc`` (the graph's) or the plant's integrated time
TCU_CLOCKS = ("stamp", "plant")


def period_ns(control_period_s: float) -> int:
    """Control period in integer ns (exact stamps ``k * period_ns``)."""
    return int(round(control_period_s * 1e9))


def periods_per_thermal_step(thermal_dt_s: float, control_period_s: float, what: str = "thermal") -> int:
    """Control periods per thermal step; ValueError unless ``thermal_dt_s`` is a multiple of the period."""
    n = int(round(thermal_dt_s / control_period_s))
    if n < 1 or abs(n * control_period_s - thermal_dt_s) > 1e-9:
        raise ValueError(f"{what} dt_s {thermal_dt_s} is not a multiple of the control period {control_period_s}")
    return n


def mean_heat_flux_per_pair_w_m2(heat_j: float, dt_s: float, clutch) -> float:
    """Mean flux per contact pair [W/m^2] of the clutch heat ``heat_j`` [J] dissipated over ``dt_s``.

    ``q = (heat_j / dt_s) / (n A)`` (``clutch``: ``PlantParams.clutch``), evaluated as
    ``heat_j / (n (A dt_s))`` so that the thermal model receives exactly the dissipated energy.
    """
    return heat_flux_per_pair_w_m2(heat_j, clutch.n_pairs, clutch.area_m2 * dt_s)


class ThermalCadence:
    """Sums a per-control-period quantity over one thermal step of ``thermal_dt_s``."""

    def __init__(self, thermal_dt_s: float, control_period_s: float, what: str = "thermal"):
        self.n = periods_per_thermal_step(thermal_dt_s, control_period_s, what)
        self._sum = 0.0
        self._k = 0

    def add(self, value: float) -> float | None:
        """Add one period's ``value``; the sum over the thermal step when it is due, else None."""
        self._sum += value
        self._k += 1
        if self._k < self.n:
            return None
        s = self._sum
        self._sum = 0.0
        self._k = 0
        return s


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


@dataclass(frozen=True)
class StepRecord:
    """One closed-loop control period ``k``: what the TCU measured, saw and commanded, and the plant's sample."""

    k: int
    meas: TcuMeasurement
    cmd: TcuCommand
    temps: ClutchTemps               # the temperatures command k was computed with
    estimate: ThermalState | None    # the observer's estimate k (None: the controller saw the truth)
    sample: PlantSample


class ThermalObserver:
    """Thermal observer: a thermal model (the ROM) driven by the TCU's torque estimate x measured slip.

    Estimate ``k+1`` from command ``k``: the flux per contact pair the TCU believes in,
    ``q = |T_est omega_sl,meas| / (n A)`` (eq. (4) over section 4's contact area), averaged
    over the model's step.  It never sees plant truth.
    """

    def __init__(self, model: ThermalModel, plant_params):
        self.rom = model
        self.tc = plant_params.sim.control_period_s
        self.dt_ns = period_ns(self.tc)
        self._clutch = plant_params.clutch
        self._cadence = ThermalCadence(model.dt_s, self.tc, "observer")
        self.n_th = self._cadence.n
        model.reset()
        self.state = model.state()
        self.last_k = -1            # last command step integrated
        self._held = (0.0, 0.0)
        self.n_gap_steps = 0

    def heat_flux_w_m2(self, torque_est_nm: float, slip_rad_s: float) -> float:
        """Estimated flux per contact pair: ``|T_est * omega_sl| / (n_pairs A)`` [W/m^2]."""
        if not (math.isfinite(torque_est_nm) and math.isfinite(slip_rad_s)):
            return 0.0
        return heat_flux_per_pair_w_m2(abs(torque_est_nm * slip_rad_s), self._clutch.n_pairs, self._clutch.area_m2)

    def _advance(self, flux: float) -> None:
        s = self._cadence.add(flux)
        if s is not None:
            self.state = self.rom.step(s / self.n_th)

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


class ClosedLoop:
    """Plant + truth thermal model (+ controller, + observer) for ``engagements`` load cycles of ``scenario``.

    ``thermal``: the truth thermal model (:class:`~clutch_core.interface.ThermalModel`), its
    ``dt_s`` a multiple of the control period.  ``controller``
    (:class:`~clutch_core.interface.Controller`): needed by :meth:`step` only (the plant
    node gets its commands over DDS).  ``observer``: a :class:`ThermalObserver`; with one,
    :meth:`step` feeds the controller its estimate, without one the true temperatures.
    ``scenario`` None: no fixed cycles (the generator); :meth:`start_cycle` starts each one.
    """

    def __init__(self, scenario, plant_params, thermal: ThermalModel, engagements: int = 1, *,
                 controller: Controller | None = None, observer: ThermalObserver | None = None,
                 tcu_clock: str = "stamp"):
        if engagements < 1:
            raise ValueError("engagements must be >= 1")
        if tcu_clock not in TCU_CLOCKS:
            raise ValueError(f"tcu_clock: {tcu_clock!r} not in {TCU_CLOCKS}")
        sim = plant_params.sim
        self.scenario = scenario
        self.params = plant_params
        self.tc = sim.control_period_s
        self.dt_ns = period_ns(self.tc)
        self.substep_s = sim.substep_s
        self.n_sub = sim.substeps_per_period
        self.thermal = thermal
        self._cadence = ThermalCadence(thermal.dt_s, self.tc)
        self.n_th = self._cadence.n
        self.controller = controller
        self.observer = observer
        self.tcu_clock = tcu_clock
        self.engagements = engagements
        self.n_ctrl = int(round(scenario.cycle_s / self.tc)) if scenario is not None else None
        self.total_steps = self.n_ctrl * engagements if scenario is not None else None
        self.plant = Plant(plant_params)
        thermal.reset()
        self.th = thermal.state()
        self.temps = self.th.clutch_temps()
        self.k = 0
        self.cycle = 0
        self.energy: list[dict] = []     # Plant.energy() at the end of each load cycle
        self._pending = None
        if scenario is not None:
            self.plant.set_road_grade(scenario.road_grade_rad)
            self.plant.reset(t_s=0.0, gear=scenario.launch.gear)

    # ------------------------------------------------------------------ time base
    @property
    def done(self) -> bool:
        return self.total_steps is not None and self.k >= self.total_steps

    def stamp_ns(self, k: int | None = None) -> int:
        return (self.k if k is None else k) * self.dt_ns

    def engagement_of(self, k: int) -> int:
        return min(k // self.n_ctrl, self.engagements - 1)

    # ------------------------------------------------------------------ load cycles
    def start_cycle(self, *, gear: int, t_s: float, engine_speed_rad_s: float | None = None,
                    plant: Plant | None = None) -> None:
        """Start a load cycle without a scenario: ``plant`` (default the current one) at rest.

        The thermal state and its heat accumulation carry over.
        """
        if plant is not None:
            self.plant = plant
        if self.k > 0:
            self.cycle += 1
        self.plant.reset(t_s=t_s, gear=gear, engine_speed_rad_s=engine_speed_rad_s)

    def _end_of_cycle(self) -> None:
        self.energy.append(self.plant.energy())
        if not self.done:
            # next load cycle: vehicle back at rest, heat carries over
            self.cycle += 1
            self.plant.reset(t_s=self.plant.t_s, gear=self.scenario.launch.gear)

    # ------------------------------------------------------------------ one period
    def measure(self) -> TcuMeasurement:
        """Measurement ``k`` on the TCU's clock."""
        m = self.plant.measure()
        if self.tcu_clock == "plant":
            return m
        # the TCU's clock is the stamp (exact k * tc), not the plant's float time
        return TcuMeasurement(t_s=self.stamp_ns() * 1e-9, omega_engine_rad_s=m.omega_engine_rad_s,
                              omega_clutch_rad_s=m.omega_clutch_rad_s, actuator_pos_m=m.actuator_pos_m,
                              engine_torque_nm=m.engine_torque_nm, gear=m.gear)

    def advance(self, cmd: PlantCommand) -> None:
        """The mechanical part of period ``k`` under ``cmd`` (then measurement ``k+1`` is available)."""
        plant = self.plant
        q0 = plant.clutch_heat_j
        out = plant.step_n(cmd, self.temps, self.substep_s, self.n_sub)     # one kernel call per period
        self._end_period(out, q0)

    def advance_replay(self, pos_from_m: float, pos_to_m: float, torque_from_nm: float, torque_to_nm: float,
                       gear: int, brake_decel_m_s2: float | None = None) -> None:
        """Period ``k`` driven by a bearing position and engine torque, linear over the period.

        (:meth:`Plant.step_replay` per sub-step); ``brake_decel_m_s2``: the vehicle (and the
        disc, through the open clutch) braked to rest at this deceleration (:meth:`Plant.brake`).
        """
        plant, temps, n = self.plant, self.temps, self.n_sub
        h = self.substep_s
        q0 = plant.clutch_heat_j
        for s in range(n):
            f = (s + 1) / n
            plant.step_replay(pos_from_m + (pos_to_m - pos_from_m) * f,
                              torque_from_nm + (torque_to_nm - torque_from_nm) * f, gear, temps, h)
            if brake_decel_m_s2 is not None:
                plant.brake(brake_decel_m_s2, h)
        self._end_period(plant.output(), q0)

    def _end_period(self, out: PlantOutput, q0: float) -> None:
        plant = self.plant
        self._pending = (self.k, self.cycle, out, plant.clutch_heat_j - q0, plant.clutch_heat_j,
                         plant.engine_work_j)
        self.k += 1
        if self.n_ctrl is not None and self.k % self.n_ctrl == 0:
            self._end_of_cycle()

    def complete(self) -> PlantSample:
        """Truth thermal step of the period :meth:`advance` integrated; its sample."""
        k, cycle, out, dq, heat_j, work_j = self._pending
        self._pending = None
        heat = self._cadence.add(dq if dq > 0.0 else 0.0)     # a round-off negative period heat feeds 0
        if heat is not None:
            self.th = self.thermal.step(mean_heat_flux_per_pair_w_m2(heat, self.thermal.dt_s, self.params.clutch))
            self.temps = self.th.clutch_temps()
        p = dq / self.tc
        return PlantSample(k=k, stamp_ns=(k + 1) * self.dt_ns, out=out, thermal=self.th, heat_power_w=p,
                           heat_flux_w_m2=heat_flux_per_pair_w_m2(p, self.params.clutch.n_pairs,
                                                                  self.params.clutch.area_m2),
                           engagement=cycle, clutch_energy_j=heat_j, engine_work_j=work_j)

    def apply(self, meas: TcuMeasurement, cmd: TcuCommand, temps: ClutchTemps,
              estimate: ThermalState | None = None) -> StepRecord:
        """Period ``k`` under the TCU's command ``cmd`` (computed from ``meas`` and ``temps``).

        Plant mechanics, truth thermal step, then the observer's estimate ``k+1``.
        """
        k = self.k
        self.advance(PlantCommand(cmd.actuator_pos_cmd_m, cmd.engine_torque_cmd_nm, cmd.gear_cmd))
        sample = self.complete()
        if self.observer is not None:
            self.observer.on_command(k, cmd.clutch_torque_est_nm, meas.omega_engine_rad_s - meas.omega_clutch_rad_s)
        return StepRecord(k=k, meas=meas, cmd=cmd, temps=temps, estimate=estimate, sample=sample)

    def step(self) -> StepRecord:
        """One control period with the controller: reset at a cycle start, command ``k``, :meth:`apply`."""
        if self.controller is None:
            raise RuntimeError("ClosedLoop.step needs a controller")
        if self.k % self.n_ctrl == 0:
            self.controller.reset()
        meas = self.measure()
        est = self.observer.state if self.observer is not None else None
        temps = est.clutch_temps() if est is not None else self.temps
        return self.apply(meas, self.controller.step(meas, temps), temps, est)
