"""Settings of ``clutch diagnose`` (``config/diagnose.yaml``, ``diagnose_node.ros__parameters``)."""

from __future__ import annotations

import dataclasses as _dc

from clutch_core.config import load_section, param
from clutch_analysis.candidates import CandidateBounds, CurveSettings, ReplaySettings
from clutch_analysis.measured import default_config_path

__all__ = ["SigmaFloor", "ReplayAccuracy", "SensorSigma", "DiagnoseSettings", "load_settings", "load_curve_settings"]


@_dc.dataclass(frozen=True)
class SigmaFloor:
    omega_rad_s: float = param("rad/s", "noise floor of speed channels", 0.0, lo_open=True)
    torque_nm: float = param("N m", "noise floor of torque channels", 0.0, lo_open=True)
    speed_m_s: float = param("m/s", "noise floor of the vehicle speed", 0.0, lo_open=True)
    temp_k: float = param("K", "noise floor of thermocouples", 0.0, lo_open=True)


@_dc.dataclass(frozen=True)
class ReplayAccuracy:
    """RMS error of the replay twin itself on noise-free nominal data (``bench/bench_diagnose.py
    --accuracy``): the verdict compares a channel's replay RMSE with the combined budget
    ``sqrt(sigma_noise^2 + accuracy^2)``, so the twin's own discretisation error is not
    reported as a discrepancy when the sensor noise is small."""

    omega_rad_s: float = param("rad/s", "replay accuracy of speed channels", 0.0)
    torque_nm: float = param("N m", "replay accuracy of torque channels", 0.0)
    speed_m_s: float = param("m/s", "replay accuracy of the vehicle speed", 0.0)
    temp_k: float = param("K", "replay accuracy of thermocouples", 0.0)


@_dc.dataclass(frozen=True)
class SensorSigma:
    torque_nm: float = param("N m", "bench torque sensor noise (separating measurement)", 0.0, lo_open=True)
    temp_k: float = param("K", "thermocouple noise (separating measurement)", 0.0, lo_open=True)
    speed_m_s: float = param("m/s", "vehicle speed noise (separating measurement)", 0.0, lo_open=True)


@_dc.dataclass(frozen=True)
class DiagnoseSettings:
    noise_ratio_threshold: float = param("-", "replay RMSE / sensor noise above which a channel disagrees", 1.0)
    min_score: float = param("-", "smallest held-out share of the excess error a cause must explain", 0.0, 1.0)
    min_delta_bic: float = param("-", "smallest BIC improvement of a cause", 0.0)
    min_extra_score: float = param("-", "smallest further share a second cause must explain", 0.0, 1.0)
    min_significance: float = param("-", "a further cause's parameter must differ from nominal by this many "
                                    "sigmas", 0.0)
    tie_rel: float = param("-", "two causes tie when their held-out mean square errors (noise included) differ "
                           "by less than this fraction", 0.0, 10.0)
    tie_t: float = param("-", "... or when the Diebold-Mariano |t| of their per-engagement held-out losses is "
                         "below this", 0.0)
    confusion_corr: float = param("-", "correlation of fitted corrections above which tied causes are confused",
                                  0.0, 1.0)
    separation_ratio: float = param("-", "RMS prediction difference in sensor sigmas that separates two causes",
                                    0.0, lo_open=True)
    max_causes: int = param("-", "most causes in the extended model", 1, 4)
    complete_score: float = param("-", "no further cause is sought when the first explains this share", 0.0, 1.0)
    max_pool: int = param("-", "further-cause trials per round (the remaining candidates that best explain "
                          "the current residual)", 1, 20)
    joint_design_points: int = param("-", "space-filling sample of the joint box evaluated with the two plain "
                                     "starts of a joint fit, the best row starts it (0 = the plain starts alone)",
                                     0, 4096)
    max_nfev: int = param("-", "model calls (batches) per fit", 2, 200)
    xtol: float = param("-", "least-squares step tolerance (relative)", 1e-12, 0.1)
    stop_sigma: float = param("-", "a fit stops when the Gauss-Newton model puts the optimum within this many "
                              "standard errors", 1e-6, 1.0)
    loeo_steps: int = param("-", "Gauss-Newton steps per left-out fold", 1, 10)
    interval_level: float = param("-", "confidence level of the reported intervals (profile likelihood and "
                                  "engagement jackknife)", 0.5, 0.999)
    rel_step: float = param("-", "finite-difference step / parameter scale", 1e-6, 0.5)
    lb_lags: int = param("-", "Ljung-Box lags", 1, 200)
    temp_bins_c: tuple[float, ...] = param("degC", "facing-temperature range edges of the residual table",
                                           -50.0, 600.0)
    sigma_floor: SigmaFloor
    replay_accuracy: ReplayAccuracy
    sensor_sigma: SensorSigma


def load_settings(path=None):
    """(DiagnoseSettings, ReplaySettings, CandidateBounds) from config/diagnose.yaml."""
    p = path or default_config_path()
    return (load_section(p, "diagnose_node", DiagnoseSettings, key="diagnosis"),
            load_section(p, "diagnose_node", ReplaySettings, key="replay"),
            load_section(p, "diagnose_node", CandidateBounds, key="candidates"))


def load_curve_settings(path=None) -> CurveSettings:
    """The correction-curve families (config/diagnose.yaml ``curves``)."""
    return load_section(path or default_config_path(), "diagnose_node", CurveSettings, key="curves")
