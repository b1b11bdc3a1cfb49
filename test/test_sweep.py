"""``clutch sweep`` on a real Dask cluster (issue #14).

One ``dask scheduler`` and two ``dask worker`` processes are started by the test on loopback
(``--host 127.0.0.1 --no-dashboard``, each in its own process group, bounded in time).  Cases are
launch1 x 1 with the mMPC and the lumped thermal model (~1 s each).

* a small factorial sweep equals the same cases run serially through ``clutch simulate``, row for row;
* a rerun does no work and gives the same table;
* a bad spec field is one line naming the file and the field, exit 2, nothing written;
* killing one worker mid-sweep still gives the complete table, each case once (runs last: it
  leaves one worker).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from clutch_ros.launcher import NUMERIC_THREAD_ENV
from distributed import Client

from clutch_cli.main import main as clutch_main
from clutch_core.config import config_dir
from clutch_fleet.case import run_case
from clutch_fleet.spec import build_cases, load_spec
from clutch_fleet.sweep import run_sweep
from clutch_fleet.table import read_parquet_rows

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
MASSES, GRADES = (1500.0, 1900.0), (0.0, 0.1)


def _spec(tmp_path, name="t", design="full_factorial", factors=None, samples=0, seed=0, **over) -> Path:
    sec = {"name": name, "scenario": "launch1", "controller": "mmpc", "thermal": "lumped", "temps": "estimate",
           "engagements": 1, "design": design, "seed": seed, "samples": samples, "map_x": "", "map_y": "",
           "map_panels": "", "cases": [],
           "factors": factors or {"plant.vehicle.mass_kg": list(MASSES), "scenario.road_grade_rad": list(GRADES)}}
    sec.update(over)
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump({"sweep": {"ros__parameters": sec}}, sort_keys=False))
    return p


def _env():
    env = dict(os.environ, PYTHONPATH=str(REPO), HOME=os.environ.get("HOME", "/tmp"))
    env.setdefault("DASK_DISTRIBUTED__WORKER__DAEMON", "True")
    return env


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """(address, [worker Popen, worker Popen]) of a scheduler and two workers on 127.0.0.1."""
    d = tmp_path_factory.mktemp("dask")
    sched_file = d / "scheduler.json"
    procs = []

    def start(args, log):
        p = subprocess.Popen([str(BIN / "dask"), *args], cwd=d, env=_env(), start_new_session=True,
                             stdout=open(d / log, "w"), stderr=subprocess.STDOUT)
        procs.append(p)
        return p

    try:
        start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
               "--scheduler-file", str(sched_file)], "scheduler.log")
        t0 = time.monotonic()
        while not sched_file.is_file() or not sched_file.read_text().strip():
            assert time.monotonic() - t0 < 60, "dask scheduler did not start"
            time.sleep(0.2)
        addr = json.loads(sched_file.read_text())["address"]
        workers = [start(["worker", addr, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1",
                          "--no-dashboard", "--name", f"w{i}"], f"worker{i}.log") for i in range(2)]
        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield addr, workers
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5)


@pytest.fixture(scope="module")
def factorial(cluster, tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    spec = load_spec(_spec(d))
    run = run_sweep(spec, d / "out", scheduler=cluster[0], progress=False)
    return d, spec, run


#: the BLAS threading of a Dask worker (its nanny sets these): the last bits of a closed loop
#: depend on how BLAS splits its sums, so the serial reference runs with the same
SINGLE_THREAD_BLAS = NUMERIC_THREAD_ENV


def _simulate_cases(tmp, cases) -> list[dict]:
    """``clutch simulate`` of each (mass, grade), serially in one process: a plant file and a
    scenario file with the case's values each."""
    argvs, outs = [], []
    for mass, grade in cases:
        plant = yaml.safe_load((config_dir() / "plant.yaml").read_text())
        section = next(k for k in plant if k.rsplit("/", 1)[-1] == "plant_node")   # "/**/plant_node"
        plant[section]["ros__parameters"]["vehicle"]["mass_kg"] = mass
        sc = yaml.safe_load((config_dir() / "scenarios" / "launch1.yaml").read_text())
        sc["scenario"]["ros__parameters"]["road_grade_rad"] = grade
        sc["scenario"]["ros__parameters"]["plant_params_file"] = f"plant_{mass}_{grade}.yaml"
        (tmp / f"plant_{mass}_{grade}.yaml").write_text(yaml.safe_dump(plant))
        scp = tmp / f"sc_{mass}_{grade}.yaml"
        scp.write_text(yaml.safe_dump(sc))
        outs.append(tmp / f"sim_{mass}_{grade}")
        argvs.append(["simulate", str(scp), "-n", "1", "--controller", "mmpc", "--thermal", "lumped",
                      "--out", str(outs[-1])])
    code = ("import sys\nfrom clutch_cli.main import main\n"
            f"sys.exit(max(main(a) for a in {argvs!r}))\n")
    proc = subprocess.run([sys.executable, "-c", code], env=dict(_env(), **SINGLE_THREAD_BLAS), cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return [json.loads((o / "summary.json").read_text()) for o in outs]


def test_sweep_equals_clutch_simulate_row_for_row(factorial, tmp_path):
    d, spec, run = factorial
    assert (run.total, run.ran, run.skipped, run.failed, run.interrupted) == (4, 4, 0, (), False)
    rows = read_parquet_rows(d / "out" / "sweep.parquet")
    assert [r["case"] for r in rows] == [0, 1, 2, 3]
    expected = [(m, g) for m in MASSES for g in GRADES]
    keys = ("slip_time_s", "energy_j", "peak_power_w", "peak_heat_flux_w_m2", "interface_peak_k", "cushion_peak_k",
            "lockup_jerk_m_s3", "min_engine_speed_rad_s")
    for row, (m, g), sim in zip(rows, expected, _simulate_cases(tmp_path, expected)):
        assert (row["plant.vehicle.mass_kg"], row["scenario.road_grade_rad"]) == (m, g)
        assert row["error"] is None and row["engagement"] == 0 and row["stalled"] is False
        eng = sim["engagements"][0]
        for k in keys:
            assert row[k] == eng[k], k                      # bit for bit: the same closed loop
        launches = row["launches_to_fade"]
        assert launches == (1 if row["interface_peak_k"] >= row["fade_onset_k"] else None)
    for f in ("summary.md", "map_fade.png", "map_critical.png", "spec.yaml"):
        assert (d / "out" / f).is_file(), f
    assert len(list((d / "out" / "cases").glob("*.json"))) == 4


def test_rerun_does_no_work_and_gives_the_same_table(factorial, cluster):
    d, spec, _ = factorial
    before = read_parquet_rows(d / "out" / "sweep.parquet")
    t0 = time.perf_counter()
    again = run_sweep(load_spec(d / "t.yaml"), d / "out", scheduler=cluster[0], progress=False)
    assert (again.ran, again.skipped) == (0, 4)
    assert time.perf_counter() - t0 < 5.0
    assert read_parquet_rows(d / "out" / "sweep.parquet") == before


@pytest.mark.parametrize("over, field", [
    ({"factors": {"plant.vehicle.mass_kg": [1500.0, -3.0]}}, "factors.plant.vehicle.mass_kg"),
    ({"factors": {"plant.vehicle.mass_kgg": [1500.0]}}, "plant.vehicle.mass_kgg"),
    ({"factors": {"ambient": {"set": ["thermal.ambient_temp_k"], "values": [float("nan")]}}},
     "factors.ambient: thermal.ambient_temp_k"),
    ({"design": "sobol"}, "design"),
    ({"engagements": 0}, "engagements"),
])
def test_a_bad_spec_field_is_one_line_exit_2_nothing_written(tmp_path, capsys, over, field):
    spec = _spec(tmp_path, name="bad", **over)
    out = tmp_path / "out"
    assert clutch_main(["sweep", str(spec), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(spec) in err and field in err, err
    assert not out.exists()


def test_an_unreachable_scheduler_is_one_line_exit_2_nothing_written(tmp_path, capsys):
    out = tmp_path / "out"
    assert clutch_main(["sweep", str(_spec(tmp_path, name="nosched")), "--out", str(out),
                        "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--scheduler" in err, err
    assert not out.exists()


def test_a_bad_combination_is_a_row_with_its_error(tmp_path):
    # each level is valid alone; together the kiss point lies beyond the stroke: that case fails alone
    factors = {"plant.actuator.stroke_m": [0.010, 0.0093], "plant.clutch.touch_offset_m": [0.0, 0.0001]}
    cases = build_cases(load_spec(_spec(tmp_path, name="combo", factors=factors)))
    bad = run_case(cases[3])
    assert bad.error is not None and "stroke_m" in bad.error and bad.results == ()


def test_latin_hypercube_is_seeded(tmp_path):
    f = {"plant.vehicle.mass_kg": {"range": [1300.0, 2000.0]}, "scenario": {"values": ["launch1", "launch2"]}}
    a = load_spec(_spec(tmp_path, name="a", design="latin_hypercube", samples=5, seed=3, factors=f)).rows
    b = load_spec(_spec(tmp_path, name="b", design="latin_hypercube", samples=5, seed=3, factors=f)).rows
    c = load_spec(_spec(tmp_path, name="c", design="latin_hypercube", samples=5, seed=4, factors=f)).rows
    assert a == b and a != c
    masses = sorted(dict(r)["plant.vehicle.mass_kg"] for r in a)
    assert all(1300.0 + 140.0 * i <= m < 1300.0 + 140.0 * (i + 1) for i, m in enumerate(masses))   # one per stratum


def test_killing_a_worker_mid_sweep_loses_no_case(cluster, tmp_path):
    addr, workers = cluster
    spec = _spec(tmp_path, name="kill", design="latin_hypercube", samples=6, seed=1,
                 factors={"plant.vehicle.mass_kg": {"range": [1400.0, 1800.0]}})
    out = tmp_path / "out"
    proc = subprocess.Popen([str(BIN / "clutch"), "sweep", str(spec), "--scheduler", addr, "--out", str(out),
                             "--json"], env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        t0 = time.monotonic()
        while not list(out.glob("cases/*.json")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() - t0 < 120, "no case finished"
            time.sleep(0.1)
        os.killpg(workers[0].pid, signal.SIGKILL)           # mid-sweep: the other cases are queued or running
        workers[0].wait(timeout=10)
        stdout, stderr = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 0, stderr
    summary = json.loads(stdout)
    assert (summary["cases"], summary["ran"], summary["failed_cases"], summary["not_run"]) == (6, 6, 0, [])
    rows = read_parquet_rows(out / "sweep.parquet")
    assert [r["case"] for r in rows] == list(range(6))       # complete, each case once
    assert len({r["key"] for r in rows}) == 6
    assert all(r["error"] is None and math.isfinite(r["energy_j"]) for r in rows)
    assert len(list((out / "cases").glob("*.json"))) == 6
