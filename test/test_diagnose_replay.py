"""The diagnosis's vectorised twins equal the project's models they are built from.

* the replay's clutch model is the plant's array form with the fitted columns as parameters
  (the array form itself is checked against the scalar one in ``test_plant_kernels.py``);
* ``ParametricThermal`` vs ``clutch_thermal.fe.FullThermalModel`` for a train of flux pulses,
  at nominal and at perturbed convection / partition (the fitted parameters);
* ``BatchReplay`` vs ``Plant.step_replay`` + FE model (the generator) on noise-free data:
  inside the compared windows the replay reproduces the plant.
"""

import dataclasses

import numpy as np
import pytest

from clutch_analysis.candidates import PARAM_PATHS, BatchReplay, ParametricThermal, clutch_arrays
from clutch_analysis.diagnose import load_settings
from clutch_plant.clutch_model import ClutchModel
from clutch_plant.params import load_plant_params
from clutch_thermal.fe import FullThermalModel
from clutch_core.geometry import FacingRadii
from clutch_thermal.params import load_thermal_params


@pytest.fixture(scope="module")
def params():
    return load_plant_params(), load_thermal_params()


def test_the_replay_clutch_is_the_plant_model_of_each_row_of_the_parameter_matrix(params):
    plant, _ = params
    rows = [{"fade_per_k": 0.0, "touch_offset_m": 0.0, "touch_drift_m_per_k": 0.0, "softening_per_k": 0.0,
             "beta": plant.friction.beta, "mu_delta": plant.friction.mu_delta,
             "v_star_m_s": plant.friction.v_star_m_s},
            {"fade_per_k": 0.003, "touch_offset_m": 1e-4, "touch_drift_m_per_k": 2e-6, "softening_per_k": 0.002,
             "beta": 0.2, "mu_delta": 0.15, "v_star_m_s": 1.1}]
    cols = {k: np.array([r.get(k, 1.0) for r in rows]) for k in PARAM_PATHS}   # thermal / actuator: ignored
    arr = clutch_arrays(plant, cols)
    y, tcs, tcm, slip = np.full(2, 0.0085), np.full(2, 330.0), np.full(2, 560.0), np.full(2, 12.0)
    cap, slope, stat = arr.capacity_slope_static(y, tcs, tcm, slip)
    for b, r in enumerate(rows):
        p2 = dataclasses.replace(
            plant,
            friction=dataclasses.replace(plant.friction, fade_per_k=r["fade_per_k"], beta=r["beta"],
                                         mu_delta=r["mu_delta"], v_star_m_s=r["v_star_m_s"]),
            clutch=dataclasses.replace(plant.clutch, touch_offset_m=r["touch_offset_m"],
                                       touch_drift_m_per_k=r["touch_drift_m_per_k"]),
            cushion=dataclasses.replace(plant.cushion, softening_per_k=r["softening_per_k"]))
        ref = ClutchModel(p2)
        c_ref, s_ref = ref.capacity_and_slope(y[b], tcs[b], tcm[b], slip[b])
        assert cap[b] == pytest.approx(c_ref, rel=1e-12)
        assert slope[b] == pytest.approx(s_ref, rel=1e-12)
        assert stat[b] == pytest.approx(ref.static_capacity(y[b], tcs[b], tcm[b]), rel=1e-12)
    assert cap[1] != cap[0]


@pytest.mark.parametrize("h,scale", [(20.0, 1.0), (70.0, 4.0), (5.0, 0.5)])
def test_parametric_thermal_equals_the_full_fe_model(params, h, scale):
    plant, thermal = params
    _, rs, _ = load_settings()
    radii = FacingRadii(plant.clutch.r_inner_m, plant.clutch.r_outer_m)
    probe = [(0.0975, 0.003)]
    pt = ParametricThermal(thermal, radii, 0.01, probe, (rs.h_lo_w_m2k, rs.h_hi_w_m2k),
                           rs.thermal_shifts_rad_s, rs.thermal_rel_tol)
    th = dataclasses.replace(thermal, convection_w_m2k=h,
                             interface=dataclasses.replace(thermal.interface, partition_scale=scale))
    full = FullThermalModel(th, radii, 0.01)
    q = np.zeros(2500)
    for k in range(3):
        q[k * 800 + 50:k * 800 + 350] = np.linspace(4e5, 0.0, 300)
    tb = pt.batch(np.array([h]), np.array([scale]))
    err = 0.0
    for qq in q:
        full.step(qq)
        tb.step(np.array([qq]))
        ref = np.array([full.outputs()[1], full.outputs()[4], full.probe_temps(probe)[0]])
        err = max(err, float(np.max(np.abs(tb.outputs()[0] - ref))))
    # projection error only (same Crank-Nicolson scheme); the pulses heat the interface by ~100 K
    assert err < 1e-3


def test_batch_replay_reproduces_the_plant_on_noise_free_data(params):
    from clutch_analysis.generator import generate
    plant, thermal = params
    data, truth = generate("launch,heavy*2", noise_scale=0.0, seed=0, torque_sensor=True)
    _, rs, _ = load_settings()
    rep = BatchReplay(data, plant, thermal, rs)
    out = rep.run(np.repeat(rep.theta0[None], 2, axis=0))
    mask = rep.compared_mask()
    assert mask.sum() > 500
    for ch, tol in (("omega_engine_rad_s", 0.01), ("omega_clutch_rad_s", 0.05), ("clutch_torque_nm", 0.05)):
        meas = np.interp(rep.t_grid, data.t_s, data.channels[ch])
        err = np.abs(out[ch][0][mask] - meas[mask])
        # RMS over the windows: the plant's own arithmetic, differences only where a lock-up
        # falls on the neighbouring sub-step (a single sample)
        assert np.sqrt(np.mean(err ** 2)) < tol, ch
    np.testing.assert_array_equal(out["omega_engine_rad_s"][0], out["omega_engine_rad_s"][1])
    facing = np.interp(rep.t_grid, data.t_s, truth["facing_temp_k"])
    assert np.max(np.abs(out["facing_temp_k"][0] - facing)) < 0.05
