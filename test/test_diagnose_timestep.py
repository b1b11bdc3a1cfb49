"""The replay's time-step error on data closer to the continuous truth (issue #13 item 5).

The issue's finding: null logs integrated at a fine step were all called discrepant, naming
``actuator_lag`` (the plant's step_replay takes the inputs at the end of a 5 ms sub-step: an
apparent bearing lead of h/2).  The replay now takes them at the sub-step centre and carries its
step-halving error estimate in the verdict budget.  Checked here on the project's generator
with the plant at 0.1 ms (50 x finer than the replay) and on a null log at 1 kHz; a moderate
actuator lag (20 ms, half the lower end of the generator's realistic 40-100 ms range) at the
fine step is still found and fitted.
"""

import pytest

from clutch_analysis.diagnose import diagnose
from clutch_analysis.generator import generate


def test_fine_step_null_log_is_no_discrepancy():
    data, _ = generate(seed=5101, substep_s=1e-4)
    res = diagnose(data)
    assert res.verdict == "no_discrepancy", res.nominal
    j = res.as_json()
    # the budget carries the estimated time-step error (step halving), per channel
    assert j["nominal"]["omega_clutch_rad_s"]["replay_step_error"] > 0.0
    assert j["nominal"]["omega_clutch_rad_s"]["replay_thermal_error"] > 0.0
    assert j["nominal"]["omega_clutch_rad_s"]["replay_input_error"] == 0.0    # a 100 Hz log: none


def test_moderate_actuator_lag_at_a_fine_step_is_found_and_fitted():
    data, _ = generate("launch,heavy*2,hill_start", seed=7, substep_s=1e-4, effects={"tob_lag_s": 0.02})
    res = diagnose(data)
    assert res.verdict == "discrepancy"
    assert res.causes[0].name == "actuator_lag"
    # within 10 % of the truth (the replay's time-step error biased it by +4 % at 30 ms)
    assert res.extended["tob_lag_s"][0] == pytest.approx(0.02, rel=0.1)


def test_null_log_at_1khz_is_no_discrepancy_and_decimated():
    data, _ = generate(seed=5200, sample_period_s=0.001)
    res = diagnose(data)
    assert res.verdict == "no_discrepancy", res.nominal
    assert any("decimated" in n for n in res.notes)
    assert res.nominal["_data_input"]["sample_period_s"] == pytest.approx(0.001)
