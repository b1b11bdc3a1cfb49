"""The input checks of issue #12, without ROS: clutch_ros.validate, the raw decoders, Plant.step."""

import math

import pytest

from clutch_core.interface import ClutchTemps, PlantCommand, TcuCommand, TcuMeasurement, ThermalState
from clutch_plant.params import input_limits, load_plant_params
from clutch_plant.plant import Plant
from clutch_ros import msgs as M
from clutch_ros import validate as V

NAN, INF = math.nan, math.inf
PP = load_plant_params()
LIM = input_limits(PP)


def _kind(fn, *a):
    with pytest.raises(V.Rejected) as e:
        fn(*a)
    return e.value.kind


def test_limits_come_from_the_plant_parameters():
    assert LIM.stroke_m == PP.actuator.stroke_m and LIM.n_gears == PP.n_gears == 5
    assert LIM.torque_min_nm == min(PP.engine.curve_drag_torque_nm)
    assert LIM.torque_max_nm == max(PP.engine.curve_max_torque_nm)


@pytest.mark.parametrize("y, te, gear, kind", [
    (NAN, 0.0, 1, "non_finite"), (INF, 0.0, 1, "non_finite"), (-INF, 0.0, 1, "non_finite"),
    (0.0, NAN, 1, "non_finite"), (0.0, 0.0, NAN, "non_finite"), (0.0, 0.0, INF, "non_finite"),
    (1.0, 0.0, 1, "out_of_range"), (0.0, 1e6, 1, "out_of_range"), (0.0, 0.0, 9, "out_of_range"),
    (0.0, 0.0, 1.5, "out_of_range"), (0.0, 0.0, -1, "out_of_range")])
def test_bad_commands_are_rejected_by_kind(y, te, gear, kind):
    assert _kind(V.check_command, y, te, gear, LIM, 0.01) == kind


def test_valid_commands_pass_with_the_margin():
    assert V.check_command(0.0, 0.0, 0, LIM, 0.0) == 0
    assert V.check_command(LIM.stroke_m * 1.005, LIM.torque_max_nm, 5.0, LIM, 0.01) == 5
    assert _kind(V.check_command, LIM.stroke_m * 1.02, 0.0, 1, LIM, 0.01) == "out_of_range"


def test_measurements_and_estimates():
    ok = TcuMeasurement(0.0, 100.0, 50.0, 0.005, 30.0, 1)
    V.check_measurement(ok, LIM, 0.01)
    assert _kind(V.check_measurement, TcuMeasurement(0.0, NAN, 50.0, 0.005, 30.0, 1), LIM, 0.01) == "non_finite"
    assert _kind(V.check_measurement, TcuMeasurement(0.0, 1.0, 50.0, 0.005, 30.0, 9), LIM, 0.01) == "out_of_range"
    V.check_estimate(300.0, 290.0)
    assert _kind(V.check_estimate, NAN, 290.0) == "non_finite"
    assert _kind(V.check_estimate, 300.0, -1.0) == "out_of_range"


def _cmd_raw(ns=0, **kw):
    c = dict(actuator_pos_cmd_m=0.001, engine_torque_cmd_nm=20.0, gear_cmd=1, clutch_torque_est_nm=0.0, mode="launch")
    c.update(kw)
    return M.command_msg(TcuCommand(**c), 0.0, ns, raw=True)


def test_raw_decoders_reject_bad_shapes_and_rows_never_crash():
    from clutch_ros import cdr
    from clutch_core import topics

    good = _cmd_raw(10)
    assert M.command_from_cdr(good)[:4] == (10, 0.001, 20.0, 1)
    assert _kind(M.command_from_cdr, good[:40]) == "bad_shape"
    assert _kind(M.command_from_cdr, b"garbage") == "bad_shape"
    assert _kind(M.command_from_cdr, b"") == "bad_shape"
    rows = topics.COMMAND_ROWS
    n = len(rows)
    short = cdr.joint_state(cdr.StringTable(rows), 0, [0.0] * n, [0.0] * n, [0.0] * n)
    # a short position array: the same message with one entry less
    m = M.command_msg(TcuCommand(0.0, 0.0, 1, 0.0, "launch"), 0.0, 0)
    m.position = list(m.position)[:-1]
    from rclpy.serialization import serialize_message
    assert _kind(M.command_from_cdr, serialize_message(m)) == "bad_shape"
    assert M.command_from_cdr(short)[0] == 0
    missing = cdr.joint_state(cdr.StringTable(rows[:-1]), 0, [0.0] * (n - 1), [0.0] * (n - 1), [0.0] * (n - 1))
    assert _kind(M.command_from_cdr, missing) == "unknown_row"
    extra = cdr.joint_state(cdr.StringTable((*rows, "x")), 0, [0.0] * (n + 1), [0.0] * (n + 1), [0.0] * (n + 1))
    assert _kind(M.command_from_cdr, extra) == "unknown_row"
    assert _kind(M.command_from_cdr, _cmd_raw(gear_cmd=NAN)) == "non_finite"
    assert _kind(M.command_from_cdr, _cmd_raw(gear_cmd=INF)) == "non_finite"
    assert _kind(M.estimate_from_cdr, good) == "unknown_row"
    assert M.estimate_from_cdr(M.estimate_msg(ThermalState(*[300.0] * 6), 5, raw=True)) == (5, 300.0, 300.0)


def test_stamp_gate_behind_ahead_and_a_restarted_writer():
    g = V.StampGate(50)
    g.check(100, b"a", True, reference_ns=100)
    g.accept(100, b"a")
    assert _kind(g.check, 100, b"a", True, 110) == "stamp_behind"        # duplicate
    assert _kind(g.check, 90, b"a", True, 110) == "stamp_behind"         # old
    assert _kind(g.check, 161, b"a", True, 110) == "stamp_ahead"         # beyond the reference's window
    g.check(160, b"a", True, 110)
    # no reference: relative to the same writer's last message
    assert _kind(g.check, 200, b"a", True) == "stamp_ahead"
    assert _kind(g.check, 200, b"x", False) == "stamp_ahead"            # a foreign writer too
    g.check(150, b"a", True)
    g.accept(150, b"a")
    g.check(10_000, b"b", True)                                          # a restarted (trusted) writer
    # a trusted writer that really jumped: one message rejected, then followed
    assert _kind(g.check, 500, b"a", True) == "stamp_ahead"
    g.check(510, b"a", True)
    g.accept(510, b"a")
    assert _kind(g.check, 900, b"a", True) == "stamp_ahead"             # a single stray one ...
    g.check(520, b"a", True)                                             # ... and the stream goes on


def test_publisher_gate_trusts_the_expected_node_by_gid_and_looks_up_once():
    calls = []

    def lookup():
        calls.append(1)
        return [("tcu_node", b"t1"), ("intruder", b"f1")]
    p = V.PublisherGate("tcu_node", lookup)
    assert p.trusted(b"t1") and p.trusted(b"t1") and not p.trusted(b"f1") and not p.trusted(b"f1")
    assert len(calls) == 2 and p.foreign_nodes == {b"f1": "intruder"}
    assert not p.trusted(b"new") and p.foreign_nodes[b"new"] == "<not yet discovered>"
    assert p.trusted(None)


def test_counter_levels_and_values():
    c = V.InputCounter()
    assert c.level() == "ok" and not c.report_due() and c.summary() == "none"
    c.reject(V.Rejected("non_finite", "x"), "commands")
    assert c.level() == "warn" and c.report_due() and not c.report_due()
    c.reject(V.Rejected("foreign_publisher", "y"), "commands")
    assert c.level() == "error" and "intruder" in c.message(["intruder"])
    v = c.values()
    assert v["rejected_non_finite"] == 1 and v["rejected_foreign_publisher"] == 1 and v["rejected_total"] == 2
    assert set(v) == {f"rejected_{k}" for k in V.KINDS} | {"rejected_total"}


@pytest.mark.parametrize("cmd", [PlantCommand(NAN, 0.0, 1), PlantCommand(0.0, NAN, 1), PlantCommand(INF, 0.0, 1),
                                 PlantCommand(0.0, -INF, 1), PlantCommand(0.0, 0.0, 9), PlantCommand(0.0, 0.0, NAN)])
def test_plant_step_refuses_a_command_it_cannot_take(cmd):
    p = Plant(PP)
    with pytest.raises(ValueError, match="Plant.step: invalid command"):
        p.step(cmd, ClutchTemps(300.0, 300.0), 1e-3)
    p.step(PlantCommand(0.02, 1e3, 1), ClutchTemps(300.0, 300.0), 1e-3)   # out of range: physics clamps it
    assert math.isfinite(p.y) and p.y <= PP.actuator.stroke_m
