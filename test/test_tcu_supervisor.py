"""The TCU's supervision as a pure state machine (clutch_tcu.supervisor.TcuSupervisor), no rclpy.

Events in (measurement / estimate / wall-clock tick / DDS match counts, wall time passed in),
outputs (commands, diagnostics, log lines) collected from the sink.  The same transitions
run in real processes in test_ros_faults.py.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import pytest

from clutch_core.config import load_section
from clutch_core.interface import MODE_CODES, ClutchTemps, Mode, TcuCommand, TcuMeasurement
from clutch_ros.graph_params import TcuGraphParams
from clutch_tcu.supervisor import CommandOut, DiagnosticOut, LogOut, TcuCore, TcuSupervisor, TimingOut
from clutch_tcu.tcu_params import conservative_temps, load_tcu_params

GRAPH_YAML = Path(__file__).resolve().parent.parent / "config" / "graph.yaml"
DT_NS = 10_000_000
EST = ClutchTemps(330.0, 320.0)


class FakeController:
    """Records what it was stepped with; no physics."""

    def __init__(self):
        self.calls = []
        self.models = []
        self.resets = 0
        self.last_reference = (1.0, 2.0)

    def reset(self):
        self.resets += 1

    def set_temperature_model(self, name):
        self.models.append(name)

    def step(self, meas, temps):
        self.calls.append((meas.t_s, temps))
        return TcuCommand(0.001, 10.0, 1, 5.0, Mode.LAUNCH)


def meas(k):
    return TcuMeasurement(k * 0.01, 100.0, 40.0, 0.001, 20.0, 1)


def make(realtime=False, steps=100, **graph):
    g = dataclasses.replace(load_section(GRAPH_YAML, "tcu_node", TcuGraphParams, key="graph"),
                            realtime=realtime, **graph)
    ctrl = FakeController()
    scenario = SimpleNamespace(cycle_s=steps * 0.01)
    plant_params = SimpleNamespace(sim=SimpleNamespace(control_period_s=0.01))
    out = []
    core = TcuCore(ctrl, scenario, plant_params, g, 1, conservative_temps(load_tcu_params()))
    sup = TcuSupervisor(core, g, DT_NS, "fake", out.append)
    return sup, ctrl, out, g


def commands(out):
    return [o for o in out if isinstance(o, CommandOut)]


def logs(out, level):
    return [o.text for o in out if isinstance(o, LogOut) and o.level == level]


def lose_observer(sup, g, k=0, t=0.0):
    """Measurement k, no estimate, tick after the lockstep timeout: observer lost."""
    sup.on_measurement(k * DT_NS, meas(k), t)
    sup.on_lockstep_tick(t + g.lockstep_timeout_s + 0.01, 1, 2)


def test_lockstep_command_k_waits_for_estimate_k_and_uses_it():
    sup, ctrl, out, _ = make()
    sup.on_measurement(0, meas(0), 0.0)
    assert commands(out) == [] and sup.pending is not None
    sup.on_estimate(DT_NS, EST)                  # estimate of another step: still waiting
    assert commands(out) == []
    sup.on_estimate(0, EST)
    (c,) = commands(out)
    assert c.k == 0 and ctrl.calls == [(0.0, EST)]
    assert c.mode_code == MODE_CODES["launch"] and c.refs == (1.0, 2.0) and c.slip_rad_s == 60.0
    assert sup.pending is None and not sup.core.fallback


def test_lockstep_estimate_before_the_measurement_computes_at_once():
    sup, ctrl, out, _ = make()
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    assert [c.k for c in commands(out)] == [0] and ctrl.calls[0][1] == EST


def test_measurements_not_newer_than_the_last_step_are_ignored():
    sup, ctrl, out, _ = make()
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    sup.on_measurement(0, meas(0), 0.1)
    assert len(commands(out)) == 1 and sup.pending is None


def test_lockstep_timeout_declares_the_observer_lost_and_falls_back_to_conservative_friction():
    sup, ctrl, out, g = make()
    sup.on_measurement(0, meas(0), 0.0)
    sup.on_lockstep_tick(g.lockstep_timeout_s / 2, 0, 0)          # not yet
    assert commands(out) == [] and not sup.observer_absent
    sup.on_lockstep_tick(g.lockstep_timeout_s + 0.01, 0, 0)
    assert sup.observer_absent and [c.k for c in commands(out)] == [0]
    assert ctrl.calls[0][1] == sup.core.fallback_temps and ctrl.models == ["conservative"]
    assert any("no observer estimate for step 0" in t for t in logs(out, "warning"))
    diag = [o for o in out if isinstance(o, DiagnosticOut)][-1]
    assert diag.level == "warn" and diag.values["observer_fallback"] is True
    # lost: the next step runs on without waiting for the estimate
    sup.on_measurement(DT_NS, meas(1), 2.0)
    assert [c.k for c in commands(out)] == [0, 1] and sup.core.n_fallback_steps == 2


def test_a_superseding_measurement_declares_the_observer_lost_and_counts_the_unsent_command():
    sup, ctrl, out, _ = make()
    sup.on_measurement(0, meas(0), 0.0)
    sup.on_measurement(DT_NS, meas(1), 0.05)       # the plant gave up waiting for command 0
    assert sup.observer_absent and sup.n_superseded == 1
    assert [c.k for c in commands(out)] == [1]     # command 0 is never sent
    assert len(logs(out, "warning")) == 1


def test_reappearing_observer_writers_give_bounded_waits_then_it_runs_on_again():
    sup, ctrl, out, g = make()
    lose_observer(sup, g)
    assert sup.observer_absent and sup.est_writers == 1
    sup.on_lockstep_tick(1.5, 2, 2)                # a restarted observer's writer matched
    assert sup.rejoin_waits == g.observer_rejoin_waits > 0
    assert "observer writers matched: 2" in logs(out, "info")
    t = 2.0
    for k in range(1, g.observer_rejoin_waits + 1):
        sup.on_measurement(k * DT_NS, meas(k), t)
        assert [c.k for c in commands(out)][-1] == k - 1, "waits for the estimate"
        sup.on_lockstep_tick(t + g.lockstep_timeout_s + 0.01, 2, 2)   # it did not come
        assert [c.k for c in commands(out)][-1] == k
        assert sup.rejoin_waits == g.observer_rejoin_waits - k
        t += 2.0
    k = g.observer_rejoin_waits + 1                # waits used up: run on at once
    sup.on_measurement(k * DT_NS, meas(k), t)
    assert [c.k for c in commands(out)][-1] == k


def test_writers_reappearing_while_the_observer_is_present_change_no_wait():
    sup, ctrl, out, _ = make()
    sup.on_lockstep_tick(0.0, 1, 2)
    sup.on_lockstep_tick(0.1, 2, 2)
    assert sup.rejoin_waits == 0 and not sup.observer_absent
    assert logs(out, "info") == ["observer writers matched: 1", "command readers matched: 2",
                                 "observer writers matched: 2"]
    sup.on_lockstep_tick(0.2, 1, 1)
    assert logs(out, "info")[-2:] == ["observer writers gone: 1", "command readers gone: 1"]


def test_an_estimate_rejoins_the_lost_observer_and_ends_the_fallback():
    sup, ctrl, out, g = make()
    lose_observer(sup, g)
    sup.on_estimate(DT_NS, EST)
    assert not sup.observer_absent and sup.rejoin_waits == 0
    assert "observer estimates back at step 1" in logs(out, "info")
    sup.on_measurement(DT_NS, meas(1), 3.0)        # estimate 1 is in: computed with it
    assert ctrl.calls[-1][1] == EST and ctrl.models == ["conservative", "estimate"]
    assert sup.core.status().level == "ok"
    sup.on_measurement(2 * DT_NS, meas(2), 3.1)    # present again: waits for estimate 2
    assert [c.k for c in commands(out)][-1] == 1


def test_realtime_computes_on_each_measurement_with_the_newest_estimate_until_it_is_stale():
    sup, ctrl, out, g = make(realtime=True)
    sup.on_estimate(0, EST)
    for k in range(g.observer_stale_periods + 2):
        sup.on_measurement(k * DT_NS, meas(k), 0.01 * k)
    temps = [c[1] for c in ctrl.calls]
    n = g.observer_stale_periods + 1
    assert temps[:n] == [EST] * n                  # estimate 0 used up to k = stale periods
    assert temps[n] == sup.core.fallback_temps and sup.core.fallback
    assert [c.k for c in commands(out)] == list(range(n + 1))


def test_realtime_stale_measurements_command_the_safe_state_every_period():
    sup, ctrl, out, g = make(realtime=True)
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    n = g.stale_measurement_periods
    for _ in range(n - 1):
        sup.on_period(1, 2)
    assert len(commands(out)) == 1 and not sup.core.safe
    sup.on_period(1, 2)
    sup.on_period(1, 2)
    safe = commands(out)[1:]
    assert [c.k for c in safe] == [n, n + 1]
    assert all(c.mode_code == MODE_CODES["safe"] and c.cmd.mode == Mode.SAFE and math.isnan(c.slip_rad_s)
               and c.cmd.actuator_pos_cmd_m == g.safe_actuator_pos_m for c in safe)
    assert len(logs(out, "error")) == 1            # said once, commanded every period
    diag = [o for o in out if isinstance(o, DiagnosticOut)][-1]
    assert diag.level == "error" and diag.values["stale_periods"] == n + 1
    assert f"{n + 1} control periods" in diag.message
    sup.on_measurement(DT_NS, meas(1), 0.05)       # the plant is back: control resumes
    assert commands(out)[-1].k == 1 and commands(out)[-1].mode_code == MODE_CODES["launch"]
    assert not sup.core.safe and sup.periods_without_meas == 0


def test_realtime_safe_command_is_never_stamped_ahead_of_the_tcu_clock():
    # the TCU's period tick is not in phase with the plant's deadlines: after n ticks the clock
    # may not yet have reached step last_k + n; the safe command takes the clock's step then
    sup, ctrl, out, g = make(realtime=True)
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    n = g.stale_measurement_periods
    for i in range(1, n):
        sup.on_period(1, 2, step_now=i - 1)
    sup.on_period(1, 2, step_now=n - 1)
    sup.on_period(1, 2, step_now=n + 1)
    safe = commands(out)[1:]
    assert [c.k for c in safe] == [n - 1, n + 1]
    sup2, _, out2, _ = make(realtime=True)
    sup2.on_measurement(0, meas(0), 0.0)
    for _ in range(n):
        sup2.on_period(1, 2, step_now=0)          # a clock behind the last measurement: still after it
    assert [c.k for c in commands(out2)[1:]] == [1]


def test_lockstep_watchdog_commands_the_safe_state_once_the_plant_is_silent():
    sup, ctrl, out, g = make()
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    sup.on_lockstep_tick(g.lockstep_watchdog_s - 0.1, 1, 2)
    assert len(commands(out)) == 1
    sup.on_lockstep_tick(g.lockstep_watchdog_s + 0.1, 1, 2)
    sup.on_lockstep_tick(g.lockstep_watchdog_s + 0.2, 1, 2)   # in the safe state already
    safe = commands(out)[1:]
    assert [c.k for c in safe] == [1] and safe[0].mode_code == MODE_CODES["safe"]
    assert logs(out, "error") == [f"measurements stale for {g.lockstep_watchdog_s + 0.1:.2f} s wall: safe state"]


def test_a_paused_plant_holds_the_lockstep_watchdog_until_its_activation():
    # the plant is the clock: pausing it (lifecycle deactivate) stops sim time, and a harness
    # pausing and resuming the nodes one ros2 call at a time leaves seconds between them
    sup, ctrl, out, g = make()
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    sup.on_plant_state(False, 0.5)                            # deactivate plant
    sup.on_lockstep_tick(10 * g.lockstep_watchdog_s, 1, 2)
    assert len(commands(out)) == 1 and not sup.core.safe
    t_active = 10 * g.lockstep_watchdog_s + 1.0
    sup.on_plant_state(True, t_active)                        # activate plant: the watchdog counts from here
    sup.on_lockstep_tick(t_active + g.lockstep_watchdog_s - 0.1, 1, 2)
    assert len(commands(out)) == 1 and not sup.core.safe
    sup.on_lockstep_tick(t_active + g.lockstep_watchdog_s + 0.1, 1, 2)   # active and silent: lost
    assert sup.core.safe and commands(out)[-1].mode_code == MODE_CODES["safe"]
    assert [t for t in logs(out, "info") if t.startswith("plant")] == ["plant paused: lockstep watchdog held",
                                                                      "plant active: lockstep watchdog on"]


def test_realtime_a_paused_plant_is_stale_measurements_all_the_same():
    sup, ctrl, out, g = make(realtime=True)
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    sup.on_plant_state(False, 0.0)
    for _ in range(g.stale_measurement_periods):
        sup.on_period(1, 2)
    assert sup.core.safe and not [t for t in logs(out, "info") if t.startswith("plant")]


def test_no_safe_state_after_the_last_step():
    sup, ctrl, out, g = make(steps=2)
    for k in range(2):
        sup.on_estimate(k * DT_NS, EST)
        sup.on_measurement(k * DT_NS, meas(k), 0.0)
    assert sup.finished
    sup.on_lockstep_tick(g.lockstep_watchdog_s + 1.0, 1, 2)
    assert len(commands(out)) == 2 and not sup.core.safe


def test_estimates_older_than_the_keep_window_are_forgotten():
    sup, _, _, g = make(estimate_keep_periods=5)
    for k in range(10):
        sup.on_estimate(k * DT_NS, EST)
    assert sorted(sup._est) == [k * DT_NS for k in range(4, 10)]


def test_dropped_commands_are_computed_but_not_sent():
    sup, ctrl, out, _ = make(drop_command_fraction=1.0)
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    assert len(ctrl.calls) == 1 and commands(out) == [] and sup.core.n_dropped == 1
    diag = [o for o in out if isinstance(o, DiagnosticOut)][-1]
    assert diag.values["commands_dropped"] == 1


def test_diagnostics_and_timing_come_on_change_and_every_n_steps():
    sup, ctrl, out, g = make(diagnostics_every_steps=4)
    for k in range(9):
        sup.on_estimate(k * DT_NS, EST)
        sup.on_measurement(k * DT_NS, meas(k), 0.0)
    assert [o.k for o in out if isinstance(o, DiagnosticOut)] == [0, 4, 8]
    timing = [o for o in out if isinstance(o, TimingOut)]
    assert [o.k for o in timing] == [0, 4, 8]
    assert timing[-1].values["controller_step_p50_ms"] <= timing[-1].values["controller_step_p99_ms"]


def test_the_controller_is_reset_at_each_load_cycle():
    sup, ctrl, out, _ = make(steps=3)
    sup.core.engagements = 2
    for k in range(6):
        sup.on_estimate(k * DT_NS, EST)
        sup.on_measurement(k * DT_NS, meas(k), 0.0)
    assert ctrl.resets == 2


@pytest.mark.parametrize("realtime", [False, True])
def test_the_command_is_out_before_its_diagnostics(realtime):
    sup, ctrl, out, _ = make(realtime=realtime)
    sup.on_estimate(0, EST)
    sup.on_measurement(0, meas(0), 0.0)
    assert [type(o) for o in out] == [CommandOut, DiagnosticOut, TimingOut]
