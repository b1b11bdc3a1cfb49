"""Cost of the nodes' input validation (issue #12) against the control step it guards, same run.

Per lockstep control period the graph validates four control messages (:mod:`clutch_ros.validate`):
the plant and the observer one command each (``check_command`` + the stamp/writer gate), the TCU
one measurement (``check_measurement`` + gate) and one observer estimate (``check_estimate`` +
gate).  The peer is one control period of the closed loop the graph runs, in one process
(``ClosedLoop.step``: the mMPC, the plant sub-steps, the FE model as the truth; without the
observer's ROM step and the messages, which the graph adds, so the ratio is an upper bound of
the share).  Issue #12 asks that validation cost <= 5 % of lockstep speed.

    .venv/bin/python bench/bench_validate.py [--write-docs]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from clutch_plant.params import input_limits  # noqa: E402
from clutch_plant.scenario import load_scenario, scenario_plant_params  # noqa: E402
from clutch_ros import validate as V  # noqa: E402
from clutch_sim.loop import ClosedLoop  # noqa: E402
from clutch_sim.factory import make_thermal  # noqa: E402
from clutch_tcu.controllers import DEFAULT_CONTROLLER, make_controller  # noqa: E402

import docs_figures  # noqa: E402  (bench/docs_figures.py)

GID = b"\x01" * 24


def validation_us(n: int, limits, margin: float = 0.05) -> float:
    """Mean CPU time of validating the four control messages of one period [us]."""
    def gate(node, window_ns):
        return V.TopicGate(node, lambda: [(node, GID)], window_ns)
    g_plant, g_obs, g_meas, g_est = gate("tcu_node", 0), gate("tcu_node", 0), gate("plant_node", 10**7), \
        gate("thermal_node", 10**7)
    meas = SimpleNamespace(omega_engine_rad_s=150.0, omega_clutch_rad_s=80.0, actuator_pos_m=0.004,
                           engine_torque_nm=120.0, gear=1.0)
    t = time.process_time_ns()
    for k in range(1, n + 1):
        s = k * 10_000_000
        V.check_command(0.004, 120.0, 1.0, limits, margin)
        g_plant.admit(s, GID, s)
        V.check_command(0.004, 120.0, 1.0, limits, margin)
        g_obs.admit(s, GID, s)
        V.check_measurement(meas, limits, margin)
        g_meas.admit(s, GID, s)
        V.check_estimate(350.0, 320.0)
        g_est.admit(s, GID, s)
    return (time.process_time_ns() - t) / n / 1e3


def step_us(sc, pp) -> tuple[float, int]:
    """Mean CPU time of one closed-loop control period [us] (launch1 x 1) and the step count."""
    loop = ClosedLoop(sc, pp, make_thermal("full", pp)[0], 1, controller=make_controller(DEFAULT_CONTROLLER, sc, pp),
                      tcu_clock="plant")
    n = 0
    t = time.process_time_ns()
    while not loop.done:
        loop.step()
        n += 1
    return (time.process_time_ns() - t) / n / 1e3, n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    docs_figures.add_argument(ap)
    args = ap.parse_args(argv)
    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)
    limits = input_limits(pp)
    with docs_figures.recorded("bench_validate", args.write_docs):
        val, step = [], []
        for _ in range(args.repeats):          # interleaved, best of: robust to other jobs
            s, n = step_us(sc, pp)
            step.append(s)
            val.append(validation_us(n, limits))
        v, s = min(val), min(step)
        print(f"validation of the 4 control messages of a period: {v:.2f} us CPU (best of {args.repeats})")
        print(f"peer, one closed-loop period ({DEFAULT_CONTROLLER}, FE truth; launch1 x 1): {s:.1f} us CPU")
        print(f"ratio: {100.0 * v / s:.2f} % of the step (an upper bound: the graph adds the observer and the "
              f"messages); issue #12 target <= 5 %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
