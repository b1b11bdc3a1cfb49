"""ROS 2 parameters declared from the frozen dataclass schemas (``clutch_core.config``).

A node's own YAML section (``<node>: ros__parameters:``, given with ``--params-file``) is
what rcl loads as parameter overrides.  Every leaf of the node's dataclasses is declared
with a :class:`ParameterDescriptor` built from :func:`clutch_core.config.flat_schema`
(description, unit, range; read-only), and the values read back are turned into the frozen
dataclass by :func:`clutch_core.config.from_mapping` - the same validator the CLI uses -
so a bad value gives the same one-line :class:`ConfigError` naming the file and the field.

Before ``rclpy.init`` the node validates its ``--params-file`` files with
:func:`prevalidate` (missing file, not YAML, wrong type, out of range, missing or unknown
key), because rcl's own message for those is a multi-line error.
"""

from __future__ import annotations

import array
import math
import typing
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import yaml

from clutch_core.config import ConfigError, flat_schema, flatten, from_mapping, read_yaml, unflatten
from clutch_ros.rclpy_private import parameter_override

__all__ = ["Block", "params_files", "param_overrides", "load_block", "prevalidate", "declare_blocks", "type_of"]

_DBL_MAX = 1.7976931348623157e308


class Block(typing.NamedTuple):
    """One dataclass loaded from a node's parameters: at ``key`` (None = the top level)."""

    key: str | None
    cls: type
    #: top-level keys that belong to other blocks (skipped when key is None)
    exclude: tuple[str, ...] = ()


def _ros_options(argv: Sequence[str], names: tuple[str, ...]) -> list[tuple[str, str]]:
    """``(option, value)`` of the options ``names`` inside ``--ros-args`` ... ``--``, in order."""
    out: list[tuple[str, str]] = []
    in_ros = False
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--ros-args":
            in_ros = True
        elif a == "--" and in_ros:
            in_ros = False
        elif in_ros and a in names and i + 1 < len(argv):
            out.append((a, argv[i + 1]))
            i += 1
        i += 1
    return out


def params_files(argv: Sequence[str]) -> list[Path]:
    """The ``--params-file`` arguments of a ``--ros-args`` command line, in order."""
    return [Path(v) for _, v in _ros_options(argv, ("--params-file",))]


def param_overrides(argv: Sequence[str]) -> dict[str, Any]:
    """The ``-p NAME:=VALUE`` arguments of a ``--ros-args`` command line (the last one of a
    name wins), each value read as a YAML scalar or list, as rcl reads it."""
    out: dict[str, Any] = {}
    for _, item in _ros_options(argv, ("-p", "--param")):
        name, sep, text = item.partition(":=")
        if not sep:
            raise ConfigError(f"-p {item}: expected NAME:=VALUE")
        try:
            out[name] = yaml.safe_load(text)
        except yaml.YAMLError:
            out[name] = text
    return out


def load_block(argv: Sequence[str], node_name: str, block: Block):
    """The dataclass of ``block`` as the node started with ``argv`` loads it: the node's
    section of every ``--params-file`` in order, then the ``-p`` overrides (later values
    win, as in rcl), validated by :func:`clutch_core.config.from_mapping` (one-line
    :class:`ConfigError`).  For what the launcher needs of a node's parameters before the
    node runs (``clutch run``'s recorder follows ``graph.cpu_index`` of ``plant_node``)."""
    if block.key is None:
        raise ValueError("load_block: a keyed block (e.g. Block('graph', ...)) is needed")
    prefix = f"{block.key}."
    files = params_files(argv)
    source = " + ".join(str(f) for f in files) or "<ros parameters>"      # as the node names it
    flat: dict[str, Any] = {}
    for path in files:
        sec = _section(path, node_name)
        if sec is not None and block.key in sec:
            flat.update(flatten(sec[block.key], prefix) if isinstance(sec[block.key], Mapping)
                        else {block.key: sec[block.key]})
    flat.update({k: v for k, v in param_overrides(argv).items() if k.startswith(prefix)})
    if not flat:
        raise ConfigError(f"{source}: {node_name}.ros__parameters.{block.key}: missing section")
    nested = unflatten(flat)
    return from_mapping(block.cls, nested.get(block.key), path=source, prefix=prefix)


def _section(path: Path, node_name: str) -> Mapping | None:
    doc = read_yaml(path)
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{path}: expected a mapping of node names")
    for name in (node_name, "/" + node_name, "/**"):
        sec = doc.get(name)
        if isinstance(sec, Mapping) and isinstance(sec.get("ros__parameters"), Mapping):
            return sec["ros__parameters"]
    return None


def prevalidate(argv: Sequence[str], node_name: str, blocks: Iterable[Block],
                run_keys: Iterable[str] = ()) -> None:
    """Check every ``--params-file`` of ``argv`` that has a section for ``node_name``.

    Each block present in a file is validated in full (missing keys included); a block a
    file does not mention is left to another file.  Raises :class:`ConfigError`.
    """
    blocks = list(blocks)
    run_keys = set(run_keys)
    for path in params_files(argv):
        sec = _section(path, node_name)
        if sec is None:
            continue
        known = set(run_keys)
        for b in blocks:
            if b.key is not None:
                known.add(b.key)
                if b.key in sec:
                    from_mapping(b.cls, sec[b.key], path=str(path), prefix=f"{b.key}.")
            else:
                sub = {k: v for k, v in sec.items() if k not in b.exclude and k not in run_keys}
                if sub:
                    from_mapping(b.cls, sub, path=str(path), prefix="")
                known.update(sub)
        unknown = sorted(set(sec) - known)
        if unknown:
            raise ConfigError(f"{path}: {node_name}.ros__parameters.{unknown[0]}: unknown key (misspelled?)")


def type_of(tp: Any):
    """Python type hint -> rclpy ``Parameter.Type``."""
    from rclpy.parameter import Parameter

    scalar = {float: Parameter.Type.DOUBLE, int: Parameter.Type.INTEGER,
              bool: Parameter.Type.BOOL, str: Parameter.Type.STRING}
    if tp in scalar:
        return scalar[tp]
    if typing.get_origin(tp) is tuple:
        elem = typing.get_args(tp)[0]
        arr = {float: Parameter.Type.DOUBLE_ARRAY, int: Parameter.Type.INTEGER_ARRAY,
               bool: Parameter.Type.BOOL_ARRAY, str: Parameter.Type.STRING_ARRAY}
        return arr[elem]
    raise TypeError(f"no ROS parameter type for {tp!r}")


def descriptor_for(name: str, spec: Mapping[str, Any]):
    """ParameterDescriptor (description, unit and range in the constraints, read-only)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    tp = spec["type"]
    lo, hi = spec.get("lo"), spec.get("hi")
    unit = spec.get("unit", "")
    rng = ""
    if lo is not None or hi is not None:
        lb = "(" if spec.get("lo_open") else "["
        rb = ")" if spec.get("hi_open") else "]"
        rng = f"{lb}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}{rb}"
    d = ParameterDescriptor(
        name=name,
        type=int(type_of(tp).value),
        description=f"{spec.get('description', '')} [{unit}]",
        additional_constraints=f"range {rng} {unit}".strip() if rng else f"unit {unit}",
        read_only=True,
        dynamic_typing=True,  # YAML 1450 (int) for a float field is accepted; from_mapping converts
    )
    if tp is float and (lo is not None or hi is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=-_DBL_MAX if lo is None else float(lo),
            to_value=_DBL_MAX if hi is None else float(hi), step=0.0)]
    elif tp is int and (lo is not None or hi is not None):
        d.integer_range = [IntegerRange(
            from_value=-(2**63) if lo is None else int(math.ceil(lo)),
            to_value=2**63 - 1 if hi is None else int(math.floor(hi)), step=1)]
    return d


def _plain(value: Any) -> Any:
    if isinstance(value, (array.array, list, tuple)):
        return [v for v in value]
    return value


def declare_blocks(node, blocks: Iterable[Block], source: str) -> list[Any]:
    """Declare every leaf of each block's dataclass on ``node``; return the dataclasses.

    ``source`` names where the values came from (the params file) in error messages.
    """
    from rclpy.exceptions import InvalidParameterValueException

    out = []
    for b in blocks:
        prefix = f"{b.key}." if b.key else ""
        schema = flat_schema(b.cls, prefix)
        values: dict[str, Any] = {}
        for name, spec in schema.items():
            desc = descriptor_for(name, spec)
            try:
                p = node.declare_parameter(name, None, desc)
            except InvalidParameterValueException:
                v = parameter_override(node, name)
                raise ConfigError(f"{source}: {name}: {_plain(v)!r} out of range "
                                  f"({desc.additional_constraints})") from None
            if p.value is not None:
                values[name[len(prefix):]] = _plain(p.value)
        out.append(from_mapping(b.cls, unflatten(values), path=source, prefix=prefix))
    return out
