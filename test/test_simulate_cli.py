"""``clutch simulate``: outputs, JSON summary, and bad input (one line, exit 2, nothing written).

Runs the ``clutch`` dispatcher (``python -m clutch_cli.main simulate ...``, what the
``clutch`` console script calls) in a subprocess.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from clutch_core.config import config_dir

REPO = Path(__file__).resolve().parent.parent
PLANT_YAML = config_dir() / "plant.yaml"
LAUNCH1 = config_dir() / "scenarios" / "launch1.yaml"


def clutch_simulate(*args, cwd=None, module=("clutch_cli.main", "simulate")):
    return subprocess.run([sys.executable, "-m", *module, *map(str, args)],
                          capture_output=True, text=True, cwd=cwd or REPO, timeout=300)


def _scenario_with_plant(tmp_path, old, new):
    text = PLANT_YAML.read_text()
    assert old in text
    (tmp_path / "bad_plant.yaml").write_text(text.replace(old, new, 1))
    sc = LAUNCH1.read_text().replace('plant_params_file: ""', 'plant_params_file: "bad_plant.yaml"')
    path = tmp_path / "bad_scenario.yaml"
    path.write_text(sc)
    return path


@pytest.fixture(scope="module")
def json_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "launch_upshift"
    proc = clutch_simulate("launch_upshift", "--engagements", "2", "--thermal", "lumped",
                           "--out", out, "--json")
    assert proc.returncode == 0, proc.stderr
    return out, json.loads(proc.stdout)


def test_json_summary_has_the_per_engagement_metrics(json_run):
    _, summary = json_run
    assert summary["scenario"] == "launch_upshift"
    assert len(summary["engagements"]) == 2
    for e in summary["engagements"]:
        for key in ("slip_time_s", "energy_j", "peak_power_w", "peak_heat_flux_w_m2",
                    "min_engine_speed_rad_s", "lockup_jerk_m_s3", "interface_peak_k", "cushion_peak_k"):
            assert isinstance(e[key], float), key
        assert e["energy_j"] > 0.0
    # heat carries over: the second engagement ends hotter
    assert summary["engagements"][1]["interface_peak_k"] > summary["engagements"][0]["interface_peak_k"]


def test_outputs_are_written(json_run):
    out, summary = json_run
    names = sorted(p.name for p in out.iterdir())
    assert names == ["clutch_torque.png", "heat.png", "speeds.png", "summary.json",
                     "temperatures.png", "timeseries.csv"]
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t_s", "engagement", "omega_engine_rad_s"]
    rows = (out / "timeseries.csv").read_text().splitlines()[1:]
    assert len(rows) == 2 * 800                       # 2 x 8 s at 10 ms
    assert json.loads((out / "summary.json").read_text()) == summary
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_human_summary_without_json(tmp_path):
    proc = clutch_simulate("launch1", "-n", "1", "--thermal", "lumped", "--out", tmp_path / "o")
    assert proc.returncode == 0, proc.stderr
    assert "launch1: 1 engagement(s)" in proc.stdout


def _assert_bad(proc, *needles):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    err = proc.stderr.strip()
    assert "Traceback" not in proc.stderr
    assert len(err.splitlines()) == 1, err
    for n in needles:
        assert n in err, (n, err)
    assert proc.stdout == ""


@pytest.mark.parametrize("old,new,needles", [
    ("mass_kg: 1500.0", "mass_kg: -1500.0", ["bad_plant.yaml", "vehicle.mass_kg"]),
    ("r_outer_m: 0.115", "r_outer_m: 0.07", ["bad_plant.yaml", "clutch.r_outer_m"]),
    ("v_star_m_s: 0.5 ", "v_star_m_s: .nan ", ["bad_plant.yaml", "friction.v_star_m_s", "not finite"]),
    ("rolling_coeff: 0.012", "rolling_cooef: 0.012", ["bad_plant.yaml", "vehicle.rolling_cooef", "unknown key"]),
    ("      gravity_m_s2: 9.81", "", ["bad_plant.yaml", "vehicle.gravity_m_s2", "missing key"]),
])
def test_bad_plant_parameters_fail_cleanly_and_write_nothing(tmp_path, old, new, needles):
    sc = _scenario_with_plant(tmp_path, old, new)
    out = tmp_path / "out"
    _assert_bad(clutch_simulate(sc, "--out", out, "--thermal", "lumped"), *needles)
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad_plant.yaml", "bad_scenario.yaml"]


def test_unknown_scenario_fails_cleanly(tmp_path):
    out = tmp_path / "out"
    _assert_bad(clutch_simulate("launch9", "--out", out), "launch9", "unknown scenario")
    assert not out.exists()


def test_bad_scenario_key_names_the_scenario_file(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(LAUNCH1.read_text().replace("cycle_s: 8.45", "cycle_seconds: 8.45"))
    _assert_bad(clutch_simulate(path, "--out", tmp_path / "out"), "s.yaml", "cycle_s")
    assert not (tmp_path / "out").exists()


def test_failed_run_keeps_what_was_already_in_the_output_dir(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old result")
    _assert_bad(clutch_simulate("launch9", "--out", out), "unknown scenario")
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "old result"


def test_bad_engagement_count_and_controller(tmp_path):
    _assert_bad(clutch_simulate("launch1", "-n", "0", "--out", tmp_path / "a"), "--engagements")
    _assert_bad(clutch_simulate("launch1", "--controller", "pid9", "--out", tmp_path / "b"),
                "--controller", "pid9")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv,needle", [
    (["simulate"], "SCENARIO"),
    (["simulate", "launch1", "-n", "two"], "--engagements"),
    (["simulate", "launch1", "--thermal", "hot"], "--thermal"),
    (["thermal", "--flux", "f.csv", "--model", "exact"], "--model"),
])
def test_command_line_usage_errors_are_one_line_exit_2(tmp_path, monkeypatch, capsys, argv, needle):
    """argparse errors follow the bad-input rule too (one line naming the option, exit 2)."""
    from clutch_cli.main import main
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err, err
    assert list(tmp_path.iterdir()) == []
