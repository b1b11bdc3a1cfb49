"""Every incoming message is validated (issue #12): a foreign rclpy node on a real-time graph.

The intruder (``ros_intruder.py``, its own process, the graph's domain) publishes on
``commands`` NaN / +-inf / out-of-range actuator, torque and gear commands, a short array,
truncated CDR, a missing row, a valid 'open' command stamped 0.2 s ahead and five valid
commands of its own; on ``measurements`` and ``observer/estimate`` NaN and out-of-range
values and a valid measurement.  Each is rejected and counted by kind (``<node>/inputs`` on
``diagnostics``), nothing crashes, and the launch ends with the nominal figures.
"""

import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import ros_graph_runs as G
import ros_intruder as I

pytestmark = [pytest.mark.ros]


def _expected(cases):
    return Counter(kind for kind, _ in cases)


@pytest.fixture(scope="module")
def intruded(graph_runs):
    from clutch_analysis.bag import analyze_bag, read_bag

    state = {}

    def on_progress(sim_s, ctl):  # noqa: ARG001
        if sim_s >= 0.3 and "proc" not in state:
            state["proc"] = subprocess.Popen([sys.executable, str(Path(I.__file__))], env=G.env(),
                                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    res, bag = graph_runs("intruded", realtime=True, on_progress=on_progress)
    out = state["proc"].communicate(timeout=60)[0] if "proc" in state else ""
    assert res["completed"], G.log_tail(res) + out
    assert f"sent {len(I.COMMANDS) + len(I.MEASUREMENTS) + len(I.ESTIMATES)}" in out, out
    return res, read_bag(bag), analyze_bag(bag)


def _counts(data, name):
    st = [d for d in data.diagnostics if d[1] == name]
    assert st, f"no {name} status on diagnostics"
    return {k[len("rejected_"):]: int(v) for k, v in st[-1][4].items() if k.startswith("rejected_")}, st


@pytest.mark.parametrize("node", ["plant_node", "thermal_node"])
def test_every_bad_command_is_rejected_and_counted_by_kind(intruded, node):
    _, data, _ = intruded
    counts, st = _counts(data, f"{node}/inputs")
    print(f"{node} rejected:", counts)
    want = _expected(I.COMMANDS)
    # only the intruder sends these kinds: exact; the TCU's own commands are never rejected
    # but, on a loaded machine, a safe-state command after a plant stall may be stamped ahead
    for kind in ("non_finite", "out_of_range", "bad_shape", "unknown_row", "foreign_publisher"):
        assert counts[kind] == want[kind], (kind, counts)
    assert counts["stamp_ahead"] >= 1, counts
    assert any(d[2] == 2 and "foreign publisher" in d[3] and "intruder" in d[3] for d in st), \
        "no ERROR naming the foreign publisher"
    assert any(d[2] == 1 for d in st) or counts["foreign_publisher"] == 0


def test_bad_measurements_and_estimates_are_rejected_by_the_tcu(intruded):
    _, data, _ = intruded
    counts, _ = _counts(data, "tcu_node/inputs")
    print("tcu_node rejected:", counts)
    want = _expected(I.MEASUREMENTS) + _expected(I.ESTIMATES)
    for kind in ("non_finite", "out_of_range", "foreign_publisher"):
        assert counts[kind] == want[kind], (kind, counts)


def test_the_plant_survives_and_the_launch_is_nominal(intruded):
    res, data, rep = intruded
    assert res["node_exit"] == {"plant_node": 0, "tcu_node": 0, "thermal_node": 0} or \
        all(rc in (0, -2, 130) for rc in res["node_exit"].values()), res["node_exit"]
    s = data.series
    assert np.all(np.isfinite(s["actuator_pos_m"])) and np.all(np.isfinite(s["engine_torque_nm"]))
    e = rep["engagements"][0]
    print("intruded real-time launch1:", e)
    # nominal: 3.47 s slip, tracking ~0.34 rad/s, observer error ~0.32 K (docs/ros.md)
    assert abs(e["slip_time_s"] - 3.47) <= 0.03, e
    assert e["tracking_rms_rad_s"] < 0.6, e
    assert e["observer_error_max_k"] < 1.0, e
