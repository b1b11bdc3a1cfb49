"""Data as it comes (issue #13 item 6): resampling, decimation and channel delays, unit level.

* jittered stamps are resampled onto a uniform grid at the median period;
* a 1 kHz log is low-pass filtered (zero phase) and decimated to the replay's 100 Hz: a 5 Hz
  sine (inside the driveline band) passes with its amplitude and no delay, white sensor noise
  comes out white at sigma / sqrt(10) (cutoff at the 100 Hz Nyquist rate);
* the least-squares shift finds a known delay to a fraction of a sample, and on the
  generator's logs the partner pair (disc vs engine speed, locked) finds a 30 ms delay of the
  disc speed and none on a log without delay.
"""

import numpy as np
import pytest

from clutch_analysis.alignment import correct_delays, estimate_delay, partner_delays, prepare_data
from clutch_analysis.diagnose_stats import noise_sigma
from clutch_analysis.generator import generate
from clutch_analysis.measured import MeasuredData, load_input_settings, load_limits, lowpass_fir, resample_uniform
from clutch_plant.params import load_plant_params


def _data(t, **ch):
    n = t.size
    base = {"omega_engine_rad_s": np.full(n, 100.0), "omega_clutch_rad_s": np.zeros(n),
            "actuator_pos_m": np.zeros(n), "engine_torque_nm": np.zeros(n)}
    base.update(ch)
    return MeasuredData(source="<test>", t_s=t, channels=base, engagement=np.zeros(n, dtype=int))


def test_jittered_stamps_are_resampled_onto_a_uniform_grid():
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 5.0, 0.01)
    tj = t + rng.uniform(-0.003, 0.003, t.size)
    tj[0], tj[-1] = t[0], t[-1]
    x = 3.0 * np.sin(2 * np.pi * 1.0 * tj)
    d, notes = resample_uniform(_data(tj, omega_clutch_rad_s=x), 0.01, load_input_settings())
    dt = np.diff(d.t_s)
    # the grid: the mean period, snapped to the replay's 10 ms when within jitter_tol of it
    assert np.ptp(dt) < 1e-9 and abs(dt[0] - 0.01) < 1e-12
    assert any("non-uniform stamps" in n for n in notes)
    # linear interpolation of a 1 Hz sine, amplitude 3, between stamps up to 16 ms apart: error
    # <= (2 pi f dt)^2 / 8 x amplitude = 0.0038
    np.testing.assert_allclose(d.channels["omega_clutch_rad_s"], 3.0 * np.sin(2 * np.pi * d.t_s), atol=4e-3)


def test_uniform_log_at_the_replay_rate_is_left_alone():
    t = np.arange(0.0, 2.0, 0.01)
    d0 = _data(t)
    d, notes = resample_uniform(d0, 0.01, load_input_settings())
    assert d is d0 and notes == []


def test_decimation_is_zero_phase_keeps_the_driveline_band_and_whitens_the_noise():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 20.0, 0.001)
    sig = 2.0 * np.sin(2 * np.pi * 5.0 * t)
    noise = rng.normal(0.0, 0.15, t.size)
    d, notes = resample_uniform(_data(t, omega_clutch_rad_s=sig + noise, actuator_pos_m=sig), 0.01,
                                load_input_settings())
    assert np.allclose(np.diff(d.t_s), 0.01) and any("decimated" in n for n in notes)
    clean = d.channels["actuator_pos_m"]
    inner = slice(20, -20)
    # gain and phase at 5 Hz: a delay of 0.1 ms would show as 2 * 2 pi 5 * 1e-4 = 6e-3
    # (the FIR's gain at 5 Hz is 1.0016: 3.1e-3 on an amplitude of 2)
    np.testing.assert_allclose(clean[inner], 2.0 * np.sin(2 * np.pi * 5.0 * d.t_s[inner]), atol=4.5e-3)
    nz = d.channels["omega_clutch_rad_s"][inner] - clean[inner]
    # white noise through the FIR: sigma sqrt(sum h^2) (0.27 sigma for 81 taps, cutoff 50 Hz; the
    # ideal brick-wall filter would give sigma / sqrt(10) = 0.32 sigma)
    from clutch_analysis.measured import _fir
    gain = np.sqrt(np.sum(_fir(0.05, 40) ** 2))
    assert np.std(nz) == pytest.approx(0.15 * gain, rel=0.1)
    assert d.noise_hint["omega_clutch_rad_s"] == pytest.approx(0.15 * gain, rel=0.1)
    rho1 = np.corrcoef(nz[:-1], nz[1:])[0, 1]
    assert abs(rho1) < 0.15         # about white at the decimated rate (measured 0.11: gain 0.5 at Nyquist)
    # the data's own noise estimate (MAD of second differences) sees the decimated noise
    # the estimate on the decimated samples alone reads low (filter correlation): the hint is used
    assert noise_sigma(nz, 1e-6) < np.std(nz)
    assert d.inputs_hr is not None and d.inputs_hr["t_s"].size == t.size


def test_lowpass_has_unit_dc_gain():
    x = np.full(500, 7.0)
    np.testing.assert_allclose(lowpass_fir(x, 0.05, 40), 7.0, rtol=1e-12)


def test_least_squares_shift_finds_a_known_delay_between_samples():
    dt = 0.01
    t = np.arange(0.0, 10.0, dt)
    ref = np.sin(2 * np.pi * 0.7 * t) + 0.3 * t
    x = np.interp(t - 0.034, t, ref)
    d = estimate_delay(dt, x, ref, np.ones(t.size, bool), 0.1)
    assert d == pytest.approx(0.034, abs=0.002)
    assert estimate_delay(dt, ref, x, np.ones(t.size, bool), 0.1) == pytest.approx(-0.034, abs=0.002)


@pytest.mark.parametrize("delay_s", [0.0, 0.03])
def test_partner_pair_finds_the_disc_speed_delay_of_a_generated_log(delay_s):
    data, _ = generate("launch,heavy", seed=4, channel_delay_s={"omega_clutch_rad_s": delay_s})
    lim = load_limits()
    est = partner_delays(data, dt_s=0.01, lock_slip_rad_s=lim.lock_slip_rad_s, max_lag_s=0.1)
    assert est[0].channel == "omega_clutch_rad_s"
    # tolerance 3 ms: a third of the replay period (the search resolves fractions of a sample)
    assert est[0].delay_s == pytest.approx(delay_s, abs=0.003)
    fixed, notes = correct_delays(data, est, load_input_settings().min_delay_s)
    if delay_s:
        # after the shift the pair differs by the two sensors' noise alone (sqrt(2) x 0.15 rad/s)
        assert est[0].rms_after < 1.1 * np.sqrt(2.0) * 0.15 < est[0].rms_before
        assert any("omega_clutch_rad_s: delayed by" in n for n in notes)
        assert not np.array_equal(fixed.channels["omega_clutch_rad_s"], data.channels["omega_clutch_rad_s"])
    else:
        assert fixed is data


def test_prepare_data_of_a_1khz_log_with_an_engine_speed_delay():
    data, _ = generate("launch", seed=5, sample_period_s=0.001, channel_delay_s={"omega_engine_rad_s": 0.02})
    out, info = prepare_data(data, load_plant_params())
    assert np.allclose(np.diff(out.t_s), 0.01)
    assert info["sample_period_s"] == pytest.approx(0.001)
    # the engine speed is late: the disc speed leads it (negative delay of the disc)
    assert info["delays"][0]["delay_s"] == pytest.approx(-0.02, abs=0.003)
    assert any("omega_engine_rad_s: delayed by" in n for n in info["notes"])
