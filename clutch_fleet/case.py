"""One sweep case: its inputs (:class:`Case`), its run (:func:`run_case`) and its result (:class:`CaseResult`).

:func:`run_case` is what a Dask worker executes.  It applies the case's field overrides to its
base configuration (validated as a parameter file is), runs the closed loop of ``clutch simulate``
(:func:`clutch_sim.run.run_closed_loop`) and keeps the per-engagement metrics of
:func:`clutch_analysis.metrics.run_summary`, the same numbers as ``clutch simulate``'s
``summary.json``.  Anything that goes wrong inside a case (a combination that fails a cross-field
check, a solver failure) is the case's ``error``, never an exception out of the worker.

Thermal protection (the calibration target): ``launches_to_fade`` is the first launch (1-based)
whose interface peak reaches ``plant.friction.fade_onset_k`` (250 degC), ``launches_to_critical``
the first that reaches ``plant.friction.critical_temp_k`` (300 degC, the paper's critical point);
``None`` when the case's launches do not get there.  ``stalled``: the engine fell below
``plant.engine.stall_speed_rad_s`` (the plant's own stall condition).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.metadata
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from clutch_analysis.metrics import run_summary
from clutch_core.config import from_mapping, to_mapping
from clutch_plant.params import PlantParams
from clutch_plant.scenario import Scenario
from clutch_sim.run import run_closed_loop
from clutch_tcu.tcu_params import TcuParams
from clutch_thermal.params import ThermalParams

__all__ = ["Case", "EngagementResult", "CaseResult", "run_case", "apply_overrides", "project_version",
           "ENGAGEMENT_FIELDS"]

#: per-engagement columns of the sweep table (names of clutch simulate's summary.json)
ENGAGEMENT_FIELDS = ("slip_time_s", "energy_j", "peak_power_w", "peak_heat_flux_w_m2", "interface_peak_k",
                     "cushion_peak_k", "lockup_jerk_m_s3", "min_engine_speed_rad_s")


@functools.lru_cache(maxsize=1)
def project_version() -> str:
    """The installed project's version and a digest of its Python sources (a code change re-keys
    every case, so a rerun never reuses a result of other code)."""
    try:
        version = importlib.metadata.version("clutch_tcu")
    except importlib.metadata.PackageNotFoundError:
        version = "0+unknown"
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for pkg in sorted(root.glob("clutch_*")):
        for f in sorted(pkg.rglob("*.py")):
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return f"{version}+{h.hexdigest()[:12]}"


def apply_overrides(obj, overrides, *, path: str, prefix: str):
    """A copy of config dataclass ``obj`` with ``overrides`` ((dotted-in-obj, value), ...) set,
    validated as a parameter file is (errors name ``path`` and ``prefix + field``)."""
    data = to_mapping(obj)
    for dotted, value in overrides:
        node = data
        parts = dotted.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = list(value) if isinstance(value, tuple) else value
    return from_mapping(type(obj), data, path=path, prefix=prefix)


@dataclass(frozen=True)
class Case:
    """Everything a worker needs to run one case (no file is read on the worker)."""

    index: int                                  # position in the design
    key: str                                    # hash of the inputs, base configuration and version
    inputs: tuple[tuple[str, Any], ...]         # (factor name, value): the table's input columns
    scenario: Scenario                          # base scenario (before overrides)
    plant: PlantParams                          # its plant parameters
    thermal_params: ThermalParams
    tcu_params: TcuParams
    overrides: tuple[tuple[str, Any], ...]      # (dotted field, value), prefixes plant/thermal/tcu/scenario
    controller: str
    thermal: str
    temps: str
    engagements: int
    scenario_name: str                          # the run's scenario as the spec names it
    version: str                                # project_version() of the client that built the case


@dataclass(frozen=True)
class EngagementResult:
    engagement: int                 # 0-based, as in clutch simulate's summary.json
    slip_time_s: float | None
    energy_j: float | None
    peak_power_w: float | None
    peak_heat_flux_w_m2: float | None
    interface_peak_k: float | None
    cushion_peak_k: float | None
    lockup_jerk_m_s3: float | None
    min_engine_speed_rad_s: float | None
    stalled: bool


@dataclass(frozen=True)
class CaseResult:
    index: int
    key: str
    inputs: tuple[tuple[str, Any], ...]
    scenario: str
    controller: str
    thermal: str
    temps: str
    engagements: int
    version: str
    fade_onset_k: float | None
    critical_temp_k: float | None
    launches_to_fade: int | None
    launches_to_critical: int | None
    stalled: bool | None
    error: str | None
    wall_s: float
    results: tuple[EngagementResult, ...]

    def as_json(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> "CaseResult":
        d = dict(d)
        d["inputs"] = tuple((n, _tuple(v)) for n, v in d["inputs"])
        d["results"] = tuple(EngagementResult(**e) for e in d["results"])
        return cls(**d)


def _tuple(v):
    return tuple(_tuple(x) for x in v) if isinstance(v, list) else v


def _first_reaching(results, limit_k: float) -> int | None:
    for r in results:
        if r.interface_peak_k is not None and r.interface_peak_k >= limit_k:
            return r.engagement + 1
    return None


def _configs(case: Case):
    objs = {"scenario": case.scenario, "plant": case.plant, "thermal": case.thermal_params, "tcu": case.tcu_params}
    by_head: dict[str, list] = {}
    for target, value in case.overrides:
        head, _, rest = target.partition(".")
        by_head.setdefault(head, []).append((rest, value))
    for head, ovs in by_head.items():
        objs[head] = apply_overrides(objs[head], ovs, path=f"case {case.index}", prefix=f"{head}.")
    return objs


def run_case(case: Case) -> CaseResult:
    """Run one case (on a worker); an error inside the case is the result's ``error``."""
    common = dict(index=case.index, key=case.key, inputs=case.inputs, scenario=case.scenario_name,
                  controller=case.controller, thermal=case.thermal, temps=case.temps, engagements=case.engagements,
                  version=case.version)
    try:
        objs = _configs(case)
        plant = objs["plant"]
        outcome = run_closed_loop(objs["scenario"], plant, case.engagements, controller=case.controller,
                                  thermal=case.thermal, temps=case.temps, thermal_params=objs["thermal"],
                                  tcu_params=objs["tcu"])
        summary = run_summary(objs["scenario"].name, outcome)
    except Exception as exc:  # noqa: BLE001 - a failed case is a row with its error
        msg = " ".join(str(exc).split()) or exc.__class__.__name__
        return CaseResult(**common, fade_onset_k=None, critical_temp_k=None, launches_to_fade=None,
                          launches_to_critical=None, stalled=None, error=f"{exc.__class__.__name__}: {msg}",
                          wall_s=0.0, results=())
    stall = plant.engine.stall_speed_rad_s
    results = tuple(
        EngagementResult(engagement=int(e["engagement"]), **{k: e.get(k) for k in ENGAGEMENT_FIELDS},
                         stalled=bool(e["min_engine_speed_rad_s"] is not None and e["min_engine_speed_rad_s"] < stall))
        for e in summary["engagements"])
    fr = plant.friction
    return CaseResult(**common, fade_onset_k=fr.fade_onset_k, critical_temp_k=fr.critical_temp_k,
                      launches_to_fade=_first_reaching(results, fr.fade_onset_k),
                      launches_to_critical=_first_reaching(results, fr.critical_temp_k),
                      stalled=any(r.stalled for r in results), error=None, wall_s=float(outcome.wall_s),
                      results=results)
