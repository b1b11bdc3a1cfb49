"""``clutch generate-measured``: the hidden effect stays out of the data file; the data file
is in the measured-data schema; nothing is overwritten; the diagnosis never imports the
generator."""

import json
import subprocess
import sys

from clutch_analysis.measured import load_measured
from clutch_cli.main import main


def test_generated_file_is_valid_schema_and_hides_the_effect(tmp_path, capsys):
    out, truth = tmp_path / "d.csv", tmp_path / "truth.json"
    assert main(["generate-measured", str(out), "--set", "tob_lag_s=0.05", "--recipe", "launch,heavy",
                 "--seed", "2", "--truth", str(truth)]) == 0
    d = load_measured(out)
    assert d.n_engagements == 2
    assert {"omega_engine_rad_s", "omega_clutch_rad_s", "actuator_pos_m", "engine_torque_nm", "tc_pp_k"} <= set(
        d.channels)
    text = out.read_text()
    assert "tob_lag" not in text and "0.05" not in text.splitlines()[1]
    assert json.loads(truth.read_text())["effects"] == {"tob_lag_s": 0.05}
    capsys.readouterr()
    assert main(["generate-measured", str(out), "--recipe", "launch"]) == 2
    assert "already exists" in capsys.readouterr().err


def test_unknown_effect_is_a_one_line_error(tmp_path, capsys):
    capsys.readouterr()
    assert main(["generate-measured", str(tmp_path / "x.csv"), "--effect", "warp_drive"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "warp_drive" in err


def test_diagnosis_modules_do_not_import_the_generator():
    code = ("import sys, clutch_analysis.diagnose, clutch_cli.diagnose, clutch_analysis.candidates, "
            "clutch_analysis.measured\nprint('clutch_analysis.generator' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
