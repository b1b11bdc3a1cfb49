"""Independent launch simulator: measured-data test logs that share no code with the replay.

``clutch diagnose`` replays the project's plant and FE thermal model; data generated with those
same models (``clutch_analysis.generator``) test the replay against itself.  This module is a
second, independent implementation of the same *physics* (issue #13 item 7), written from the
paper: it imports numpy, scipy (sparse), PyYAML and, from the project, only ``clutch_core``
(the config folder, the error class) and ``clutch_analysis.measured`` (to hand back a
:class:`MeasuredData`); the ``.importlinter`` contract ``independent`` keeps it so.  Parameters: ``config/independent.yaml``.

Model (SI units)::

    J_e w_e' = T_e - T_c                                   engine
    J_1 w_c' = T_c - T_s / i                               disc + gearbox input, i = i_gear i_final
    J_2 w_w' = T_s - r F_road - T_brake,  J_2 = m r^2 + J_w
    phi'     = w_c / i - w_w,  T_s = k phi + c phi'        drive shafts at the wheels
    F_road   = m g (c_rr tanh(v / eps) cos a + sin a) + rho c_dA v |v| / 2,  v = r w_w
    T_e'     = (T_req - T_e) / tau_e,  T_req in [drag(w_e), max(w_e)]
    y'       = clip((y_cmd - y) / tau_y, -rate, rate)      bearing servo

Clutch, paper eq. (1)-(3): plate travel ``y / lever`` past the kiss point compresses the
cushion, ``F = F_c s(T_cs) g(u)``, ``g(u) = c1 u + c2 u^2 + c3 u^3``, ``p = F / A``;
``mu = alpha + beta p / p0 + f(T_cm) + mu_d (tanh(v_s / v*) - 1)`` (f: Figure 2 table);
``T_cap = n mu R_m F``.  Slipping: ``T_c = sign(slip) T_cap``.  Locked (one speed): ``T_c`` is
the reaction, kept while it is inside the static capacity (mu at v_s -> inf); lock-up at the
located zero crossing of the slip with the momentum-conserving merge (its kinetic-energy loss
is heat).

Heat (eq. (4)): ``Q = |T_c slip|``, uniform over the facing ring (paper section 4: uniform
pressure), ``Q / n`` per contact pair; the facing takes ``gamma`` of it, Charron's eq. (5)
``gamma = e_f / (e_f + e_p)``, ``e = sqrt(k rho c)``.  Thermal model of one pair: axisymmetric
finite volumes of the facing (back adiabatic, Figure 15) and the stepped pressure plate, ``h``
on every air-exposed face (section 4).  Outputs: contact temperature at ``R_m``
``T_cm = gamma T_f + (1 - gamma) T_p`` (surfaces extrapolated from the first cells), cushion
side ``T_cs`` (facing back at ``R_m``), the thermocouple (plate, bilinear in the cell centres).

Integrator: classical RK4 of the whole state (mechanics, servo, driver integrator, finite
volumes, heat and convection integrals) at a fixed step ``integrator.step_s``, the lock-up
located inside the step.  Driver (own design, not the project's controllers): pedal map plus
idle governor for the engine, bearing = approach + ramp + PI on the engine speed, fully closed
near lock-up; the brake holds the car at rest in the pause and is released shortly before the launch
(a car on a grade rolls back until the clutch pulls; the replay has no brake input).

Hidden effects (``effects``: shapes the candidates do not assume) and sensor faults
(``faults``) are drawn by :func:`draw_case`; every case carries its ground truth.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import yaml

from clutch_core.config import config_dir
from clutch_core.errors import ConfigError
from clutch_analysis.measured import MeasuredData

__all__ = ["IndependentConfig", "load_config", "Case", "draw_case", "simulate", "to_measured",
           "generate", "EFFECT_FAMILIES", "FAULTS", "SENSOR_FAULT_NAMES", "Trajectory"]


#: sensor fault -> the name a diagnosis should give it (the project's sensor-candidate vocabulary
#: is being written; the bench matches these by keyword, see bench/bench_diagnose.py)
SENSOR_FAULT_NAMES = {
    "torque_bias": "engine_torque_bias", "torque_gain": "engine_torque_gain",
    "speed_scale": "speed_sensor_scale", "tc_lag": "thermocouple_lag", "tc_offset": "thermocouple_offset",
    "channel_delay": "channel_delay",
}
FAULTS = tuple(SENSOR_FAULT_NAMES)
EFFECT_FAMILIES = ("fade_saturating", "fade_knee_shift", "fade_linear", "cushion_quadratic", "cushion_onset",
                   "touch_energy", "slip_exponential", "pressure_saturating", "convection_speed",
                   "convection_const", "partition_temp", "lag_second_order", "lag_dead_time")


@dataclass
class IndependentConfig:
    raw: dict
    source: str

    def __getitem__(self, key):
        return self.raw[key]


def load_config(path: str | Path | None = None) -> IndependentConfig:
    """``config/independent.yaml`` (or ``path``), section ``independent``."""
    path = Path(path or config_dir() / "independent.yaml")
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read ({exc.__class__.__name__})") from None
    if not isinstance(doc, dict) or "independent" not in doc:
        raise ConfigError(f"{path}: no 'independent' section")
    raw = doc["independent"]
    for key in ("integrator", "clutch", "engine", "actuator", "driveline", "thermal", "thermocouple", "driver",
                "designs", "sequences", "logging", "effects", "faults"):
        if key not in raw:
            raise ConfigError(f"{path}: independent.{key}: missing")
    return IndependentConfig(raw, str(path))


# --------------------------------------------------------------------------- the case

@dataclass
class Case:
    """One data set to generate and its ground truth."""

    seed: int
    sequence: list[str]
    rate_hz: float = 100.0
    noise_scale: float = 1.0
    step_s: float | None = None          # None: integrator.step_s
    effect: dict | None = None           # {"family", "maps", "size", <shape params>, "true": {...}}
    fault: dict | None = None            # {"name", "size", "channel"?}
    jitter: bool = False
    initial_temp_k: float | None = None  # None: ambient
    start_mid: bool = False
    thermocouple: bool = True

    def truth(self) -> dict:
        out = {"seed": self.seed, "rate_hz": self.rate_hz, "noise_scale": self.noise_scale,
               "step_s": self.step_s, "jitter": self.jitter, "initial_temp_k": self.initial_temp_k,
               "start_mid": self.start_mid, "thermocouple": self.thermocouple, "sequence": list(self.sequence)}
        if self.effect:
            out.update(kind="effect", mechanism=self.effect["maps"], family=self.effect["family"],
                       size=self.effect["size"], size_class=self.effect.get("size_class"),
                       true_params=self.effect.get("true", {}))
        elif self.fault:
            out.update(kind="fault", mechanism=SENSOR_FAULT_NAMES[self.fault["name"]], family=self.fault["name"],
                       size=self.fault["size"], size_class=self.fault.get("size_class"), true_params={})
        else:
            out.update(kind="null", mechanism=None, family=None, size=0.0, size_class=None, true_params={})
        return out


def _size(rng, lo_hi, size_class):
    lo, hi = lo_hi
    u = {"small": (0.0, 0.33), "medium": (0.33, 0.67), "large": (0.67, 1.0)}.get(size_class, (0.0, 1.0))
    return lo + (hi - lo) * rng.uniform(*u)


def draw_case(seed: int, kind: str = "null", family: str | None = None, *, size_class: str | None = None,
              rate_hz: float | None = None, noise_scale: float | None = None, cfg: IndependentConfig | None = None,
              **conditions) -> Case:
    """A seeded case: ``kind`` 'null', 'effect' (``family`` in :data:`EFFECT_FAMILIES`, random when None)
    or 'fault' (``family`` in :data:`FAULTS`); sizes uniform in the configured range, or in its lower /
    middle / upper third for ``size_class`` 'small' / 'medium' / 'large'.  ``conditions`` go to :class:`Case`."""
    cfg = cfg or load_config()
    rng = np.random.default_rng(seed)
    seqs = cfg["sequences"]
    seq = list(seqs[int(rng.integers(len(seqs)))])
    lg = cfg["logging"]
    rate = float(rate_hz if rate_hz is not None else lg["rates_hz"][int(rng.integers(len(lg["rates_hz"])))])
    ns = float(noise_scale if noise_scale is not None else math.exp(rng.uniform(*np.log(lg["noise_scale"]))))
    case = Case(seed=seed, sequence=seq, rate_hz=rate, noise_scale=ns, **conditions)
    if kind == "effect":
        fam = family or EFFECT_FAMILIES[int(rng.integers(len(EFFECT_FAMILIES)))]
        spec = cfg["effects"].get(fam)
        if spec is None:
            raise ConfigError(f"{cfg.source}: independent.effects.{fam}: unknown effect family")
        eff = {"family": fam, "maps": spec["maps"], "size_class": size_class,
               "size": _size(rng, spec["size"], size_class)}
        for k, v in spec.items():
            if k not in ("maps", "size"):
                eff[k] = float(rng.uniform(*v))
        # the true value of the candidate parameter, where the family is the candidate's own shape
        if fam == "fade_linear":
            eff["true"] = {"fade_per_k": eff["size"]}
        elif fam == "convection_const":
            eff["true"] = {"convection_w_m2k": eff["size"]}
        case.effect = eff
    elif kind == "fault":
        fam = family or FAULTS[int(rng.integers(len(FAULTS)))]
        spec = cfg["faults"].get(fam)
        if spec is None:
            raise ConfigError(f"{cfg.source}: independent.faults.{fam}: unknown sensor fault")
        if fam in ("tc_lag", "tc_offset"):
            case.thermocouple = True
        case.fault = {"name": fam, "size": _size(rng, spec["size"], size_class), "size_class": size_class}
    elif kind != "null":
        raise ValueError(f"kind: {kind!r} (null, effect or fault)")
    return case


# --------------------------------------------------------------------------- thermal finite volumes

def _axial_cells(length, first, growth, largest, breaks=()):
    """Cell faces on [0, length] growing from ``first``; every value of ``breaks`` is a face."""
    faces = [0.0]
    h = first
    while faces[-1] < length - 1e-12:
        nxt = faces[-1] + h
        for b in sorted(breaks):
            if faces[-1] + 1e-9 < b < nxt - 1e-9:
                nxt = b
        faces.append(min(nxt, length))
        h = min(h * growth, largest)
    return np.array(faces)


def _radial_faces(edges, size):
    out = [edges[0]]
    for a, b in zip(edges[:-1], edges[1:]):
        n = max(1, int(math.ceil((b - a) / size - 1e-9)))
        out += list(np.linspace(a, b, n + 1)[1:])
    return np.array(out)


class Thermal:
    """Finite volumes of one contact pair: ``C T' = -G T + g_conv T_amb * h/h0 + q (gamma b_f + (1-gamma) b_p)``."""

    def __init__(self, cfg: IndependentConfig):
        th, cl = cfg["thermal"], cfg["clutch"]
        ri, re = cl["r_inner_m"], cl["r_outer_m"]
        self.ri, self.re = ri, re
        self.rm = 2.0 / 3.0 * (re ** 3 - ri ** 3) / (re ** 2 - ri ** 2)
        oi, oo = th["plate_overhang_m"]
        edges = list(th["plate_zone_edges_m"])
        thick = list(th["plate_zone_thickness_m"])
        rf_pl = _radial_faces(sorted({ri - oi, ri, re, re + oo, *edges}), th["cell_radial_m"])
        rho_f, c_f, k_f = th["facing_rho_c_k"]
        rho_p, c_p, k_p = th["plate_rho_c_k"]
        self.gamma = math.sqrt(k_f * rho_f * c_f) / (math.sqrt(k_f * rho_f * c_f) + math.sqrt(k_p * rho_p * c_p))
        self.h0 = th["convection_w_m2k"]
        zf_pl = _axial_cells(max(thick), th["cell_first_m"], th["cell_growth"], th["cell_max_m"], thick)
        zf_fa = _axial_cells(th["facing_thickness_m"], th["cell_first_m"], th["cell_growth"], th["cell_max_m"])
        rf_fa = rf_pl[(rf_pl >= ri - 1e-12) & (rf_pl <= re + 1e-12)]
        cells = []  # (body, ir, iz, r0, r1, z0, z1)
        index = {}

        def zone_thick(rc):
            return thick[int(np.searchsorted(edges, rc, side="right"))]
        for ir in range(len(rf_fa) - 1):
            for iz in range(len(zf_fa) - 1):
                index[("f", ir, iz)] = len(cells)
                cells.append(("f", ir, iz, rf_fa[ir], rf_fa[ir + 1], zf_fa[iz], zf_fa[iz + 1]))
        for ir in range(len(rf_pl) - 1):
            rc = 0.5 * (rf_pl[ir] + rf_pl[ir + 1])
            t = zone_thick(rc)
            for iz in range(len(zf_pl) - 1):
                if zf_pl[iz + 1] <= t + 1e-12:
                    index[("p", ir, iz)] = len(cells)
                    cells.append(("p", ir, iz, rf_pl[ir], rf_pl[ir + 1], zf_pl[iz], zf_pl[iz + 1]))
        n = len(cells)
        self.n = n
        cap = np.zeros(n)
        rows, cols, vals = [], [], []
        gconv = np.zeros(n)
        bf = np.zeros(n)
        bp = np.zeros(n)
        mat = {"f": (rho_f * c_f, k_f), "p": (rho_p * c_p, k_p)}
        for i, (b, ir, iz, r0, r1, z0, z1) in enumerate(cells):
            rc_, k = mat[b]
            ring = math.pi * (r1 * r1 - r0 * r0)
            cap[i] = rc_ * ring * (z1 - z0)
            # radial neighbour (outwards) and axial neighbour (deeper)
            for key in ((b, ir + 1, iz), (b, ir, iz + 1)):
                j = index.get(key)
                if j is None:
                    continue
                o = cells[j]
                if key[1] != ir:
                    area, dist = 2 * math.pi * r1 * (z1 - z0), 0.5 * (o[4] - o[3]) + 0.5 * (r1 - r0)
                else:
                    area, dist = ring, 0.5 * (o[6] - o[5]) + 0.5 * (z1 - z0)
                g = k * area / dist
                rows += [i, j, i, j]
                cols += [i, j, j, i]
                vals += [g, g, -g, -g]
            # exposed faces: inner / outer radial, deep axial, and z = 0 off the friction ring (plate)
            inner_open = index.get((b, ir - 1, iz)) is None
            outer_open = index.get((b, ir + 1, iz)) is None
            deep_open = index.get((b, ir, iz + 1)) is None
            if inner_open:
                gconv[i] += 2 * math.pi * r0 * (z1 - z0)
            if outer_open:
                gconv[i] += 2 * math.pi * r1 * (z1 - z0)
            if b == "p":
                if deep_open:
                    gconv[i] += ring
                if iz == 0:
                    rc = 0.5 * (r0 + r1)
                    if ri - 1e-12 <= rc <= re + 1e-12:
                        bp[i] = ring
                    else:
                        gconv[i] += ring
            else:
                if iz == 0:
                    bf[i] = ring   # facing friction face at z = 0 (its cells run from the surface to the back)
                # facing back (deepest cell) is the adiabatic disc mid-plane: nothing
        self.G = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
        self.cap = cap
        self.gconv = gconv          # exposed area [m^2] per cell; the conductance is h * gconv
        self.bf = bf                # friction area per cell [m^2], facing
        self.bp = bp
        self.cells = cells
        self.index = index
        self.k = {"f": k_f, "p": k_p}
        self.rf_fa, self.zf_fa, self.rf_pl, self.zf_pl = rf_fa, zf_fa, rf_pl, zf_pl
        self.area = math.pi * (re * re - ri * ri)
        self._out = {}

    # --- outputs ----------------------------------------------------------------------------
    def _radial_weights(self, faces, r):
        cen = 0.5 * (faces[:-1] + faces[1:])
        j = int(np.clip(np.searchsorted(cen, r) - 1, 0, len(cen) - 2))
        w = float(np.clip((r - cen[j]) / (cen[j + 1] - cen[j]), 0.0, 1.0))
        return j, w

    def output_weights(self, r_tc: float | None, z_tc: float | None):
        """Linear maps T -> (T_f surface, T_p surface, T_cs, T_tc) at R_m, plus their flux terms."""
        n = self.n
        out = {}
        jf, wf = self._radial_weights(self.rf_fa, self.rm)
        jp, wp = self._radial_weights(self.rf_pl, self.rm)
        dz_f = self.zf_fa[1] - self.zf_fa[0]
        dz_p = self.zf_pl[1] - self.zf_pl[0]
        a = np.zeros(n)
        a[self.index[("f", jf, 0)]] += 1 - wf
        a[self.index[("f", jf + 1, 0)]] += wf
        out["f_surf"] = (a, 0.5 * dz_f / self.k["f"])     # T_s = a.T + coef * q_body
        a = np.zeros(n)
        a[self.index[("p", jp, 0)]] += 1 - wp
        a[self.index[("p", jp + 1, 0)]] += wp
        out["p_surf"] = (a, 0.5 * dz_p / self.k["p"])
        a = np.zeros(n)
        last = len(self.zf_fa) - 2
        a[self.index[("f", jf, last)]] += 1 - wf
        a[self.index[("f", jf + 1, last)]] += wf
        out["cs"] = a
        if r_tc is not None:
            j, w = self._radial_weights(self.rf_pl, r_tc)
            cen = 0.5 * (self.zf_pl[:-1] + self.zf_pl[1:])
            k = int(np.clip(np.searchsorted(cen, z_tc) - 1, 0, len(cen) - 2))
            wz = float(np.clip((z_tc - cen[k]) / (cen[k + 1] - cen[k]), 0.0, 1.0))
            a = np.zeros(n)
            for jj, ww in ((j, 1 - w), (j + 1, w)):
                for kk, vv in ((k, 1 - wz), (k + 1, wz)):
                    a[self.index[("p", jj, kk)]] += ww * vv
            out["tc"] = a
        return out


# --------------------------------------------------------------------------- the simulation

def _interp(xs, ys, x):
    """Piecewise-linear table lookup, end values held (plain floats: the inner loop's speed)."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x)
    return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1])


@dataclass
class Trajectory:
    """The fine-step truth: every step's time and channels, plus the energy integrals."""

    t: np.ndarray
    ch: dict                 # name -> array at every step
    engagement: np.ndarray
    slip_onsets: list
    energy: dict = field(default_factory=dict)
    gamma: float = 0.0


class _Sim:
    def __init__(self, cfg: IndependentConfig, case: Case):
        self.cfg = cfg
        self.case = case
        cl, en, ac, dl, dr = cfg["clutch"], cfg["engine"], cfg["actuator"], cfg["driveline"], cfg["driver"]
        self.cl, self.en, self.ac, self.dl, self.dr = cl, en, ac, dl, dr
        self.amb = cfg["integrator"]["ambient_k"]
        self.th = Thermal(cfg)
        tc = cfg["thermocouple"]
        self.w = self.th.output_weights(tc["r_m"], tc["z_m"])
        self.area = self.th.area
        self.rm = self.th.rm
        self.n = float(cl["n_pairs"])
        self.f_t = tuple(float(v) + 273.15 for v in cl["f_temp_c"])
        self.f_v = tuple(float(v) for v in cl["f_value"])
        self.curve = tuple(float(v) for v in en["curve_rad_s"])
        self.drag = tuple(float(v) for v in en["drag_torque_nm"])
        self.tmax = tuple(float(v) for v in en["max_torque_nm"])
        self.eff = case.effect or {}
        self.fam = self.eff.get("family")
        self.i_tot = dl["gear_ratios"][0] * dl["final_drive"]
        self.je = en["inertia_kg_m2"]
        self.j1 = dl["disc_inertia_kg_m2"]
        self.kiss_y = cl["lever_ratio"] * cl["touch_point_m"]
        self.closed_y = cl["lever_ratio"] * (cl["touch_point_m"] + cl["closed_deflection_m"]) + ac["closed_margin_m"]
        self.y_hist_t: list[float] = []
        self.y_hist: list[float] = []

    # --- clutch ---------------------------------------------------------------------------------
    def f_theta(self, t_cm, e_j):
        f = _interp(self.f_t, self.f_v, t_cm)
        e = self.eff
        if self.fam == "fade_saturating" and t_cm > e["knee_k"]:
            f -= e["size"] * (1.0 - math.exp(-(t_cm - e["knee_k"]) / e["width_k"]))
        elif self.fam in ("fade_knee_shift", "fade_linear"):
            knee = 523.15
            if self.fam == "fade_knee_shift":
                knee -= e["shift_k"] * (1.0 - math.exp(-e_j / e["energy_j"]))
            if t_cm > knee:
                f -= e["size"] * (t_cm - knee)
        return f

    def clamp(self, y_eff, t_cs, e_j):
        cl, e = self.cl, self.eff
        kiss = cl["touch_point_m"]
        if self.fam == "touch_energy":
            kiss += e["size"] * (1.0 - math.exp(-e_j / e["energy_j"]))
        d = y_eff / cl["lever_ratio"] - kiss
        if d <= 0.0:
            return 0.0
        u = min(d / cl["closed_deflection_m"], 1.0)
        dt = t_cs - cl["softening_ref_k"]
        s = 1.0 - cl["softening_per_k"] * dt
        if self.fam == "cushion_quadratic":
            s -= e["size"] * dt * dt
        elif self.fam == "cushion_onset" and t_cs > e["onset_k"]:
            s -= e["size"] * (t_cs - e["onset_k"])
        s = max(s, cl["softening_min"])
        c1, c2, c3 = cl["shape"]
        return cl["closed_force_n"] * s * u * (c1 + u * (c2 + u * c3))

    def mu(self, v_s, p, t_cm, e_j, static=False):
        cl, e = self.cl, self.eff
        mu = cl["alpha"] + cl["beta"] * p / cl["p0_pa"] + self.f_theta(t_cm, e_j)
        if self.fam == "pressure_saturating":
            mu += e["size"] * ((1.0 - math.exp(-p / e["p_sat_pa"])) - (1.0 - math.exp(-cl["p0_pa"] / e["p_sat_pa"])))
        if not static:
            mu += cl["mu_delta"] * (math.tanh(v_s / cl["v_star_m_s"]) - 1.0)
            if self.fam == "slip_exponential":
                mu -= e["size"] * math.exp(-v_s / e["v0_m_s"])
        return max(mu, cl["mu_floor"])

    def capacity(self, y_eff, t_cs, t_cm, slip, e_j, static=False):
        F = self.clamp(y_eff, t_cs, e_j)
        if F <= 0.0:
            return 0.0
        return self.n * self.mu(self.rm * abs(slip), F / self.area, t_cm, e_j, static) * self.rm * F

    # --- engine and road ----------------------------------------------------------------------------
    def engine_limits(self, w):
        en = self.en
        return _interp(self.curve, self.drag, w), _interp(self.curve, self.tmax, w)

    def road_torque(self, ww, m, grade):
        dl = self.dl
        v = dl["tyre_radius_m"] * ww
        f = m * dl["gravity_m_s2"] * (dl["rolling_coeff"] * math.tanh(v / dl["rolling_eps_m_s"]) * math.cos(grade)
                                      + math.sin(grade)) + 0.5 * dl["air_density_kg_m3"] * dl["drag_area_m2"] * v * abs(v)
        return dl["tyre_radius_m"] * f

    # --- effective bearing position (actuator-lag effects) -------------------------------------------
    def y_delayed(self, t, d):
        if not self.y_hist_t or t - d < self.y_hist_t[0]:
            return None
        n = int(d / self._h) + 3
        return float(np.interp(t - d, self.y_hist_t[-n:], self.y_hist[-n:]))

    def run(self) -> Trajectory:
        cfg, case, dr, dl, en, ac = self.cfg, self.case, self.dr, self.dl, self.en, self.ac
        h = case.step_s or cfg["integrator"]["step_s"]
        self._h = h
        th = self.th
        nT = th.n
        # state: we, wc, ww, phi, te, y, ye1, ye2, ie(PI), E_in, E_conv, [T]
        NS = 11
        x = np.zeros(NS + nT)
        t0_k = case.initial_temp_k if case.initial_temp_k is not None else self.amb
        x[NS:] = t0_k
        x[0] = en["idle_rad_s"]
        designs = cfg["designs"]
        fam, e = self.fam, self.eff
        wtc = self.w.get("tc")
        wf_a, wf_c = self.w["f_surf"]
        wp_a, wp_c = self.w["p_surf"]
        wcs = self.w["cs"]
        G, cap, gconv, bf, bp = th.G, th.cap, th.gconv, th.bf, th.bp
        gamma0 = th.gamma
        amb = self.amb
        r_t = dl["tyre_radius_m"]

        # C T' = -(G + h diag(a_conv)) T + h a_conv T_amb + q (g b_f + (1 - g) b_p), divided by C once
        A0 = (-(sp.diags(1.0 / cap) @ (G + th.h0 * sp.diags(gconv)))).tocsr()
        gc_c = gconv / cap
        bf_c, bp_c = bf / cap, bp / cap
        W = np.vstack([wf_a, wp_a, wcs] + ([wtc] if wtc is not None else []) + [gconv])
        gsum = float(gconv.sum())

        def temps(T, q, y=None):
            y = W @ T if y is None else y
            g = self.gamma_of(y, q)
            tf = y[0] + wf_c * g * q
            tp = y[1] + wp_c * (1.0 - g) * q
            return g * tf + (1.0 - g) * tp, y[2], g

        self.gamma_of = lambda y, q: gamma0
        if fam == "partition_temp":
            def gamma_of(y, q):
                tcm = y[0]
                sc = 1.0 + (e["size"] - 1.0) * (1.0 - math.exp(-max(tcm - amb, 0.0) / e["temp_k"]))
                return min(1.0, gamma0 * sc)
            self.gamma_of = gamma_of

        def h_of(v):
            if fam == "convection_speed":
                return th.h0 + e["size"] * abs(v)
            if fam == "convection_const":
                return e["size"]
            return th.h0

        ctx = {}
        self._ctx = ctx

        def rhs(t, x, locked):
            we, wc, ww, phi, te, y, ye1, ye2, _, E = x[:10].tolist()
            T = x[NS:]
            m, grade = ctx["mass"], ctx["grade"]
            # effective bearing position at the plate
            if fam == "lag_second_order":
                y_eff = ye1
            elif fam == "lag_dead_time":
                yd = self.y_delayed(t, e["size"])
                y_eff = y if yd is None else yd
            else:
                y_eff = y

            q_guess = ctx["q"]
            yT = W @ T
            # driver
            ycmd, treq = self.driver(t, x, locked)
            lo, hi = self.engine_limits(we)
            treq = min(max(treq, lo), hi)
            dte = (treq - te) / en["tau_s"]
            dy = min(max((ycmd - y) / ac["tau_s"], -ac["rate_max_m_s"]), ac["rate_max_m_s"])
            if fam == "lag_second_order":
                tau, z = e["size"], e["zeta"]
                wn = 1.0 / tau
                dye1, dye2 = ye2, wn * wn * (y - ye1) - 2.0 * z * wn * ye2
            else:
                dye1 = dye2 = 0.0
            i = self.i_tot
            dphi = wc / i - ww
            ts = dl["shaft_stiffness_nm_rad"] * phi + dl["shaft_damping_nm_s_rad"] * dphi
            j2 = m * r_t * r_t + dl["wheel_inertia_kg_m2"]
            tr = self.road_torque(ww, m, grade)
            if ctx["hold"]:
                dww = 0.0
            else:
                tb = ctx["brake"] * m * r_t * math.tanh(ww * r_t / 0.05)
                dww = (ts - tr - tb) / j2
            if locked:
                dw = (te - ts / i) / (self.je + self.j1)
                tc = te - self.je * dw
                dwe = dwc = dw
                slip = 0.0
                Q = 0.0
                t_cm, t_cs, _ = temps(T, 0.0, yT)
            else:
                slip = we - wc
                # the surface temperatures need the flux, the flux the friction: two passes (a contraction,
                # the facing surface moves ~1e-5 K per W/m^2 through the first half cell)
                for _ in range(2):
                    t_cm, t_cs, _ = temps(T, q_guess, yT)
                    tc = math.copysign(self.capacity(y_eff, t_cs, t_cm, slip, E), slip) if slip != 0.0 else 0.0
                    Q = abs(tc * slip)
                    q_guess = Q / self.n / self.area
                dwe = (te - tc) / self.je
                dwc = (tc - ts / i) / self.j1
            q = Q / self.n / self.area
            gq = self.gamma_of(yT, q)
            hh = h_of(r_t * ww)
            dT = A0 @ T + (q * gq) * bf_c + (q * (1.0 - gq)) * bp_c
            if hh != th.h0:
                dT -= (hh - th.h0) * gc_c * (T - amb)
            dT += (hh * amb) * gc_c
            conv = hh * (yT[-1] - gsum * amb)
            dx = np.empty_like(x)
            pi_on = self.phase == "launch" and t - self.t_phase >= self.dr["approach_s"]
            dx[:NS] = (dwe, dwc, dww, dphi, dte, dy, dye1, dye2, (we - self.wref(t)) if pi_on else 0.0, Q / self.n,
                       conv)
            dx[NS:] = dT
            ctx["last"] = (tc, slip, Q, t_cm, t_cs, y_eff)
            return dx

        self._temps0 = lambda x_: temps(x_[NS:], 0.0)[:2]
        self._cap0 = 0.0
        # schedule of engagements
        self.phase = "pause"
        t = 0.0
        out_t, rows, eng_idx = [], [], []
        onsets = []
        locked = False  # the engine idles with the clutch open: "slipping" with zero torque
        x[1] = 0.0      # disc at rest with the car (gear engaged, clutch open)
        ctx.update(q=0.0, hold=True, brake=0.0)
        for k_eng, dname in enumerate(case.sequence):
            d = designs[dname]
            ctx.update(mass=d["mass_kg"], grade=d["grade_rad"])
            self.design = d
            # phases: pause, launch (until lock-up and closed), engaged, opening, braking
            self.t_phase = t
            self.phase = "pause"
            x[8] = 0.0
            steps_max = int(60.0 / h)
            slip_started = False
            for _ in range(steps_max):
                self.update_phase(t, x, locked, ctx)
                if self.phase == "done":
                    break
                # lock/break-away logic at the step start
                if locked:
                    rhs(t, x, True)
                    tc = ctx["last"][0]
                    t_cm, t_cs, _ = temps(x[NS:], 0.0)
                    if abs(tc) > self.capacity(self.eff_y(t, x), t_cs, t_cm, 0.0, x[9], static=True):
                        locked = False
                        x[1] = x[0] - 1e-9 * math.copysign(1.0, tc)
                x_new = self.rk4(rhs, t, x, h, locked)
                if not locked and self.phase in ("launch", "closing") and x[0] - x[1] > 0.0:
                    frac = self._lockup_fraction(rhs, t, x, x_new, h)
                    if frac is not None:
                        # lock-up inside the step: integrate to the zero crossing, merge, finish locked
                        xa = self.rk4(rhs, t, x, frac * h, False) if frac > 0.0 else x.copy()
                        w = (self.je * xa[0] + self.j1 * xa[1]) / (self.je + self.j1)
                        loss = 0.5 * self.je * self.j1 / (self.je + self.j1) * (xa[0] - xa[1]) ** 2
                        xa[0] = xa[1] = w
                        xa[9] += loss / self.n
                        # the merge's loss heats the pair at once (over the friction cells)
                        g = self.gamma_of(W @ xa[NS:], 0.0)
                        xa[NS:] += loss / self.n * (g * bf + (1.0 - g) * bp) / self.area / cap
                        locked = True
                        x_new = self.rk4(rhs, t + frac * h, xa, (1.0 - frac) * h, True) if frac < 1.0 else xa
                x = x_new
                t = round(t + h, 12)
                if self.phase in ("launch", "closing") and not slip_started and ctx["last"][2] > 50.0:
                    slip_started = True
                    onsets.append(t)
                # history of the measured bearing position (dead-time effect)
                self.y_hist_t.append(t)
                self.y_hist.append(x[5])
                tc_, slip_, Q_, t_cm, t_cs, y_eff = ctx["last"]
                ctx["q"] = Q_ / self.n / self.area
                T = x[NS:]
                rows.append((x[0], x[0] if locked else x[1], r_t * x[2], x[5], x[4], tc_, Q_, t_cm, t_cs,
                             float(wtc @ T) if wtc is not None else np.nan, x[9], x[10],
                             float(cap @ (T - t0_k)), y_eff, d["mass_kg"], d["grade_rad"], 1.0 if locked else 0.0))
                out_t.append(t)
                eng_idx.append(k_eng)
            else:
                raise RuntimeError(f"engagement {k_eng} ({dname}) did not finish in 60 s (phase {self.phase}, "
                                   f"engine {x[0]:.1f} rad/s, disc {x[1]:.1f} rad/s, locked {locked})")
        names = ("omega_engine_rad_s", "omega_clutch_rad_s", "vehicle_speed_m_s", "actuator_pos_m",
                 "engine_torque_nm", "clutch_torque_nm", "heat_w", "contact_temp_k", "cushion_temp_k", "tc_k",
                 "heat_in_pair_j", "convected_j", "stored_j", "effective_pos_m", "vehicle_mass_kg", "road_grade_rad",
                 "locked")
        arr = np.array(rows)
        ch = {nm: arr[:, j] for j, nm in enumerate(names)}
        energy = {"heat_in_pair_j": float(x[9]), "convected_j": float(x[10]),
                  "stored_j": float(cap @ (x[NS:] - t0_k))}
        return Trajectory(np.array(out_t), ch, np.array(eng_idx), onsets, energy, gamma0)

    def eff_y(self, t, x):
        if self.fam == "lag_second_order":
            return x[6]
        if self.fam == "lag_dead_time":
            yd = self.y_delayed(t, self.eff["size"])
            return x[5] if yd is None else yd
        return x[5]

    def _lockup_fraction(self, rhs, t, x, x_new, h):
        """Fraction of the step at which the slip reaches zero, or None when it stays positive.

        The friction torque changes sign with the slip (eq. (3)), so the RK4 stages of a step that
        crosses zero see the torque reverse and the step's end value is meaningless; the crossing
        is predicted from the slip derivative (Newton on the slip, RK4 sub-steps from ``x``)."""
        s0 = x[0] - x[1]
        k1 = rhs(t, x, False)
        ds = k1[0] - k1[1]
        s1 = x_new[0] - x_new[1]
        if s1 > 0.0 and s0 + h * ds > 0.0:
            return None
        if ds >= 0.0:
            return 0.0 if s1 <= 0.0 else None
        frac = min(1.0, s0 / (-ds * h))
        for _ in range(6):
            xa = self.rk4(rhs, t, x, frac * h, False)
            sa = xa[0] - xa[1]
            ka = rhs(t + frac * h, xa, False)
            dsa = ka[0] - ka[1]
            if abs(sa) < 1e-7 or dsa >= 0.0:
                break
            frac = min(1.0, max(0.0, frac + sa / (-dsa * h)))
        return frac

    @staticmethod
    def rk4(f, t, x, h, locked):
        k1 = f(t, x, locked)
        k2 = f(t + 0.5 * h, x + 0.5 * h * k1, locked)
        k3 = f(t + 0.5 * h, x + 0.5 * h * k2, locked)
        k4 = f(t + h, x + h * k3, locked)
        xn = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if locked:
            xn[1] = xn[0]
        return xn

    # --- the driver --------------------------------------------------------------------------------
    def update_phase(self, t, x, locked, ctx):
        d, dr = self.design, self.dr
        tp = t - self.t_phase
        ph = self.phase
        if ph == "pause":
            # the brake holds the car at rest and is released brake_lead_s before the launch
            ctx["hold"], ctx["brake"] = tp < d["pause_s"] - dr["brake_lead_s"], 0.0
            if tp >= d["pause_s"] - 1e-12:
                self._go("launch", t)
        elif ph == "launch":
            ctx["hold"] = False
            y_t = self._temps0(x)
            self._cap0 = self.capacity(self.eff_y(t, x), y_t[1], y_t[0], 0.0, x[9])
            if not locked and x[0] - x[1] < dr["close_slip_rad_s"] and tp > dr["approach_s"] and x[1] > 1.0:
                self.y_close0 = x[5]
                self._go("closing", t)
            elif locked:
                self.y_close0 = x[5]
                self._go("closing", t)
        elif ph == "closing":
            y_t = self._temps0(x)
            self._cap0 = self.capacity(self.eff_y(t, x), y_t[1], y_t[0], 0.0, x[9])
            if tp >= dr["close_s"] and locked:
                self._go("engaged", t)
        elif ph == "engaged":
            if tp >= d["engaged_s"] - 1e-12:
                self._go("opening", t)
        elif ph == "opening":
            if tp >= dr["open_s"] - 1e-12:
                self._go("braking", t)
        elif ph == "braking":
            ctx["brake"] = self.dr["brake_decel_m_s2"]
            if x[2] * self.dl["tyre_radius_m"] < 0.02:
                ctx["hold"], ctx["brake"] = True, 0.0
                x[2] = 0.0
                x[3] = 0.0
                x[1] = 0.0
                self._go("done", t)

    def _go(self, ph, t):
        self.phase = ph
        self.t_phase = t

    def wref(self, t):
        """Engine speed reference of the launch: from idle to the design's speed with the pedal."""
        u = min(1.0, (t - self.t_phase) / self.dr["pedal_rise_s"])
        return self.en["idle_rad_s"] + (self.design["speed_rad_s"] - self.en["idle_rad_s"]) * u

    def driver(self, t, x, locked):
        """(bearing command, engine torque request) of the own launch controller."""
        d, dr, en = self.design, self.dr, self.en
        tp = t - self.t_phase
        ph = self.phase
        we = x[0]
        idle = en["idle_gain_nm_s_rad"] * (en["idle_rad_s"] - we)
        if ph == "pause":
            return 0.0, idle
        _, tmax = self.engine_limits(we)
        if ph == "launch":
            pedal = d["pedal"] * min(1.0, tp / dr["pedal_rise_s"])
            y0 = self.kiss_y - dr["pre_kiss_m"]
            if tp < dr["approach_s"]:
                yff = y0 * tp / dr["approach_s"]
            else:
                yff = y0 + dr["ramp_m_s"] * (tp - dr["approach_s"])
            if tp < dr["approach_s"]:
                return yff, max(pedal * tmax, idle)
            err = we - self.wref(t)
            ycmd = yff + dr["kp_m_s_rad"] * err + dr["ki_m_rad"] * x[8]
            treq = pedal * tmax
            if ycmd >= self.closed_y and err > dr["runaway_rad_s"]:
                # bearing closed and the engine still runs away (a hot facing transmits less than the
                # pedal asks): the engine torque is limited to what the clutch holds near zero slip
                treq = min(treq, dr["torque_limit_share"] * self._cap0)
            return min(max(ycmd, y0), self.closed_y), max(treq, idle)
        if ph == "closing":
            u = min(1.0, tp / dr["close_s"])
            # closed and still slipping (a hot, faded facing cannot hold the engine torque): the engine
            # torque is limited to what the clutch transmits near zero slip (a TCU torque intervention)
            treq = d["pedal"] * tmax
            if tp > dr["close_s"]:
                treq = min(treq, dr["torque_limit_share"] * self._cap0)
            return self.y_close0 + (self.closed_y - self.y_close0) * u, max(treq, idle)
        if ph == "engaged":
            return self.closed_y, max(d["pedal"] * tmax, idle)
        if ph == "opening":
            u = min(1.0, tp / dr["open_s"])
            return self.closed_y * (1.0 - u), idle
        return 0.0, idle


def simulate(case: Case, cfg: IndependentConfig | None = None) -> Trajectory:
    """Integrate ``case`` at its fine step; the truth at every step."""
    cfg = cfg or load_config()
    return _Sim(cfg, case).run()


# --------------------------------------------------------------------------- logging

def _first_order(t, x, tau):
    y = np.empty_like(x)
    y[0] = x[0]
    for k in range(1, x.size):
        a = math.exp(-(t[k] - t[k - 1]) / tau)
        y[k] = a * y[k - 1] + (1.0 - a) * x[k]
    return y


def to_measured(traj: Trajectory, case: Case, cfg: IndependentConfig | None = None, source: str | None = None
                ) -> MeasuredData:
    """The log a rig would record of ``traj``: sampled at ``case.rate_hz`` (with jitter), sensor noise
    x ``case.noise_scale``, the case's sensor fault, optionally starting mid-engagement, without thermocouple."""
    cfg = cfg or load_config()
    lg = cfg["logging"]
    rng = np.random.default_rng(case.seed + 7919)
    dt = 1.0 / case.rate_hz
    t0 = traj.t[0]
    if case.start_mid and traj.slip_onsets:
        t0 = traj.slip_onsets[0] + float(rng.uniform(*lg["start_mid_s"]))
    ts = np.arange(t0 + dt, traj.t[-1] - dt, dt)
    if case.jitter:
        ts = ts + rng.normal(0.0, lg["jitter_fraction"] * dt, ts.size).clip(-0.45 * dt, 0.45 * dt)
    ch = traj.ch
    fault = case.fault or {}
    fname, fsize = fault.get("name"), fault.get("size", 0.0)
    tt = traj.t

    def at(name, delay=0.0, src=None):
        return np.interp(ts - delay, tt, ch[name] if src is None else src)
    nz = lg["noise"]
    s = case.noise_scale
    we = at("omega_engine_rad_s")
    wc = at("omega_clutch_rad_s")
    pos = at("actuator_pos_m", fsize if fname == "channel_delay" else 0.0)
    te = at("engine_torque_nm")
    v = at("vehicle_speed_m_s")
    if fname == "torque_bias":
        te = te + fsize
    elif fname == "torque_gain":
        te = te * (1.0 + fsize)
    elif fname == "speed_scale":
        wc = wc * (1.0 + fsize)
    cols = {
        "omega_engine_rad_s": we + rng.normal(0, nz["omega_rad_s"] * s, ts.size),
        "omega_clutch_rad_s": wc + rng.normal(0, nz["omega_rad_s"] * s, ts.size),
        "actuator_pos_m": pos + rng.normal(0, nz["pos_m"] * s, ts.size),
        "engine_torque_nm": te + rng.normal(0, nz["engine_torque_nm"] * s, ts.size),
        "vehicle_speed_m_s": v + rng.normal(0, nz["speed_m_s"] * s, ts.size),
        "gear": np.ones(ts.size),
    }
    tcs = {}
    if case.thermocouple:
        tc = ch["tc_k"]
        if fname == "tc_lag":
            tc = _first_order(tt, tc, fsize)
        tcv = at("tc_k", src=tc)
        if fname == "tc_offset":
            tcv = tcv + fsize
        cols["tc_pp_k"] = tcv + rng.normal(0, nz["temp_k"] * s, ts.size)
        tcs["tc_pp_k"] = (cfg["thermocouple"]["r_m"], cfg["thermocouple"]["z_m"])
    eng = np.interp(ts, tt, traj.engagement).round().astype(int)
    eng = eng - eng[0]
    # the step mass/grade channels change between engagements, keep them piecewise constant
    idx = np.clip(np.searchsorted(tt, ts), 0, tt.size - 1)
    cols["road_grade_rad"] = ch["road_grade_rad"][idx]
    cols["vehicle_mass_kg"] = ch["vehicle_mass_kg"][idx]
    return MeasuredData(source=source or f"independent-seed{case.seed}", t_s=ts, channels=cols,
                        engagement=eng, thermocouples=tcs, meta={}, notes=[])


def generate(case: Case, cfg: IndependentConfig | None = None, source: str | None = None
             ) -> tuple[MeasuredData, dict, Trajectory]:
    """(measured data, ground truth, fine-step trajectory) of ``case``."""
    cfg = cfg or load_config()
    traj = simulate(case, cfg)
    data = to_measured(traj, case, cfg, source)
    truth = case.truth()
    truth["max_contact_temp_k"] = float(traj.ch["contact_temp_k"].max())
    truth["n_engagements"] = int(data.engagement.max() + 1)
    return data, truth, traj
