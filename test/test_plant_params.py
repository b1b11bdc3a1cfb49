"""Plant parameters and scenarios: shipped files load, bad files are rejected by name."""

import re
from pathlib import Path

import pytest

from clutch_core.config import ConfigError, config_dir, flat_schema
from clutch_plant.params import PlantParams, load_plant_params
from clutch_plant.scenario import Scenario, load_scenario, scenario_plant_params, shipped_scenarios

PLANT_YAML = config_dir() / "plant.yaml"


def _edit(tmp_path, src: Path, old: str, new: str, name=None) -> Path:
    text = src.read_text()
    assert old in text, old
    out = tmp_path / (name or src.name)
    out.write_text(text.replace(old, new, 1))
    return out


def test_shipped_scenarios_are_the_three_manoeuvres():
    assert shipped_scenarios() == ["launch1", "launch2", "launch_upshift"]
    for name in shipped_scenarios():
        sc = load_scenario(name)
        assert sc.name == name
        scenario_plant_params(sc)


def test_shipped_plant_is_a_plausible_c_segment_car():
    p = load_plant_params()
    assert 1200.0 <= p.vehicle.mass_kg <= 1600.0
    assert 3.6 <= p.driveline.gear_ratios[0] <= 3.8
    assert 3.9 <= p.driveline.final_drive_ratio <= 4.2
    assert 0.075 <= p.clutch.r_inner_m <= 0.08 and 0.11 <= p.clutch.r_outer_m <= 0.12
    assert 4000.0 <= p.cushion.closed_force_n <= 5000.0
    assert p.clutch.n_pairs == 2


def test_every_yaml_value_has_a_unit_and_source_comment():
    # "# [unit] source" on every leaf line of plant.yaml and the scenarios
    files = [PLANT_YAML] + sorted((config_dir() / "scenarios").glob("*.yaml"))
    for f in files:
        for i, line in enumerate(f.read_text().splitlines(), 1):
            m = re.match(r"^\s+[a-z_0-9]+:\s*(\S.*)$", line)
            if not m or m.group(1).startswith("#"):
                continue
            assert re.search(r"#\s*\[[^\]]*\]\s*\S", line), f"{f.name}:{i}: {line.strip()}"


def test_schema_has_unit_and_description_for_every_field():
    for cls in (PlantParams, Scenario):
        for name, meta in flat_schema(cls).items():
            assert meta["unit"], name
            assert meta["description"], name


def test_diagnosis_hooks_are_nominal_off():
    p = load_plant_params()
    assert p.friction.fade_per_k == 0.0
    assert p.clutch.touch_offset_m == 0.0
    assert p.clutch.touch_drift_m_per_k == 0.0
    assert p.actuator.tob_lag_s == 0.0


@pytest.mark.parametrize("old,new,field", [
    ("mass_kg: 1500.0", "mass_kg: -1500.0", "vehicle.mass_kg"),
    ("r_outer_m: 0.115", "r_outer_m: 0.07", "clutch.r_outer_m"),
    ("tau_s: 0.10 ", "tau_s: .nan ", "engine.tau_s"),
    ("mu_delta: 0.09", "mu_dleta: 0.09", "friction.mu_dleta"),
    ("      final_drive_ratio: 3.94", "      #final_drive_ratio: 3.94", "driveline.final_drive_ratio"),
])
def test_bad_plant_file_names_file_and_field(tmp_path, old, new, field):
    bad = _edit(tmp_path, PLANT_YAML, old, new)
    with pytest.raises(ConfigError) as ei:
        load_plant_params(bad)
    msg = str(ei.value)
    assert str(bad) in msg and field in msg and "\n" not in msg


def test_unknown_scenario_name_is_a_config_error():
    with pytest.raises(ConfigError, match="nosuch: unknown scenario"):
        load_scenario("nosuch")


def test_scenario_can_point_to_its_own_plant_file(tmp_path):
    heavy = _edit(tmp_path, PLANT_YAML, "mass_kg: 1500.0", "mass_kg: 1600.0", "heavy.yaml")
    sub = tmp_path / "sc"
    sub.mkdir()
    sc_file = _edit(sub, config_dir() / "scenarios" / "launch1.yaml",
                    'plant_params_file: ""', 'plant_params_file: "../heavy.yaml"', "mine.yaml")
    sc = load_scenario(str(sc_file))
    assert Path(sc.plant_params_file) == heavy.resolve()
    assert scenario_plant_params(sc).vehicle.mass_kg == 1600.0


def test_scenario_pointing_to_a_missing_plant_file_names_it(tmp_path):
    sc_file = _edit(tmp_path, config_dir() / "scenarios" / "launch1.yaml",
                    'plant_params_file: ""', 'plant_params_file: "nothere.yaml"')
    with pytest.raises(ConfigError, match="nothere.yaml: file not found"):
        scenario_plant_params(load_scenario(str(sc_file)))


def test_scenario_lock_before_clutch_start_is_rejected(tmp_path):
    bad = _edit(tmp_path, config_dir() / "scenarios" / "launch1.yaml",
                "clutch_ref_start_s: 0.05", "clutch_ref_start_s: 4.0")
    with pytest.raises(ConfigError, match=r"launch\.lock_s"):
        load_scenario(str(bad))
