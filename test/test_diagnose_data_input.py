"""Data as it comes (issue #13 item 6), through the whole diagnosis, on the project's generator:
time jitter, a constant delay on one channel, a log that starts warm (initial temperature
fitted), no thermocouple.  Null physics in every case: the verdict must be ``no_discrepancy``."""

import pytest

from clutch_analysis.diagnose import diagnose
from clutch_analysis.generator import generate

RECIPE = "launch,heavy*2,hill_start"


def test_jittered_stamps_without_a_thermocouple():
    # stamps +-1 ms off a 100 Hz clock (+-10 % of the period); at +-3 ms the disc speed replays at 1.5 x its
    # budget (docs/diagnose.md: the double interpolation at the engagement-onset kinks)
    data, _ = generate(RECIPE, seed=11, jitter_s=0.001, thermocouple=False)
    res = diagnose(data)
    assert res.verdict == "no_discrepancy", res.nominal
    assert any("non-uniform stamps" in n for n in res.notes)
    # no thermocouple: the temperature is not observed, said so; the initial temperature stays nominal
    assert any("weakly identifiable" in n for n in res.notes)
    assert res.nominal["_data_input"]["initial_temperature"]["fitted_k"] is None


def test_a_delayed_disc_speed_is_estimated_reported_and_corrected():
    data, _ = generate(RECIPE, seed=12, channel_delay_s={"omega_clutch_rad_s": 0.03})
    res = diagnose(data)
    d = res.nominal["_data_input"]["delays"][0]
    assert d["channel"] == "omega_clutch_rad_s" and d["delay_s"] == pytest.approx(0.03, abs=0.003)
    assert any("omega_clutch_rad_s: delayed by" in n for n in res.notes)
    assert res.verdict == "no_discrepancy", res.nominal


def test_a_log_that_starts_warm_has_its_initial_temperature_fitted():
    data, _ = generate(RECIPE, seed=13, initial_temp_k=380.0)
    res = diagnose(data)
    t0 = res.nominal["_data_input"]["initial_temperature"]
    # the thermocouple reads 82 K above nominal at the start: warm; fitted within 3 K (the
    # thermocouple noise is 0.3 K, the field is uniform at the start)
    assert t0["fitted_k"] == pytest.approx(380.0, abs=3.0)
    assert res.verdict == "no_discrepancy", res.nominal


def test_null_log_at_50hz_is_no_discrepancy_with_its_input_error_in_the_budget():
    # the bearing and the torque move inside a 20 ms sample interval: the replay's monotone cubic
    # through the samples against the chords is carried in the budget (without it this log's disc
    # speed sat above the 1.3 x threshold)
    data, _ = generate(seed=5300, sample_period_s=0.02)
    res = diagnose(data)
    assert res.verdict == "no_discrepancy", res.nominal
    nom = res.as_json()["nominal"]
    assert nom["omega_clutch_rad_s"]["replay_input_error"] > 0.0
