"""Candidate model extensions of ``clutch diagnose`` and the batched replay they are fitted with.

Each candidate is a physical extension (or correction) of the nominal model, expressed
through parameters that already exist in ``config/plant.yaml`` (hooks, nominal 0) or
``config/thermal.yaml``; fitting a candidate means fitting those parameters, all others
held at their nominal values.  Names (documented in ``docs/diagnose.md``):

==========================  =================================================  ============================
name                        physics                                            fitted parameters
==========================  =================================================  ============================
``friction_fade``           f(theta) falls faster above ~250 degC (phenolic     ``friction.fade_per_k``
                            resin decomposition, paper sec. 2.1, Fig. 2)
``cushion_softening``       clamp load lost per K of cushion temperature        ``cushion.softening_per_k``
                            (paper sec. 2.2, Fig. 4)
``touch_point_drift``       kiss point offset (wear) and drift with cushion     ``clutch.touch_offset_m``,
                            temperature (thermal expansion)                     ``clutch.touch_drift_m_per_k``
``convection``              convection coefficient h differs from the 20        ``thermal.convection_w_m2k``
                            W/(m^2 K) of sec. 4
``heat_partition``          heat partition differs from Charron's eq. (5)       ``thermal.interface.partition_scale``
                            (imperfect thermal contact)
``slip_speed_friction``     eq. (2) slip-speed term differs                     ``friction.mu_delta``,
                                                                                ``friction.v_star_m_s``
``pressure_friction``       eq. (1) pressure term beta differs                  ``friction.beta``
``actuator_lag``            extra first-order lag between the measured and     ``actuator.tob_lag_s``
                            the effective throwout-bearing position
==========================  =================================================  ============================

The bounds (physically plausible ranges) and the parameter scales live in
``config/diagnose.yaml`` (``diagnose_node.ros__parameters.candidates``).

The replay evaluates the plant's own formulas on arrays (one entry per parameter set of a
batch): eq. (1)-(3) through :class:`clutch_plant.clutch_model.ClutchModelArray`, the
sub-steps through :func:`clutch_plant.plant.slip_step` / :func:`clutch_plant.plant.locked_step`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clutch_core.config import param
from clutch_plant.clutch_model import ARRAY_OVERRIDES, ClutchModelArray
from clutch_plant.plant import locked_step, road_load_force_n, slip_step
from clutch_thermal.fe import assemble_contact_pair
from clutch_thermal.params import charron_partition
from clutch_thermal.rom import m_orthonormal_basis
from clutch_plant.params import facing_radii

__all__ = [
    "Bound", "CandidateBounds", "ParamSpec", "Candidate", "CANDIDATES", "candidate_names",
    "PARAM_PATHS", "clutch_arrays", "bound_for", "spline_members", "SPLINE_FAMILIES", "CURVE_FAMILIES",
    "CURVE_QUANTITY", "correction_curve", "CurveSettings", "curve_shorts",
]


@dataclass(frozen=True)
class Bound:
    """Fit range and scale of one candidate parameter (config/diagnose.yaml)."""

    lo: float = param("SI", "lower bound of the fit")
    hi: float = param("SI", "upper bound of the fit")
    scale: float = param("SI", "typical magnitude (finite-difference step and trust-region scaling)", 0.0,
                         lo_open=True)

    def _validate(self) -> None:
        if not self.hi > self.lo:
            raise ValueError("hi: must be larger than lo")


@dataclass(frozen=True)
class CandidateBounds:
    """Fit bounds of every candidate parameter, keyed like :data:`PARAM_PATHS`."""

    fade_per_k: Bound
    softening_per_k: Bound
    touch_offset_m: Bound
    touch_drift_m_per_k: Bound
    convection_w_m2k: Bound
    partition_scale: Bound
    mu_delta: Bound
    v_star_m_s: Bound
    beta: Bound
    tob_lag_s: Bound
    fade_increment: Bound
    load_increment: Bound
    touch_increment: Bound
    te_bias_nm: Bound
    te_gain: Bound
    te_delay_s: Bound
    we_scale: Bound
    wc_scale: Bound
    tc_offset_k: Bound
    tc_lag_s: Bound


@dataclass(frozen=True)
class CurveSettings:
    """Correction-curve families (config/diagnose.yaml ``curves``): knots from ``*_lo_c`` to the
    hottest replayed temperature of the data, ``segments`` members per family."""

    segments: tuple[int, ...] = param("-", "numbers of spline segments tried per curve family (the held-out "
                                      "error picks one)", 1, 3)
    fade_lo_c: float = param("degC", "first knot of the friction correction curve (facing temperature)", -50.0,
                             600.0)
    load_lo_c: float = param("degC", "first knot of the clamp-load correction curve (cushion temperature)", -50.0,
                             600.0)
    touch_lo_c: float = param("degC", "first knot of the kiss-point correction curve (cushion temperature)", -50.0,
                              600.0)
    min_span_k: float = param("K", "a curve family needs the data to span this much above its first knot", 0.0,
                              lo_open=True)


#: curve family -> (plant hook: knots field, values field; the temperature it runs over; sign of the
#: increments: -1 monotone decreasing, 0 free sign; bound key)
CURVE_FAMILIES = {
    "fade": ("f_corr_temp_k", "f_corr_value", "facing", -1.0, "fade_increment"),
    "load": ("load_corr_temp_k", "load_corr_value", "cushion", -1.0, "load_increment"),
    "touch": ("touch_corr_temp_k", "touch_corr_m", "cushion", 0.0, "touch_increment"),
}
#: most segments of a curve member (columns fade_s<n>_<j> exist for n = 1..3)
MAX_SEGMENTS = 3


def curve_shorts(family: str, n_seg: int) -> list[str]:
    return [f"{family}_s{n_seg}_{j}" for j in range(1, n_seg + 1)]


#: short name -> (model, dotted path in the parameter dataclasses, unit)
#: models: 'plant' / 'thermal' (a field of config/plant.yaml / thermal.yaml), 'curve' (an increment
#: of a correction curve of config/plant.yaml, see CURVE_FAMILIES), 'sensor' (a correction of a
#: measured channel, no parameter file)
PARAM_PATHS = {
    "fade_per_k": ("plant", "friction.fade_per_k", "1/K"),
    "softening_per_k": ("plant", "cushion.softening_per_k", "1/K"),
    "touch_offset_m": ("plant", "clutch.touch_offset_m", "m"),
    "touch_drift_m_per_k": ("plant", "clutch.touch_drift_m_per_k", "m/K"),
    "convection_w_m2k": ("thermal", "convection_w_m2k", "W/(m^2 K)"),
    "partition_scale": ("thermal", "interface.partition_scale", "-"),
    "mu_delta": ("plant", "friction.mu_delta", "-"),
    "v_star_m_s": ("plant", "friction.v_star_m_s", "m/s"),
    "beta": ("plant", "friction.beta", "-"),
    "tob_lag_s": ("plant", "actuator.tob_lag_s", "s"),
    **{c: ("curve", {"fade": "friction.f_corr_value", "load": "cushion.load_corr_value",
                     "touch": "clutch.touch_corr_m"}[fam], {"fade": "-", "load": "-", "touch": "m"}[fam])
       for fam in CURVE_FAMILIES for n in range(1, MAX_SEGMENTS + 1) for c in curve_shorts(fam, n)},
    # sensor / estimation corrections, applied to the measured channels (nominal 0 = exact sensor):
    # engine torque used = (1 + te_gain) * measured(t + te_delay_s) + te_bias_nm
    "te_bias_nm": ("sensor", "engine_torque.bias_nm", "N m"),
    "te_gain": ("sensor", "engine_torque.gain", "-"),
    "te_delay_s": ("sensor", "engine_torque.delay_s", "s"),
    # speed sensors: measured = (1 + scale) * true
    "we_scale": ("sensor", "engine_speed.scale", "-"),
    "wc_scale": ("sensor", "clutch_speed.scale", "-"),
    # thermocouple: measured = first-order lag (tc_lag_s) of the true temperature + tc_offset_k
    "tc_offset_k": ("sensor", "thermocouple.offset_k", "K"),
    "tc_lag_s": ("sensor", "thermocouple.lag_s", "s"),
}


def bound_for(bounds: CandidateBounds, short: str) -> Bound:
    """Fit bound of a candidate parameter (curve increments share their family's bound)."""
    if PARAM_PATHS[short][0] == "curve":
        return getattr(bounds, CURVE_FAMILIES[short.split("_s")[0]][4])
    return getattr(bounds, short)


@dataclass(frozen=True)
class ParamSpec:
    name: str
    model: str       # 'plant' | 'thermal'
    path: str        # dotted field path in PlantParams / ThermalParams
    unit: str


@dataclass(frozen=True)
class Candidate:
    name: str
    title: str
    params: tuple[str, ...]       # keys of PARAM_PATHS
    uses_temperature: bool        # needs the thermal model in the loop to act
    kind: str = "physics"         # 'physics' (the model is wrong) | 'sensor' (a measured channel is)
    shape: str = "linear"         # member of the family: 'linear' (the plant hook's own law) | 'spline<n>'
    needs: str = ""               # a data channel the candidate acts on ('thermocouple': a tc_* channel)

    def specs(self) -> list[ParamSpec]:
        return [ParamSpec(p, *PARAM_PATHS[p]) for p in self.params]


CANDIDATES: tuple[Candidate, ...] = (
    Candidate("friction_fade", "friction fade above ~250 degC (resin decomposition)", ("fade_per_k",), True),
    Candidate("cushion_softening", "cushion-spring thermal softening", ("softening_per_k",), True),
    Candidate("touch_point_drift", "touch-point offset and thermal drift", ("touch_offset_m", "touch_drift_m_per_k"),
              True),
    Candidate("convection", "convection coefficient differs from nominal", ("convection_w_m2k",), True),
    Candidate("heat_partition", "heat partition differs from Charron (thermal contact)", ("partition_scale",),
              True),
    Candidate("slip_speed_friction", "slip-speed term of eq. (2) (mu_delta, v*)", ("mu_delta", "v_star_m_s"),
              False),
    Candidate("pressure_friction", "pressure term of eq. (1) (beta)", ("beta",), False),
    Candidate("actuator_lag", "extra throwout-bearing (actuator) lag", ("tob_lag_s",), False),
    # sensor and estimation faults: the model is right, a measured channel is off
    Candidate("torque_estimate", "engine-torque estimate (ECU) bias and gain", ("te_bias_nm", "te_gain"), False,
              kind="sensor"),
    Candidate("torque_delay", "delay of the engine-torque channel against the other channels", ("te_delay_s",),
              False, kind="sensor"),
    Candidate("engine_speed_scale", "engine-speed sensor scale error", ("we_scale",), False, kind="sensor"),
    Candidate("clutch_speed_scale", "clutch-speed sensor scale error", ("wc_scale",), False, kind="sensor"),
    Candidate("thermocouple", "thermocouple offset and lag", ("tc_offset_k", "tc_lag_s"), True, kind="sensor",
              needs="thermocouple"),
)

#: physical candidates whose law over temperature is also fitted as a monotone spline (family ->
#: the curve family of CURVE_FAMILIES and the parameters kept beside the curve)
SPLINE_FAMILIES = {"friction_fade": ("fade", ()), "cushion_softening": ("load", ()),
                   "touch_point_drift": ("touch", ("touch_offset_m",))}


def spline_members(segments) -> tuple[Candidate, ...]:
    """The spline members of the families of :data:`SPLINE_FAMILIES` (same name as the family,
    ``shape = 'spline<n>'``)."""
    base = {c.name: c for c in CANDIDATES}
    out = []
    for name, (fam, keep) in SPLINE_FAMILIES.items():
        c = base[name]
        for n in segments:
            out.append(Candidate(name, c.title + f" (monotone spline, {n} segments)" if CURVE_FAMILIES[fam][3]
                                 else c.title + f" (spline, {n} segments)", tuple(keep) + tuple(curve_shorts(fam, n)),
                                 True, kind="physics", shape=f"spline{n}"))
    return tuple(out)


def candidate_names(kind: str | None = None) -> list[str]:
    return [c.name for c in CANDIDATES if kind is None or c.kind == kind]


def get_path(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def replace_path(obj, dotted: str, value):
    """``dataclasses.replace`` along a dotted path of nested frozen dataclasses."""
    import dataclasses
    head, _, rest = dotted.partition(".")
    if not rest:
        cur = getattr(obj, head)
        if isinstance(cur, int) and not isinstance(cur, bool):
            value = int(round(value))
        return dataclasses.replace(obj, **{head: type(cur)(value) if isinstance(cur, float) else value})
    return dataclasses.replace(obj, **{head: replace_path(getattr(obj, head), rest, value)})


# =========================================================================== thermal

class ParametricThermal:
    """The FE contact pair of :mod:`clutch_thermal.fe`, reduced, with h and the partition free.

    In deviation from the air temperature ``theta = T - T_inf`` the FE system is
    ``M theta' + (K_c + h R) theta = q (g b_f + (1 - g) b_p)`` (``clutch_thermal.rom``
    docstring): conduction ``K_c`` and the unit-h Robin matrix ``R`` are separated by
    assembling at two values of h, the facing / plate flux vectors ``b_f, b_p`` by
    assembling at two partition factors (``g = min(1, gamma * partition_scale)``,
    Charron's gamma of eq. (5)).  A rational-Krylov basis ``V`` (``rom.shifts_rad_s``)
    built at h = lo, nominal, hi spans inputs and outputs for the whole h range; for
    each h the reduced pencil is diagonalised (``V^T M V = I``, so one symmetric
    eigenproblem ``K_r(h) phi = lambda phi``) and the modes are stepped with the FE
    model's own scheme (Crank-Nicolson with the step-mean flux, two implicit-Euler half
    steps after a reset or a flux jump larger than ``restart_jump_w_m2``), so the
    difference to :class:`clutch_thermal.fe.FullThermalModel` is the projection error
    alone (checked in ``test_diagnose_replay.py``).

    Outputs (rows): ``interface_mean_k`` (theta_cm), ``cushion_mean_k`` (theta_cs), then
    the probes ``probes_rz`` (thermocouples, (r, z) with z >= 0 in the pressure plate).
    """

    def __init__(self, thermal, radii, dt_s: float, probes_rz, h_range, shifts_rad_s=None, rel_tol=None):
        import dataclasses as dc
        from scipy.sparse.linalg import splu
        import scipy.sparse as sp

        self.params = thermal
        self.dt_s = float(dt_s)
        shifts_rad_s = thermal.rom.shifts_rad_s if shifts_rad_s is None else shifts_rad_s
        rel_tol = thermal.rom.rel_tol if rel_tol is None else rel_tol
        self.t_amb = thermal.ambient_temp_k
        self.theta0 = thermal.initial_temp_k - thermal.ambient_temp_k
        self.jump = thermal.restart_jump_w_m2
        self.gamma = charron_partition(thermal.facing.material, thermal.plate.material)
        if thermal.interface.model != "charron":
            raise ValueError("interface.model: the diagnosis needs the 'charron' interface model")
        h0 = thermal.convection_w_m2k
        s0 = 1.0
        base = dc.replace(thermal, interface=dc.replace(thermal.interface, partition_scale=s0))
        sys0 = assemble_contact_pair(base, radii)
        sys_h = assemble_contact_pair(dc.replace(base, convection_w_m2k=h0 + 1.0), radii)
        s1 = 0.5 if self.gamma < 1.0 else 0.25
        sys_g = assemble_contact_pair(dc.replace(base, interface=dc.replace(base.interface, partition_scale=s1)),
                                      radii)
        M = sys0.M
        R = (sys_h.K - sys0.K).tocsr()
        Kc = (sys0.K - h0 * R).tocsr()
        g0, g1 = min(1.0, self.gamma * s0), min(1.0, self.gamma * s1)
        dfp = (sys0.b_q - sys_g.b_q) / (g0 - g1)            # b_f - b_p
        bp = sys0.b_q - g0 * dfp
        bf = bp + dfp
        probes = np.asarray(probes_rz, float).reshape(-1, 2)
        rows = [sys0.C_out[1], sys0.C_out[4]]
        if probes.size:
            rows += list(sys0.probe_matrix(probes))
        C = np.vstack(rows)
        hs = sorted({max(h_range[0], 1e-3), max(h0, 1e-3), h_range[1]})
        cols = [np.ones(M.shape[0])]
        rhs = np.column_stack([bf, bp, C.T])
        for h in hs:
            Kh = (Kc + h * R).tocsc()
            for s in shifts_rad_s:
                cols.append(splu(sp.csc_matrix(s * M + Kh)).solve(rhs))
        V = m_orthonormal_basis(np.column_stack(cols), M, rel_tol, 10 * thermal.rom.max_order)
        self.order = V.shape[1]
        self.Kc_r = V.T @ (Kc @ V)
        self.R_r = V.T @ (R @ V)
        self.bf_r = V.T @ bf
        self.bp_r = V.T @ bp
        self.C_r = C @ V
        self.z1 = V.T @ (M @ np.ones(M.shape[0]))          # coordinates of the uniform field
        self.n_out = C.shape[0]
        self._modal: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def modal(self, h: float):
        key = float(h)
        m = self._modal.get(key)
        if m is None:
            import scipy.linalg as sla
            K = self.Kc_r + key * self.R_r
            lam, Phi = sla.eigh(0.5 * (K + K.T))
            m = (np.maximum(lam, 0.0), Phi)
            if len(self._modal) > 256:
                self._modal.clear()
            self._modal[key] = m
        return m

    def batch(self, h: np.ndarray, partition_scale: np.ndarray, initial_temp_k=None) -> "ThermalBatch":
        """Modal states of a batch; ``initial_temp_k`` (scalar or (B,)): uniform start temperature
        (default the thermal parameters' ``initial_temp_k``)."""
        return ThermalBatch(self, np.asarray(h, float), np.asarray(partition_scale, float), initial_temp_k)


class ThermalBatch:
    """Modal states of a batch of (h, partition) rows: ``eta`` (B, r)."""

    def __init__(self, pt: ParametricThermal, h: np.ndarray, scale: np.ndarray, initial_temp_k=None):
        B = h.size
        theta0 = (np.full(B, pt.theta0) if initial_temp_k is None
                  else np.broadcast_to(np.asarray(initial_temp_k, float) - pt.t_amb, (B,)))
        r = pt.order
        self.pt = pt
        lam = np.empty((B, r))
        bmix = np.empty((B, r))
        Cm = np.empty((B, pt.n_out, r))
        eta0 = np.empty((B, r))
        g = np.minimum(1.0, pt.gamma * scale)
        for u in np.unique(h):
            idx = np.flatnonzero(h == u)
            lm, Phi = pt.modal(u)
            lam[idx] = lm
            for i in idx:
                bmix[i] = Phi.T @ (g[i] * pt.bf_r + (1.0 - g[i]) * pt.bp_r)
            Cm[idx] = (pt.C_r @ Phi)[None]
            eta0[idx] = (Phi.T @ pt.z1)[None] * theta0[idx, None]
        dt = pt.dt_s
        d = 1.0 + 0.5 * dt * lam
        self.a_cn = (1.0 - 0.5 * dt * lam) / d
        self.b_cn = dt / d * bmix
        self.a_ie = 1.0 / d
        self.b_ie = 0.5 * dt / d * bmix
        self.lam = lam
        self.Cm = Cm
        self.eta = eta0
        self.q_prev = np.zeros(B)
        self.restart = np.ones(B, dtype=bool)

    def outputs(self) -> np.ndarray:
        """(B, n_out) temperatures [K]."""
        return np.einsum("bor,br->bo", self.Cm, self.eta) + self.pt.t_amb

    def step(self, q: np.ndarray) -> None:
        """One thermal step with the step-mean flux ``q`` (B,) [W/m^2] (before partition)."""
        restart = self.restart | (np.abs(q - self.q_prev) > self.pt.jump)
        qq = q[:, None]
        cn = self.a_cn * self.eta + qq * self.b_cn
        if restart.any():
            ie = self.a_ie * (self.a_ie * self.eta + qq * self.b_ie) + qq * self.b_ie
            self.eta = np.where(restart[:, None], ie, cn)
        else:
            self.eta = cn
        self.restart[:] = False
        self.q_prev = np.array(q, dtype=float)

    def coast(self, n: int, want_outputs: bool) -> np.ndarray | None:
        """``n`` steps with zero flux; returns (B, n_out, n) outputs after each step if wanted."""
        if n <= 0:
            return np.empty((self.eta.shape[0], self.pt.n_out, 0)) if want_outputs else None
        zero = np.zeros(self.eta.shape[0])
        self.step(zero)            # handles the restart of a flux jump to zero
        out = None
        if want_outputs:
            k = np.arange(n - 1)
            powers = self.a_cn[:, :, None] ** k[None, None, :]          # (B, r, n-1)
            first = self.eta
            traj = first[:, :, None] * powers                             # (B, r, n-1)
            out = np.empty((self.eta.shape[0], self.pt.n_out, n))
            out[:, :, 0] = np.einsum("bor,br->bo", self.Cm, first)
            if n > 1:
                out[:, :, 1:] = np.einsum("bor,brk->bok", self.Cm, traj * self.a_cn[:, :, None])
            out += self.pt.t_amb
        self.eta = self.eta * self.a_cn ** (n - 1)
        return out


# =========================================================================== replay

@dataclass(frozen=True)
class ReplaySettings:
    """How the replay cuts the data (config/diagnose.yaml ``replay``)."""

    window_min_pos_m: float = param("m", "a replay window needs the bearing beyond this position (clutch may "
                                    "transmit)", 0.0)
    window_pre_s: float = param("s", "replay window starts this long before the first slipping sample", 0.0)
    window_post_s: float = param("s", "replay window ends this long after lock-up", 0.0)
    slip_rad_s: float = param("rad/s", "|slip| above which a sample is slipping", 0.0, lo_open=True)
    thermo_stride: int = param("samples", "compare temperature channels every this many samples", 1)
    restart_smooth_samples: int = param("samples", "half width of the moving average of measured speeds used "
                                        "at restarts", 0)
    observer_tau_s: float = param("s", "time constant of the engine-speed output-error observer (0: pure "
                                  "open-loop replay)", 0.0)
    locked_start_accel_s: float = param("s", "a window that starts locked takes the vehicle acceleration (its "
                                        "initial shaft twist) as the mean over this long before it", 0.0,
                                        lo_open=True)
    segment_s: float = param("s", "inside a window the speeds restart from the measurement this often "
                             "(multiple shooting)", 0.0, lo_open=True)
    virtual_probe_r_m: float = param("m", "radius of the virtual pressure-plate thermocouple (separating "
                                     "measurement)", 0.0, lo_open=True)
    virtual_probe_z_m: float = param("m", "depth of the virtual thermocouple below the plate friction surface",
                                     0.0)
    thermal_shifts_rad_s: tuple[float, ...] = param("1/s", "Laplace shifts of the diagnosis's thermal basis", 0.0)
    thermal_rel_tol: float = param("-", "relative Gram eigenvalue below which basis directions are dropped", 0.0,
                                   1e-3)
    h_lo_w_m2k: float = param("W/(m^2 K)", "lowest convection coefficient the thermal basis must cover", 0.0,
                              lo_open=True)
    h_hi_w_m2k: float = param("W/(m^2 K)", "highest convection coefficient the thermal basis must cover", 0.0,
                              lo_open=True)
    pre_heat_s: float = param("s", "a log that starts mid-engagement: its facing was heated over this long "
                              "before the start (a nuisance flux is fitted)", 0.0, 30.0, lo_open=True)
    step_error_order: float = param("-", "order p of the replay's time integration assumed by the step-halving "
                                    "error estimate (Richardson: error of the coarse replay = difference / (1 - "
                                    "2^-p))", 0.5, 4.0)
    facing_temp_error_k: float = param("K", "uncertainty of the replayed facing (interface) temperature that the "
                                       "clutch torque sees (the thermal model's discretisation); its effect on the "
                                       "outputs is carried in the verdict budget", 0.0, 20.0)
    cushion_temp_error_k: float = param("K", "the same for the cushion-side temperature", 0.0, 20.0)


_THERMAL_CACHE: dict = {}


def _parametric_thermal(thermal, radii, dt_s, probes, h_range, shifts, rel_tol):
    key = (repr(thermal), radii.inner_m, radii.outer_m, dt_s, tuple(map(tuple, probes)), h_range, tuple(shifts),
           rel_tol)
    pt = _THERMAL_CACHE.get(key)
    if pt is None:
        if len(_THERMAL_CACHE) > 8:
            _THERMAL_CACHE.clear()
        pt = ParametricThermal(thermal, radii, dt_s, probes, h_range, shifts, rel_tol)
        _THERMAL_CACHE[key] = pt
    return pt


class BatchReplay:
    """Replay of measured data for a batch of parameter sets (rows of ``Theta``).

    Vectorised twin of :meth:`clutch_plant.plant.Plant.step_replay` (the same implicit
    midpoint sub-step kernels, lock-up and break-away logic, a fixed gear per sample, no
    synchronizer; the inputs at the sub-step centre, where the plant takes the end-of-step
    value, so that the replay converges at second order to the continuous trace, and its
    remaining time-step error is estimated by step halving, :meth:`step_error`) coupled to :class:`ParametricThermal` exactly as the simulator couples
    the plant and a thermal model: per control period the plant runs its sub-steps with
    the temperatures of the previous thermal step, then the thermal model takes the
    period-mean flux ``Q / n / A``.

    The mechanical states are replayed in *windows* (multiple shooting): each window
    starts from the measured speeds (local quadratic fit inside the engagement, see
    :meth:`_start_fit`) and the quasi-static drive-shaft twist shortly before the clutch
    slips under load and ends ``window_post_s`` after lock-up.  Outside the windows the clutch is open or locked:
    no friction heat, and the driveline does not depend on any clutch parameter; the
    thermal model runs through (it cools exactly).  Inputs at the sub-steps: see
    :meth:`_inputs_at_substeps` (linear between the samples at the replay rate, sub-step means of
    a faster log, a monotone cubic through a slower one).

    The engine speed is an open-loop integral of the small difference of two large
    torques, and on a hot facing (mu falling with temperature) the replay is unstable:
    a weak output-error observer ``L (omega_e,meas - omega_e)``, ``L = J_e / tau_obs``,
    is added to the engine torque.  A clutch-torque error ``dT`` then shows as a speed
    deviation ``dT / L`` (about 2.5 rad/s per N m at tau_obs = 0.5 s) instead of a
    ramp, and sensor noise enters low-passed.  Optionally the speeds also restart from a
    local quadratic fit of the measurement every ``segment_s`` (multiple shooting).
    """

    def __init__(self, data, plant, thermal, settings: ReplaySettings):
        import math
        self.data = data
        self.plant = plant
        self.thermal = thermal
        self.s = settings
        sim = plant.sim
        self.dt = sim.control_period_s
        self.nsub = sim.substeps_per_period
        self.h = self.dt / self.nsub
        if abs(thermal.dt_s - self.dt) > 1e-12:
            raise ValueError(f"thermal dt_s {thermal.dt_s:g} s must equal the plant control period {self.dt:g} s")
        t = data.t_s
        self.t_grid = np.arange(t[0], t[-1] + 0.5 * self.dt, self.dt)
        tg = self.t_grid
        n = tg.size
        self.n = n
        ch = data.channels

        def on_grid(name, default=None):
            if name in ch:
                return np.interp(tg, t, ch[name])
            return np.full(n, default, float)

        self.y_meas = on_grid("actuator_pos_m")
        self.te_meas = on_grid("engine_torque_nm")
        self.we_meas = on_grid("omega_engine_rad_s")
        self.wc_meas = on_grid("omega_clutch_rad_s")
        # restarts of the speeds use a local quadratic (Savitzky-Golay) fit of the measured speeds:
        # unbiased for curved speed traces, sensor noise reduced about 3x for 2k+1 = 21
        from scipy.signal import savgol_filter
        k = settings.restart_smooth_samples
        if 2 * k + 1 <= n and k > 1:
            self.we_s = savgol_filter(self.we_meas, 2 * k + 1, 2)
            self.wc_s = savgol_filter(self.wc_meas, 2 * k + 1, 2)
        else:
            self.we_s, self.wc_s = self.we_meas.copy(), self.wc_meas.copy()
        slip_m = np.abs(self.we_meas - self.wc_meas) > settings.slip_rad_s
        # a restart is clean where the lock state does not change within the smoothing window
        change = np.zeros(n, dtype=bool)
        change[1:] = slip_m[1:] != slip_m[:-1]
        cs = np.concatenate([[0], np.cumsum(change)])
        lo_i = np.clip(np.arange(n) - k - 1, 0, n)
        hi_i = np.clip(np.arange(n) + k + 1, 0, n)
        self.clean_restart = (cs[hi_i] - cs[lo_i]) == 0
        # runs of one engagement and one lock state: a window's start state is fitted inside its run
        # (a local quadratic across the engagement start or a lock change is biased)
        eidx0 = np.clip(np.searchsorted(t, tg, side="right") - 1, 0, t.size - 1)
        eng_g = data.engagement[eidx0]
        brk = np.zeros(n, dtype=bool)
        brk[1:] = change[1:] | (eng_g[1:] != eng_g[:-1])
        self._run_id = np.cumsum(brk)
        if "gear" in ch:
            idx = np.clip(np.searchsorted(t, tg, side="right") - 1, 0, t.size - 1)
            gear = ch["gear"][idx].astype(int)
        else:
            gear = np.ones(n, dtype=int)
        gear = np.clip(gear, 0, plant.n_gears)
        self.ratio = np.array([plant.gear_ratio(int(g)) for g in range(plant.n_gears + 1)])[gear]
        self.grade = on_grid("road_grade_rad", 0.0)
        self.mass = on_grid("vehicle_mass_kg", plant.vehicle.mass_kg)
        self.v_meas = on_grid("vehicle_speed_m_s", math.nan) if "vehicle_speed_m_s" in ch else None
        eidx = np.clip(np.searchsorted(t, tg, side="right") - 1, 0, t.size - 1)
        self.engagement = data.engagement[eidx]
        self.windows = self._windows()
        self.in_window = np.zeros(n, dtype=bool)
        for a, b in self.windows:
            self.in_window[a:b] = True
        radii = _facing_radii(plant)
        self.tc_names = sorted(data.thermocouples)
        probes = [data.thermocouples[k] for k in self.tc_names]
        probes.append((settings.virtual_probe_r_m, settings.virtual_probe_z_m))
        self.pt = _parametric_thermal(thermal, radii, self.dt, probes, (settings.h_lo_w_m2k, settings.h_hi_w_m2k),
                                      settings.thermal_shifts_rad_s, settings.thermal_rel_tol)
        self.thermo_idx = np.arange(0, n, settings.thermo_stride)
        self.area = plant.clutch.area_m2
        self.n_pairs = plant.clutch.n_pairs
        self._veh_cache: dict = {}
        self.names = list(PARAM_PATHS)
        self.theta0 = np.array([self.nominal(p) for p in self.names])
        self.initial_temp_k = float(thermal.initial_temp_k)
        self._sub_cache: dict = {}
        self.pre_heat_w_m2 = 0.0
        self.log_period_s = float(np.median(np.diff(t))) if t.size > 1 else self.dt
        # grid samples that fall on a logged sample (all of them unless the log is slower than
        # the replay): only these are compared (an interpolated measurement is not a measurement)
        near = np.abs(tg - t[np.clip(np.searchsorted(t, tg), 0, t.size - 1)])
        near = np.minimum(near, np.abs(tg - t[np.clip(np.searchsorted(t, tg) - 1, 0, t.size - 1)]))
        self.on_sample = near <= 0.01 * self.dt
        self.curve_knots: dict[str, np.ndarray] = {}      # family -> union knots [K]
        self._curve_maps: dict[str, tuple[list[int], np.ndarray]] = {}
        self.curve_member_knots: dict[str, np.ndarray] = {}  # curve_shorts(fam, n)[0] prefix -> knots [K]

    # ------------------------------------------------------------------ correction curves
    def set_curve_range(self, family: str, lo_k: float, hi_k: float, segments) -> None:
        """Knots of the curve members of ``family``: ``n`` equal segments from ``lo_k`` to ``hi_k``
        for every ``n`` of ``segments``; the plant hook gets the union of the members' knots (a
        piecewise-linear curve on a member's knots is exactly a piecewise-linear curve on the union)."""
        knots = {n: np.linspace(lo_k, hi_k, n + 1) for n in segments}
        union = np.unique(np.concatenate(list(knots.values())).round(9))
        sign = CURVE_FAMILIES[family][3]
        cols, rows = [], []
        for n, kn in knots.items():
            self.curve_member_knots[f"{family}_s{n}"] = kn
            # member values at its knots: [0, s c1, s (c1 + c2), ...] (s = sign, or +1 if free)
            L = np.zeros((n, n + 1))
            for j in range(n):
                L[j, j + 1:] = sign if sign != 0.0 else 1.0
            # interpolation of the member's knot values onto the union knots
            W = np.array([np.interp(union, kn, e) for e in np.eye(n + 1)])     # (n + 1, K)
            M = L @ W
            for j, short in enumerate(curve_shorts(family, n)):
                cols.append(self.names.index(short))
                rows.append(M[j])
        self.curve_knots[family] = union
        self._curve_maps[family] = (cols, np.array(rows))

    def curve_values(self, family: str, Theta: np.ndarray) -> np.ndarray:
        """(B, K) correction values at the union knots of ``family`` for the rows of ``Theta``."""
        cols, M = self._curve_maps[family]
        return np.atleast_2d(Theta)[:, cols] @ M

    def member_curve(self, short_prefix: str, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Knots and values of one member (``'fade_s3'``) at its increments ``x``."""
        fam = short_prefix.split("_s")[0]
        kn = self.curve_member_knots[short_prefix]
        sign = CURVE_FAMILIES[fam][3] or 1.0
        return kn, np.concatenate([[0.0], sign * np.cumsum(x)])

    def _vehicle(self, mass_kg: float):
        """The plant's vehicle parameters at the measured test mass (cached)."""
        import dataclasses
        key = float(mass_kg)
        veh = self._veh_cache.get(key)
        if veh is None:
            veh = dataclasses.replace(self.plant.vehicle, mass_kg=key)
            self._veh_cache[key] = veh
        return veh

    def nominal(self, short: str) -> float:
        model, path, _ = PARAM_PATHS[short]
        if model in ("curve", "sensor"):
            return 0.0          # no further correction / an exact sensor
        return float(get_path(self.plant if model == "plant" else self.thermal, path))

    # ------------------------------------------------------------------ windows
    def _windows(self) -> list[tuple[int, int]]:
        s = self.s
        slip = np.abs(self.we_meas - self.wc_meas) > s.slip_rad_s
        active = slip & (self.y_meas >= s.window_min_pos_m)
        pre = int(round(s.window_pre_s / self.dt))
        post = int(round(s.window_post_s / self.dt))
        out: list[tuple[int, int]] = []
        eng = self.engagement
        for e in np.unique(eng):
            idx = np.flatnonzero(eng == e)
            lo, hi = idx[0], idx[-1] + 1
            act = np.flatnonzero(active[lo:hi]) + lo
            if act.size == 0:
                continue
            # split into runs of activity, dilate, merge
            runs = np.split(act, np.flatnonzero(np.diff(act) > 1) + 1)
            for r in runs:
                a = max(lo, r[0] - pre)
                b = r[-1] + 1
                # extend past lock-up while the clutch stays closed (an open clutch no longer
                # governs the disc: brakes may act)
                while b < min(hi, r[-1] + 1 + post) and self.y_meas[b] >= s.window_min_pos_m:
                    b += 1
                if out and a <= out[-1][1] and eng[out[-1][0]] == e:
                    out[-1] = (out[-1][0], max(out[-1][1], b))
                else:
                    out.append((a, b))
        return out

    def _start_fit(self, x: np.ndarray, j: int) -> tuple[float, float]:
        """Value and slope [1/s] at grid sample ``j`` of a local quadratic fit of ``x``.

        Samples within ``restart_smooth_samples`` of ``j`` and in the same run (engagement and
        lock state) as ``j``: like the Savitzky-Golay fit of the restarts, but never across an
        engagement start or a lock change (where the measured trace has a kink).
        """
        k = self.s.restart_smooth_samples
        run = self._run_id
        lo = j
        while lo > 0 and j - lo < k and run[lo - 1] == run[j]:
            lo -= 1
        hi = j + 1
        while hi < self.n and hi - 1 - j < k and run[hi] == run[j]:
            hi += 1
        if hi - lo < 3:
            slope = (x[j] - x[lo]) / ((j - lo) * self.dt) if j > lo else 0.0
            return float(x[j]), float(slope)
        tt = (np.arange(lo, hi) - j) * self.dt
        c = np.polyfit(tt, x[lo:hi], 2)
        return float(c[2]), float(c[1])

    @property
    def starts_mid_engagement(self) -> bool:
        """The log starts with the clutch slipping under load (bearing beyond the window
        position): the temperature field at the start is not uniform and not known."""
        return bool(self.n and abs(self.we_meas[0] - self.wc_meas[0]) > self.s.slip_rad_s
                    and self.y_meas[0] >= self.s.window_min_pos_m)

    def _compared(self, a: int) -> bool:
        a0 = max(a - 1, 0)
        if a == 0 and self.starts_mid_engagement:
            # the log starts mid-engagement: the replay starts from the measured speeds, bearing
            # position and lock state, but the facing is hotter than any uniform start field (a
            # null log cut 1.3 s into a heavy launch: facing 421 K, plate thermocouple 389 K), so
            # this window's speeds are simulated for their heat only, not compared
            return False
        return not abs(self.we_meas[a0] - self.wc_meas[a0]) < self.s.slip_rad_s

    def compared_mask(self) -> np.ndarray:
        """Grid samples whose mechanical channels are compared (bool, (n,)): inside a window that
        starts slipping or open, on a logged sample."""
        m = np.zeros(self.n, dtype=bool)
        for a, b in self.windows:
            if self._compared(a):
                m[a:b] = True
        return m & self.on_sample

    # ------------------------------------------------------------------ run
    def run(self, Theta: np.ndarray, want_virtual: bool = False, nsub: int | None = None,
            initial_temp_k=None, pre_heat_w_m2=None, temp_offset_k=(0.0, 0.0),
            input_chord: bool = False) -> dict[str, np.ndarray]:
        """Simulated channels for every row of ``Theta`` (B, P) (columns ``self.names``).

        ``nsub``: sub-steps per replay period (default the plant's ``sim.substeps_per_period``);
        :meth:`step_error` replays at twice as many to estimate the time-step error.
        ``initial_temp_k`` (scalar or (B,)): uniform clutch temperature at the log start (default
        ``self.initial_temp_k``: the thermal parameters' value, or the fitted one of a warm log);
        ``pre_heat_w_m2`` (scalar or (B,)): flux per contact pair over ``replay.pre_heat_s`` before the
        log start (default ``self.pre_heat_w_m2``, 0 unless fitted for a log that starts mid-engagement).
        ``temp_offset_k`` (facing, cushion), each scalar or (B,): added to the temperatures the clutch
        torque sees (:meth:`thermal_error`); ``input_chord``: a slow log's inputs as chords between
        its samples instead of the monotone cubic (:meth:`input_error`).

        Returns arrays (B, n_grid) for ``omega_engine_rad_s``, ``omega_clutch_rad_s``,
        ``clutch_torque_nm``, ``vehicle_speed_m_s`` (NaN outside the windows), the
        facing and cushion temperatures and every thermocouple (all samples; between
        thermo-stride samples NaN unless ``want_virtual``), and ``tc_virtual_k``.
        """
        Theta = np.atleast_2d(np.asarray(Theta, float))
        B = Theta.shape[0]
        col = {name: Theta[:, i] for i, name in enumerate(self.names)}
        curves = {}
        for fam, (kf, vf, _, _, _) in CURVE_FAMILIES.items():
            if fam in self.curve_knots:
                v = self.curve_values(fam, Theta)
                if np.any(v != 0.0):
                    curves[kf] = self.curve_knots[fam]
                    curves[vf] = v
        cl = clutch_arrays(self.plant, col, curves)
        t0 = self.initial_temp_k if initial_temp_k is None else initial_temp_k
        tb = self.pt.batch(col["convection_w_m2k"], col["partition_scale"], t0)
        pre = self.pre_heat_w_m2 if pre_heat_w_m2 is None else pre_heat_w_m2
        if np.any(np.asarray(pre) > 0.0):
            # a log that starts mid-engagement: the facing was heated before the log began,
            # modelled as a constant flux over the pre_heat_s before the start (a nuisance)
            q = np.broadcast_to(np.asarray(pre, float), (B,)).copy()
            for _ in range(int(round(self.s.pre_heat_s / self.dt))):
                tb.step(q)
        tau = col["tob_lag_s"]
        nsub = int(nsub or self.nsub)
        a_lag = np.where(tau > 0.0, 1.0 - np.exp(-(self.dt / nsub) / np.maximum(tau, 1e-12)), 1.0)
        self._sensor = self._sensor_inputs(col, B)
        n = self.n
        nan = np.full((B, n), np.nan)
        out = {k: nan.copy() for k in ("omega_engine_rad_s", "omega_clutch_rad_s", "clutch_torque_nm",
                                       "vehicle_speed_m_s", "heat_flux_w_m2")}
        therm = np.full((B, self.pt.n_out, n), np.nan)
        t_next = 0
        for (a, b) in self.windows:
            want = want_virtual or bool(self.tc_names)
            if a > t_next:
                seg = tb.coast(a - t_next, want)
                if want:
                    therm[:, :, t_next:a] = seg
            self._window(a, b, B, cl, tb, a_lag, out, therm, nsub, temp_offset_k, input_chord)
            if not self._compared(a):
                # a window that starts locked (clutch opening under load) starts from an estimated
                # shaft twist: its heat is kept, its speeds are not compared
                for kname in ("omega_engine_rad_s", "omega_clutch_rad_s", "clutch_torque_nm",
                              "vehicle_speed_m_s"):
                    out[kname][:, a:b] = np.nan
            t_next = b
        if n > t_next:
            seg = tb.coast(n - t_next, want_virtual or bool(self.tc_names))
            if seg is not None:
                therm[:, :, t_next:n] = seg
        out["facing_temp_k"] = therm[:, 0]
        out["cushion_temp_k"] = therm[:, 1]
        for i, name in enumerate(self.tc_names):
            out[name] = therm[:, 2 + i]
        out["tc_virtual_k"] = therm[:, -1]
        self._sensor_outputs(col, out)
        return out

    def _inputs_at_substeps(self, nsub: int, chord: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Bearing position and engine torque of each sub-step, (n, nsub) each (cached).

        Period ``j`` runs from grid sample ``j - 1`` to ``j``; its sub-step ``s`` is centred at
        ``f = (s + 1/2) / nsub`` of it.  On the grid samples (logs at the replay rate or slower)
        the inputs are linear over a period: the value at the centre.  A decimated log keeps its
        inputs at the rate it came (``data.inputs_hr``): the sub-step takes their mean over the
        sub-step.  A 1 kHz driver moves the inputs inside a 10 ms period, and the chord between
        two 100 Hz samples missed it by 0.43 rad/s RMS disc speed on noise-free null data."""
        m = self._sub_cache.get((nsub, chord))
        if m is None:
            tg = self.t_grid
            jp = np.maximum(np.arange(self.n) - 1, 0)
            f = (np.arange(nsub) + 0.5) / nsub
            times = tg[jp][:, None] + (tg - tg[jp])[:, None] * f[None, :]
            hr = getattr(self.data, "inputs_hr", None)
            if hr:
                # the mean of the piecewise-linear log over each sub-step (the midpoint rule's
                # input; for a linear input the centre value): difference of its running integral
                t_in = hr["t_s"]
                edges = tg[jp][:, None] + (tg - tg[jp])[:, None] * (np.arange(nsub + 1) / nsub)[None, :]
                width = np.maximum(np.diff(edges, axis=1), 1e-15)
                m = []
                for name in ("actuator_pos_m", "engine_torque_nm"):
                    x = hr[name]
                    F = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t_in))])
                    Fe = np.interp(edges, t_in, F)
                    mean = np.diff(Fe, axis=1) / width
                    m.append(np.where(np.diff(edges, axis=1) > 0.0, mean, np.interp(times, t_in, x)))
                m = tuple(m)
            elif self.log_period_s > 1.01 * self.dt and not chord:
                # a log slower than the replay (50 Hz): the inputs move inside a sample interval;
                # the chord between two 20 ms samples missed them by 0.69 rad/s RMS disc speed on
                # null data, a monotone cubic (PCHIP, no overshoot at the kinks of a ramp) does not
                from scipy.interpolate import PchipInterpolator
                t_d = self.data.t_s
                m = tuple(PchipInterpolator(t_d, self.data.channels[name], extrapolate=False)(times)
                          for name in ("actuator_pos_m", "engine_torque_nm"))
                m = tuple(np.where(np.isfinite(x), x, np.interp(times, tg, g))
                          for x, g in zip(m, (self.y_meas, self.te_meas)))
            else:
                m = (np.interp(times, tg, self.y_meas), np.interp(times, tg, self.te_meas))
            self._sub_cache[(nsub, chord)] = m
        return m

    def step_error(self, theta: np.ndarray, sim_h: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Estimated time-step error of the replay of parameter row ``theta`` (P,), per channel (n,).

        Step halving: the replay at ``nsub`` and at ``2 nsub`` sub-steps per period; for a
        scheme of order p the error of the coarse replay is ``(y_h - y_h/2) / (1 - 2^-p)``
        (Richardson), with ``p = replay.step_error_order`` (config/diagnose.yaml; 1 is the
        conservative choice, the measured order of the centred-input replay is ~1.6).
        ``sim_h``: the replay at ``nsub`` if already run (rows: ``theta`` first).
        """
        theta = np.asarray(theta, float)[None]
        fine = self.run(theta, nsub=2 * self.nsub)
        coarse = sim_h if sim_h is not None else self.run(theta)
        k = 1.0 / (1.0 - 2.0 ** (-self.s.step_error_order))
        return {c: k * (coarse[c][0] - fine[c][0]) for c in fine if c in coarse}

    def thermal_error(self, theta: np.ndarray, sim: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Effect on the outputs of an error in the temperatures the clutch torque sees, for
        parameter row ``theta`` (P,), per channel (n,): the facing temperature raised by
        ``replay.facing_temp_error_k`` and, separately, the cushion side by
        ``replay.cushion_temp_error_k`` (one batch of two rows), the two changes in quadrature.

        The replay's thermal model (FE + Krylov basis) is converged to a fraction of a kelvin
        (docs/thermal.md), and an independent discretisation of the same section agrees to that
        order; above 250 degC the friction falls by 0.002 per K (paper Figure 2), the weak output
        observer turns a clutch-torque error of 0.1 N m into ~0.25 rad/s of engine speed, and the
        disc speed integrates it over the slip: a sub-kelvin temperature difference shows in the
        speeds at the noise level.  ``sim``: the replay of ``theta`` if already run.
        """
        theta = np.asarray(theta, float)[None]
        base = sim if sim is not None else self.run(theta)
        hot = self.run(np.repeat(theta, 2, axis=0),
                       temp_offset_k=(np.array([self.s.facing_temp_error_k, 0.0]),
                                      np.array([0.0, self.s.cushion_temp_error_k])))
        return {c: np.hypot(hot[c][0] - base[c][0], hot[c][1] - base[c][0]) for c in hot if c in base}

    def input_error(self, theta: np.ndarray, sim: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray] | None:
        """Effect on the outputs of where the inputs run between the samples of a log slower than
        the replay (50 Hz for a 100 Hz replay; None for any other log), for parameter row
        ``theta`` (P,), per channel (n,).

        The bearing and the engine torque move inside a 20 ms sample interval (the bite of an
        engagement falls between two samples); the replay takes a monotone cubic through the
        samples (:meth:`_inputs_at_substeps`), and the change of the outputs when it takes the
        chords instead stands for what the data cannot tell: a null 50 Hz log replayed at 3 x
        the disc-speed budget without it (single-sample spikes at every engagement onset).
        ``sim``: the replay of ``theta`` if already run.
        """
        if not self.log_period_s > 1.01 * self.dt:
            return None
        theta = np.asarray(theta, float)[None]
        base = sim if sim is not None else self.run(theta)
        alt = self.run(theta, input_chord=True)
        return {c: alt[c][0] - base[c][0] for c in alt if c in base}

    # ------------------------------------------------------------------ sensor corrections
    def _sensor_inputs(self, col, B) -> dict:
        """Measured inputs as the replay uses them under the sensor candidates of the batch rows:
        engine torque ``(1 + gain) te_meas(t + delay) + bias`` ((B, n) when any row corrects it),
        speed-sensor scales ``1 / (1 + scale)`` (B,) that turn a measured speed into the true one."""
        g, b_, d = col["te_gain"], col["te_bias_nm"], col["te_delay_s"]
        te = self.te_meas
        if np.any(g != 0.0) or np.any(b_ != 0.0) or np.any(d != 0.0):
            te = np.empty((B, self.n))
            for u in np.unique(d):
                rows = d == u
                te[rows] = np.interp(self.t_grid + u, self.t_grid, self.te_meas)[None]
            te = (1.0 + g)[:, None] * te + b_[:, None]
        return {"te": te, "ke": 1.0 / (1.0 + col["we_scale"]), "kc": 1.0 / (1.0 + col["wc_scale"])}

    def _sensor_outputs(self, col, out) -> None:
        """The simulated true channels as their (faulty) sensors would show them."""
        from scipy.signal import lfilter
        for key, sc in (("omega_engine_rad_s", col["we_scale"]), ("omega_clutch_rad_s", col["wc_scale"])):
            if np.any(sc != 0.0):
                out[key] = out[key] * (1.0 + sc)[:, None]
        lag, off = col["tc_lag_s"], col["tc_offset_k"]
        if not self.tc_names or (not np.any(lag > 0.0) and not np.any(off != 0.0)):
            return
        for name in self.tc_names:
            x = out[name]
            y = x.copy()
            for u in np.unique(lag[lag > 0.0]):
                rows = np.flatnonzero(lag == u)
                a = 1.0 - np.exp(-self.dt / u)
                # first-order lag from the true start value: y[k] = y[k-1] + a (x[k] - y[k-1])
                x0 = x[rows, :1]
                y[rows] = lfilter([a], [1.0, a - 1.0], x[rows] - x0, axis=1) + x0
            out[name] = y + off[:, None]

    def _window(self, a, b, B, cl, tb, a_lag, out, therm, nsub, temp_offset_k, input_chord):
        p = self.plant
        dt_f, dt_cs = temp_offset_k         # (facing, cushion) offsets the torque sees (thermal_error)
        e, d, v = p.engine, p.driveline, p.vehicle
        je = e.inertia_kg_m2
        j1 = d.disc_inertia_kg_m2 + d.gearbox_input_inertia_kg_m2
        r = v.tyre_radius_m
        k, c = d.shaft_stiffness_nm_rad, d.shaft_damping_nm_s_rad
        hs = self.dt / nsub
        qscale = 1.0 / (self.dt * self.n_pairs * self.area)
        # initial state: the measurement at the sample before the first replayed period
        a0 = max(a - 1, 0)
        i0 = self.ratio[a0]
        we_a, _ = self._start_fit(self.we_meas, a0)
        wc_a, acc_c = self._start_fit(self.wc_meas, a0)
        sens = self._sensor
        te_src, ke, kc = sens["te"], sens["ke"], sens["kc"]
        we = we_a * ke          # a scaled speed sensor: the replay starts from the true speed
        wc = wc_a * kc
        # wheels from the disc through the gear: consistent with wc (the twist rate of a
        # quasi-static twist is negligible)
        ww = wc / i0 if i0 > 0 else np.zeros(B)
        theta = np.zeros(B)
        y = np.full(B, self.y_meas[a0])
        locked = np.full(B, abs(self.we_meas[a0] - self.wc_meas[a0]) < self.s.slip_rad_s)
        if not locked.any() and i0 > 0.0:
            # slipping (or open) start: the drive shafts carry the torque that accelerates the disc
            # side (disc + gearbox input) against the clutch torque, j1 dwc/dt = T_fc - T_s / i:
            # quasi-static twist from the measured disc acceleration (the disc mode, ~9 Hz open,
            # is damped at zeta ~0.7 and has decayed).  A vehicle rolling back on a grade with the
            # clutch open (disc at -40 rad/s^2) twists the shafts by ~1e-3 rad; an untwisted
            # start rang at 0.36 rad/s on the disc speed.
            temps0 = tb.outputs()
            cap0, _, _ = cl.fast(y, cl.prep(temps0[:, 1] + dt_cs, temps0[:, 0] + dt_f),
                                 np.abs(we - wc))
            tf0 = np.where(we - wc > 0.0, 1.0, -1.0) * cap0
            theta = i0 * (tf0 - j1 * acc_c * kc) / k
        if locked.any() and i0 > 0.0:
            # locked start: the drive shafts carry the torque that accelerates the vehicle and
            # overcomes the road load; quasi-static twist from the measured acceleration
            # (mean over the preceding locked_start_accel_s)
            m = max(a0 - int(round(self.s.locked_start_accel_s / self.dt)), 0)
            acc = (self.we_meas[a0] - self.we_meas[m]) / max((a0 - m) * self.dt, self.dt)
            ts = i0 * (te_src[..., a0] - (je + j1) * acc * ke)
            theta = np.broadcast_to(ts / k, (B,)).copy()
            wc = we.copy()
        y_sub, te_sub = self._inputs_at_substeps(nsub, input_chord)
        seg = max(1, int(round(self.s.segment_s / self.dt)))
        l_obs = je / self.s.observer_tau_s if self.s.observer_tau_s > 0 else 0.0
        no_lag = bool(np.all(a_lag == 1.0))
        for jidx in range(a, b):
            if jidx > a and (jidx - a) % seg == 0 and self.clean_restart[jidx - 1]:
                # multiple shooting: restart the two speeds (open-loop integrators of small torque
                # differences) from the measurement; the driveline states carry on
                jm = jidx - 1
                lk = abs(self.we_meas[jm] - self.wc_meas[jm]) < self.s.slip_rad_s
                if lk:
                    locked = np.full(B, True)
                    we = self.we_s[jm] * ke
                    wc = we.copy()
                else:
                    # slipping: only the engine speed (the drifting integrator) restarts; the disc
                    # stays with the driveline it is tied to
                    locked = np.full(B, False)
                    we = self.we_s[jm] * ke
            temps = tb.outputs()
            prep = cl.prep(temps[:, 1] + dt_cs, temps[:, 0] + dt_f)
            i = self.ratio[jidx]
            j2 = self.mass[jidx] * r * r + v.wheel_inertia_kg_m2
            veh = self._vehicle(self.mass[jidx])
            grade = float(self.grade[jidx])
            jp = max(jidx - 1, 0)
            heat = np.zeros(B)
            tf_prev = lock_prev = None
            for sidx in range(nsub):
                if sidx > 0:
                    tf_prev, lock_prev = tf_n, locked
                # inputs at the sub-step centre: the implicit midpoint rule is second order only
                # with the inputs at the midpoint (the plant's step_replay takes the end-of-step
                # value, first order: on data integrated at a fine step the replay at 5 ms was off
                # by 0.39 / 0.82 rad/s RMS engine / disc speed, an apparent bearing lead of ~h/2
                # that the fit called actuator_lag; centred 0.010 / 0.060, docs/diagnose.md)
                f = (sidx + 0.5) / nsub
                y_m = y_sub[jidx, sidx]
                if te_src is self.te_meas:
                    te = te_sub[jidx, sidx]
                else:
                    # an engine-torque sensor candidate: its corrected estimate, at the same centre
                    te = te_src[..., jp] + (te_src[..., jidx] - te_src[..., jp]) * f
                if l_obs > 0.0:
                    # output-error observer on the engine speed (see class docstring)
                    f0 = sidx / nsub   # the measured speed at the start of the sub-step, like `we`
                    w_m = (self.we_meas[jp] + (self.we_meas[jidx] - self.we_meas[jp]) * f0) * ke
                    te = te + l_obs * (w_m - we)
                y = y_m if no_lag else y + (y_m - y) * a_lag
                s0 = we - wc
                cap, slope, cap_s = cl.fast(y, prep, np.abs(s0))
                tr = road_load_force_n(ww * r, veh, grade) * r
                we0, wc0, ww0, th0 = we, wc, ww, theta
                any_locked = bool(locked.any())
                if any_locked:
                    tf_l, w_l, ww_l, xm_l = locked_step(te, tr, i, hs, je, j1, j2, k, c, we0, ww0, th0)
                    th_l = th0 + hs * xm_l
                    ok_l = locked & (np.abs(tf_l) <= cap_s)
                    all_ok = bool(ok_l.all())
                    sgn = np.where(locked, np.where(tf_l > 0.0, 1.0, -1.0), np.where(s0 > 0.0, 1.0, -1.0))
                else:
                    all_ok = False
                    sgn = np.where(s0 > 0.0, 1.0, -1.0)
                if all_ok:
                    we, wc, ww, theta, tf_n = w_l, w_l, ww_l, th_l, tf_l
                    continue
                tf_s, we_s, wc_s, ww_s, xm_s = slip_step(te, tr, i, hs, je, j1, j2, k, c, we0, wc0, ww0, th0,
                                                         sgn * cap, slope)
                th_s = th0 + hs * xm_s
                dheat = tf_s * hs * (0.5 * (we0 + we_s) - 0.5 * (wc0 + wc_s))
                if any_locked:
                    we_n = np.where(ok_l, w_l, we_s)
                    wc_n = np.where(ok_l, w_l, wc_s)
                    ww_n = np.where(ok_l, ww_l, ww_s)
                    th_n = np.where(ok_l, th_l, th_s)
                    tf_n = np.where(ok_l, tf_l, tf_s)
                    dheat = np.where(ok_l, 0.0, dheat)
                    lock_n = ok_l.copy()
                    crossed = (~locked) & (s0 != 0.0) & ((we_s - wc_s) * sgn <= 0.0)
                else:
                    we_n, wc_n, ww_n, th_n, tf_n = we_s, wc_s, ww_s, th_s, tf_s
                    lock_n = np.zeros(B, dtype=bool)
                    crossed = (s0 != 0.0) & ((we_s - wc_s) * sgn <= 0.0)
                if crossed.any():
                    jt = je + j1
                    wm = (je * we0 + j1 * wc0) / jt
                    merge_heat = 0.5 * je * j1 / jt * s0 * s0
                    tf_m, w_m2, ww_m, xm_m = locked_step(te, tr, i, hs, je, j1, j2, k, c, wm, ww0, th0)
                    th_m = th0 + hs * xm_m
                    ok_m = np.abs(tf_m) <= cap_s
                    # failed lock: slip from the merged speeds with the needed torque's sign
                    cap0, slope0, _ = cl.fast(y, prep, np.zeros(B))
                    sg2 = np.where(tf_m > 0.0, 1.0, -1.0)
                    tf2, we2, wc2, ww2, xm2 = slip_step(te, tr, i, hs, je, j1, j2, k, c, wm, wm, ww0, th0,
                                                        sg2 * cap0, slope0)
                    th2 = th0 + hs * xm2
                    heat2 = tf2 * hs * (0.5 * (wm + we2) - 0.5 * (wm + wc2))
                    sel_l = crossed & ok_m
                    sel_s = crossed & ~ok_m
                    we_n = np.where(sel_l, w_m2, np.where(sel_s, we2, we_n))
                    wc_n = np.where(sel_l, w_m2, np.where(sel_s, wc2, wc_n))
                    ww_n = np.where(sel_l, ww_m, np.where(sel_s, ww2, ww_n))
                    th_n = np.where(sel_l, th_m, np.where(sel_s, th2, th_n))
                    tf_n = np.where(sel_l, tf_m, np.where(sel_s, tf2, tf_n))
                    dheat = np.where(crossed, merge_heat + np.where(ok_m, 0.0, heat2), dheat)
                    lock_n = lock_n | sel_l
                we, wc, ww, theta, locked = we_n, wc_n, ww_n, th_n, lock_n
                heat = heat + dheat
            q = heat * qscale
            tb.step(q)
            out["omega_engine_rad_s"][:, jidx] = we
            out["omega_clutch_rad_s"][:, jidx] = wc
            out["vehicle_speed_m_s"][:, jidx] = ww * r
            # the clutch torque of a sub-step is its midpoint value: the sample (end of the period)
            # is extrapolated half a sub-step from the last two, unless the lock state changed
            # (a 0.1 ms plant's torque read 1.2 N m RMS off the last midpoint value on heavy launches)
            if tf_prev is not None:
                tf_n = np.where(locked == lock_prev, tf_n + 0.5 * (tf_n - tf_prev), tf_n)
            out["clutch_torque_nm"][:, jidx] = tf_n
            out["heat_flux_w_m2"][:, jidx] = q
            therm[:, :, jidx] = tb.outputs()


def clutch_arrays(plant, columns: dict[str, np.ndarray], curves: dict | None = None) -> ClutchModelArray:
    """Eq. (1)-(3) for a batch: the plant's array form with the clutch-model columns of ``columns``
    (the rows of a parameter matrix keyed like :data:`PARAM_PATHS`) as per-row parameters, and the
    correction curves ``curves`` (hook field -> knots (K,) / values (B, K))."""
    ov = dict(curves or {})
    for short, v in columns.items():
        model, path, _ = PARAM_PATHS[short]
        section, _, field = path.rpartition(".")
        if model == "plant" and ARRAY_OVERRIDES.get(field) == section:
            ov[field] = v
    return ClutchModelArray(plant, ov)


def _facing_radii(plant):
    return facing_radii(plant)


#: curve family of a physical candidate's law -> (quantity, unit)
CURVE_QUANTITY = {"fade": ("correction added to f(theta) over the facing temperature", "-"),
                  "load": ("relative clamp-load change over the cushion temperature", "-"),
                  "touch": ("kiss-point shift over the cushion temperature", "m")}


def correction_curve(replay: BatchReplay, name: str, params, x, temps_k) -> np.ndarray | None:
    """The correction a fitted candidate ``name`` (parameters ``params`` at ``x``) makes to its
    mechanism's law at ``temps_k``, in the units of :data:`CURVE_QUANTITY` (None for a candidate
    without a law over temperature): the spline members their curve, the linear laws the
    difference of the plant's law at ``x`` from the nominal one."""
    if name not in SPLINE_FAMILIES:
        return None
    fam = SPLINE_FAMILIES[name][0]
    t = np.asarray(temps_k, float)
    v = dict(zip(params, np.asarray(x, float)))
    spl = [p for p in params if PARAM_PATHS[p][0] == "curve"]
    out = np.zeros_like(t)
    if spl:
        prefix = spl[0].rsplit("_", 1)[0]
        kn, vals = replay.member_curve(prefix, np.array([v[p] for p in spl]))
        out = out + np.interp(t, kn, vals)
    p = replay.plant
    if fam == "fade" and "fade_per_k" in v:
        on = p.friction.fade_onset_k
        out = out - (v["fade_per_k"] - p.friction.fade_per_k) * np.maximum(t - on, 0.0)
    if fam == "load" and "softening_per_k" in v:
        cu = p.cushion
        s0 = np.maximum(1.0 - cu.softening_per_k * (t - cu.softening_ref_temp_k), cu.softening_min)
        s1 = np.maximum(1.0 - v["softening_per_k"] * (t - cu.softening_ref_temp_k), cu.softening_min)
        out = out + s1 / s0 - 1.0
    if fam == "touch":
        cl = p.clutch
        out = out + (v.get("touch_offset_m", cl.touch_offset_m) - cl.touch_offset_m)
        if "touch_drift_m_per_k" in v:
            out = out + (v["touch_drift_m_per_k"] - cl.touch_drift_m_per_k) * (t - cl.touch_ref_temp_k)
    return out
