"""``clutch diagnose`` names the effect hidden in generated data, and only then.

Each test calls the generator (the project's plant and full FE thermal model with a hidden
effect of seeded, realistic magnitude, sensor noise, launches + heavy-vehicle + hill-start
manoeuvres back to back so that the facing passes 250 degC), writes the CSV, and runs the
CLI on the file.  The tool never sees the effect's name or size.
"""

import json

import numpy as np
import pytest

from clutch_analysis.candidates import candidate_names
from clutch_analysis.generator import draw_effect, generate, load_generator_settings
from clutch_analysis.measured import write_csv
from clutch_cli.main import main

# every test generates data and runs a whole diagnosis: 8-45 s each on a shared 2-core machine
pytestmark = pytest.mark.slow


def _write(tmp_path, effects, seed, name="data.csv", **kw):
    data, truth = generate(effects=effects, seed=seed, **kw)
    path = tmp_path / name
    write_csv(data, path)
    return path, truth


def _diagnose(path, capsys, *extra):
    capsys.readouterr()
    rc = main(["diagnose", str(path), "--json", *extra])
    out = capsys.readouterr().out
    assert rc == 0
    return json.loads(out)


#: the two costliest cases (~2 min each: the cushion-temperature families' spline members and the
#: joint stage) run in the long pass (CLUTCH_LONG_TESTS=1), the other six in every run
_LONG_CASES = ("cushion_softening", "touch_point_drift")


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.long) if n in _LONG_CASES else n
                                  for n in candidate_names("physics")])
def test_hidden_effect_is_named_first_and_fitted(name, tmp_path, capsys):
    seed = 11 + candidate_names("physics").index(name)
    effects = draw_effect(name, np.random.default_rng(seed), load_generator_settings())
    path, truth = _write(tmp_path, effects, seed)
    res = _diagnose(path, capsys)
    assert res["verdict"] == "discrepancy"
    assert res["causes"][0]["name"] == name, [c["name"] for c in res["causes"]]
    fitted = res["causes"][0]["params"]
    for p, v in effects.items():
        # the fitted value recovers the hidden one (noise 1x; 15 % covers the fit's bias
        # near lock-up, the reported 1-sigma is far smaller)
        assert fitted[p] == pytest.approx(v, rel=0.15), p
    for ch, g in res["gain"].items():
        assert g["heldout_rmse_after"] < g["heldout_rmse_before"], ch
    if name == "friction_fade":
        assert truth["max_facing_temp_k"] > 523.15     # the effect needs the facing beyond 250 degC


def test_nominal_data_gives_no_discrepancy_and_no_cause(tmp_path, capsys):
    path, _ = _write(tmp_path, {}, seed=3)
    res = _diagnose(path, capsys)
    assert res["verdict"] == "no_discrepancy"
    assert res["causes"] == []
    for ch, v in res["nominal"].items():
        if not ch.startswith("_"):
            assert v["ratio_to_noise"] < 1.3, ch


@pytest.mark.long          # ~2 min: the joint fit along a narrow valley (CLUTCH_LONG_TESTS=1)
def test_two_hidden_effects_are_both_ranked_on_top_and_fitted_jointly(tmp_path, capsys):
    # actuator lag 0.078 s + fade 0.0022 1/K: each alone leaves the replay at the nominal error,
    # the first cause's single fit over-attributes (fade 0.0070) and the joint optimum lies at
    # the end of a narrow curved valley (fade x lag about constant).  A joint fit that stops
    # early lands far along the valley (0.043 s / 0.0038 1/K with the former 10-evaluation
    # dogbox fit); the converged fit is 0.01 % / 0.05 % from the truth.  2 % is far outside
    # both the statistical error and the replay's own bias (the fitted fade sits 4.7 stated
    # sigmas from the truth: the uncertainty does not cover the replay twin's error), and
    # far inside the valley's span.
    st = load_generator_settings()
    rng = np.random.default_rng(0)
    effects = {**draw_effect("actuator_lag", rng, st), **draw_effect("friction_fade", rng, st)}
    path, _ = _write(tmp_path, effects, seed=100)
    res = _diagnose(path, capsys)
    assert {c["name"] for c in res["causes"][:2]} == {"actuator_lag", "friction_fade"}
    for p, v in effects.items():
        assert res["extended"][p]["value"] == pytest.approx(v, rel=0.02), (p, res["extended"])
    for ch, g in res["gain"].items():
        # the joint model predicts held-out engagements within the verdict's 1.3 x noise
        assert g["heldout_rmse_after"] < 1.3 * g["noise_sigma"], (ch, g)


def test_confounded_pair_is_flagged_with_the_measurement_that_separates_it(tmp_path, capsys):
    # a mild clamp-load loss with temperature (cushion softening), speeds only (no
    # thermocouple, no vehicle speed), three heavy launches, noise 2x: a heat-partition
    # change (hotter facing -> same clamp-load loss through the nominal softening) explains
    # the speeds as well; a pressure-plate thermocouple would tell them apart
    path, _ = _write(tmp_path, {"softening_per_k": 0.0012}, seed=5, recipe="heavy*3", noise_scale=2.0,
                     thermocouple=False, vehicle_speed=False)
    res = _diagnose(path, capsys)
    assert res["causes"][0]["name"] == "cushion_softening"
    pairs = [c for c in res["confusions"] if "cushion_softening" in c["causes"]]
    assert pairs, res["confusions"]
    sep = {c["causes"][1]: c["separating_measurement"] for c in pairs}
    assert "heat_partition" in sep
    assert sep["heat_partition"]["channel"] == "tc_virtual_k"
    assert sep["heat_partition"]["sigmas"] >= 3.0


def test_report_holds_the_extended_parameter_file_and_an_existing_dir_is_refused(tmp_path, capsys):
    path, _ = _write(tmp_path, {"tob_lag_s": 0.06}, seed=5, recipe="launch,heavy*2,hill_start")
    rep = tmp_path / "report"
    res = _diagnose(path, capsys, "--report", str(rep))
    assert res["causes"][0]["name"] == "actuator_lag"
    text = (rep / "plant_extended.yaml").read_text()
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("tob_lag_s:"))
    value = float(line.split(":")[1].split("#")[0])
    assert value == pytest.approx(res["causes"][0]["params"]["tob_lag_s"], rel=1e-12)
    assert "fitted by clutch diagnose" in line and "+-" in line
    from clutch_plant.params import load_plant_params
    assert load_plant_params(rep / "plant_extended.yaml").actuator.tob_lag_s == pytest.approx(value)
    for f in ("report.md", "diagnosis.json", "measured_vs_simulated.png"):
        assert (rep / f).is_file()
    before = sorted(p.name for p in rep.iterdir())
    capsys.readouterr()
    assert main(["diagnose", str(path), "--report", str(rep)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert sorted(p.name for p in rep.iterdir()) == before


def test_bad_data_is_one_line_and_exit_code_2(tmp_path, capsys):
    p = tmp_path / "bad.csv"
    p.write_text("# clutch-measured: 1\nt_s,omega_engine_rad_s,omega_clutch_rad_s,actuator_pos_m\n0,1,2,0.001\n")
    capsys.readouterr()
    assert main(["diagnose", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "missing required channel engine_torque_nm" in err


def test_replay_accuracy_budget_keeps_noise_free_nominal_data_clean(tmp_path):
    # noise-free nominal data: the sensor-noise estimate falls to its floors (0.01 rad/s), so
    # the replay twin's own error (~0.03 rad/s disc speed, bench_diagnose.py --accuracy) is
    # all that is left; with the measured replay_accuracy in the budget the verdict is clean,
    # with a zero accuracy the same data would be called a discrepancy
    from clutch_analysis.diagnose import diagnose
    from clutch_core.config import config_dir
    data, _ = generate(effects={}, seed=0, noise_scale=0.0)
    res = diagnose(data)
    assert res.verdict == "no_discrepancy", res.nominal
    text = (config_dir() / "diagnose.yaml").read_text()
    start = text.index("      replay_accuracy:")
    end = text.index("      sensor_sigma:")
    zero = ("      replay_accuracy:\n        omega_rad_s: 0.0\n        torque_nm: 0.0\n"
            "        speed_m_s: 0.0\n        temp_k: 0.0\n")
    cfg = tmp_path / "diagnose_zero_accuracy.yaml"
    cfg.write_text(text[:start] + zero + text[end:])
    res0 = diagnose(data, config_path=cfg)
    # the replay's error is above the noise floor, but the step-halving estimate of its time-step
    # error (issue #13 item 5, carried in the budget on every data set) covers it even with a zero
    # configured accuracy
    assert res0.nominal["omega_clutch_rad_s"]["ratio_to_noise"] > 1.3
    assert res0.nominal["omega_clutch_rad_s"]["replay_step_error"] > 0.0
    assert res0.verdict == "no_discrepancy"
