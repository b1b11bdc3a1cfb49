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


def test_batch_replay_converges_to_the_fine_step_plant_and_its_step_error_is_bounded(params):
    """The replay at the plant's 5 ms sub-step against the plant integrated at 0.1 ms (50 x finer,
    the continuous trace within ~0.02 rad/s: the plant's end-of-step inputs are first order) on
    noise-free data.  Inputs at the sub-step centre make the replay second order: 0.010 / 0.060
    rad/s RMS engine / disc speed (end-of-step inputs, as the plant takes them: 0.39 / 0.82);
    halving the step divides the disc-speed error by ~3.  The step-halving estimate
    (``BatchReplay.step_error``, p = 1) must cover the true error of the 5 ms replay."""
    from clutch_analysis.generator import generate
    plant, thermal = params
    data, truth = generate("launch,heavy*2", noise_scale=0.0, seed=0, torque_sensor=True, substep_s=1e-4)
    _, rs, _ = load_settings()
    rep = BatchReplay(data, plant, thermal, rs)
    out = rep.run(np.repeat(rep.theta0[None], 2, axis=0))
    fine = rep.run(rep.theta0[None], nsub=2 * rep.nsub)
    est = rep.step_error(rep.theta0, {k: v[:1] for k, v in out.items()})
    mask = rep.compared_mask()
    assert mask.sum() > 500
    # tolerances: 1/10 (engine) and 1/2.5 (disc) of the generator's 0.15 rad/s speed noise (RMS);
    # clutch torque: 99 % of the samples within 0.1 N m (0.05 % of a heavy-launch torque) - the
    # lock-up sample itself is off by up to 13 N m (the lock instant falls on a 5 ms sub-step)
    for ch, tol in (("omega_engine_rad_s", 0.015), ("omega_clutch_rad_s", 0.06), ("clutch_torque_nm", 0.1)):
        meas = np.interp(rep.t_grid, data.t_s, data.channels[ch])
        err = np.sqrt(np.mean((out[ch][0][mask] - meas[mask]) ** 2))
        if ch == "clutch_torque_nm":
            assert np.percentile(np.abs(out[ch][0][mask] - meas[mask]), 99) < tol
            continue
        err_fine = np.sqrt(np.mean((fine[ch][0][mask] - meas[mask]) ** 2))
        e_est = np.sqrt(np.mean(est[ch][mask] ** 2))
        assert err < tol, (ch, err)
        assert err_fine < 0.6 * err, (ch, err, err_fine)       # converging (order > 0.7)
        assert e_est >= 0.8 * err, (ch, e_est, err)            # the estimate covers the error
    np.testing.assert_array_equal(out["omega_engine_rad_s"][0], out["omega_engine_rad_s"][1])
    facing = np.interp(rep.t_grid, data.t_s, truth["facing_temp_k"])
    assert np.max(np.abs(out["facing_temp_k"][0] - facing)) < 0.05


def test_initial_temperature_of_a_batch_row_is_the_uniform_start_field(params):
    plant, thermal = params
    _, rs, _ = load_settings()
    radii = FacingRadii(plant.clutch.r_inner_m, plant.clutch.r_outer_m)
    pt = ParametricThermal(thermal, radii, 0.01, [(0.0975, 0.003)], (rs.h_lo_w_m2k, rs.h_hi_w_m2k),
                           rs.thermal_shifts_rad_s, rs.thermal_rel_tol)
    tb = pt.batch(np.full(2, thermal.convection_w_m2k), np.ones(2), np.array([thermal.initial_temp_k, 400.0]))
    out = tb.outputs()
    # a uniform field: every output (interface, cushion, probe) at the start temperature (projection
    # error of the basis, < 1e-5 K per K of the field)
    np.testing.assert_allclose(out[0], thermal.initial_temp_k, atol=1e-6)
    np.testing.assert_allclose(out[1], 400.0, atol=(400.0 - thermal.ambient_temp_k) * 1e-5)
