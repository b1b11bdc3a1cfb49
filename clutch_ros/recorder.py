"""Bag recorder: raw (serialized CDR) subscriptions written to a rosbag2 with ``rosbags``.

The bag is a rosbag2 directory (``metadata.yaml`` version 9, one MCAP file with zstd
chunks) written by :class:`rosbags.rosbag2.Writer` from the serialized bytes as they came
off the wire (no deserialize/serialize round trip).  The log time of a message is its
``header.stamp`` (``/clock``: its ``clock``), i.e. simulated time in integer ns, so two
lockstep runs give identical bags; unstamped messages (the latched graph/parameters) are logged at 0.

``rosbags`` writes ``metadata.yaml`` and the MCAP summary at :meth:`BagRecorder.close`;
``clutch run`` closes the bag on SIGINT/SIGTERM too, so a stopped run leaves a bag that
opens and holds every message received up to the stop.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Mapping

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

from clutch_ros.msgs import recorder_qos

__all__ = ["BagRecorder", "raw_stamp_ns", "STAMPED_TYPES"]

#: message types whose first field is a builtin_interfaces/Time (header.stamp or clock)
STAMPED_TYPES = {
    "rosgraph_msgs/msg/Clock", "sensor_msgs/msg/JointState", "sensor_msgs/msg/Temperature",
    "diagnostic_msgs/msg/DiagnosticArray",
}


def raw_stamp_ns(data: bytes) -> int:
    """Time at the start of a CDR payload (after the 4-byte encapsulation header) [ns]."""
    endian = "<" if data[1] == 1 else ">"
    sec, nsec = struct.unpack_from(endian + "iI", data, 4)
    return sec * 1_000_000_000 + nsec


class BagRecorder:
    """Record ``topic_types`` from ``node`` into a new rosbag2 at ``path``."""

    def __init__(self, node, path: str | Path, topic_types: Mapping[str, str], depth: int,
                 custom: Mapping[str, str] | None = None, compress: bool = True):

        self.path = Path(path)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for k, v in (custom or {}).items():
            self.writer.set_custom_data(k, v)
        self.writer.open()
        self._store = get_typestore(Stores.ROS2_JAZZY)
        self._node = node
        self._qos = recorder_qos(depth)
        self.counts: dict[str, int] = {}
        self.last_stamp_ns: dict[str, int] = {}
        self.latest_ns = 0
        self.subscriptions = []
        self._closed = False
        for topic, typename in topic_types.items():
            self.add(topic, typename)

    def add(self, topic: str, typename: str) -> None:
        """Record one more topic (a new raw subscription and bag connection)."""
        import importlib

        conn = self.writer.add_connection(topic, typename, typestore=self._store)
        pkg, _, name = typename.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
        stamped = typename in STAMPED_TYPES
        sub = self._node.create_subscription(cls, topic, lambda m: None, self._qos, raw=True)
        self.subscriptions.append((sub, self._handler(topic, conn, stamped)))
        self.counts[topic] = 0

    def _handler(self, topic, conn, stamped):
        def on_raw(data: bytes) -> None:
            if self._closed:
                return
            if stamped:
                ts = raw_stamp_ns(data)
                self.latest_ns = max(self.latest_ns, ts)
            else:
                # unstamped = the latched run-level message (graph/parameters): valid from the
                # start of the run, logged at 0.  (Not "the latest stamp seen": when a latched
                # sample arrives relative to the stamped stream depends on discovery timing,
                # which made two sim-time bags differ.)  Both readers order by log time.
                ts = 0
            self.writer.write(conn, ts, data)
            self.counts[topic] += 1
            self.last_stamp_ns[topic] = ts
        return on_raw

    def has_stamp(self, topic: str, stamp_ns: int) -> bool:
        return self.last_stamp_ns.get(topic, -1) >= stamp_ns

    def total(self) -> int:
        return sum(self.counts.values())

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.writer.close()

