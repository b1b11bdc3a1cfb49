"""Measured-data schema: good files load; every defect is one line naming the problem.

The data here are hand-made arrays in the documented schema (no simulation needed):
a 100 Hz log with two launches.
"""

import numpy as np
import pytest

from clutch_analysis.measured import MeasuredData, load_measured, read_csv, write_csv
from clutch_core.errors import MeasuredDataError


def _columns(n=600):
    t = np.arange(n) * 0.01
    # two engagements: slip from 0..2 s and 3..5 s, locked in between
    we = np.full(n, 150.0)
    wc = np.clip((t % 3.0) / 2.0, 0, 1) * 150.0
    return {
        "t_s": t,
        "omega_engine_rad_s": we,
        "omega_clutch_rad_s": wc,
        "actuator_pos_m": 0.008 * np.clip((t % 3.0) / 2.0, 0, 1),
        "engine_torque_nm": np.full(n, 80.0),
        "clutch_torque_nm": np.full(n, 75.0),
        "tc_pp_k": 300.0 + t,
    }


def _write(tmp_path, cols, name="d.csv", header="# clutch-measured: 1\n# thermocouple: tc_pp_k r_m=0.1 z_m=0.003\n"):
    p = tmp_path / name
    keys = list(cols)
    lines = [",".join(keys)]
    for i in range(len(next(iter(cols.values())))):
        lines.append(",".join("" if np.isnan(cols[k][i]) else repr(float(cols[k][i])) for k in keys))
    p.write_text(header + "\n".join(lines) + "\n")
    return p


def _error(path):
    with pytest.raises(MeasuredDataError) as exc:
        load_measured(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg
    return msg


def test_valid_file_loads_with_engagements_segmented_from_slip(tmp_path):
    d = load_measured(_write(tmp_path, _columns()))
    assert isinstance(d, MeasuredData)
    assert d.n == 600 and d.n_engagements == 2
    assert d.thermocouples == {"tc_pp_k": (0.1, 0.003)}
    assert d.output_channels() == ["omega_engine_rad_s", "omega_clutch_rad_s", "clutch_torque_nm", "tc_pp_k"]


def test_write_then_read_round_trips_and_refuses_to_overwrite(tmp_path):
    d = load_measured(_write(tmp_path, _columns()))
    out = tmp_path / "copy.csv"
    write_csv(d, out)
    d2 = read_csv(out)
    assert np.array_equal(d2.engagement, d.engagement)
    for k, v in d.channels.items():
        np.testing.assert_allclose(d2.channels[k], v, rtol=1e-6)
    with pytest.raises(MeasuredDataError, match="already exists"):
        write_csv(d, out)


@pytest.mark.parametrize("channel", ["t_s", "omega_engine_rad_s", "omega_clutch_rad_s", "actuator_pos_m",
                                     "engine_torque_nm"])
def test_missing_required_channel_is_named(tmp_path, channel):
    cols = _columns()
    del cols[channel]
    assert f"missing required channel {channel}" in _error(_write(tmp_path, cols))


def test_duplicate_time_is_reported_with_its_sample(tmp_path):
    cols = _columns()
    cols["t_s"][100] = cols["t_s"][99]
    assert "duplicate time" in _error(_write(tmp_path, cols))


def test_unsorted_time_is_reported(tmp_path):
    cols = _columns()
    cols["t_s"][[100, 101]] = cols["t_s"][[101, 100]]
    assert "not sorted" in _error(_write(tmp_path, cols))


def test_long_nan_run_is_an_error_short_dropout_is_interpolated(tmp_path):
    cols = _columns()
    cols["omega_clutch_rad_s"][200:260] = np.nan
    msg = _error(_write(tmp_path, cols))
    assert "omega_clutch_rad_s: NaN run of 60 samples" in msg
    cols = _columns()
    cols["omega_clutch_rad_s"][200:202] = np.nan
    d = load_measured(_write(tmp_path, cols, name="ok.csv"))
    assert np.isfinite(d.channels["omega_clutch_rad_s"]).all()
    assert any("interpolated" in n for n in d.notes)


@pytest.mark.parametrize("channel,factor,hint", [
    ("omega_engine_rad_s", 60 / (2 * np.pi), "rpm"),
    ("actuator_pos_m", 1000.0, "mm"),
    ("engine_torque_nm", 1e-3, "kN m"),
    ("t_s", 1000.0, "ms"),
])
def test_unit_off_by_a_factor_is_named_with_the_likely_unit(tmp_path, channel, factor, hint):
    cols = _columns()
    cols[channel] = cols[channel] * factor
    msg = _error(_write(tmp_path, cols))
    assert channel in msg and hint in msg


def test_thermocouple_in_celsius_is_caught(tmp_path):
    cols = _columns()
    cols["tc_pp_k"] = cols["tc_pp_k"] - 273.15
    assert "degC" in _error(_write(tmp_path, cols))


def test_thermocouple_without_position_and_unknown_column_are_errors(tmp_path):
    cols = _columns()
    assert "no '# thermocouple" in _error(_write(tmp_path, cols, header="# clutch-measured: 1\n"))
    cols["engine_speed_rpm"] = cols["omega_engine_rad_s"]
    assert "unknown column 'engine_speed_rpm'" in _error(_write(tmp_path, cols, name="u.csv"))


def test_truncated_csv_row_is_reported(tmp_path):
    p = _write(tmp_path, _columns())
    text = p.read_text()
    p.write_text(text[: len(text) - 25])
    assert "truncated" in _error(p)


def test_non_numeric_cell_is_reported_with_row_and_column(tmp_path):
    p = _write(tmp_path, _columns())
    lines = p.read_text().splitlines()
    lines[10] = lines[10].replace(lines[10].split(",")[1], "fast", 1)
    p.write_text("\n".join(lines) + "\n")
    msg = _error(p)
    assert "omega_engine_rad_s" in msg and "not a number" in msg
