"""docs/ros.md "Interface contract" is the layout the code publishes (issue #12).

The table (topic, type, row, field, quantity, unit) is parsed from the doc and compared with
the messages the builders of ``clutch_ros/msgs.py`` make from inputs with a distinct value per
quantity: every (row, field) the table names carries exactly that quantity, every other cell
is NaN, the rows are ``clutch_core.topics``' constants in that order, each array one entry per
row, and the unit is the one the quantity's name carries.  A layout change without the doc
(or the reverse) fails here.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from types import SimpleNamespace

import pytest

from clutch_core import topics as T
from clutch_core.interface import PlantOutput, TcuCommand, TcuMeasurement, ThermalState

DOC = Path(__file__).resolve().parent.parent / "docs" / "ros.md"
FIELDS = ("position", "velocity", "effort")

#: unit by the name's suffix (longest first), the naming rule of STYLE.md
SUFFIX_UNITS = (("_rad_s", "rad/s"), ("_w_m2", "W/m^2"), ("_m_s2", "m/s^2"), ("_m_s", "m/s"), ("_nm", "N m"),
                ("_k", "K"), ("_w", "W"), ("_j", "J"), ("_m", "m"))


def _unit(name: str) -> str:
    for suffix, unit in SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return "-"


def _doc_table() -> list[tuple[str, str, str, str, str, str]]:
    text = DOC.read_text()
    sec = text.split("\n## Interface contract\n", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in sec.splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) == 6 and cells[0] not in ("topic",) and not set(cells[0]) <= set("-"):
            rows.append(tuple(cells))
    assert rows, "no table under 'Interface contract'"
    return rows


def _fill(cls, start: float, names: dict):
    """An instance of dataclass ``cls`` with a distinct value per field; records value -> name."""
    kw = {}
    for i, f in enumerate(dataclasses.fields(cls)):
        v = start + i
        if f.type in (int, "int"):
            v = int(v)
        elif f.type in (bool, "bool"):
            kw[f.name] = True              # carried as 1.0 (no fill is 1): "locked"
            continue
        elif f.type in (str, "str"):
            kw[f.name] = "launch"          # TcuCommand.mode: carried as its code (mode_code)
            continue
        kw[f.name] = v
        names.setdefault(float(v), f.name)
    return cls(**kw)


def _code_messages():
    msgs_mod = pytest.importorskip("clutch_ros.msgs")          # needs the ROS message packages
    names: dict[float, str] = {1.0: "locked"}
    out = {}
    meas = _fill(TcuMeasurement, 11.0, names)
    out[T.MEASUREMENTS] = msgs_mod.measurement_msg(meas, 0)
    po = _fill(PlantOutput, 101.0, names)
    out[T.TRUTH_DRIVELINE] = msgs_mod.truth_driveline_msg(po, 0)
    th = _fill(ThermalState, 301.0, names)
    sample = SimpleNamespace(out=po, thermal=th, heat_power_w=401.0, heat_flux_w_m2=402.0, engagement=403,
                             clutch_energy_j=404.0, engine_work_j=405.0)
    names.update({401.0: "heat_power_w", 402.0: "heat_flux_w_m2", 403.0: "engagement",
                  404.0: "clutch_energy_j", 405.0: "engine_work_j", 406.0: "missed_deadlines"})
    out[T.TRUTH_CLUTCH_STATE] = msgs_mod.truth_clutch_state_msg(sample, 0, 406)
    out[T.OBSERVER_ESTIMATE] = msgs_mod.estimate_msg(th, 0)
    cmd = _fill(TcuCommand, 501.0, names)
    names.update({601.0: "slip_meas_rad_s", 602.0: "omega_engine_ref_rad_s", 603.0: "omega_clutch_ref_rad_s",
                  604.0: "mode_code"})
    out[T.COMMANDS] = msgs_mod.command_msg(cmd, 601.0, 0, refs=(602.0, 603.0), mode_code=604)
    return out, names


ROWS = {T.MEASUREMENTS: T.MEASUREMENT_ROWS, T.TRUTH_DRIVELINE: T.TRUTH_ROWS,
        T.TRUTH_CLUTCH_STATE: T.CLUTCH_STATE_ROWS, T.OBSERVER_ESTIMATE: T.ESTIMATE_ROWS,
        T.COMMANDS: T.COMMAND_ROWS}


def test_doc_table_names_every_joint_state_topic_with_its_type_and_the_si_unit_of_each_quantity():
    table = _doc_table()
    assert {r[0] for r in table} == set(ROWS)
    for topic, typ, row, field, qty, unit in table:
        assert typ == "sensor_msgs/JointState" and T.TOPIC_TYPES[topic] == "sensor_msgs/msg/JointState", topic
        assert field in FIELDS, (topic, row, field)
        assert unit == _unit(qty), f"{topic} {row}: {qty} is in {_unit(qty)}, the doc says {unit}"
    # rows in the code's order
    for topic, rows in ROWS.items():
        doc_rows = list(dict.fromkeys(r[2] for r in table if r[0] == topic))
        assert doc_rows == [r for r in rows if r in doc_rows], topic
        assert set(doc_rows) == set(rows), f"{topic}: rows {set(rows) ^ set(doc_rows)} not both in doc and code"


def test_doc_table_is_the_layout_the_builders_publish_and_every_other_cell_is_nan():
    msgs, names = _code_messages()
    want = {(r[0], r[2], r[3]): r[4] for r in _doc_table()}
    got = {}
    for topic, m in msgs.items():
        assert list(m.name) == list(ROWS[topic]), topic
        for field in FIELDS:
            arr = list(getattr(m, field))
            assert len(arr) == len(m.name), (topic, field)        # one entry per row
            for row, v in zip(m.name, arr):
                if math.isnan(v):
                    continue
                assert v in names, f"{topic} {row}.{field} = {v}: not one of the inputs"
                got[(topic, row, field)] = names[v]
    assert got == want


def test_the_section_states_the_measured_reason_without_dates():
    sec = DOC.read_text().split("\n## Interface contract\n", 1)[1].split("\n## ", 1)[0]
    assert "rosidl_default_generators" in sec and re.search(r"\d+ s\b", sec)
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b", sec)
