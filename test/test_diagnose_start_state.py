"""The replay window's start state on a grade (BatchReplay._window).

A launch on a grade starts with the vehicle rolling back through the open clutch: the
drive shafts carry the torque that decelerates the disc side (disc + gearbox input,
j1 = 0.016 kg m^2, about -40 rad/s^2 at 3 t on 10 %), so they are twisted by
i j1 |dwc/dt| / k ~ 1e-3 rad.  An untwisted start rang at 0.36-0.38 rad/s on the disc
speed in the first samples of every heavy-launch and hill-start window (replay of
noise-free nominal data); the quasi-static twist from the measured disc acceleration
removes it.
"""

import numpy as np
import pytest

from clutch_analysis.candidates import BatchReplay
from clutch_analysis.diagnose import load_settings
from clutch_analysis.generator import generate, load_generator_settings
from clutch_plant.params import load_plant_params
from clutch_thermal.params import load_thermal_params


@pytest.fixture(scope="module")
def replay():
    data, _ = generate("heavy*2,hill_start", noise_scale=0.0, seed=0)
    _, rs, _ = load_settings()
    rep = BatchReplay(data, load_plant_params(), load_thermal_params(), rs)
    return rep, rep.run(rep.theta0[None])


def test_grade_windows_start_without_ringing(replay):
    rep, out = replay
    # bound: a third of the generator's speed-sensor noise (generator.noise.omega_rad_s = 0.15
    # rad/s in config/diagnose.yaml): the start-state error must stay well inside the noise.
    # Untwisted starts gave 0.36 (heavy) / 0.38 rad/s (hill start); the twisted start ~0.02.
    bound = load_generator_settings().noise.omega_rad_s / 3.0
    n_grade = 0
    for a, b in rep.windows:
        if not rep._compared(a) or rep.grade[a] <= 0.0:
            continue
        n_grade += 1
        # the start transient: the first 0.3 s (the lock-up sample later in the window is off by up
        # to ~1 rad/s on data of a 0.2 ms plant: the lock instant falls on a 5 ms sub-step)
        e_ = min(b, a + 30)
        err = out["omega_clutch_rad_s"][0, a:e_] - rep.wc_meas[a:e_]
        assert np.max(np.abs(err)) < bound, (a, np.max(np.abs(err)))
    assert n_grade == 3


def test_start_fit_does_not_cross_the_engagement_start(replay):
    rep, _ = replay
    # a heavy window starts 0.1 s after its engagement begins: the local fit of the start
    # speed stays inside the engagement (a fit across the kink was off by 0.04 rad/s)
    a, _ = next(w for w in rep.windows if rep._compared(w[0]) and rep.engagement[w[0]] == 1)
    wc_a, acc = rep._start_fit(rep.wc_meas, a - 1)
    assert abs(wc_a - rep.wc_meas[a - 1]) < 0.025
    assert acc < -30.0   # rolling back: the disc decelerates at about -40 rad/s^2


def test_a_log_that_starts_mid_engagement_starts_from_the_measured_state():
    """A null log cut 1.3 s into the second heavy launch (clutch slipping under load, facing at
    421 K, plate thermocouple at 389 K): the first window starts at the first sample from the
    measured speeds, bearing position and lock state; its speeds are not compared (the start field
    is unknown), and the start field is fitted as a nuisance (a uniform temperature plus a
    pre-start flux): its facing starts within 20 K of the truth (a uniform field alone: 47 K
    low)."""
    from clutch_analysis.diagnose_compare import Comparison, fit_initial_temperature
    from clutch_analysis.measured import load_input_settings
    data, truth = generate("heavy*2,hill_start", noise_scale=0.0, seed=0, start_s=7.5)
    ds, rs, _ = load_settings()
    rep = BatchReplay(data, load_plant_params(), load_thermal_params(), rs)
    assert rep.starts_mid_engagement
    a, b = rep.windows[0]
    assert a == 0 and not rep._compared(a) and any(rep._compared(w[0]) for w in rep.windows[1:])
    comp = Comparison(data, rep, ds)
    fit = fit_initial_temperature(rep, comp, load_input_settings())
    assert fit["pre_heat_w_m2"] > 0.0 and any("mid-engagement" in n for n in fit["notes"])
    out = rep.run(rep.theta0[None], want_virtual=True)
    assert abs(out["facing_temp_k"][0, 0] - truth["facing_temp_k"][0]) < 20.0
