"""The lockstep protocol of the node graph, free of ROS (numpy only; tested without rclpy).

The nodes are adapters: message -> dataclass -> one call of the closed-loop stepper
(:class:`clutch_sim.loop.ClosedLoop` in ``plant_node``, :class:`clutch_sim.loop.ThermalObserver`
in ``thermal_node``, :class:`clutch_tcu.supervisor.TcuCore` in ``tcu_node``) -> message.  The
same objects run in-process in :func:`run_inprocess`, which is the lockstep protocol
without DDS; a sim-time graph run reproduces it bit for bit (``test_ros_graph``).

Time base: control step ``k`` starts at ``t_k = k * tc`` (``tc`` =
``plant_params.sim.control_period_s``), stamped ``stamp_ns = k * tc_ns``.  Per step:

1. plant: measurement ``k`` (after the cycle reset at a cycle start);
2. TCU: command ``k`` from measurement ``k`` and observer estimate ``k``;
3. plant: integrates period ``k`` with command ``k`` (:meth:`ClosedLoop.advance`, then the
   truth thermal step :meth:`ClosedLoop.complete`); its truth sample is stamped ``t_{k+1}``
   (end of the period, before a cycle reset), like one row of the simulator's series;
4. observer: estimate ``k+1`` from command ``k`` (:meth:`ThermalObserver.on_command`).  It
   never sees plant truth.

The TCU supervisor adds what a real TCU does around the controller: controller reset at
each load cycle, safe state on stale measurements, conservative friction when the
observer's estimate is stale.  In-process nothing is stale, so ``run_inprocess`` equals
``clutch_sim.simulator.simulate(..., temps="estimate")`` step for step.
"""

from __future__ import annotations

from clutch_sim.loop import ClosedLoop, StepRecord, ThermalObserver, period_ns
from clutch_tcu.supervisor import TcuCore
from clutch_tcu.tcu_params import TcuParams, conservative_temps, load_tcu_params

__all__ = ["run_inprocess", "period_ns"]


def run_inprocess(scenario, plant_params, controller, truth_thermal, observer_rom, graph,
                  engagements: int, tcu_params: TcuParams | None = None) -> list[StepRecord]:
    """The lockstep protocol without DDS: one :class:`~clutch_sim.loop.StepRecord` per step.

    ``tcu_params`` (``None``: ``config/tcu.yaml``) gives the supervisor's fallback temperatures.

    ``StepRecord.estimate`` is the observer estimate command ``k`` used.
    """
    loop = ClosedLoop(scenario, plant_params, truth_thermal, engagements,
                      observer=ThermalObserver(observer_rom, plant_params))
    tcu = TcuCore(controller, scenario, plant_params, graph, engagements,
                  conservative_temps(tcu_params if tcu_params is not None else load_tcu_params()))
    records = []
    while not loop.done:
        meas = loop.measure()
        est = loop.observer.state
        temps = est.clutch_temps()
        records.append(loop.apply(meas, tcu.step(loop.k, meas, temps), temps, est))
    return records
