"""Section 5 trends with the plant's own heat input (clutch_sim.simulator, baseline
controller, full FE model in the loop, 5 engagements) - issue #3 "What it must reproduce"."""

import numpy as np
import pytest

from clutch_thermal import make_model
from clutch_plant.params import facing_radii

pytest.importorskip("clutch_sim.simulator")

N_ENG = 5


def _simulate(name):
    from clutch_plant.scenario import load_scenario, scenario_plant_params
    from clutch_sim.simulator import simulate
    from clutch_tcu.controllers import make_controller
    sc = load_scenario(name)
    pp = scenario_plant_params(sc)
    res = simulate(sc, pp, make_controller("baseline", sc, pp), make_model("full", facing_radii(pp)), N_ENG)
    return {k: np.asarray(v) for k, v in res.series.items()}


@pytest.fixture(scope="module")
def launch1():
    return _simulate("launch1")


def _rises(s, key="interface_mean_k"):
    out = []
    for e in range(N_ENG):
        seg = s[key][s["engagement"] == e]
        out.append(float(seg.max() - seg[0]))
    return np.array(out)


def test_launch1_interface_rises_30_to_35_k_per_slip_phase(launch1):
    # paper sec. 5.1: "about 30-35 K" per slipping phase; tolerance: the stated band, at the
    # inner and the mean radius in every one of the five slips (the outer radius warms less)
    for key in ("interface_inner_k", "interface_mean_k"):
        r = _rises(launch1, key)
        assert np.all((r >= 30.0) & (r <= 35.0)), (key, r)


def test_launch1_reaches_430_to_450_k_after_five_engagements(launch1):
    # paper sec. 5.1 and sec. 6: "after only five repeated engagements the interface temperature
    # can attain about 430-450 K"; tolerance: the stated band, at the inner and the mean radius
    # of the last engagement (the outer one warms less, sec. 5.1), and each engagement ends
    # hotter than the last
    s = launch1
    keys = ("interface_inner_k", "interface_mean_k", "interface_outer_k")
    peaks = np.array([[s[k][s["engagement"] == e].max() for k in keys] for e in range(N_ENG)])
    # both the inner and the mean radius reach the band; the inner one (thin zone) is hottest
    assert np.all((peaks[-1][:2] >= 430.0) & (peaks[-1][:2] <= 450.0)), peaks[-1]
    assert np.argmax(peaks[-1]) == 0, peaks[-1]
    assert np.all(np.diff(peaks.max(axis=1)) > 15.0), peaks.max(axis=1)


def test_launch2_rises_30_to_40_k_and_ends_hotter_than_launch1(launch1):
    # paper sec. 5.2: "the interface temperature rises of about 30-40 K" per engagement, more
    # heat than manoeuvre 1, "close to the critical value" after five; tolerance: the band
    s = _simulate("launch2")
    for key in ("interface_inner_k", "interface_mean_k"):
        r = _rises(s, key)
        assert np.all((r >= 30.0) & (r <= 40.0)), (key, r)
    r = _rises(s)
    assert np.all(r > _rises(launch1)), (r, _rises(launch1))
    for key in ("interface_inner_k", "interface_mean_k"):
        assert s[key].max() > launch1[key].max(), key


def test_launch1_outer_radius_cooler_cushion_smoother_and_lagging(launch1):
    s = launch1
    assert s["interface_outer_k"].max() < s["interface_inner_k"].max()
    assert s["interface_outer_k"].max() < s["interface_mean_k"].max()
    last = s["engagement"] == N_ENG - 1
    iface, cush = s["interface_mean_k"][last], s["cushion_mean_k"][last]
    assert np.ptp(cush) < 0.5 * np.ptp(iface)
    assert np.argmax(cush) > np.argmax(iface)
    # convection cannot remove the heat of a slip phase before the next one (sec. 5.1)
    starts = [s["interface_mean_k"][s["engagement"] == e][0] for e in range(N_ENG)]
    assert np.all(np.diff(starts) > 10.0)


def test_upshift_adds_practically_nothing_and_total_rise_is_lower(launch1):
    from clutch_core.interface import MODE_CODES
    s = _simulate("launch_upshift")
    shift = np.isin(s["mode"], [MODE_CODES["shift_open"], MODE_CODES["shift_sync"], MODE_CODES["shift_close"]])
    first = shift & (s["engagement"] == 0)
    assert first.any(), "scenario has no up-shift"
    seg = s["interface_mean_k"][first]
    shift_rise = float(seg.max() - seg[0])
    launch_rise = _rises(s)[0]
    assert shift_rise < 0.1 * launch_rise, (shift_rise, launch_rise)
    assert s["interface_mean_k"].max() < launch1["interface_mean_k"].max()
