"""``clutch diagnose`` on logs of the independent launch simulator (issue #13, item 7 and its Checks).

The logs come from ``clutch_analysis/independent.py``, which shares no code with the replay (the
``independent`` contract of ``.importlinter``), written to CSV and read back as a user would.
Expectations that the diagnosis does not meet would be ``xfail(strict=True)`` citing issue #13:
when the diagnosis learns them the test passes, the strict xfail turns it into a failure, and
the mark is to be removed.  Select with ``-m independent``; the bench with the figures is
``bench/bench_diagnose.py``.
"""

from __future__ import annotations

import pytest

from clutch_analysis import independent as ind
from clutch_analysis.diagnose import diagnose
from clutch_analysis.measured import read_csv, write_csv

# a diagnosis of these logs takes ~1 min on an idle 2-core machine, far longer under load
pytestmark = [pytest.mark.independent, pytest.mark.slow, pytest.mark.long, pytest.mark.timeout(3000)]

FRICTION_CAUSES = ("friction_fade", "slip_speed_friction", "pressure_friction")


def _diagnose(case, tmp_path):
    data, truth, _ = ind.generate(case)
    path = tmp_path / "log.csv"
    write_csv(data, path)
    return diagnose(read_csv(path)), truth


def _fade_case():
    """A large saturating friction fade (f loses up to 0.08 above 220 degC, over ~25 K): a shape the
    friction_fade candidate (linear above a fixed 250 degC onset) does not have."""
    case = ind.Case(seed=21, sequence=["car"] + ["trailer"] * 5, rate_hz=100.0)
    case.effect = {"family": "fade_saturating", "maps": "friction_fade", "size": 0.08, "width_k": 25.0,
                   "knee_k": 493.15, "size_class": "large"}
    return case


def _bias_case():
    """The ECU engine-torque estimate 8 N m high (the nominal clutch, a sensor error)."""
    case = ind.Case(seed=22, sequence=["car", "trailer", "trailer"], rate_hz=100.0)
    case.fault = {"name": "torque_bias", "size": 8.0, "size_class": "large"}
    return case


@pytest.fixture(scope="module")
def fade(tmp_path_factory):
    return _diagnose(_fade_case(), tmp_path_factory.mktemp("fade"))


@pytest.fixture(scope="module")
def bias(tmp_path_factory):
    return _diagnose(_bias_case(), tmp_path_factory.mktemp("bias"))


def test_large_friction_fade_is_a_discrepancy(fade):
    res, truth = fade
    assert truth["max_contact_temp_k"] > 493.15 + 25.0      # the fade is active in the data
    assert res.verdict == "discrepancy"


def test_large_friction_fade_names_a_friction_cause_first(fade):
    res, _ = fade
    assert res.causes and res.causes[0].name in FRICTION_CAUSES, [c.name for c in res.causes]


def test_large_torque_bias_is_flagged(bias):
    res, _ = bias
    assert res.verdict == "discrepancy"


def test_large_torque_bias_is_named_as_a_sensor_fault_with_its_size(bias):
    res, _ = bias
    assert res.kind == "sensor", (res.kind, [c.name for c in res.causes])
    first = res.causes[0]
    assert first.name == "torque_estimate", [c.name for c in res.causes]
    # the estimate reads 8 N m high: the replay's correction (1 + te_gain) T + te_bias_nm - T of
    # the measured torque is -8 N m over the launch torques (bias and gain are fitted together)
    p = dict(zip(first.params, first.x))
    for torque_nm in (50.0, 150.0):
        corr = p["te_gain"] * torque_nm + p["te_bias_nm"]
        assert corr == pytest.approx(-8.0, abs=2.0), (torque_nm, p)
