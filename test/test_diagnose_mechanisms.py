"""``clutch diagnose`` attributes effects to their mechanism whatever the shape, names sensor
faults as sensor faults, and its detection limits predict what it detects.

The data come from the project's generator (plant + full FE thermal model, seeded noise); shapes
outside the plant's own linear laws enter through the plant's correction-curve hooks
(``config/plant.yaml`` ``friction.f_corr_*``, ``cushion.load_corr_*``), sensor faults are applied
to the generated channels the way a faulty sensor would show them.  The diagnosis never sees them.
"""

import dataclasses

import numpy as np
import pytest
from scipy.signal import lfilter

from clutch_analysis.candidates import CANDIDATES
from clutch_analysis.diagnose import diagnose
from clutch_analysis.generator import generate
from clutch_plant.params import load_plant_params

# every test generates data and runs whole diagnoses: 20-90 s each on a shared 2-core machine
pytestmark = [pytest.mark.slow, pytest.mark.long]


def _with_curve(section, knots_field, values_field, knots_c, values):
    p = load_plant_params()
    sec = getattr(p, section)
    return dataclasses.replace(p, **{section: dataclasses.replace(sec, **{knots_field: tuple(knots_c),
                                                                          values_field: tuple(values)})})


def test_a_saturating_fade_is_attributed_to_friction_with_its_curve():
    # f drops 0.03 by 240 degC, 0.05 by 280 degC and saturates (0.055 at 320 degC): the linear law
    # above 250 degC cannot follow it; the monotone spline member can
    pl = _with_curve("friction", "f_corr_temp_c", "f_corr_value", (200, 240, 280, 320), (0, -0.03, -0.05, -0.055))
    data, truth = generate(effects={}, seed=21, plant=pl)
    res = diagnose(data)
    assert res.verdict == "discrepancy" and res.kind == "physics"
    first = res.causes[0]
    assert first.name == "friction_fade", [c.name for c in res.causes]
    curve = first.curve
    assert curve is not None and curve["unit"] == "-"
    # the fitted correction at the hottest replayed temperature: the true drop there within 30 %
    t_hot = curve["temp_c"][-1]
    true_hot = float(np.interp(t_hot, (200, 240, 280, 320), (0, -0.03, -0.05, -0.055)))
    assert curve["value"][-1] == pytest.approx(true_hot, rel=0.3)
    assert all(lo <= v <= hi for v, lo, hi in zip(curve["value"], curve["lo"], curve["hi"]))


@pytest.mark.xfail(strict=True, reason="issue #13: with the cushion/touch families ranked by their linear law "
                   "(so a cushion spline cannot absorb a friction fade), a fade spline takes this quadratic "
                   "cushion softening: friction_fade first; the ranking rule must be symmetric")
def test_a_quadratic_cushion_softening_is_attributed_to_the_cushion():
    temps = np.array([25.0, 75.0, 125.0, 175.0, 225.0])
    pl = _with_curve("cushion", "load_corr_temp_c", "load_corr_value", temps, -0.25 * ((temps - 25.0) / 200.0) ** 2)
    data, _ = generate(effects={}, seed=22, plant=pl)
    res = diagnose(data)
    assert res.verdict == "discrepancy" and res.kind == "physics"
    assert res.causes[0].name == "cushion_softening", [c.name for c in res.causes]


def test_an_engine_torque_estimate_gain_and_bias_is_named_a_sensor_fault():
    data, _ = generate(effects={}, seed=23)
    ch = dict(data.channels)
    ch["engine_torque_nm"] = ch["engine_torque_nm"] * 1.05 + 2.0      # the ECU reads 5 % + 2 N m high
    res = diagnose(dataclasses.replace(data, channels=ch))
    assert res.verdict == "discrepancy"
    assert res.kind == "sensor", [c.name for c in res.causes]
    first = res.causes[0]
    assert first.name == "torque_estimate"
    x = dict(zip(first.params, first.x))
    # used = (1 + g) measured + b = true: g = 1/1.05 - 1 = -0.0476, b = -2 / 1.05 = -1.90 N m
    assert x["te_gain"] == pytest.approx(1 / 1.05 - 1, abs=0.01)


def test_a_lagging_thermocouple_with_an_offset_is_named_a_sensor_fault():
    data, _ = generate(effects={}, seed=24)
    ch = dict(data.channels)
    name = sorted(data.thermocouples)[0]
    x = ch[name]
    a = 1.0 - np.exp(-0.01 / 2.0)                                          # 2 s lag at 100 Hz
    ch[name] = lfilter([a], [1.0, a - 1.0], x - x[0]) + x[0] + 3.0          # + 3 K offset
    res = diagnose(dataclasses.replace(data, channels=ch))
    assert res.verdict == "discrepancy" and res.kind == "sensor"
    first = res.causes[0]
    assert first.name == "thermocouple"
    xs = dict(zip(first.params, first.x))
    assert xs["tc_offset_k"] == pytest.approx(3.0, abs=0.5)
    assert xs["tc_lag_s"] == pytest.approx(2.0, rel=0.25)


@pytest.mark.parametrize("param", ["beta", "tob_lag_s"])
def test_the_reported_detection_limit_predicts_what_is_detected(param):
    # null data: no discrepancy, with a detection limit per candidate parameter; the same data
    # (same seed: the same noise) with the effect at 2x that limit is a discrepancy, at 0.3x it is not
    data, _ = generate(effects={}, seed=3)
    res = diagnose(data)
    assert res.verdict == "no_discrepancy"
    lim = {p: v for ps in res.detection["candidates"].values() for p, v in ps.items()}
    assert res.detection["basis"] == "verdict"
    d = lim[param]
    assert d is not None and d > 0.0
    nominal = {"beta": load_plant_params().friction.beta, "tob_lag_s": 0.0}[param]
    big, _ = generate(effects={param: nominal + 2.0 * d}, seed=3)
    small, _ = generate(effects={param: nominal + 0.3 * d}, seed=3)
    # the verdict comes before any cause is fitted: one candidate keeps the check cheap
    one = [c for c in CANDIDATES if param in c.params]
    assert diagnose(big, candidates=one).verdict == "discrepancy"
    assert diagnose(small, candidates=one).verdict == "no_discrepancy"
