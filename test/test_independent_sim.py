"""Physics sanity of the independent launch simulator (clutch_analysis/independent.py, issue #13 item 7).

* a nominal launch of the C-segment car completes: the clutch locks, the slip phase and the
  temperature rise are in the band the heat implies (see the test's comment);
* energy balance of the clutch heat: the integral of T_c * slip (from the fine-step channels)
  equals the thermal energy stored in the contact pair plus the convected heat;
* convergence: halving the RK4 step changes the logged channels by less than the sensor noise,
  and the temperatures' error falls at least like first order (the lock-up is located inside the step; phase switches of the driver
  and the break-away sit on step boundaries, so the scheme is not fourth order across them);
* its nominal launch and the project's own ``clutch simulate launch1`` (the same car and scenario
  class, different models, controllers and integrators) agree roughly: the heat per engagement,
  the slip time and the contact-temperature rise per kJ;
* the measured-data log it writes is read back by the project's CSV reader.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from clutch_analysis import independent as ind
from clutch_analysis.measured import read_csv, write_csv

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def cfg():
    return ind.load_config()


@pytest.fixture(scope="module")
def car(cfg):
    case = ind.Case(seed=3, sequence=["car"], rate_hz=100.0)
    return ind.simulate(case, cfg)


def _slip_phase(tr):
    """(start, lock-up) time of the first engagement: heat above 50 W until the clutch locks."""
    q = tr.ch["heat_w"]
    t0 = tr.t[np.argmax(q > 50.0)]
    locked = (tr.ch["locked"] > 0.5) & (tr.t > t0)
    return t0, tr.t[np.argmax(locked)]


def test_nominal_launch_locks_with_plausible_slip_time_and_temperature_rise(car, cfg):
    t0, t_lock = _slip_phase(car)
    assert car.ch["locked"].max() == 1.0
    # the slip time of a brisk car launch in 1st: 0.5-3 s (paper manoeuvre 1: 3.45 s at 2800 rpm)
    assert 0.5 < t_lock - t0 < 3.0
    # heat per pair E; the rise of the contact temperature at the mean radius.  Band: the paper's
    # 30-35 K per engagement is for the project's launch (~2800 rpm, 3.45 s slip: ~4x this heat);
    # for this gentler launch the rise scales with the heat: it must lie between the rise of the
    # whole plate + facing ring taking E (lower bound, uniform heating) and a semi-infinite plate
    # surface under the mean flux over the slip (upper bound, no spreading: 2 q sqrt(t / pi) / e)
    e_j = car.ch["heat_in_pair_j"][-1]
    th = ind.Thermal(cfg)
    rise = car.ch["contact_temp_k"].max() - cfg["integrator"]["ambient_k"]
    lower = e_j / th.cap.sum()
    rho, c, k = cfg["thermal"]["plate_rho_c_k"]
    q_mean = e_j / th.area / (t_lock - t0)
    upper = 2.0 * q_mean * np.sqrt((t_lock - t0) / np.pi) / np.sqrt(k * rho * c)
    assert lower < rise < upper, (lower, rise, upper)
    assert 5.0 < rise < 40.0
    # the car is at rest again at the end (brake), the engine idles
    assert abs(car.ch["vehicle_speed_m_s"][-1]) < 0.05


def test_energy_balance_of_the_clutch_heat(car):
    ch = car.ch
    # integral of T_c * slip over the fine steps (trapezoid) plus the lock-up merges, per pair
    slip = ch["omega_engine_rad_s"] - ch["omega_clutch_rad_s"]
    p = np.abs(ch["clutch_torque_nm"] * slip) / 2.0
    e_trapz = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(car.t)))
    stored, conv = car.energy["stored_j"], car.energy["convected_j"]
    assert conv > 0.0
    # the integrator's own bookkeeping: exact to round-off (RK4 keeps linear invariants)
    assert abs(car.energy["heat_in_pair_j"] - stored - conv) < 1e-9 * stored
    # the independent sum of the logged T_c * slip: within 1 % (trapezoid of a 1 ms grid, lock-up merge)
    assert abs(e_trapz - stored - conv) < 0.01 * (stored + conv), (e_trapz, stored, conv)


def test_halving_the_step_converges(cfg):
    seq = ["car"]
    runs = [ind.simulate(ind.Case(seed=3, sequence=seq, step_s=h), cfg) for h in (0.002, 0.001, 0.0005)]
    # compare on a common 10 ms grid (every run has a step boundary there), up to the break-away as the
    # clutch opens: the break-away is taken at a step start (not located inside the step), so the disc
    # speed's fast drop after it shifts by up to a step; the diagnosis' windows end there
    def t_break(r):
        lk = r.ch["locked"] > 0.5
        k_lock = np.argmax(lk)
        return r.t[k_lock + np.argmax(~lk[k_lock:])]
    tg = np.arange(0.5, min(t_break(r) for r in runs) - 0.05, 0.01)

    def at(r, name):
        return np.interp(tg, r.t, r.ch[name])
    errs = {}
    for name in ("omega_engine_rad_s", "omega_clutch_rad_s", "contact_temp_k", "tc_k"):
        d1 = np.max(np.abs(at(runs[0], name) - at(runs[1], name)))
        d2 = np.max(np.abs(at(runs[1], name) - at(runs[2], name)))
        errs[name] = (d1, d2)
    # at the default 1 ms step the logged speeds move by less than the speed-sensor noise (0.15 rad/s)
    # and the temperatures by less than 0.05 K when the step is halved
    assert errs["omega_engine_rad_s"][1] < 0.15 and errs["omega_clutch_rad_s"][1] < 0.15, errs
    assert errs["contact_temp_k"][1] < 0.05 and errs["tc_k"][1] < 0.05, errs
    # the temperatures' error falls at least like first order (ratio of successive differences >= 2,
    # 20 % slack).  The speeds' max difference does not fall monotonically: the driver's phase switches
    # (close at slip < 8 rad/s) fire at the first step boundary past the condition, a timing error
    # anywhere in [0, h) (measured 2 -> 1 -> 0.5 ms: engine speed 0.064 / 0.074 rad/s); it stays below
    # the speed-sensor noise, asserted above
    for name in ("contact_temp_k", "tc_k"):
        d1, d2 = errs[name]
        assert d2 <= d1 / 1.6 + 1e-6, (name, d1, d2)


def test_log_is_read_back_by_the_project_reader(tmp_path, cfg):
    case = ind.draw_case(5, "fault", "tc_offset", size_class="large", rate_hz=1000.0, jitter=True, cfg=cfg)
    case.sequence = ["car"]
    data, truth, tr = ind.generate(case, cfg)
    path = tmp_path / "log.csv"
    write_csv(data, path)
    back = read_csv(path)
    assert back.n == data.n
    assert set(back.channels) >= {"omega_engine_rad_s", "omega_clutch_rad_s", "actuator_pos_m", "engine_torque_nm",
                                  "vehicle_speed_m_s", "tc_pp_k"}
    dt = np.diff(back.t_s)
    assert np.all(dt > 0.0) and 0.02 < np.std(dt) / 0.001 < 0.2          # 1 kHz with 10 % jitter
    assert truth["kind"] == "fault" and truth["mechanism"] == "thermocouple_offset"
    # the offset is on the logged thermocouple: log minus the fine-step truth at the sample times
    off = np.mean(back.channels["tc_pp_k"] - np.interp(back.t_s, tr.t, tr.ch["tc_k"]))
    assert abs(off - case.fault["size"]) < 0.05, (off, case.fault["size"])


def test_agrees_roughly_with_clutch_simulate_launch1(tmp_path, cfg):
    out = tmp_path / "sim"
    proc = subprocess.run([sys.executable, "-m", "clutch_cli.main", "simulate", "launch1", "-n", "1", "--json",
                           "--out", str(out)], capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr
    eng = json.loads(proc.stdout)["engagements"][0]
    # the same scenario class with the independent simulator's own driver: the car on a level road,
    # the engine held at the launch speed of launch1 (2800 rpm) while the clutch slips
    c2 = copy.deepcopy(cfg)
    c2.raw["designs"]["launch1"] = dict(c2.raw["designs"]["car"], speed_rad_s=293.2, pedal=0.35)
    tr = ind.simulate(ind.Case(seed=1, sequence=["launch1"]), c2)
    t0, t_lock = _slip_phase(tr)
    e_total = 2.0 * tr.ch["heat_in_pair_j"][-1]
    rise = tr.ch["contact_temp_k"].max() - cfg["integrator"]["ambient_k"]
    rise_ref = eng["interface_peak_k"] - 298.0
    # heat and slip time within a factor 2 (different drivers), temperature rise per kJ within 25 %
    # (the same heat into two independent thermal models of the same section)
    assert 0.5 < e_total / eng["energy_j"] < 2.0, (e_total, eng["energy_j"])
    assert 0.5 < (t_lock - t0) / eng["slip_time_s"] < 2.0, (t_lock - t0, eng["slip_time_s"])
    assert abs((rise / e_total) / (rise_ref / eng["energy_j"]) - 1.0) < 0.25, (rise, e_total, rise_ref,
                                                                               eng["energy_j"])
