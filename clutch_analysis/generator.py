"""Synthetic "measured data" with one hidden effect (``clutch generate-measured``).

This module stands in for a test rig: it runs the project's own models - the plant
(:class:`clutch_plant.plant.Plant`, driven by a bearing-position and engine-torque profile
through :meth:`clutch_sim.loop.ClosedLoop.advance_replay`) and the *full* FE thermal model
(:class:`clutch_thermal.fe.FullThermalModel`) in the closed-loop stepper - with a *hidden effect*: one or more
plant / thermal parameters set away from their nominal values (``EFFECTS``), then
records the channels of the measured-data schema with seeded Gaussian sensor noise.

The diagnosis (:mod:`clutch_analysis.diagnose`) never imports this module: it only sees
the written file and the nominal parameters.

Manoeuvres (``config/diagnose.yaml`` ``generator.manoeuvres``): ``launch`` (flat road,
nominal car), ``hill_start`` (grade), ``heavy`` (loaded vehicle on a grade).  One
engagement = pause at rest with the clutch open, launch (bearing ramp from just before
the kiss point to closed, engine speed held by a PI "driver/ECU" on a reference), engaged
phase, clutch opening and braking to rest.  The inputs are piecewise linear between the
samples (the replay's convention).  Repeating severe manoeuvres back to back heats the
facing beyond 250 degC (friction fade needs it).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from clutch_core.config import ConfigError, load_section, param
from clutch_analysis.measured import default_config_path
from clutch_analysis.measured import MeasuredData
from clutch_plant.params import load_plant_params
from clutch_plant.plant import Plant
from clutch_thermal.fe import FullThermalModel
from clutch_thermal.params import load_thermal_params
from clutch_plant.clutch_model import ClutchModel
from clutch_plant.params import facing_radii
from clutch_sim.loop import ClosedLoop

__all__ = ["EFFECTS", "GeneratorSettings", "load_generator_settings", "draw_effect", "generate",
           "parse_recipe"]

#: effect name (= the diagnosis's candidate name) -> {parameter: (model, dotted path)}
EFFECTS = {
    "friction_fade": {"fade_per_k": ("plant", "friction.fade_per_k")},
    "cushion_softening": {"softening_per_k": ("plant", "cushion.softening_per_k")},
    "touch_point_drift": {"touch_offset_m": ("plant", "clutch.touch_offset_m"),
                          "touch_drift_m_per_k": ("plant", "clutch.touch_drift_m_per_k")},
    "convection": {"convection_w_m2k": ("thermal", "convection_w_m2k")},
    "heat_partition": {"partition_scale": ("thermal", "interface.partition_scale")},
    "slip_speed_friction": {"mu_delta": ("plant", "friction.mu_delta"),
                            "v_star_m_s": ("plant", "friction.v_star_m_s")},
    "pressure_friction": {"beta": ("plant", "friction.beta")},
    "actuator_lag": {"tob_lag_s": ("plant", "actuator.tob_lag_s")},
}


@dataclass(frozen=True)
class Range:
    lo: float = param("SI", "lower end of the drawn magnitude")
    hi: float = param("SI", "upper end of the drawn magnitude")


@dataclass(frozen=True)
class EffectRanges:
    """Realistic magnitudes of each hidden effect (drawn uniformly, seeded)."""

    fade_per_k: Range
    softening_per_k: Range
    touch_offset_m: Range
    touch_drift_m_per_k: Range
    convection_w_m2k: Range
    partition_scale: Range
    mu_delta: Range
    v_star_m_s: Range
    beta: Range
    tob_lag_s: Range


@dataclass(frozen=True)
class Manoeuvre:
    mass_kg: float = param("kg", "vehicle test mass (the plant's vehicle.mass_kg range)", 500.0, 4000.0)
    grade_rad: float = param("rad", "road grade (uphill positive)", -0.3, 0.3)
    launch_speed_rad_s: float = param("rad/s", "engine speed the driver holds while slipping", 50.0, 600.0)
    slip_s: float = param("s", "longest slip phase before the bearing closes anyway", 0.2, 10.0)
    launch_torque_nm: float = param("N m", "clutch torque the rig's TCU asks for while slipping", 1.0, 3000.0)
    engaged_s: float = param("s", "engaged phase after lock-up", 0.0, 60.0)
    engaged_torque_nm: float = param("N m", "engine torque above the road load in the engaged phase", 0.0, 500.0)
    pause_s: float = param("s", "pause at rest with the clutch open before the launch", 0.0, 60.0)


@dataclass(frozen=True)
class Manoeuvres:
    launch: Manoeuvre
    hill_start: Manoeuvre
    heavy: Manoeuvre


@dataclass(frozen=True)
class Noise:
    """Sensor noise standard deviations at ``noise_scale`` 1."""

    omega_rad_s: float = param("rad/s", "speed sensors", 0.0)
    pos_m: float = param("m", "bearing position sensor", 0.0)
    engine_torque_nm: float = param("N m", "ECU torque estimate", 0.0)
    clutch_torque_nm: float = param("N m", "bench torque sensor", 0.0)
    speed_m_s: float = param("m/s", "vehicle speed", 0.0)
    temp_k: float = param("K", "thermocouples", 0.0)


@dataclass(frozen=True)
class Driver:
    kp_nm_s_rad: float = param("N m s/rad", "engine speed PI proportional gain", 0.0)
    ki_nm_rad: float = param("N m/rad", "engine speed PI integral gain", 0.0)
    ref_rise_s: float = param("s", "engine speed reference rise from idle to launch speed", 0.01)
    pre_kiss_m: float = param("m", "bearing starts its slow ramp this far before the nominal kiss point", 0.0)
    approach_s: float = param("s", "fast bearing approach from open to the ramp start", 0.01)
    open_s: float = param("s", "bearing opening time after the engaged phase", 0.01)
    torque_rise_s: float = param("s", "wanted clutch torque rise at the launch", 0.01)
    close_slip_rad_s: float = param("rad/s", "slip below which the bearing closes fully", 0.0)
    close_s: float = param("s", "bearing closing time near lock-up", 0.01)
    torque_margin: float = param("-", "wanted clutch torque at most this share of the engine's full load", 0.1, 1.0)
    brake_decel_m_s2: float = param("m/s^2", "braking to rest after the engaged phase", 0.1)
    closed_margin_m: float = param("m", "bearing travel beyond the closed point when closed", 0.0)


@dataclass(frozen=True)
class GeneratorSettings:
    sample_period_s: float = param("s", "logging period (a multiple of the plant sub-step)", 1e-4, 1.0)
    plant_substep_s: float = param("s", "sub-step the rig's plant is integrated at (finer than the replay's: the "
                                   "world is not integrated at the replay's step)", 1e-4, 0.01)
    default_recipe: str = param("-", "manoeuvre sequence, e.g. 'launch,heavy*3,hill_start'")
    thermocouple_r_m: float = param("m", "radius of the generated pressure-plate thermocouple", 0.0, 1.0,
                                    lo_open=True)
    thermocouple_z_m: float = param("m", "depth of the thermocouple below the plate friction surface", 0.0, 0.1)
    noise: Noise
    driver: Driver
    manoeuvres: Manoeuvres
    effects: EffectRanges


def load_generator_settings(path=None) -> GeneratorSettings:
    return load_section(path or default_config_path(), "diagnose_node", GeneratorSettings, key="generator")


def parse_recipe(recipe: str) -> list[str]:
    """'launch,heavy*3' -> ['launch', 'heavy', 'heavy', 'heavy']."""
    out: list[str] = []
    for part in recipe.split(","):
        part = part.strip()
        if not part:
            continue
        name, _, times = part.partition("*")
        name = name.strip()
        if name not in ("launch", "hill_start", "heavy"):
            raise ConfigError(f"recipe: unknown manoeuvre {name!r} (launch, hill_start, heavy)")
        try:
            n = int(times) if times else 1
        except ValueError:
            raise ConfigError(f"recipe: {part!r}: repeat count must be an integer") from None
        if n < 1:
            raise ConfigError(f"recipe: {part!r}: repeat count must be >= 1")
        out += [name] * n
    if not out:
        raise ConfigError("recipe: empty")
    return out


def draw_effect(name: str, rng: np.random.Generator, settings: GeneratorSettings) -> dict[str, float]:
    """Seeded magnitudes of effect ``name`` within its realistic range."""
    if name not in EFFECTS:
        raise ConfigError(f"effect: unknown {name!r} (known: {', '.join(EFFECTS)})")
    out = {}
    for p in EFFECTS[name]:
        r = getattr(settings.effects, p)
        out[p] = float(rng.uniform(r.lo, r.hi))
    if name == "slip_speed_friction":
        # one of the two eq. (2) parameters is off (both off would be a two-effect case)
        if rng.uniform() < 0.5:
            out.pop("v_star_m_s")
        else:
            out.pop("mu_delta")
    if name == "touch_point_drift":
        if rng.uniform() < 0.5:
            out.pop("touch_drift_m_per_k")
        else:
            out.pop("touch_offset_m")
    return out


def _replace_path(obj, dotted: str, value: float):
    head, _, rest = dotted.partition(".")
    if not rest:
        return dataclasses.replace(obj, **{head: float(value)})
    return dataclasses.replace(obj, **{head: _replace_path(getattr(obj, head), rest, value)})


def apply_effects(plant, thermal, effects: dict[str, float]):
    """Plant and thermal parameters with the hidden effect values set."""
    paths = {p: mp for eff in EFFECTS.values() for p, mp in eff.items()}
    for p, v in effects.items():
        if p not in paths:
            raise ConfigError(f"effect parameter {p!r} unknown")
        model, path = paths[p]
        if model == "plant":
            plant = _replace_path(plant, path, v)
        else:
            thermal = _replace_path(thermal, path, v)
    return plant, thermal


def _smooth(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def generate(recipe: list[str] | str | None = None, *, effects: dict[str, float] | None = None, seed: int = 0,
             noise_scale: float = 1.0, thermocouple: bool = True, torque_sensor: bool = False,
             vehicle_speed: bool = True, plant=None, thermal=None, settings: GeneratorSettings | None = None,
             source: str = "<generated>", substep_s: float | None = None, sample_period_s: float | None = None,
             jitter_s: float = 0.0, channel_delay_s: dict[str, float] | None = None, start_s: float = 0.0,
             initial_temp_k: float | None = None):
    """Simulate the recipe with the hidden ``effects`` and return ``(MeasuredData, truth)``.

    ``effects`` maps parameter short names (see :data:`EFFECTS`) to their true values;
    ``truth`` records them with the per-sample facing temperature (never written to the
    data file).

    How the data comes (issue #13 item 6; defaults from ``config/diagnose.yaml`` ``generator``):

    * ``substep_s``: the sub-step the plant is integrated at (``generator.plant_substep_s``);
    * ``sample_period_s``: the logging period (``generator.sample_period_s``); a period that
      divides the thermal step (1 kHz: 1 ms) is the rig's control period (its driver and
      inputs run at that rate), a longer one (50 Hz) keeps every k-th period of the thermal step;
    * ``jitter_s``: the samples are taken at ``t_k + u``, u uniform in +-``jitter_s`` (below
      0.45 periods), and stamped with their true time (values interpolated in the simulated
      trace, noise added after);
    * ``channel_delay_s``: {channel: d}: that channel logs its value of ``d`` seconds earlier
      (a constant delay, e.g. a filtered or CAN-buffered signal);
    * ``start_s``: the log starts at this time (mid-engagement when it falls in one);
    * ``initial_temp_k``: the uniform temperature of the clutch when the recipe starts
      (``thermal.initial_temp_k`` when None): a log that starts warm.
    ``thermocouple=False`` drops the thermocouple channel.
    """

    st = settings or load_generator_settings()
    plant_nom = plant or load_plant_params()
    thermal_nom = thermal or load_thermal_params()
    if isinstance(recipe, str) or recipe is None:
        recipe = parse_recipe(recipe or st.default_recipe)
    effects = dict(effects or {})
    pp, tp = apply_effects(plant_nom, thermal_nom, effects)
    if initial_temp_k is not None:
        tp = dataclasses.replace(tp, initial_temp_k=float(initial_temp_k))
    rng = np.random.default_rng(seed)
    sp = float(sample_period_s if sample_period_s is not None else st.sample_period_s)
    th_dt = tp.dt_s
    if sp <= th_dt + 1e-12:
        dt, keep = sp, 1                 # the rig's control period is the logging period
        if abs(th_dt / dt - round(th_dt / dt)) > 1e-9:
            raise ConfigError(f"generator: sample period {sp:g} s must divide the thermal step {th_dt:g} s "
                              "or be a multiple of it")
    else:
        dt, keep = th_dt, int(round(sp / th_dt))
        if abs(keep * th_dt - sp) > 1e-9:
            raise ConfigError(f"generator: sample period {sp:g} s must divide the thermal step {th_dt:g} s "
                              "or be a multiple of it")
    sub = float(substep_s if substep_s is not None else st.plant_substep_s)
    sub = dt / max(1, int(round(dt / sub)))
    try:
        pp = dataclasses.replace(pp, sim=dataclasses.replace(pp.sim, control_period_s=dt, substep_s=sub))
    except ValueError as exc:
        raise ConfigError(f"generator: plant step: {exc}") from None
    radii = facing_radii(pp)
    th = FullThermalModel(tp, radii, th_dt)
    loop = ClosedLoop(None, pp, th)        # the rig: plant + FE truth, driven by the profile below
    probe = np.array([[st.thermocouple_r_m, st.thermocouple_z_m]])
    dv = st.driver
    lever = pp.clutch.lever_ratio
    y_kiss = lever * (plant_nom.clutch.touch_point_m + plant_nom.clutch.touch_offset_m)
    y_closed = lever * (plant_nom.clutch.touch_point_m + plant_nom.clutch.touch_offset_m
                        + plant_nom.cushion.closed_deflection_m) + dv.closed_margin_m
    y_closed = min(y_closed, pp.actuator.stroke_m)
    y_start = max(0.0, y_kiss - dv.pre_kiss_m)
    e = pp.engine
    cm_nom = ClutchModel(plant_nom)
    rec: dict[str, list[float]] = {k: [] for k in (
        "t_s", "engagement", "omega_engine_rad_s", "omega_clutch_rad_s", "actuator_pos_m", "engine_torque_nm",
        "clutch_torque_nm", "vehicle_speed_m_s", "gear", "road_grade_rad", "vehicle_mass_kg", "tc", "facing_k", "flux")}
    t = 0.0
    y_prev, te_prev = 0.0, 0.0
    plants: dict[float, Plant] = {}
    plant_obj = None
    we_keep = e.idle_speed_rad_s
    for k_eng, name in enumerate(recipe):
        man: Manoeuvre = getattr(st.manoeuvres, name)
        mp = dataclasses.replace(pp, vehicle=dataclasses.replace(pp.vehicle, mass_kg=man.mass_kg))
        key = man.mass_kg
        if key not in plants:
            plants[key] = Plant(mp)
        plant_obj = plants[key]
        plant_obj.set_road_grade(man.grade_rad)
        loop.start_cycle(gear=1, t_s=t, engine_speed_rad_s=we_keep, plant=plant_obj)
        integ = 0.0
        t0 = t
        phase_t = {"pause": man.pause_s, "launch": None, "engaged": man.engaged_s}
        lock_time = None
        t_launch = t0 + man.pause_s
        t_end_launch_max = t_launch + man.slip_s + 6.0
        phase = "pause"
        t_open = None
        t_close = None
        y_close0 = 0.0
        while True:
            tl = t - t_launch
            temps_now = loop.th
            # ---- driver / ECU: inputs at the end of this period (sampled values)
            if phase == "pause":
                y_cmd = 0.0
                w_ref = e.idle_speed_rad_s
                if t + dt >= t_launch - 1e-12:
                    phase = "launch"
            elif phase == "launch":
                w_ref = e.idle_speed_rad_s + (man.launch_speed_rad_s - e.idle_speed_rad_s) * _smooth(
                    tl / dv.ref_rise_s)
                t_des = min(man.launch_torque_nm * _smooth(tl / dv.torque_rise_s),
                            dv.torque_margin * float(np.interp(plant_obj.we, e.curve_speed_rad_s,
                                                               e.curve_max_torque_nm)))
                if tl < dv.approach_s:
                    y_cmd = y_start * _smooth(tl / dv.approach_s)
                elif t_close is None:
                    # the rig's TCU: bearing position for the wanted torque, nominal model, current temps
                    y_cmd = max(y_start, cm_nom.position_for_torque(t_des, temps_now.cushion_temp_k,
                                                                    temps_now.facing_temp_k,
                                                                    plant_obj.we - plant_obj.wc))
                    if abs(plant_obj.we - plant_obj.wc) < dv.close_slip_rad_s or tl > man.slip_s:
                        t_close, y_close0 = t, y_prev
                else:
                    y_cmd = y_close0 + (y_closed - y_close0) * _smooth((t - t_close) / dv.close_s)
                if plant_obj.locked and t_close is not None and y_cmd >= y_closed - 1e-9:
                    phase = "engaged"
                    t_eng = t
                    w_hold = plant_obj.we
                elif t > t_end_launch_max:
                    phase = "engaged"
                    t_eng = t
                    w_hold = plant_obj.we
            elif phase == "engaged":
                y_cmd = y_closed
                w_ref = w_hold
                if t - t_eng >= man.engaged_s:
                    phase = "open"
                    t_open = t
            else:  # open, then brake
                y_cmd = y_closed * (1.0 - _smooth((t - t_open) / dv.open_s))
                w_ref = e.idle_speed_rad_s
            braking = phase == "open" and t - t_open >= dv.open_s
            # engine torque: PI on the speed error + clutch-torque feed-forward (engaged: road load + extra)
            err = w_ref - plant_obj.we
            integ += err * dt
            ff = plant_obj.tf
            if phase == "launch" and t_close is None and tl >= dv.approach_s:
                ff = t_des
            if phase == "engaged":
                v_ = pp.vehicle
                road = v_.tyre_radius_m * man.mass_kg * v_.gravity_m_s2 * (
                    v_.rolling_coeff * math.cos(man.grade_rad) + math.sin(man.grade_rad))
                ff = road / plant_obj.ratios[1] + man.engaged_torque_nm
            te_cmd = ff + dv.kp_nm_s_rad * err + dv.ki_nm_rad * integ
            tmax = float(np.interp(plant_obj.we, e.curve_speed_rad_s, e.curve_max_torque_nm))
            tmin = float(np.interp(plant_obj.we, e.curve_speed_rad_s, e.curve_drag_torque_nm))
            if te_cmd > tmax or te_cmd < tmin:
                integ -= err * dt   # anti-windup
            te_cmd = min(max(te_cmd, tmin), tmax)
            # rig brake: the vehicle (and, through the open clutch, the disc) to rest
            loop.advance_replay(y_prev, y_cmd, te_prev, te_cmd, 1,
                                brake_decel_m_s2=dv.brake_decel_m_s2 if braking else None)
            y_prev, te_prev = y_cmd, te_cmd
            smp = loop.complete()
            rec["flux"].append(smp.heat_flux_w_m2)
            t = t0 + (round((t - t0) / dt) + 1) * dt
            out = smp.out
            rec["t_s"].append(t)
            rec["engagement"].append(k_eng)
            rec["omega_engine_rad_s"].append(out.omega_engine_rad_s)
            rec["omega_clutch_rad_s"].append(out.omega_clutch_rad_s)
            rec["actuator_pos_m"].append(y_cmd)
            rec["engine_torque_nm"].append(te_cmd)
            rec["clutch_torque_nm"].append(out.clutch_torque_nm)
            rec["vehicle_speed_m_s"].append(out.vehicle_speed_m_s)
            rec["gear"].append(1)
            rec["road_grade_rad"].append(man.grade_rad)
            rec["vehicle_mass_kg"].append(man.mass_kg)
            rec["tc"].append(float(th.probe_temps(probe)[0]))
            rec["facing_k"].append(smp.thermal.facing_temp_k)
            if plant_obj.stalled:
                raise ConfigError(f"generator: engine stalled in engagement {k_eng} ({name}); the manoeuvre "
                                  "asks more than the engine gives")
            if phase == "open" and plant_obj.ww <= 0.0 and t - t_open >= dv.open_s:
                break
        we_keep = plant_obj.we
    arr = {k: np.asarray(v, float) for k, v in rec.items()}
    n_th = int(round(th_dt / dt))
    if n_th > 1:
        # logged faster than the thermal step: the thermal state is exact at the end of each
        # thermal step (every n_th-th period) and is interpolated linearly between (a real
        # thermocouple reads a continuous temperature, not the FE model's staircase)
        idx = np.arange(n_th - 1, arr["t_s"].size, n_th)
        for k in ("tc", "facing_k"):
            arr[k] = np.interp(arr["t_s"], arr["t_s"][idx], arr[k][idx])
    arr = _as_logged(arr, keep, sp, jitter_s, channel_delay_s or {}, start_s, rng)
    n = arr["t_s"].size
    ns = st.noise
    sc = noise_scale
    ch = {
        "omega_engine_rad_s": arr["omega_engine_rad_s"] + rng.normal(0, ns.omega_rad_s * sc, n),
        "omega_clutch_rad_s": arr["omega_clutch_rad_s"] + rng.normal(0, ns.omega_rad_s * sc, n),
        "actuator_pos_m": arr["actuator_pos_m"] + rng.normal(0, ns.pos_m * sc, n),
        "engine_torque_nm": arr["engine_torque_nm"] + rng.normal(0, ns.engine_torque_nm * sc, n),
        "gear": arr["gear"],
        "road_grade_rad": arr["road_grade_rad"],
        "vehicle_mass_kg": arr["vehicle_mass_kg"],
    }
    if vehicle_speed:
        ch["vehicle_speed_m_s"] = arr["vehicle_speed_m_s"] + rng.normal(0, ns.speed_m_s * sc, n)
    if torque_sensor:
        ch["clutch_torque_nm"] = arr["clutch_torque_nm"] + rng.normal(0, ns.clutch_torque_nm * sc, n)
    tcs = {}
    if thermocouple:
        ch["tc_pp_k"] = arr["tc"] + rng.normal(0, ns.temp_k * sc, n)
        tcs["tc_pp_k"] = (st.thermocouple_r_m, st.thermocouple_z_m)
    _, eng = np.unique(arr["engagement"], return_inverse=True)
    data = MeasuredData(source=source, t_s=arr["t_s"], channels=ch, engagement=eng.astype(int),
                        thermocouples=tcs, meta={}, notes=[])
    truth = {"effects": effects, "recipe": list(recipe), "max_facing_temp_k": float(arr["facing_k"].max()),
             "facing_temp_k": arr["facing_k"], "heat_flux_w_m2": arr["flux"], "seed": seed, "noise_scale": noise_scale,
             "plant_substep_s": sub, "sample_period_s": sp, "jitter_s": jitter_s,
             "channel_delay_s": dict(channel_delay_s or {}), "start_s": start_s,
             "initial_temp_k": tp.initial_temp_k}
    return data, truth


def _as_logged(arr: dict[str, np.ndarray], keep: int, sp: float, jitter_s: float, delay: dict[str, float],
               start_s: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The simulated trace (one row per rig period) as the logger records it: every ``keep``-th
    period, stamps jittered by up to ``jitter_s`` (true stamps, interpolated values), channels in
    ``delay`` shifted by their delay, the part before ``start_s`` cut off."""
    t = arr["t_s"]
    for c, d in delay.items():
        if c not in arr or c in ("t_s", "engagement"):
            raise ConfigError(f"generator: channel_delay_s: unknown channel {c!r}")
        arr[c] = np.interp(t - float(d), t, arr[c])
    if keep > 1:
        arr = {k: v[keep - 1::keep] for k, v in arr.items()}
        t = arr["t_s"]
    if jitter_s > 0.0:
        if jitter_s >= 0.45 * sp:
            raise ConfigError(f"generator: jitter_s {jitter_s:g} s must stay below 0.45 sample periods")
        tj = t + rng.uniform(-jitter_s, jitter_s, t.size)
        tj[0], tj[-1] = t[0], t[-1]
        step = {"engagement", "gear", "road_grade_rad", "vehicle_mass_kg"}
        out = {}
        for k, v in arr.items():
            if k == "t_s":
                out[k] = tj
            elif k in step:
                out[k] = v[np.clip(np.searchsorted(t, tj, side="right") - 1, 0, t.size - 1)]
            else:
                out[k] = np.interp(tj, t, v)
        arr = out
        t = tj
    if start_s > 0.0:
        m = arr["t_s"] >= start_s
        arr = {k: v[m] for k, v in arr.items()}
    return arr
