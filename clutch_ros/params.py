"""ROS 2 parameters declared from the frozen dataclass schemas (``clutch_core.config``).

Where a node's values come from, later layers winning key by key (as in rcl):

1. the shipped files (``config/``, installed under ``share/clutch_tcu/config``; the one home of
   every value): the node's own file (``plant.yaml``, or the scenario's ``plant_params_file``;
   ``tcu.yaml``; ``thermal.yaml``) and ``graph.yaml``, sections ``/**/<node>:`` and ``/**:`` -
   these are the declared defaults, so a node started without arguments runs its defaults;
2. every ``--params-file`` in order, the sections that match the node's fully qualified
   name as rcl matches them (``/**``, ``/**/plant_node``, ``/car1/plant_node``,
   ``plant_node`` only in the root namespace; nested or flat dotted keys, as launch_ros
   writes them);
3. the ``-p NAME:=VALUE`` overrides.

Every leaf of the node's dataclasses is declared with that default and a
:class:`ParameterDescriptor` built from :func:`clutch_core.config.flat_schema` (description
starting with ``[unit]``, the range, read-only: every value is read once at start), and the
values read back are turned into the frozen dataclass by
:func:`clutch_core.config.from_mapping` - the same validator the CLI uses - so a bad value
gives a one-line :class:`ConfigError` naming the layer that set it and the field.  A key of any
layer that the node does not declare (``use_sim_time`` is declared by rclpy) is refused as
unknown.  Before ``rclpy.init`` the node only checks that each ``--params-file`` is readable
YAML (:func:`check_files`): rcl's own message for that is a multi-line error.
"""

from __future__ import annotations

import array
import math
import re
import typing
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import yaml

from clutch_core.config import ConfigError, config_dir, flat_schema, flatten, from_mapping, read_yaml, unflatten
from clutch_ros.rclpy_private import parameter_override

__all__ = ["Block", "Layers", "NodeParams", "params_files", "param_overrides", "check_files", "shipped_files",
           "load_block", "declare_blocks", "type_of", "descriptor_for", "section_matches"]

_DBL_MAX = 1.7976931348623157e308
#: the placeholder source handed to from_mapping; replaced by the layer that set the key
_SRC = "\x00src"


class Block(typing.NamedTuple):
    """One dataclass loaded from a node's parameters: at ``key`` (None = the top level)."""

    key: str | None
    cls: type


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


def section_matches(key: str, fqn: str) -> bool:
    """Does a params-file section ``key`` apply to the node ``fqn`` (``/ns/name``)?  As rcl:
    ``/**`` any namespaces, ``*`` one name token, a relative ``name`` only at the root."""
    if not key.startswith("/"):
        key = "/" + key
    pattern = re.escape(key).replace(r"/\*\*", "(/[^/]+)*").replace(r"\*", "[^/]+")
    return re.fullmatch(pattern, fqn) is not None


class _ParamsLoader(yaml.SafeLoader):
    """Safe YAML plus ``!!python/tuple``, which launch_ros writes for a list parameter
    (``yaml.dump`` of its tuples) and rcl's parser reads as a plain sequence."""


_ParamsLoader.add_constructor("tag:yaml.org,2002:python/tuple", lambda loader, node: loader.construct_sequence(node))


def file_params(path: Path, fqn: str) -> dict[str, Any]:
    """The flat parameters (dotted keys) that the file ``path`` gives the node ``fqn``."""
    doc = read_yaml(path, _ParamsLoader)
    if not isinstance(doc, Mapping):
        raise ConfigError(f"{path}: expected a mapping of node names")
    out: dict[str, Any] = {}
    for key, sec in doc.items():
        if isinstance(key, str) and isinstance(sec, Mapping) and section_matches(key, fqn):
            params = sec.get("ros__parameters")
            if isinstance(params, Mapping):
                out.update(flatten(params))
    return out


def check_files(argv: Sequence[str]) -> None:
    """Every ``--params-file`` exists and is a YAML mapping (before ``rclpy.init``)."""
    for path in params_files(argv):
        file_params(path, "/")


def shipped_files(node_name: str, scenario=None) -> list[Path]:
    """The shipped parameter files of a node (its defaults): its own file, then ``graph.yaml``.
    ``node_name`` None: ``graph.yaml`` alone (the run parameters of ``/**``)."""
    cdir = config_dir()
    own = {"plant_node": (Path(scenario.plant_params_file) if scenario is not None and scenario.plant_params_file
                          else cdir / "plant.yaml"),
           "tcu_node": cdir / "tcu.yaml", "thermal_node": cdir / "thermal.yaml"}
    return ([own[node_name]] if node_name else []) + [cdir / "graph.yaml"]


class Layers:
    """Ordered ``(source, flat parameters)`` layers; later layers win key by key."""

    def __init__(self, layers: Iterable[tuple[str, Mapping[str, Any]]] = ()):
        self.layers = [(src, dict(flat)) for src, flat in layers]

    @classmethod
    def of(cls, files: Iterable[Path], fqn: str, cli: Mapping[str, Any] | None = None) -> "Layers":
        layers = [(str(f), file_params(Path(f), fqn)) for f in files]
        if cli:
            layers.append(("-p", dict(cli)))
        return cls(layers)

    def merged(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for _, flat in self.layers:
            out.update(flat)
        return out

    def source_of(self, key: str) -> str:
        for src, flat in reversed(self.layers):
            if key in flat:
                return src
        return " + ".join(src for src, _ in self.layers if src != "-p") or "<ros parameters>"

    def rebased(self, exc: ConfigError) -> ConfigError:
        """``exc`` of a :func:`from_mapping` on :data:`_SRC`, with the layer of its key as source."""
        msg = str(exc)
        if not msg.startswith(_SRC + ": "):
            return exc
        rest = msg[len(_SRC) + 2:]
        key = re.split(r"[:\[]", rest, maxsplit=1)[0]
        return ConfigError(f"{self.source_of(key)}: {rest}")


def load_block(argv: Sequence[str], node_name: str, block: Block, scenario=None):
    """The dataclass of ``block`` as the node ``node_name`` (root namespace) started with ``argv``
    loads it: the shipped files, every ``--params-file`` in order, then ``-p``; validated by
    :func:`clutch_core.config.from_mapping` (one-line :class:`ConfigError`).  For what the
    launcher needs of a node's parameters before the node runs (``clutch run``'s recorder
    follows ``graph.cpu_index`` of ``plant_node``)."""
    fqn = "/" + node_name
    layers = Layers.of([*shipped_files(node_name, scenario), *params_files(argv)], fqn, param_overrides(argv))
    prefix = f"{block.key}." if block.key else ""
    flat = {k[len(prefix):]: v for k, v in layers.merged().items() if k.startswith(prefix) and k in
            flat_schema(block.cls, prefix)}
    try:
        return from_mapping(block.cls, unflatten(flat), path=_SRC, prefix=prefix)
    except ConfigError as exc:
        raise layers.rebased(exc) from None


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


def _range_text(spec: Mapping[str, Any]) -> str:
    lo, hi = spec.get("lo"), spec.get("hi")
    if lo is None and hi is None:
        return ""
    lb = "(" if spec.get("lo_open") else "["
    rb = ")" if spec.get("hi_open") else "]"
    return f"{lb}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}{rb}"


def descriptor_for(name: str, spec: Mapping[str, Any]):
    """ParameterDescriptor: description ``[unit] meaning``, the range (also in the
    constraints text), read-only (every value is read once, at start)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    tp = spec["type"]
    lo, hi = spec.get("lo"), spec.get("hi")
    unit = spec.get("unit", "")
    rng = _range_text(spec)
    d = ParameterDescriptor(
        name=name,
        type=int(type_of(tp).value),
        description=f"[{unit}] {spec.get('description', '')}",
        additional_constraints=(f"range {rng} {unit}; " if rng else "")
        + "read-only: read once at start (set it with --params-file or -p and restart the node)",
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


def _default_value(tp: Any, value: Any) -> Any:
    """A shipped value as the declared default: ints of a float field as floats (so that
    ``ros2 param get`` shows the schema's type); anything odd is left for from_mapping."""
    if value is None:
        return None
    if tp is float and type(value) is int:
        return float(value)
    if typing.get_origin(tp) is tuple and isinstance(value, list):
        elem = typing.get_args(tp)[0]
        if elem is float and all(type(v) in (int, float) for v in value):
            return [float(v) for v in value]
        return list(value)
    return value


def declare_blocks(node, blocks: Iterable[Block], layers: Layers, defaults: Mapping[str, Any]) -> list[Any]:
    """Declare every leaf of each block's dataclass on ``node`` with its shipped default
    (``defaults``, flat) and descriptor; return the dataclasses of the values rcl gave the node.
    ``layers`` names the source of a bad value in the one-line :class:`ConfigError`."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    out = []
    for b in blocks:
        prefix = f"{b.key}." if b.key else ""
        values: dict[str, Any] = {}
        for name, spec in flat_schema(b.cls, prefix).items():
            desc = descriptor_for(name, spec)
            try:
                p = node.declare_parameter(name, _default_value(spec["type"], defaults.get(name)), desc)
            except (InvalidParameterValueException, InvalidParameterTypeException):
                v = parameter_override(node, name)
                v = defaults.get(name) if v is None else v
                raise ConfigError(f"{layers.source_of(name)}: {name}: {_plain(v)!r} out of range "
                                  f"({desc.additional_constraints.split(';')[0]})") from None
            if p.value is not None:
                values[name[len(prefix):]] = _plain(p.value)
        try:
            out.append(from_mapping(b.cls, unflatten(values), path=_SRC, prefix=prefix))
        except ConfigError as exc:
            raise layers.rebased(exc) from None
    return out


class NodeParams:
    """The parameters of one running node: its shipped defaults, then what rcl was given.

    ``argv``: the node's command line (``--params-file``, ``-p``); the sections that apply are
    those matching the node's fully qualified name, as rcl matches them."""

    def __init__(self, node, node_name: str, argv: Sequence[str]):
        self.node = node
        self.node_name = node_name
        self.fqn = node.get_fully_qualified_name()
        self.user = Layers.of(params_files(argv), self.fqn, param_overrides(argv))
        self.layers = Layers(self.user.layers)

    def declare(self, blocks: Iterable[Block], files: Sequence[Path]) -> list[Any]:
        """Declare ``blocks`` with the shipped ``files`` (sections of this node's kind) as defaults."""
        shipped = Layers.of(files, "/" + self.node_name)
        self.layers = Layers([*shipped.layers, *self.layers.layers])
        return declare_blocks(self.node, blocks, self.layers, shipped.merged())

    def check_unknown(self) -> None:
        """Refuse a key of any layer that the node did not declare (misspelled, or another node's)."""
        for src, flat in self.layers.layers:
            for key in flat:
                if not self.node.has_parameter(key):
                    raise ConfigError(f"{src}: {key}: unknown key (misspelled?)")
