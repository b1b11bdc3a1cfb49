"""Direct CDR encoding of the graph's per-step messages (no rclpy message objects).

Publishing an rclpy message object costs ~70 us in Python (building the object, then the
rosidl C conversion and serialization inside ``publish``); publishing the same message as
its serialized bytes costs ~3 us plus the encoding here (~3 us with ``struct``).  The
per-step topics (``measurements``, ``commands``, truth, temperatures, ``/clock``) are
therefore encoded here and published with ``Publisher.publish(bytes)``.

Encoding: OMG CDR (XCDR1) little-endian as rmw_fastrtps writes it: the 4-byte
encapsulation header ``00 01 00 00``, then the fields, each aligned to its size relative
to the end of the header (strings: ``uint32`` length including the NUL, the bytes, NUL;
sequences: ``uint32`` count then the elements), padding bytes zero.  The bytes are
identical to ``rclpy.serialization.serialize_message`` of the same message
(``test_ros_mechanics.py::test_direct_cdr_encoding_is_byte_identical_to_rclpy``), so the
bag content does not depend on which path published it.
"""

from __future__ import annotations

import struct

__all__ = ["joint_state", "clock", "temperature", "diagnostic_array", "StringTable"]

_HEAD = b"\x00\x01\x00\x00"
_II = struct.Struct("<iI")
_I = struct.Struct("<I")


def _string(s: bytes) -> bytes:
    return _I.pack(len(s) + 1) + s + b"\x00"


def _pad(n: int, align: int) -> bytes:
    return b"\x00" * ((-n) % align)


class StringTable:
    """The constant part of a JointState after the stamp: frame_id and the row names."""

    __slots__ = ("prefix", "n", "_dbl")

    def __init__(self, rows, frame_id: str = ""):
        body = _string(frame_id.encode())
        body += _pad(8 + len(body), 4) + _I.pack(len(rows))
        for r in rows:
            body += _pad(8 + len(body), 4) + _string(r.encode())
        # body starts at offset 8 (after the stamp); the position count is 4-aligned
        body += _pad(8 + len(body), 4)
        self.prefix = body
        self.n = len(rows)
        self._dbl = struct.Struct(f"<{self.n}d")


def joint_state(table: StringTable, stamp_ns: int, position, velocity, effort) -> bytes:
    """``sensor_msgs/JointState`` (every array has ``len(rows)`` entries)."""
    n = table.n
    out = bytearray(_HEAD)
    out += _II.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
    out += table.prefix
    dbl = table._dbl
    for arr in (position, velocity, effort):
        out += _I.pack(n)
        out += _pad(len(out) - 4, 8)
        out += dbl.pack(*arr)
    return bytes(out)


def clock(stamp_ns: int) -> bytes:
    """``rosgraph_msgs/Clock``."""
    return _HEAD + _II.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)


_TEMP_CACHE: dict[str, bytes] = {}
_DD = struct.Struct("<dd")


def temperature(temp_c: float, stamp_ns: int, frame_id: str) -> bytes:
    """``sensor_msgs/Temperature`` (``temp_c`` in degrees Celsius, variance 0)."""
    mid = _TEMP_CACHE.get(frame_id)
    if mid is None:
        mid = _string(frame_id.encode())
        mid += _pad(8 + len(mid), 8)
        _TEMP_CACHE[frame_id] = mid
    return _HEAD + _II.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000) + mid + _DD.pack(temp_c, 0.0)


def diagnostic_array(stamp_ns: int, level: int, name: str, message: str, hardware_id: str,
                     values) -> bytes:
    """``diagnostic_msgs/DiagnosticArray`` with one status (``values``: (key, value) strings).

    Encoded here, not by rclpy, for its zero padding: rmw's serialization of a message object
    leaves whatever its buffer held in the padding after a string, so two runs with the same
    diagnostics gave different bytes (the determinism test compares the bag bytes)."""
    out = bytearray(_HEAD)
    out += _II.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)
    out += _string(b"")                          # frame_id
    out += _pad(len(out) - 4, 4) + _I.pack(1)    # one status
    out += bytes((level,))
    for text in (name, message, hardware_id):
        out += _pad(len(out) - 4, 4) + _string(text.encode())
    out += _pad(len(out) - 4, 4) + _I.pack(len(values))
    for k, v in values:
        out += _pad(len(out) - 4, 4) + _string(k.encode())
        out += _pad(len(out) - 4, 4) + _string(v.encode())
    return bytes(out)


# -- decoding (raw subscriptions: ~5 us instead of ~30 us for taking a message object) ------



def _align(off: int, a: int) -> int:
    # offsets in the buffer include the 4-byte encapsulation header; alignment is relative to it
    return off + ((-(off - 4)) % a)


def parse_joint_state(data: bytes):
    """CDR ``sensor_msgs/JointState`` -> (stamp_ns, names, position, velocity, effort)."""
    if data[:2] != b"\x00\x01":
        raise ValueError("not little-endian CDR")
    sec, nsec = _II.unpack_from(data, 4)
    off = 12
    (ln,) = _I.unpack_from(data, off)
    off += 4 + ln                               # frame_id (ignored)
    off = _align(off, 4)
    (n,) = _I.unpack_from(data, off)
    off += 4
    names = []
    for _ in range(n):
        off = _align(off, 4)
        (ln,) = _I.unpack_from(data, off)
        names.append(data[off + 4:off + 3 + ln].decode())
        off += 4 + ln
    arrays = []
    for _ in range(3):
        off = _align(off, 4)
        (m,) = _I.unpack_from(data, off)
        off += 4
        if m:
            off = _align(off, 8)
        arrays.append(struct.unpack_from(f"<{m}d", data, off))
        off += 8 * m
    return sec * 1_000_000_000 + nsec, names, arrays[0], arrays[1], arrays[2]
