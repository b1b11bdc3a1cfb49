"""Parameter files: one definition, validated on load, into frozen dataclasses.

Every number of the project lives in a YAML file under ``config/`` keyed the ROS 2
way::

    plant_node:
      ros__parameters:
        vehicle:
          mass_kg: 1450.0     # [kg] source: ...

The *values* and their sources live only in YAML.  The *schema* (unit, range, meaning)
lives only on the dataclass fields, through :func:`param`; no field has a default, so
nothing re-declares a value.  :func:`load_section` maps the nested YAML mapping onto
nested frozen dataclasses and rejects, with a one-line :class:`ConfigError` that names
the file and the dotted field:

* a missing file or a file that is not YAML,
* a missing or an unknown (misspelled) key,
* a value of the wrong type, NaN or infinity, or outside the field's range,
* a failed cross-field check (a dataclass may define ``_validate(self) -> None``
  raising ``ValueError('field: message')``).

The same schema is what the ROS nodes use to declare their parameters with a
description and a range (:func:`flat_schema`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import typing
from pathlib import Path
from typing import Any, Mapping

import yaml

from clutch_core.errors import ConfigError

__all__ = [
    "ConfigError",
    "param",
    "load_section",
    "section_key",
    "read_yaml",
    "from_mapping",
    "flat_schema",
    "flatten",
    "unflatten",
    "config_dir",
    "to_mapping",
    "read_text",
]


def param(unit: str, description: str, lo: float | None = None, hi: float | None = None,
          *, lo_open: bool = False, hi_open: bool = False) -> Any:
    """Schema of one parameter: unit, meaning and an inclusive (or open) range."""
    return dataclasses.field(metadata={
        "unit": unit, "description": description, "lo": lo, "hi": hi,
        "lo_open": lo_open, "hi_open": hi_open,
    })


def config_dir() -> Path:
    """The ``config/`` folder: the source tree's, or the installed ``share/clutch_tcu/config``."""
    env = os.environ.get("CLUTCH_CONFIG_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent.parent / "config"
    if here.is_dir():
        return here
    for base in (Path(sys.prefix), Path(sys.prefix) / "local"):
        cand = base / "share" / "clutch_tcu" / "config"
        if cand.is_dir():
            return cand
    raise ConfigError(f"{here}: config directory not found (set CLUTCH_CONFIG_DIR)")


def read_text(path: str | os.PathLike) -> str:
    """The text of ``path``; a missing or unreadable file is a one-line :class:`ConfigError`."""
    try:
        return Path(path).read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc.__class__.__name__})") \
            from None


def read_yaml(path: str | os.PathLike, loader: type = yaml.SafeLoader) -> Any:
    """The YAML document of ``path``; a missing, unreadable or malformed file is a one-line
    :class:`ConfigError` (the one place config files are parsed).  ``loader``: a
    ``yaml.SafeLoader`` subclass (the ROS layer's adds the tuples launch_ros writes)."""
    text = read_text(path)
    try:
        return yaml.load(text, Loader=loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}") from None


def section_key(doc: Any, node_name: str) -> str | None:
    """The key of ``node_name``'s own section in a parameter file: ``/**/<node>`` (what the
    shipped files use: it matches the node in any namespace), ``/<node>`` or ``<node>``."""
    if isinstance(doc, Mapping):
        for k in (f"/**/{node_name}", f"/{node_name}", node_name):
            if isinstance(doc.get(k), Mapping):
                return k
    return None


def load_section(path: str | os.PathLike, node_name: str, cls: type, *, key: str | None = None):
    """Load ``/**/<node_name>: ros__parameters: [key:]`` of ``path`` into dataclass ``cls``
    (or the section keyed ``<node_name>:``, :func:`section_key`)."""
    path = Path(path)
    doc = read_yaml(path)
    name = section_key(doc, node_name)
    where = f"{name or '/**/' + node_name}.ros__parameters"
    try:
        sec = doc[name]["ros__parameters"]
    except (TypeError, KeyError):
        raise ConfigError(f"{path}: {where}: missing section") from None
    if key is not None:
        if not isinstance(sec, Mapping) or key not in sec:
            raise ConfigError(f"{path}: {where}.{key}: missing section")
        sec = sec[key]
        where = f"{where}.{key}"
    return from_mapping(cls, sec, path=str(path), prefix="")


def _type_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def from_mapping(cls: type, data: Any, *, path: str = "<mapping>", prefix: str = ""):
    """Build frozen dataclass ``cls`` from a nested mapping, validating every field."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: {prefix or '<root>'}: expected a mapping, got {type(data).__name__}")
    hints = _type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{path}: {prefix}{unknown[0]}: unknown key (misspelled?)")
    kwargs = {}
    for name, f in fields.items():
        dotted = f"{prefix}{name}"
        if name not in data:
            raise ConfigError(f"{path}: {dotted}: missing key")
        kwargs[name] = _convert(hints[name], data[name], f, path, dotted)
    obj = cls(**kwargs)
    check = getattr(obj, "_validate", None)
    if check is not None:
        try:
            check()
        except ValueError as exc:
            msg = str(exc)
            raise ConfigError(f"{path}: {prefix}{msg}") from None
    return obj


def _is_dataclass_type(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _convert(tp: Any, value: Any, f: dataclasses.Field, path: str, dotted: str):
    if _is_dataclass_type(tp):
        return from_mapping(tp, value, path=path, prefix=dotted + ".")
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        elem = args[0]
        if not isinstance(value, (list, tuple)) or len(value) == 0:
            raise ConfigError(f"{path}: {dotted}: expected a non-empty list")
        return tuple(_scalar(elem, v, f, path, f"{dotted}[{i}]") for i, v in enumerate(value))
    return _scalar(tp, value, f, path, dotted)


def _scalar(tp: Any, value: Any, f: dataclasses.Field, path: str, dotted: str):
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: {dotted}: expected true/false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: {dotted}: expected a string, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: {dotted}: expected an integer, got {value!r}")
        _check_range(float(value), f, path, dotted)
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            if isinstance(value, str) and value.strip().lower() in ("nan", ".nan", "inf", ".inf", "-inf"):
                raise ConfigError(f"{path}: {dotted}: value is not finite ({value})")
            raise ConfigError(f"{path}: {dotted}: expected a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise ConfigError(f"{path}: {dotted}: value is not finite ({value})")
        _check_range(v, f, path, dotted)
        return v
    raise TypeError(f"unsupported parameter type {tp!r} for {dotted}")


def _check_range(v: float, f: dataclasses.Field, path: str, dotted: str) -> None:
    md = f.metadata
    lo, hi = md.get("lo"), md.get("hi")
    unit = md.get("unit", "")
    if lo is not None and (v < lo or (md.get("lo_open") and v == lo)):
        op = ">" if md.get("lo_open") else ">="
        raise ConfigError(f"{path}: {dotted}: {v:g} out of range (must be {op} {lo:g} {unit})".rstrip() + "")
    if hi is not None and (v > hi or (md.get("hi_open") and v == hi)):
        op = "<" if md.get("hi_open") else "<="
        raise ConfigError(f"{path}: {dotted}: {v:g} out of range (must be {op} {hi:g} {unit})")


def flat_schema(cls: type, prefix: str = "") -> dict[str, dict[str, Any]]:
    """Dotted name -> {type, unit, description, lo, hi} for every leaf of ``cls``."""
    out: dict[str, dict[str, Any]] = {}
    hints = _type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        name = f"{prefix}{f.name}"
        if _is_dataclass_type(tp):
            out.update(flat_schema(tp, name + "."))
        else:
            out[name] = {"type": tp, **dict(f.metadata)}
    return out


def to_mapping(obj: Any) -> Any:
    """Inverse of :func:`from_mapping`: nested dicts of plain values (tuples -> lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_mapping(v) for v in obj]
    return obj


def flatten(data: Mapping, prefix: str = "") -> dict[str, Any]:
    """Nested mapping -> dotted keys (the form ROS 2 parameters take)."""
    out: dict[str, Any] = {}
    for k, v in data.items():
        if isinstance(v, Mapping):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted keys -> nested mapping."""
    out: dict[str, Any] = {}
    for k, v in flat.items():
        node = out
        parts = k.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = v
    return out
