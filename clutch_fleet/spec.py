"""Sweep specs (``config/sweeps/*.yaml``): a design of experiments over scenario and parameter fields.

A spec is a YAML file keyed like the parameter files::

    sweep:
      ros__parameters:
        name: demo                    # [-] names the default output directory results/sweeps/<name>
        scenario: launch1             # [-] base scenario: shipped name or path (relative to the spec)
        controller: mmpc              # [-] clutch simulate --controller
        thermal: lumped               # [-] clutch simulate --thermal: full | rom | lumped
        temps: estimate               # [-] clutch simulate --temps
        engagements: 6                # [-] back-to-back launches per case
        design: full_factorial        # [-] full_factorial | latin_hypercube | table
        seed: 0                       # [-] latin_hypercube: the generator's seed
        samples: 0                    # [-] latin_hypercube: number of cases
        map_x: plant.vehicle.mass_kg  # [-] calibration map: x axis, y axis, one panel per value of
        map_y: scenario.road_grade_rad  #     map_panels ("" = none); factor names
        map_panels: ambient_k
        factors:
          plant.vehicle.mass_kg: [1500.0, 2100.0]       # a field by its dotted name: its levels
          ambient_k:                                    # one factor that sets several fields
            set: [plant.lumped_thermal.ambient_k, thermal.ambient_temp_k]
            values: [298.0, 318.0]                      # (latin_hypercube: range: [lo, hi])
        cases: []                     # design table: a list of {factor: value} rows

Dotted names start with ``plant.`` (``config/plant.yaml``, or the scenario's own plant file),
``thermal.`` (``config/thermal.yaml``), ``tcu.`` (``config/tcu.yaml``) or ``scenario.`` (the
base scenario).  Five factor names choose the run itself: ``scenario`` (a scenario name or path:
the launch style), ``engagements``, ``controller``, ``thermal``, ``temps``.

Every level is checked as the parameter files are (type, range, the field's own checks): a bad
one is a one-line :class:`~clutch_core.errors.ConfigError` naming the spec and the field.  A
combination of valid levels that fails a cross-field check is not an error of the spec: that case
becomes a row with its error (:func:`clutch_fleet.case.run_case`).

:func:`load_spec` -> :class:`SweepSpec`; :func:`build_cases` -> the :class:`~clutch_fleet.case.Case`
list, each keyed by a hash of its inputs, its base configuration and the project's version.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from scipy.stats import qmc

from clutch_core.config import ConfigError, flat_schema, from_mapping, param, read_yaml, to_mapping
from clutch_fleet.case import Case, apply_overrides, project_version
from clutch_plant.params import PlantParams
from clutch_plant.scenario import Scenario, load_scenario, scenario_plant_params
from clutch_sim.factory import THERMAL_KINDS
from clutch_sim.simulator import TEMPS_KINDS
from clutch_tcu.controllers import available_controllers
from clutch_tcu.tcu_params import TcuParams, load_tcu_params
from clutch_thermal.params import ThermalParams, load_thermal_params

__all__ = ["SweepSettings", "Factor", "SweepSpec", "load_spec", "build_cases", "DESIGNS", "RUN_FACTORS",
           "SECTIONS"]

DESIGNS = ("full_factorial", "latin_hypercube", "table")

#: factor names that choose the run rather than a parameter field
RUN_FACTORS = ("scenario", "engagements", "controller", "thermal", "temps")

#: dotted-name prefix -> the dataclass of that configuration
SECTIONS = {"plant": PlantParams, "thermal": ThermalParams, "tcu": TcuParams, "scenario": Scenario}


@dataclass(frozen=True)
class SweepSettings:
    """``sweep.ros__parameters`` of a spec, less ``factors`` and ``cases``."""

    name: str = param("-", "sweep name (default output directory results/sweeps/<name>)")
    scenario: str = param("-", "base scenario: a shipped name or a path relative to the spec")
    controller: str = param("-", "controller of every case (clutch simulate --controller)")
    thermal: str = param("-", "truth thermal model of every case: full, rom or lumped")
    temps: str = param("-", "what the controller sees: estimate or truth")
    engagements: int = param("-", "back-to-back launches (load cycles) per case", 1, 1000)
    design: str = param("-", "full_factorial, latin_hypercube or table")
    seed: int = param("-", "latin_hypercube: seed of the generator", 0, 2 ** 32 - 1)
    samples: int = param("-", "latin_hypercube: number of cases", 0, 10 ** 6)
    map_x: str = param("-", "calibration map: factor on the x axis ('' = the first factor)")
    map_y: str = param("-", "calibration map: factor on the y axis ('' = the second factor)")
    map_panels: str = param("-", "calibration map: one panel per value of this factor ('' = one panel)")

    def _validate(self) -> None:
        if self.design not in DESIGNS:
            raise ValueError(f"design: {self.design!r} not one of {', '.join(DESIGNS)}")
        if self.thermal not in THERMAL_KINDS:
            raise ValueError(f"thermal: {self.thermal!r} not one of {', '.join(THERMAL_KINDS)}")
        if self.temps not in TEMPS_KINDS:
            raise ValueError(f"temps: {self.temps!r} not one of {', '.join(TEMPS_KINDS)}")
        if self.controller not in available_controllers():
            raise ValueError(f"controller: {self.controller!r} not one of {', '.join(available_controllers())}")
        if self.design == "latin_hypercube" and self.samples < 1:
            raise ValueError("samples: a latin_hypercube needs samples >= 1")


@dataclass(frozen=True)
class Factor:
    """One axis of the design: the fields it sets and its levels (or its range)."""

    name: str
    targets: tuple[str, ...]            # dotted field names, or (name,) for a run factor
    values: tuple[Any, ...]             # levels (full_factorial; latin_hypercube: categorical)
    range: tuple[float, float] | None   # latin_hypercube: continuous [lo, hi]


@dataclass(frozen=True)
class SweepSpec:
    path: str
    settings: SweepSettings
    factors: tuple[Factor, ...]
    rows: tuple[tuple[tuple[str, Any], ...], ...]     # the design: per case, (factor, value) pairs
    text: str                                          # the spec file as read


def _freeze(v):
    if isinstance(v, list):
        return tuple(_freeze(x) for x in v)
    return v


def _base_scenario(name: str, spec_dir: Path) -> Scenario:
    p = Path(name)
    if ("/" in name or name.endswith((".yaml", ".yml"))) and not p.is_absolute():
        name = str(spec_dir / p)
    return load_scenario(name)


@dataclass(frozen=True)
class _Bases:
    """Loaded base configurations (the parameter files, each validated with its own path)."""

    thermal: ThermalParams
    tcu: TcuParams
    scenarios: dict          # scenario name or path -> (Scenario, PlantParams)

    def scenario(self, name: str, spec_dir: Path):
        if name not in self.scenarios:
            sc = _base_scenario(name, spec_dir)
            self.scenarios[name] = (sc, scenario_plant_params(sc))
        return self.scenarios[name]


def _split_target(target: str) -> tuple[str, str]:
    head, _, rest = target.partition(".")
    return head, rest


def _check_target(spec: str, fname: str, target: str) -> type | None:
    """The leaf type of dotted ``target`` (``None`` for a run factor); ConfigError if unknown."""
    if target in RUN_FACTORS:
        return None
    head, rest = _split_target(target)
    if head not in SECTIONS or not rest:
        raise ConfigError(f"{spec}: factors.{fname}: {target!r} is not a field (dotted names start with "
                          f"{', '.join(p + '.' for p in SECTIONS)}; run factors: {', '.join(RUN_FACTORS)})")
    schema = flat_schema(SECTIONS[head])
    if rest not in schema:
        raise ConfigError(f"{spec}: factors.{fname}: {target}: unknown field (misspelled?)")
    return schema[rest]["type"]


def _parse_factor(spec: str, fname: str, raw, design: str) -> Factor:
    where = f"{spec}: factors.{fname}"
    if isinstance(raw, list):
        targets, values, rng = (fname,), raw, None
    elif isinstance(raw, Mapping):
        unknown = sorted(set(raw) - {"set", "values", "range"})
        if unknown:
            raise ConfigError(f"{where}.{unknown[0]}: unknown key (set, values, range)")
        targets = raw.get("set", [fname])
        if not isinstance(targets, list) or not targets or not all(isinstance(t, str) for t in targets):
            raise ConfigError(f"{where}.set: expected a non-empty list of dotted field names")
        targets = tuple(targets)
        values, rng = raw.get("values"), raw.get("range")
        if rng is not None:
            if (not isinstance(rng, list) or len(rng) != 2
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                               for x in rng) or not rng[1] > rng[0]):
                raise ConfigError(f"{where}.range: expected [lo, hi] with lo < hi")
            rng = (float(rng[0]), float(rng[1]))
    else:
        raise ConfigError(f"{where}: expected a list of levels or a mapping (set, values, range)")
    if design == "table":
        if values is not None or rng is not None:
            raise ConfigError(f"{where}: a table design gives its values in cases, not here")
        values = []
    elif design == "full_factorial":
        if rng is not None:
            raise ConfigError(f"{where}.range: a full_factorial needs values (levels), not a range")
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{where}: expected a non-empty list of levels")
    else:
        if (values is None) == (rng is None):
            raise ConfigError(f"{where}: a latin_hypercube factor needs a range [lo, hi] or a list of values")
        if values is not None and (not isinstance(values, list) or not values):
            raise ConfigError(f"{where}.values: expected a non-empty list")
    if len(targets) > 1 and any(t in RUN_FACTORS for t in targets):
        raise ConfigError(f"{where}.set: a run factor ({', '.join(RUN_FACTORS)}) cannot be combined")
    return Factor(fname, targets, tuple(_freeze(v) for v in (values or [])), rng)


def _lhs_rows(settings: SweepSettings, factors, types) -> list[list]:
    u = qmc.LatinHypercube(d=len(factors), rng=np.random.default_rng(settings.seed)).random(settings.samples)
    rows = []
    for i in range(settings.samples):
        row = []
        for j, f in enumerate(factors):
            if f.range is not None:
                v = f.range[0] + float(u[i, j]) * (f.range[1] - f.range[0])
                if types[f.name] is int:
                    v = int(round(v))
            else:
                v = f.values[min(int(u[i, j] * len(f.values)), len(f.values) - 1)]
            row.append((f.name, v))
        rows.append(row)
    return rows


def _table_rows(spec: str, factors, raw_cases) -> list[list]:
    if not isinstance(raw_cases, list) or not raw_cases:
        raise ConfigError(f"{spec}: cases: a table design needs a non-empty list of {{factor: value}} rows")
    names = [f.name for f in factors]
    rows = []
    for i, c in enumerate(raw_cases):
        if not isinstance(c, Mapping):
            raise ConfigError(f"{spec}: cases[{i}]: expected a mapping factor -> value")
        unknown = sorted(set(c) - set(names))
        if unknown:
            raise ConfigError(f"{spec}: cases[{i}].{unknown[0]}: not a declared factor")
        missing = [n for n in names if n not in c]
        if missing:
            raise ConfigError(f"{spec}: cases[{i}].{missing[0]}: missing value")
        rows.append([(n, _freeze(c[n])) for n in names])
    return rows


def load_spec(path) -> SweepSpec:
    """Read and validate a sweep spec (one-line ConfigError naming the file and the field)."""
    path = Path(path)
    doc = read_yaml(path)
    spec = str(path)
    try:
        sec = dict(doc["sweep"]["ros__parameters"])
    except (TypeError, KeyError, ValueError):
        raise ConfigError(f"{spec}: sweep.ros__parameters: missing section") from None
    for key in ("factors", "cases"):
        if key not in sec:
            raise ConfigError(f"{spec}: {key}: missing key")
    raw_factors, raw_cases = sec.pop("factors"), sec.pop("cases")
    settings = from_mapping(SweepSettings, sec, path=spec)
    if not isinstance(raw_factors, Mapping) or not raw_factors:
        raise ConfigError(f"{spec}: factors: expected a non-empty mapping factor -> levels")
    factors = tuple(_parse_factor(spec, str(n), raw, settings.design) for n, raw in raw_factors.items())
    types = {}
    for f in factors:
        ts = [_check_target(spec, f.name, t) for t in f.targets]
        types[f.name] = ts[0]
        if f.range is not None and any(t not in (int, float) for t in ts):
            raise ConfigError(f"{spec}: factors.{f.name}.range: only numeric fields take a range")
    names = [f.name for f in factors]
    for key in ("map_x", "map_y", "map_panels"):
        v = getattr(settings, key)
        if v and v not in names:
            raise ConfigError(f"{spec}: {key}: {v!r} is not a factor ({', '.join(names)})")
    if settings.design == "full_factorial":
        if raw_cases:
            raise ConfigError(f"{spec}: cases: only a table design lists cases")
        rows = [list(zip(names, combo)) for combo in itertools.product(*(f.values for f in factors))]
    elif settings.design == "latin_hypercube":
        if raw_cases:
            raise ConfigError(f"{spec}: cases: only a table design lists cases")
        rows = _lhs_rows(settings, factors, types)
    else:
        rows = _table_rows(spec, factors, raw_cases)
    out = SweepSpec(spec, settings, factors, tuple(tuple(r) for r in rows), path.read_text())
    _check_levels(out)
    return out


def _check_levels(spec: SweepSpec) -> None:
    """Every level (every range end) of every factor, alone on the base configuration, must
    pass the parameter files' own checks (type, range, cross-field)."""
    bases = _load_bases()
    spec_dir = Path(spec.path).parent
    levels: dict[str, set] = {f.name: set() for f in spec.factors}
    for row in spec.rows:
        for n, v in row:
            levels[n].add(json.dumps(v, sort_keys=True))
    for f in spec.factors:
        if f.range is not None:
            levels[f.name] |= {json.dumps(f.range[0]), json.dumps(f.range[1])}
        for lv in sorted(levels[f.name]):
            value = _freeze(json.loads(lv))
            overrides = tuple((t, value) for t in f.targets)
            _case_configs(spec.settings, bases, spec_dir, overrides, spec.path, f"factors.{f.name}: ")


def _run_value(spec_path: str, where: str, name: str, value):
    ok = {"engagements": lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 1000,
          "controller": lambda v: v in available_controllers(),
          "thermal": lambda v: v in THERMAL_KINDS,
          "temps": lambda v: v in TEMPS_KINDS,
          "scenario": lambda v: isinstance(v, str) and v != ""}[name]
    if not ok(value):
        raise ConfigError(f"{spec_path}: {where}{name}: {value!r} is not a valid {name}")
    return value


def _case_configs(settings: SweepSettings, bases: _Bases, spec_dir: Path, overrides, spec_path: str, where: str):
    """(run settings, scenario, plant, thermal, tcu) of a case with ``overrides`` applied."""
    run = {n: getattr(settings, n) for n in RUN_FACTORS}
    fields: dict[str, list] = {k: [] for k in SECTIONS}
    for target, value in overrides:
        if target in RUN_FACTORS:
            run[target] = _run_value(spec_path, where, target, value)
        else:
            head, rest = _split_target(target)
            fields[head].append((rest, value))
    sc, plant = bases.scenario(run["scenario"], spec_dir)
    objs = {"scenario": sc, "plant": plant, "thermal": bases.thermal, "tcu": bases.tcu}
    for head, ovs in fields.items():
        if ovs:
            objs[head] = apply_overrides(objs[head], ovs, path=spec_path, prefix=f"{where}{head}.")
    return run, objs["scenario"], objs["plant"], objs["thermal"], objs["tcu"]


def _load_bases() -> _Bases:
    return _Bases(thermal=load_thermal_params(), tcu=load_tcu_params(), scenarios={})


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def build_cases(spec: SweepSpec) -> list[Case]:
    """The cases of ``spec``, in design order, each with its key (hash of the inputs, the base
    configuration of its scenario and :func:`clutch_fleet.case.project_version`)."""
    bases = _load_bases()
    spec_dir = Path(spec.path).parent
    version = project_version()
    base_digest = {}
    factors = {f.name: f for f in spec.factors}
    cases = []
    for i, row in enumerate(spec.rows):
        overrides = tuple((t, v) for n, v in row for t in factors[n].targets)
        run = {n: getattr(spec.settings, n) for n in RUN_FACTORS}
        run.update({t: v for t, v in overrides if t in RUN_FACTORS})
        sc, plant = bases.scenario(run["scenario"], spec_dir)
        if run["scenario"] not in base_digest:
            base_digest[run["scenario"]] = _digest({k: to_mapping(v) for k, v in
                                                    (("scenario", sc), ("plant", plant), ("thermal", bases.thermal),
                                                     ("tcu", bases.tcu))})
        field_ovs = tuple((t, v) for t, v in overrides if t not in RUN_FACTORS)
        key = _digest({"version": version, "base": base_digest[run["scenario"]], "run": run,
                       "overrides": [[t, v] for t, v in field_ovs]})[:20]
        cases.append(Case(index=i, key=key, inputs=tuple(row), scenario=sc, plant=plant, thermal_params=bases.thermal,
                          tcu_params=bases.tcu, overrides=field_ovs, controller=run["controller"],
                          thermal=run["thermal"], temps=run["temps"], engagements=int(run["engagements"]),
                          scenario_name=run["scenario"], version=version))
    return cases
