"""Full FE model and ROM: energy balance, ROM accuracy, paper trends, CLI (issue #3)."""

import csv
import dataclasses

import numpy as np
import pytest

from clutch_thermal import make_model
from clutch_cli import main as cli_main
from clutch_cli import thermal as cli_thermal
from clutch_cli.thermal import run_flux
from clutch_plant.params import facing_radii
from clutch_thermal.fe import FullThermalModel, assemble_contact_pair
from clutch_thermal.geometry import build_geometry
from clutch_thermal.flux import repeat_cycle, synthetic_launch
from clutch_core.geometry import FacingRadii
from clutch_thermal.params import load_thermal_params
from clutch_thermal.rom import ReducedThermalModel, rom_matvec

RADII = FacingRadii(0.0775, 0.115)   # plant values (config/plant.yaml)
DT = 0.01

# Development stand-ins of the plant's manoeuvres (per contact pair; shapes of sec. 3, energies
# the plant targets: ~35 kJ per launch-1 engagement for both pairs).  Not the paper
# reproduction (that uses the plant's own flux, bench/bench_thermal.py).
MANOEUVRES = {
    "launch1": dict(energy_per_pair_j=17.5e3, slip_s=3.45, rise_s=0.3, engaged_s=5.0),
    "launch2": dict(energy_per_pair_j=22.0e3, slip_s=2.70, rise_s=0.5, engaged_s=5.0),
    "launch_upshift": dict(energy_per_pair_j=12.0e3, slip_s=2.0, rise_s=0.3, engaged_s=6.0),
}


def _flux(name, n=5):
    return repeat_cycle(synthetic_launch(area_m2=RADII.area_m2, dt_s=DT, **MANOEUVRES[name]), n)


@pytest.fixture(scope="module")
def params():
    return load_thermal_params()


@pytest.mark.parametrize("model", ["charron", "conjugate"])
def test_energy_balance_stored_plus_convected_equals_input(params, model):
    m = FullThermalModel(params, RADII, DT, interface_model=model)
    for q in _flux("launch1", 2):
        m.step(q)
    e = m.energy()
    assert e["input_j"] == pytest.approx(2 * 17.5e3, rel=1e-9)
    # issue #3: within 0.5 %
    assert abs(e["stored_j"] + e["convected_j"] - e["input_j"]) <= 5e-3 * e["input_j"]
    assert e["convected_j"] > 0.0


@pytest.fixture(scope="module")
def full_and_rom(params):
    sys_ = assemble_contact_pair(params, RADII)
    return FullThermalModel(params, RADII, DT, system=sys_), ReducedThermalModel.build(params, RADII, DT, system=sys_)


@pytest.mark.parametrize("name", sorted(MANOEUVRES))
def test_rom_error_against_full_within_0p2_k_over_five_engagements(full_and_rom, name):
    full, rom = full_and_rom
    q = _flux(name)
    yf, yr = run_flux(full, q), run_flux(rom, q)
    assert yf.max() - 298.0 > 30.0                 # a real heating history, not a trivial one
    assert np.abs(yf - yr).max() <= 0.2            # issue #3: <= 0.2 K


def test_rom_reproduces_build_time_probes(params):
    # thermocouples in the pressure plate, half-way into its local thickness
    r_tc = np.array([0.085, 0.11])
    probes = np.column_stack([r_tc, 0.5 * build_geometry(params, RADII).plate_thickness_at(r_tc)])
    sys_ = assemble_contact_pair(params, RADII)
    full = FullThermalModel(params, RADII, DT, system=sys_)
    rom = ReducedThermalModel.build(params, RADII, DT, system=sys_, probes_rz=probes)
    err = 0.0
    for q in _flux("launch1", 2):
        full.step(q)
        rom.step(q)
        err = max(err, float(np.abs(full.probe_temps(probes) - rom.probe_temps(probes)).max()))
    assert err <= 0.2


def test_outer_radius_cooler_and_cushion_side_smoother_and_lagging(params):
    # section 5.1 trends; thinner inner plate zone -> outer radius warms less
    m = FullThermalModel(params, RADII, DT)
    q = _flux("launch1")
    y = run_flux(m, q)
    inner, mean, outer, c_mean = y[:, 0], y[:, 1], y[:, 2], y[:, 4]
    assert outer.max() < inner.max() and outer.max() < mean.max()
    # smoother: smaller swing within the last cycle; lagging: its last-cycle peak comes later
    last = slice(len(q) - len(q) // 5, len(q))
    assert np.ptp(c_mean[last]) < 0.5 * np.ptp(mean[last])
    assert np.argmax(c_mean[last]) > np.argmax(mean[last])
    # cumulative: every engagement ends hotter than the previous one (convection cannot cool it)
    ends = y[len(q) // 5 - 1::len(q) // 5, 1]
    assert np.all(np.diff(ends) > 0)


def test_step_rejects_negative_or_nan_flux(params):
    m = make_model("full", RADII, params, DT)
    r = make_model("rom", RADII, params, DT)
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            m.step(bad)
        with pytest.raises(ValueError):
            r.step(bad)


def test_make_model_takes_facing_radii_from_the_plant_params(params):
    from clutch_plant.params import load_plant_params
    pp = load_plant_params()
    m = make_model("full", facing_radii(pp), params, DT)
    assert (m.radii.inner_m, m.radii.outer_m) == (pp.clutch.r_inner_m, pp.clutch.r_outer_m)


# ---- CLI -------------------------------------------------------------------------------

def _cli(argv, monkeypatch):
    monkeypatch.setattr(cli_main, "SUBCOMMANDS", {"thermal": cli_thermal})
    return cli_main.main(argv)


def _write(path, text):
    path.write_text(text)
    return path


def test_cli_writes_csv_with_the_issue_columns(tmp_path, monkeypatch, capsys):
    q = _flux("launch1", 1)
    t = np.arange(len(q) + 1) * DT
    f = _write(tmp_path / "flux.csv", "time_s,heat_flux_w_m2\n" + "\n".join(
        f"{a:.3f},{b:.3f}" for a, b in zip(t, np.concatenate([[0.0], q]))))
    rc = _cli(["thermal", "--flux", str(f), "--model", "rom", "--out", str(tmp_path / "o"), "--json", "--no-figures"], monkeypatch)
    assert rc == 0
    with open(tmp_path / "o" / "thermal.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time_s", "interface_inner_k", "interface_mean_k", "interface_outer_k",
                       "cushion_inner_k", "cushion_mean_k", "cushion_outer_k"]
    assert len(rows) - 1 == len(q)
    import json
    out = json.loads(capsys.readouterr().out)
    assert out["interface_peak_k"] > 300.0 and out["cushion_peak_k"] > 298.0


@pytest.mark.parametrize("text,needle", [
    ("time_s,flux\n0,1\n1,2\n", "missing column 'heat_flux_w_m2'"),
    ("time_s,heat_flux_w_m2\n0,1\n0,2\n", "not increasing"),
    ("time_s,heat_flux_w_m2\n0,1\n1,nan\n", "not finite"),
    ("time_s,heat_flux_w_m2\n0,1\n1,-5\n", "negative"),
])
def test_cli_bad_flux_file_is_one_line_exit_2(tmp_path, monkeypatch, capsys, text, needle):
    f = _write(tmp_path / "bad.csv", text)
    keep = tmp_path / "o" / "thermal.csv"
    keep.parent.mkdir()
    keep.write_text("earlier result\n")
    rc = _cli(["thermal", "--flux", str(f), "--out", str(keep.parent)], monkeypatch)
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and needle in err and "Traceback" not in err
    assert keep.read_text() == "earlier result\n"     # nothing already written is lost


def test_rom_step_compiled_matvec_equals_numpy(params):
    """``rom.kernel: numba`` (the compiled loop of :func:`rom_matvec`) against numpy's mat-vec (the
    reference): the same products summed in another order, so equal to 1e-12 relative, over five
    launch-1 cycles with restarts (implicit-Euler half steps) and random flux jumps; the loop run as
    plain Python is the same function (checked against numpy too)."""
    numba = pytest.importorskip("numba")   # noqa: F841  (the pure path needs no numba)
    sys_ = assemble_contact_pair(params, RADII)
    p_nb = dataclasses.replace(params, rom=dataclasses.replace(params.rom, kernel="numba"))
    ref = ReducedThermalModel.build(params, RADII, DT, system=sys_)
    got = ReducedThermalModel.build(p_nb, RADII, DT, system=dataclasses.replace(sys_, params=p_nb))
    assert (ref.kernel, got.kernel) == ("python", "numba")
    rng = np.random.default_rng(5)
    q = np.concatenate([_flux("launch1", 5), rng.uniform(0.0, 6e5, 500) * (rng.random(500) < 0.3)])
    y_ref, y_got = run_flux(ref, q), run_flux(got, q)
    np.testing.assert_allclose(y_got, y_ref, rtol=1e-12, atol=0.0)
    assert y_ref.max() > 400.0
    W, u = ref._W_cn, rng.uniform(-1.0, 1.0, ref._W_cn.shape[1])
    z = np.zeros(W.shape[0])
    rom_matvec(W, u, z)
    np.testing.assert_allclose(z, W @ u, rtol=1e-12, atol=1e-12 * np.abs(W).sum(axis=1).max())
