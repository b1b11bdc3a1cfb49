"""The one mode scheduler of both controllers (clutch_tcu.scheduler.ModeScheduler)."""

from __future__ import annotations

import pytest

from clutch_core.interface import Mode, TcuMeasurement
from clutch_plant.scenario import load_scenario, scenario_plant_params
from clutch_tcu.baseline import BaselineController
from clutch_tcu.mmpc import MmpcController
from clutch_tcu.scheduler import ModeScheduler
from clutch_tcu.tcu_params import load_tcu_params

Y_KISS = 0.004


@pytest.fixture(scope="module")
def upshift():
    sc = load_scenario("launch_upshift")
    return sc, scenario_plant_params(sc)


def m(t, we, wc, y=0.006, gear=1):
    return TcuMeasurement(t, we, wc, y, 50.0, gear)


def test_lock_needs_the_hold_steps_in_a_row_and_not_before_the_clutch_reference_starts(upshift):
    sc, pp = upshift
    s = ModeScheduler(sc, pp.gear_ratio, 0.5, 3)
    t = 0.0
    for _ in range(5):                      # zero slip before clutch_ref_start_s: still launch
        s.step(m(t, 0.0, 0.0), Y_KISS)
        t += 0.01
    assert s.mode == Mode.LAUNCH and sc.launch.clutch_ref_start_s > 0.0
    assert s.locked_count == 5
    t = sc.launch.clutch_ref_start_s + 0.5
    s.step(m(t - 0.01, 150.0, 100.0), Y_KISS)
    s.step(m(t, 150.0, 149.8), Y_KISS)
    s.step(m(t + 0.01, 150.0, 149.8), Y_KISS)
    s.step(m(t + 0.02, 150.0, 140.0), Y_KISS)           # the run is broken
    assert s.locked_count == 0 and s.mode == Mode.LAUNCH
    for i in range(3):
        s.step(m(t + 0.03 + 0.01 * i, 150.0, 149.8, y=0.0051), Y_KISS)
    assert s.mode == Mode.LOCKUP and s.entered(Mode.LOCKUP) and s.path == (Mode.LAUNCH, Mode.LOCKUP)
    assert s.lock_y == 0.0051 and s.hold_speed == 150.0 and s.t_lock == s.t_mode


def test_lockup_becomes_engaged_after_the_close_time(upshift):
    sc, pp = upshift
    s = ModeScheduler(sc, pp.gear_ratio, 2.0, 1)
    s.step(m(0.0, 100.0, 0.0), Y_KISS)
    t_lock = sc.launch.clutch_ref_start_s + 1.0
    s.step(m(t_lock, 150.0, 149.9), Y_KISS)
    assert s.mode == Mode.LOCKUP
    s.step(m(t_lock + 0.5 * sc.engaged.close_time_s, 150.0, 150.0), Y_KISS)
    assert s.mode == Mode.LOCKUP and s.path == (Mode.LOCKUP,)
    s.step(m(t_lock + sc.engaged.close_time_s, 150.0, 150.0), Y_KISS)
    assert s.mode == Mode.ENGAGED and s.path == (Mode.LOCKUP, Mode.ENGAGED)
    assert s.t_lock == pytest.approx(t_lock)


def test_the_upshift_sequence_changes_gear_once_open_and_reengages_once_synchronised(upshift):
    sc, pp = upshift
    assert sc.upshift.enabled
    s = ModeScheduler(sc, pp.gear_ratio, 2.0, 1)
    s.step(m(0.0, 100.0, 0.0), Y_KISS)
    t = sc.launch.clutch_ref_start_s + 1.0
    s.step(m(t, 150.0, 150.0), Y_KISS)
    t += sc.engaged.close_time_s
    s.step(m(t, 150.0, 150.0), Y_KISS)
    assert s.mode == Mode.ENGAGED
    w = sc.upshift.trigger_speed_rad_s
    s.step(m(t + 0.01, w, w), Y_KISS)                      # trigger; bearing still closed
    assert s.mode == Mode.SHIFT_OPEN and s.pre_shift_wc == w and s.gear == sc.launch.gear
    s.step(m(t + 0.02, w, w, y=0.5 * Y_KISS), Y_KISS)      # open: gear command changes
    assert s.mode == Mode.SHIFT_SYNC and s.gear == sc.upshift.gear and s.sync0 == (w, w)
    target = w * pp.gear_ratio(sc.upshift.gear) / pp.gear_ratio(sc.launch.gear)
    assert s.sync_speed_target(w, sc.launch.gear) == target
    assert s.sync_speed_target(123.0, sc.upshift.gear) == 123.0
    slip = sc.upshift.reengage_slip_rad_s + 10.0
    s.step(m(t + 0.03, target + slip, target, y=0.0, gear=sc.upshift.gear), Y_KISS)
    assert s.mode == Mode.SHIFT_SYNC                       # not synchronised yet
    s.step(m(t + 0.04, target + 0.5 * sc.upshift.reengage_slip_rad_s, target, y=0.0,
             gear=sc.upshift.gear), Y_KISS)
    assert s.mode == Mode.SHIFT_CLOSE and s.shift_done
    assert s.slip0 == pytest.approx(0.5 * sc.upshift.reengage_slip_rad_s)
    s.step(m(t + 0.05, target + 1.0, target, gear=sc.upshift.gear), Y_KISS)
    assert s.mode == Mode.LOCKUP
    s.step(m(t + 0.05 + sc.engaged.close_time_s, 400.0, 400.0, gear=sc.upshift.gear), Y_KISS)
    assert s.mode == Mode.ENGAGED                          # no second shift in the same cycle


def test_the_synchronisation_times_out_into_the_reengagement(upshift):
    sc, pp = upshift
    s = ModeScheduler(sc, pp.gear_ratio, 2.0, 1)
    s.mode, s.t0, s.t_mode = Mode.SHIFT_SYNC, 0.0, 1.0
    s.step(m(1.0 + 0.5 * sc.upshift.sync_timeout_s, 500.0, 100.0, gear=sc.upshift.gear), Y_KISS)
    assert s.mode == Mode.SHIFT_SYNC
    s.step(m(1.0 + sc.upshift.sync_timeout_s + 0.01, 500.0, 100.0, gear=1), Y_KISS)
    assert s.mode == Mode.SHIFT_SYNC                       # the gearbox has not the new gear
    s.step(m(1.0 + sc.upshift.sync_timeout_s + 0.02, 500.0, 100.0, gear=sc.upshift.gear), Y_KISS)
    assert s.mode == Mode.SHIFT_CLOSE and s.slip0 == 400.0


def test_reset_starts_a_new_load_cycle_in_the_launch_gear(upshift):
    sc, pp = upshift
    s = ModeScheduler(sc, pp.gear_ratio, 2.0, 1)
    s.mode, s.gear, s.shift_done, s.t0 = Mode.ENGAGED, 2, True, 5.0
    s.reset()
    assert (s.mode, s.gear, s.shift_done, s.t0) == (Mode.LAUNCH, sc.launch.gear, False, None)
    assert s.step(m(7.0, 100.0, 0.0), Y_KISS) == 0.0


def test_both_controllers_run_the_same_scheduler():
    sc = load_scenario("launch1")
    pp = scenario_plant_params(sc)
    tp = load_tcu_params()
    b, c = BaselineController(sc, pp, tp), MmpcController(sc, pp, tp)
    assert type(b.sched) is type(c.sched) is ModeScheduler
    assert (b.sched.lock_slip_rad_s, b.sched.lock_hold_steps) == (sc.baseline.lock_slip_rad_s,
                                                                 tp.baseline.lock_hold_steps)
    assert (c.sched.lock_slip_rad_s, c.sched.lock_hold_steps) == (tp.scheduler.locked_slip_rad_s,
                                                                 tp.scheduler.locked_hold_steps)
