"""``clutch diagnose LOG...`` fleet mode (issue #14): many logs on Dask, one row per log.

The fast test uses logs that fail validation (a row with the error, the rest goes on) and a
rerun that does no work; the real diagnosis of the example data set (~10-30 s) is ``slow``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from clutch_cli.main import main as clutch_main
from clutch_fleet.table import read_parquet_rows

REPO = Path(__file__).resolve().parent.parent


def test_a_glob_of_logs_gives_one_row_per_log_and_a_rerun_does_no_work(tmp_path, capsys):
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "a.csv").write_text("t_s,omega_engine_rad_s\n0.0,80.0\n")
    (logs / "b.csv").write_text("not,a,log\n")
    out = tmp_path / "out"
    assert clutch_main(["diagnose", str(logs / "*.csv"), "--out", str(out), "--workers", "1"]) == 0
    rows = read_parquet_rows(out / "diagnoses.parquet")
    assert [Path(r["log"]).name for r in rows] == ["a.csv", "b.csv"]
    assert all(r["verdict"] is None and "missing required channel" in r["error"] for r in rows)
    assert (out / "summary.md").is_file() and (out / "causes.png").is_file()
    assert len(list((out / "logs").glob("*.json"))) == 2
    stamp = {p: p.stat().st_mtime_ns for p in (out / "logs").glob("*.json")}
    assert clutch_main(["diagnose", str(logs / "a.csv"), str(logs / "b.csv"), "--out", str(out)]) == 0
    assert {p: p.stat().st_mtime_ns for p in (out / "logs").glob("*.json")} == stamp
    capsys.readouterr()


def test_a_missing_log_is_one_line_exit_2_nothing_written(tmp_path, capsys):
    out = tmp_path / "out"
    assert clutch_main(["diagnose", str(tmp_path / "nope*.csv"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "nope*.csv" in err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.long          # ~80 s: a whole diagnosis through the fleet layer (CLUTCH_LONG_TESTS=1)
def test_the_example_log_in_fleet_mode_matches_the_single_log_verdict(tmp_path, capsys):
    a = tmp_path / "a.csv"
    shutil.copy(REPO / "examples" / "measured" / "launches.csv", a)
    out = tmp_path / "out"
    assert clutch_main(["diagnose", str(a), "--out", str(out), "--workers", "1"]) == 0
    row, = read_parquet_rows(out / "diagnoses.parquet")
    assert row["verdict"] == "discrepancy" and row["first_cause"] == "friction_fade"
    assert row["heldout_gain_pct"] > 0.0
    capsys.readouterr()
