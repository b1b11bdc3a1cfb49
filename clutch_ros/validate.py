"""Input validation of every message a node takes (issue #12): pure, no rclpy (unit-tested without ROS).

Each node decodes an incoming message (:mod:`clutch_ros.msgs`), then checks it here before
anything is applied.  A bad message raises :class:`Rejected` with one of :data:`KINDS`;
the node counts it (:class:`InputCounter`), never applies it, and reports the counts on
``diagnostics`` (WARN; ERROR for a foreign publisher) and in its final log line.

Kinds, checked in this order (the first one that fails is counted):

* ``bad_shape``: not decodable CDR, arrays not one entry per row, a row name twice;
* ``unknown_row``: a row missing, or a row the topic does not have (:mod:`clutch_core.topics`);
* ``non_finite``: NaN or +-inf in a value the receiver uses;
* ``out_of_range``: outside the plant's physical limits (:func:`clutch_plant.params.input_limits`:
  actuator stroke, engine torque curves, gears ``0..n_gears``, widened by the node's
  ``graph.input_range_margin``), a gear that is not an integer, a temperature <= 0 K;
* ``stamp_behind``: stamped at or before the last message accepted on the topic (old or duplicate);
* ``stamp_ahead``: stamped beyond the receiver's window: the plant knows its step ``k``
  exactly (lockstep: nothing after its stamp ``t_k``; real time: ``graph.stamp_window_s`` after it);
  the other nodes allow ``graph.stamp_window_s`` after their reference (the last measurement
  for an estimate, else the last message accepted from the same publisher);
* ``foreign_publisher``: a well-formed message from a writer that is not the expected node's
  (:class:`PublisherGate`: the writer's DDS gid against the publishers of the topic by node
  name) - the expected node's messages still win.

Time base: every check compares wire stamps with wire stamps (the receiver's stamped step or
the last accepted stamp), so it holds for both stamp bases: lockstep ``k*dt`` (sim time) and
real time ``t0 + k*dt`` (ROS time; ``t0`` the plant's node clock at step 0).  A node maps the
wire stamps to its steps with :class:`StepClock`.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable

__all__ = ["KINDS", "Rejected", "StepClock", "InputCounter", "PublisherGate", "StampGate", "TopicGate", "check_command",
           "check_measurement", "check_estimate", "check_gear", "joint_rows",
           "with_publisher"]

KINDS = ("bad_shape", "unknown_row", "non_finite", "out_of_range", "stamp_behind", "stamp_ahead",
         "foreign_publisher")

_isfinite = math.isfinite


class Rejected(ValueError):
    """A message that must not be used: ``kind`` (one of :data:`KINDS`) and what was wrong."""

    def __init__(self, kind: str, detail: str):
        super().__init__(f"{kind}: {detail}")
        self.kind = kind
        self.detail = detail


# -- values --------------------------------------------------------------------------------

def _in(name: str, value: float, lo: float, hi: float, margin: float) -> None:
    if not _isfinite(value):
        raise Rejected("non_finite", f"{name} = {value!r}")
    pad = margin * (hi - lo)
    if not lo - pad <= value <= hi + pad:
        raise Rejected("out_of_range", f"{name} = {value!r} outside [{lo:g}, {hi:g}]")


def check_gear(value: float, n_gears: int | None = None, name: str = "gear") -> int:
    """A gear row (a float on the wire) -> the gear, a whole number (``0..n_gears`` if given);
    :class:`Rejected` otherwise."""
    if not _isfinite(value):
        raise Rejected("non_finite", f"{name} = {value!r}")
    g = int(value)
    if g != value or g < 0 or (n_gears is not None and g > n_gears):
        raise Rejected("out_of_range", f"{name} = {value!r} not one of 0..{n_gears if n_gears is not None else 'n'}")
    return g


def joint_rows(names, arrays, expected) -> dict[str, int]:
    """Row name -> index of a decoded JointState whose rows must be exactly ``expected`` (any
    order) and whose three arrays have one entry per row; :class:`Rejected` otherwise."""
    n = len(names)
    if any(len(a) != n for a in arrays):
        raise Rejected("bad_shape", f"arrays of {[len(a) for a in arrays]} entries for {n} rows")
    idx = {r: i for i, r in enumerate(names)}
    if len(idx) != n:
        raise Rejected("bad_shape", "a row name appears twice")
    for r in expected:
        if r not in idx:
            raise Rejected("unknown_row", f"row {r!r} missing")
    if n != len(expected):
        raise Rejected("unknown_row", f"unknown row(s) {sorted(set(idx) - set(expected))}")
    return idx


def check_command(actuator_pos_m: float, engine_torque_nm: float, gear: float, limits, margin: float) -> int:
    """The rows of a command the plant applies; returns the gear.  ``limits``:
    :class:`clutch_plant.params.InputLimits`; ``margin``: fraction of each range allowed beyond it."""
    _in("actuator position command [m]", actuator_pos_m, 0.0, limits.stroke_m, margin)
    _in("engine torque request [N m]", engine_torque_nm, limits.torque_min_nm, limits.torque_max_nm, margin)
    return check_gear(gear, limits.n_gears, "gear command")


def check_measurement(meas, limits, margin: float) -> None:
    """A :class:`clutch_core.interface.TcuMeasurement` (speeds finite, the rest in the plant's limits)."""
    for name in ("omega_engine_rad_s", "omega_clutch_rad_s"):
        v = getattr(meas, name)
        if not _isfinite(v):
            raise Rejected("non_finite", f"{name} = {v!r}")
    _in("bearing position [m]", meas.actuator_pos_m, 0.0, limits.stroke_m, margin)
    _in("engine torque [N m]", meas.engine_torque_nm, limits.torque_min_nm, limits.torque_max_nm, margin)
    check_gear(meas.gear, limits.n_gears, "gear")


def check_estimate(interface_k: float, cushion_k: float) -> None:
    """The observer's estimate [K]: finite and above absolute zero."""
    for name, v in (("interface [K]", interface_k), ("cushion [K]", cushion_k)):
        if not _isfinite(v):
            raise Rejected("non_finite", f"{name} = {v!r}")
        if v <= 0.0:
            raise Rejected("out_of_range", f"{name} = {v!r} <= 0 K")


# -- stamps and publishers -------------------------------------------------------------------

class PublisherGate:
    """Accepts the messages of the writers of ``expected_node`` on a topic, by DDS gid.

    ``lookup()`` -> iterable of (node_name, gid bytes) of the topic's publishers (the node:
    ``get_publishers_info_by_topic``); it is called only for a gid not seen before, so a
    restarted ``expected_node`` (a new writer) is trusted too and a foreign writer costs one
    lookup.  ``gid`` None (no gid available): trusted.
    """

    def __init__(self, expected_node: str, lookup: Callable[[], Iterable[tuple[str, bytes]]]):
        self.expected_node = expected_node
        self._lookup = lookup
        self._known: dict[bytes, bool] = {}
        self.foreign_nodes: dict[bytes, str] = {}

    def trusted(self, gid: bytes | None) -> bool:
        if gid is None:
            return True
        ok = self._known.get(gid)
        if ok is None:
            names = {g: n for n, g in self._lookup()}
            ok = names.get(gid) == self.expected_node
            if gid in names or ok:          # an unlisted gid is looked up again next time
                self._known[gid] = ok
            if not ok:
                self.foreign_nodes[gid] = names.get(gid, "<not yet discovered>")
        return ok


class StepClock:
    """Wire stamps <-> a node's step time ``k*dt`` (``stamp = t0 + k*dt``).

    Lockstep: ``t0 = 0`` (sim time).  Real time: ``t0`` is learnt from the first accepted
    message of the plant's time base (:meth:`learn`): in a run's start that is measurement 0
    (the start gates make it every reader's first message), so ``t0`` is the plant's exactly.
    A node that (re)joins mid-run takes its first message as its step 0: its step counter is
    offset, its stamps (``t0 + k*dt``) are still the wire's.
    """

    def __init__(self, realtime: bool):
        self.epoch_ns: int | None = None if realtime else 0

    @property
    def known(self) -> bool:
        return self.epoch_ns is not None

    def learn(self, stamp_ns: int) -> None:
        if self.epoch_ns is None:
            self.epoch_ns = int(stamp_ns)

    def step_ns(self, stamp_ns: int) -> int:
        """Wire stamp -> ``k*dt`` (the epoch must be known)."""
        return stamp_ns - self.epoch_ns

    def stamp_ns(self, step_ns: int) -> int:
        """``k*dt`` -> wire stamp (before the epoch is known: ``k*dt``)."""
        return step_ns + (self.epoch_ns or 0)


class StampGate:
    """Stamp checks of one topic (see the module docstring); :meth:`admit` raises :class:`Rejected`."""

    def __init__(self, window_ns: int):
        self.window_ns = int(window_ns)
        self.last_ns: int | None = None
        self.last_gid: bytes | None = None
        self._ahead_ns: int | None = None

    def check(self, stamp_ns: int, gid: bytes | None, trusted: bool, reference_ns: int | None = None,
              window_ns: int | None = None) -> None:
        """``reference_ns``: the receiver's own 'now' on the stamp time base (None: the last
        message accepted from the same writer); a trusted new writer (a restarted node) may
        start anywhere ahead of the last stamp."""
        w = self.window_ns if window_ns is None else window_ns
        last = self.last_ns
        if last is not None and stamp_ns <= last:
            raise Rejected("stamp_behind", f"stamp {stamp_ns} ns <= last accepted {last} ns")
        if reference_ns is not None:
            if stamp_ns > reference_ns + w:
                raise Rejected("stamp_ahead", f"stamp {stamp_ns} ns > {reference_ns} ns + window {w} ns")
        elif last is not None and (gid == self.last_gid or not trusted) and stamp_ns > last + w:
            # relative to the writer's last message: a trusted writer that really jumped (the
            # next message is beyond the rejected one) is followed after one rejection, so
            # the stream never stays locked out
            ahead = self._ahead_ns
            if not (trusted and ahead is not None and stamp_ns > ahead):
                if trusted:
                    self._ahead_ns = stamp_ns
                raise Rejected("stamp_ahead", f"stamp {stamp_ns} ns > last {last} ns + window {w} ns")

    def accept(self, stamp_ns: int, gid: bytes | None) -> None:
        self.last_ns = stamp_ns
        self.last_gid = gid
        self._ahead_ns = None


class TopicGate:
    """The stamp and writer checks of one topic, run after the content checks: :meth:`admit`."""

    def __init__(self, expected_node: str, lookup: Callable[[], Iterable[tuple[str, bytes]]], window_ns: int):
        self.publishers = PublisherGate(expected_node, lookup)
        self.stamps = StampGate(window_ns)

    @property
    def last_ns(self) -> int | None:
        return self.stamps.last_ns

    def foreign_nodes(self) -> list[str]:
        return list(self.publishers.foreign_nodes.values())

    def admit(self, stamp_ns: int, gid: bytes | None, reference_ns: int | None = None,
              window_ns: int | None = None) -> None:
        """Stamp (:meth:`StampGate.check`), then writer; accepted if both pass, else :class:`Rejected`."""
        trusted = self.publishers.trusted(gid)
        self.stamps.check(stamp_ns, gid, trusted, reference_ns, window_ns)
        if not trusted:
            raise Rejected("foreign_publisher", f"writer of node {self.publishers.foreign_nodes[gid]!r}")
        self.stamps.accept(stamp_ns, gid)


def with_publisher(handler):
    """Mark a raw-subscription handler ``handler(data, gid)``: the node's wait set
    (:class:`clutch_ros.lockstep.Poller`) then passes the writer's DDS gid with the bytes."""
    handler.wants_publisher = True
    return handler


class InputCounter:
    """Rejected messages per kind (:data:`KINDS`), for ``diagnostics`` and the final log line."""

    def __init__(self):
        self.counts = dict.fromkeys(KINDS, 0)
        self.total = 0
        self._reported = 0
        self.last_detail = ""

    def reject(self, exc: Rejected, topic: str) -> None:
        self.counts[exc.kind] += 1
        self.total += 1
        self.last_detail = f"{topic}: {exc}"

    def report_due(self) -> bool:
        """True once after each change of the counts (the node then publishes them)."""
        if self.total == self._reported:
            return False
        self._reported = self.total
        return True

    def level(self) -> str:
        if self.counts["foreign_publisher"]:
            return "error"
        return "warn" if self.total else "ok"

    def message(self, foreign_nodes: Iterable[str] = ()) -> str:
        if not self.total:
            return "inputs valid"
        text = f"{self.total} input message(s) rejected (last: {self.last_detail})"
        nodes = sorted(set(foreign_nodes))
        if self.counts["foreign_publisher"]:
            text = f"foreign publisher(s) {', '.join(nodes) or '?'} on a control topic; " + text
        return text

    def values(self) -> dict:
        return {f"rejected_{k}": v for k, v in self.counts.items()} | {"rejected_total": self.total}

    def summary(self) -> str:
        return ", ".join(f"{k} {v}" for k, v in self.counts.items() if v) or "none"
