"""The correction-curve hooks of the clutch model (diagnosis hooks, ``config/plant.yaml``
``friction.f_corr_*``, ``cushion.load_corr_*``, ``clutch.touch_corr_*``): nominal zero is the
model without them, the scalar and the array form (one curve per batch row) agree to 1e-12,
and each acts as documented in :mod:`clutch_plant.clutch_model`."""

import dataclasses
import itertools

import numpy as np
import pytest

from clutch_plant import clutch_model as cm
from clutch_plant.params import load_plant_params

REL = 1e-12


@pytest.fixture(scope="module")
def params():
    return load_plant_params()


def _with_curves(params, f=None, load=None, touch=None):
    fr, cu, cl = params.friction, params.cushion, params.clutch
    if f is not None:
        fr = dataclasses.replace(fr, f_corr_temp_c=tuple(f[0]), f_corr_value=tuple(f[1]))
    if load is not None:
        cu = dataclasses.replace(cu, load_corr_temp_c=tuple(load[0]), load_corr_value=tuple(load[1]))
    if touch is not None:
        cl = dataclasses.replace(cl, touch_corr_temp_c=tuple(touch[0]), touch_corr_m=tuple(touch[1]))
    return dataclasses.replace(params, friction=fr, cushion=cu, clutch=cl)


KNOTS_C = (150.0, 220.0, 280.0, 320.0)
ROWS = [
    dict(f=(0.0, -0.02, -0.08, -0.10), load=(0.0, -0.05, -0.06, -0.2), touch=(0.0, 2e-5, 5e-5, 1.2e-4)),
    dict(f=(0.0, 0.0, -0.01, -0.15), load=(0.0, 0.0, 0.0, -0.3), touch=(-1e-4, -1e-4, 0.0, 3e-4)),
    dict(f=(0.0, 0.0, 0.0, 0.0), load=(0.0, 0.0, 0.0, 0.0), touch=(0.0, 0.0, 0.0, 0.0)),
]


def _grid():
    ys = np.linspace(0.0, 0.0099, 10)
    tcs = np.array([280.0, 293.15, 400.0, 470.0, 560.0, 620.0])
    tcm = np.array([280.0, 423.15, 480.0, 523.15, 560.0, 593.15, 640.0])
    slip = np.array([-30.0, 0.0, 0.3, 50.0])
    return [np.array(a, float) for a in zip(*itertools.product(ys, tcs, tcm, slip))]


def test_nominal_curves_are_zero_and_leave_the_model_unchanged(params):
    assert all(v == 0.0 for v in params.friction.f_corr_value)
    assert all(v == 0.0 for v in params.cushion.load_corr_value)
    assert all(v == 0.0 for v in params.clutch.touch_corr_m)
    ref = cm.ClutchModel(params)
    assert not (ref.f_corr_on or ref.load_corr_on or ref.touch_corr_on)


def test_scalar_and_array_forms_of_the_correction_curves_agree(params):
    y, tcs, tcm, slip = _grid()
    knots_k = np.array(KNOTS_C) + 273.15
    ov = {"f_corr_temp_k": knots_k, "load_corr_temp_k": knots_k, "touch_corr_temp_k": knots_k,
          "f_corr_value": np.array([[r["f"]] for r in ROWS]),          # (B, 1, K) against states (n,)
          "load_corr_value": np.array([[r["load"]] for r in ROWS]),
          "touch_corr_m": np.array([[r["touch"]] for r in ROWS])}
    arr = cm.ClutchModelArray(params, ov)
    cap, slope, stat = arr.capacity_slope_static(y, tcs, tcm, slip)
    assert cap.shape == (len(ROWS), y.size)
    for b, r in enumerate(ROWS):
        p = _with_curves(params, (KNOTS_C, r["f"]), (KNOTS_C, r["load"]), (KNOTS_C, r["touch"]))
        ref = cm.ClutchModel(p)
        cs = [ref.capacity_and_slope(*s) for s in zip(y, tcs, tcm, slip)]
        c_ref = np.array([c for c, _ in cs])
        scale = float(np.max(c_ref))
        assert scale > 200.0
        np.testing.assert_allclose(cap[b], c_ref, rtol=REL, atol=REL * scale)
        np.testing.assert_allclose(stat[b], [ref.static_capacity(*s) for s in zip(y, tcs, tcm)], rtol=REL,
                                   atol=REL * scale)
        np.testing.assert_allclose(arr.kiss(tcs)[b], [ref.kiss(t) for t in tcs], rtol=REL, atol=1e-15)
        np.testing.assert_allclose(arr.f_theta(tcm)[b], [ref.f_theta(t) for t in tcm], rtol=REL, atol=REL)
    # one curve per batch row against per-row states (the replay's use): row b at state b
    t_row = np.array([500.0, 560.0, 600.0])
    arr2 = cm.ClutchModelArray(params, {"f_corr_temp_k": knots_k, "f_corr_value": np.array([r["f"] for r in ROWS])})
    for b, r in enumerate(ROWS):
        ref = cm.ClutchModel(_with_curves(params, f=(KNOTS_C, r["f"])))
        assert arr2.f_theta(t_row)[b] == pytest.approx(ref.f_theta(t_row[b]), rel=REL, abs=REL)


def test_each_curve_acts_as_documented(params):
    p = _with_curves(params, f=((200.0, 300.0), (0.0, -0.1)), load=((100.0, 200.0), (0.0, -0.2)),
                     touch=((100.0, 200.0), (0.0, 1e-4)))
    ref, nom = cm.ClutchModel(p), cm.ClutchModel(params)
    # f: half way between the knots half the correction, end values held beyond them
    assert ref.f_theta(523.15) - nom.f_theta(523.15) == pytest.approx(-0.05, abs=1e-12)
    assert ref.f_theta(700.0) - nom.f_theta(700.0) == pytest.approx(-0.1, abs=1e-12)
    assert ref.f_theta(400.0) == nom.f_theta(400.0)
    # clamp load x (1 + c); kiss point + c
    assert ref.softening(473.15) / nom.softening(473.15) == pytest.approx(0.8, rel=1e-12)
    assert ref.kiss(423.15) - nom.kiss(423.15) == pytest.approx(0.5e-4, abs=1e-15)
    assert ref.kiss(300.0) == pytest.approx(nom.kiss(300.0), abs=1e-15)


def test_a_curve_with_unsorted_knots_or_missing_values_is_refused(params):
    with pytest.raises(ValueError, match="f_corr_temp_c"):
        dataclasses.replace(params.friction, f_corr_temp_c=(300.0, 200.0), f_corr_value=(0.0, 0.0))._validate()
    with pytest.raises(ValueError, match="load_corr_value"):
        dataclasses.replace(params.cushion, load_corr_temp_c=(20.0, 200.0), load_corr_value=(0.0,))._validate()
