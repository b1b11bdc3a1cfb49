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
        err = out["omega_clutch_rad_s"][0, a:b] - rep.wc_meas[a:b]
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
