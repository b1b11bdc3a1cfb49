"""The parameter loader rejects bad YAML with one line naming the file and the field."""

from dataclasses import dataclass

import pytest

from clutch_core.config import ConfigError, flat_schema, flatten, load_section, param, unflatten


@dataclass(frozen=True)
class _Inner:
    radius_m: float = param("m", "a radius", 0.0, 1.0, lo_open=True)


@dataclass(frozen=True)
class _Outer:
    mass_kg: float = param("kg", "a mass", 0.0, None, lo_open=True)
    n: int = param("-", "a count", 1, 10)
    table: tuple[float, ...] = param("-", "a table")
    inner: _Inner = param("", "a section")

    def _validate(self):
        if self.n > len(self.table):
            raise ValueError("n: more than table entries")


GOOD = """
node:
  ros__parameters:
    mass_kg: 1450.0
    n: 2
    table: [1.0, 2.0]
    inner: {radius_m: 0.1}
"""


def _write(tmp_path, text):
    p = tmp_path / "p.yaml"
    p.write_text(text)
    return p


def test_good_file_loads_into_frozen_dataclass(tmp_path):
    obj = load_section(_write(tmp_path, GOOD), "node", _Outer)
    assert obj.mass_kg == 1450.0 and obj.inner.radius_m == 0.1 and obj.table == (1.0, 2.0)


@pytest.mark.parametrize("old,new,field", [
    ("mass_kg: 1450.0", "mass_kg: -3.0", "mass_kg"),
    ("mass_kg: 1450.0", "mass_kg: .nan", "mass_kg"),
    ("mass_kg: 1450.0", "mass_kg: abc", "mass_kg"),
    ("mass_kg: 1450.0", "mas_kg: 1450.0", "mas_kg"),
    ("radius_m: 0.1", "radius_m: 0.0", "inner.radius_m"),
    ("n: 2", "n: 2.5", "n"),
    ("n: 2", "n: 3", "n"),
    ("    table: [1.0, 2.0]\n", "", "table"),
])
def test_bad_value_names_file_and_field(tmp_path, old, new, field):
    p = _write(tmp_path, GOOD.replace(old, new))
    with pytest.raises(ConfigError) as exc:
        load_section(p, "node", _Outer)
    msg = str(exc.value)
    assert "\n" not in msg and str(p) in msg and f" {field}:" in msg


def test_missing_file_and_broken_yaml(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_section(tmp_path / "nope.yaml", "node", _Outer)
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_section(_write(tmp_path, "node: [unclosed"), "node", _Outer)
    with pytest.raises(ConfigError, match="missing section"):
        load_section(_write(tmp_path, "other: {}"), "node", _Outer)


def test_flat_schema_and_flatten_round_trip():
    schema = flat_schema(_Outer)
    assert schema["inner.radius_m"]["unit"] == "m" and schema["mass_kg"]["lo"] == 0.0
    nested = {"a": {"b": 1, "c": {"d": 2}}, "e": 3}
    assert unflatten(flatten(nested)) == nested
