"""config/tcu.yaml: loads, and bad values give a one-line ConfigError naming file and field."""

import pytest

from clutch_core.config import ConfigError
from clutch_tcu.tcu_params import default_tcu_path, load_tcu_params


def test_shipped_tcu_parameters_load_and_meet_the_issue_limits():
    tp = load_tcu_params()
    assert tp.horizon >= 20                      # issue #4: horizon >= 20 at 10 ms
    assert tp.osqp.eps_abs <= 1e-4 and tp.osqp.eps_rel <= 1e-4


@pytest.mark.parametrize("old,new,field", [
    ("eps_abs: 1.0e-5", "eps_abs: 1.0e-3", "osqp.eps_abs"),          # looser than issue #4 allows
    ("horizon: 20", "horizon: -3", "horizon"),
    ("slip_rad_s: 1.0 ", "slip_rad_s: .nan ", "phases.lockup.slip_rad_s"),
    ("lockup_slip_rad_s: 20.0", "lockup_slip_rad_s_typo: 20.0", "scheduler.lockup_slip_rad_s"),
    ("backend: auto", "backend: fast", "osqp.backend"),              # not auto / codegen / python
])
def test_bad_tcu_parameter_names_file_and_field(tmp_path, old, new, field):
    text = default_tcu_path().read_text()
    assert old in text
    bad = tmp_path / "tcu.yaml"
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError) as exc:
        load_tcu_params(bad)
    msg = str(exc.value)
    assert str(bad) in msg and field.split(".")[-1] in msg and "\n" not in msg
