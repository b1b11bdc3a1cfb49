"""Bag recorder: raw (serialized CDR) subscriptions written to a rosbag2 with ``rosbags``.

The bag is a rosbag2 directory (``metadata.yaml`` version 9, one MCAP file with zstd
chunks) written by :class:`rosbags.rosbag2.Writer` from the serialized bytes as they came
off the wire (no deserialize/serialize round trip), so ``ros2 bag play`` can replay it as
``ros2 bag record`` would have written it:

* **topic names** fully qualified (``/measurements``, ``/car1/commands`` for a recorder
  node in ``/car1``): each name is resolved in the recorder node's namespace
  (``Node.resolve_topic_name``); the recorder's own bookkeeping (``counts``,
  ``last_stamp_ns``) stays keyed by the names it was given;
* **log time = receive time**: the recorder node's clock when the message is taken, i.e. ROS
  time: simulated time (the last ``/clock`` it received) for a node with
  ``use_sim_time`` (a lockstep run), the system clock otherwise (a real-time run); never
  before the previous message's log time (a clock stepping back is held, so the MCAP file
  stays in log-time order).  The payload, header stamp included, is untouched.  In lockstep
  the log time of a message depends on when the last ``/clock`` arrived, so two runs give
  identical *payloads* per topic, not identical log times: analysis orders by header stamp;
* **offered QoS per topic** (``offered_qos_profiles``): the QoS of every publisher of the
  topic when the recorder subscribed (``Node.get_publishers_info_by_topic``; DDS discovery
  carries no history or depth: ``unknown`` / 0, as in a rosbag2 Jazzy bag);
* **subscription QoS adapted to the offers**, as ``ros2 bag record`` does
  (``Rosbag2QoS::adapt_request_to_offers``): reliable if every publisher is reliable, else
  best effort; transient-local if every publisher is, else volatile.  A topic is subscribed
  once its first publisher is discovered; :meth:`BagRecorder.refresh` re-checks the graph
  every ``refresh_s`` (rosbag2: ``--topic-polling-interval``, 100 ms; the publisher count
  of each topic, about 0.2 ms of CPU for the graph's 21 topics, and the publishers' QoS only
  where the count changed), and a publisher that
  joins later with a QoS the subscription cannot match (a volatile ``ros2 topic pub`` on a
  transient-local topic, a best-effort one on a reliable topic) gets a second, compatible
  subscription: both are taken until the new one has matched every publisher, a message
  received on both is written once, then the old one goes (rosbag2 only warns there, and
  loses that publisher's messages).

``rosbags`` writes ``metadata.yaml`` and the MCAP summary at :meth:`BagRecorder.close`;
``clutch run`` closes the bag on SIGINT/SIGTERM too, so a stopped run leaves a bag that
opens and holds every message received up to the stop.
"""

from __future__ import annotations

import importlib
import time
from collections import Counter
from pathlib import Path
from typing import Mapping

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

from clutch_analysis.bag import STAMPED_TYPES, cdr_stamp_ns

__all__ = ["BagRecorder", "raw_stamp_ns", "STAMPED_TYPES", "request_qos", "offered_qos", "compatible"]

#: a re-subscription's overlap ends at the latest this long after it started [s]
_OVERLAP_MAX_S = 2.0
#: payloads taken from one of two overlapping subscriptions are remembered this long [s]
_DEDUP_HOLD_S = 1.0


raw_stamp_ns = cdr_stamp_ns       # (the recorder's name for it)


def request_qos(offers, depth: int) -> QoSProfile:
    """The subscription QoS for publishers offering ``offers`` (rclpy QoSProfiles), as
    ``ros2 bag record``: reliable / transient-local only if every publisher offers it."""
    reliable = bool(offers) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    latched = bool(offers) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def compatible(sub: QoSProfile, offer) -> bool:
    """Whether a subscription with QoS ``sub`` receives from a publisher offering ``offer``
    (reliability and durability: the policies the graph sets)."""
    if sub.reliability == ReliabilityPolicy.RELIABLE and offer.reliability != ReliabilityPolicy.RELIABLE:
        return False
    return not (sub.durability == DurabilityPolicy.TRANSIENT_LOCAL
                and offer.durability != DurabilityPolicy.TRANSIENT_LOCAL)


def _qos_time(d) -> QosTime:
    ns = int(d.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def offered_qos(q) -> Qos:
    """rclpy QoSProfile of a discovered publisher -> the rosbags ``Qos`` of the bag's
    ``offered_qos_profiles`` (the enums have the same values in rmw, rclpy and rosbags)."""
    return Qos(history=QosHistory(int(q.history)), depth=int(q.depth),
               reliability=QosReliability(int(q.reliability)), durability=QosDurability(int(q.durability)),
               deadline=_qos_time(q.deadline), lifespan=_qos_time(q.lifespan),
               liveliness=QosLiveliness(int(q.liveliness)),
               liveliness_lease_duration=_qos_time(q.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


class _Topic:
    """One recorded topic: its bag connection and its (one or two) subscriptions."""

    def __init__(self, key: str, name: str, typename: str):
        self.key = key                     # the name the recorder was given (bookkeeping)
        self.name = name                   # fully qualified (the bag's)
        self.typename = typename
        pkg, _, cls = typename.split("/")
        self.cls = getattr(importlib.import_module(f"{pkg}.msg"), cls)
        self.stamped = typename in STAMPED_TYPES
        self.conn = None
        self.subs: list[tuple[object, QoSProfile]] = []   # newest last
        self.overlap_since = None          # monotonic time a second subscription was made
        self.seen: list[Counter] = []      # per subscription during an overlap: payloads not yet seen on the other
        self.hold_until = 0.0
        self.n_pub = -1                    # publishers at the last check


class BagRecorder:
    """Record ``topic_types`` (name -> rosbags type name) from ``node`` into a new rosbag2 at
    ``path``.  ``subscriptions`` lists (subscription, handler) for a
    :class:`clutch_ros.lockstep.Poller` (the node's ``/clock`` time-source subscription first,
    when it has one); after :meth:`refresh` or :meth:`add` returned True it has changed and the
    caller builds its poller again."""

    def __init__(self, node, path: str | Path, topic_types: Mapping[str, str], depth: int,
                 custom: Mapping[str, str] | None = None, compress: bool = True, refresh_s: float = 0.1):

        self.path = Path(path)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:
            self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for k, v in (custom or {}).items():
            self.writer.set_custom_data(k, v)
        self.writer.open()
        self._store = get_typestore(Stores.ROS2_JAZZY)
        self._node = node
        self._clock = node.get_clock()
        self._depth = depth
        self._refresh_s = refresh_s
        self._next_refresh = 0.0
        self._topics: dict[str, _Topic] = {}
        self.counts: dict[str, int] = {}
        self.last_stamp_ns: dict[str, int] = {}      # header stamp of the last message per topic
        self.first_stamp_ns: dict[str, int] = {}     # ... and of the first one
        self.latest_ns = 0                           # the latest header stamp seen
        self.last_log_ns = 0                         # the last log time written
        self.resubscriptions = 0
        self.subscriptions: list = []
        self._closed = False
        for topic, typename in topic_types.items():
            self._topics[topic] = _Topic(topic, node.resolve_topic_name(topic), typename)
            self.counts[topic] = 0
        self.refresh(force=True)

    # -- graph ------------------------------------------------------------------------------

    def add(self, topic: str, typename: str) -> bool:
        """Record one more topic (subscribed now if it has a publisher, else once one is
        discovered); True if ``subscriptions`` changed."""
        if topic not in self._topics:
            self._topics[topic] = _Topic(topic, self._node.resolve_topic_name(topic), typename)
            self.counts[topic] = 0
        return self.refresh(force=True)

    def refresh(self, force: bool = False) -> bool:
        """Re-check the publishers of every topic (at most every ``refresh_s`` unless
        ``force``): subscribe to newly published topics, add a compatible subscription for a
        publisher the current one cannot match, end finished overlaps.  True if
        ``subscriptions`` changed."""
        now = time.monotonic()
        if self._closed or (not force and now < self._next_refresh):
            return False
        self._next_refresh = now + self._refresh_s
        changed = False
        for tp in self._topics.values():
            n_pub = self._node.count_publishers(tp.name)
            if n_pub == tp.n_pub and tp.overlap_since is None and not (tp.hold_until and now > tp.hold_until):
                continue            # nothing changed (the count: ~10x cheaper than the infos)
            tp.n_pub = n_pub
            infos = self._node.get_publishers_info_by_topic(tp.name)
            offers = [i.qos_profile for i in infos]
            if not tp.subs:
                if not offers:
                    tp.n_pub = -1           # (counted but not yet listed: look again next time)
                else:
                    self._subscribe(tp, request_qos(offers, self._depth))
                    tp.conn = self.writer.add_connection(tp.name, tp.typename, typestore=self._store,
                                                         offered_qos_profiles=[offered_qos(q) for q in offers])
                    changed = True
                continue
            if tp.overlap_since is not None:
                newest = tp.subs[-1][0]
                if newest.get_publisher_count() >= len(offers) or now - tp.overlap_since > _OVERLAP_MAX_S:
                    for old, _ in tp.subs[:-1]:
                        self._node.destroy_subscription(old)
                    tp.subs = tp.subs[-1:]
                    tp.seen = tp.seen[:1]      # the old one's copies the new one may still bring
                    tp.overlap_since = None
                    tp.hold_until = now + _DEDUP_HOLD_S
                    changed = True
                continue
            if tp.hold_until and now > tp.hold_until:
                tp.seen, tp.hold_until = [], 0.0
            qos = tp.subs[-1][1]
            if any(not compatible(qos, o) for o in offers):
                # a publisher this subscription cannot match: a second one, volatile (the
                # latched history was taken by the first), best effort if any offer is
                want = request_qos(offers, self._depth)
                want.durability = DurabilityPolicy.VOLATILE
                tp.seen = [Counter(), Counter()]
                tp.overlap_since = now
                self._subscribe(tp, want)
                self.resubscriptions += 1
                changed = True
        if changed:
            self._build()
        return changed

    def _subscribe(self, tp: _Topic, qos: QoSProfile) -> None:
        sub = self._node.create_subscription(tp.cls, tp.name, lambda m: None, qos, raw=True)
        tp.subs.append((sub, qos))

    def _build(self) -> None:
        subs = [(s, s.callback) for s in self._node.subscriptions
                if s.topic_name == "/clock" and not s.raw]          # the time source's (use_sim_time)
        for tp in self._topics.values():
            for i, (sub, _) in enumerate(tp.subs):
                subs.append((sub, self._handler(tp, i)))
        self.subscriptions = subs

    # -- messages -----------------------------------------------------------------------------

    def _handler(self, tp: _Topic, index: int):
        def on_raw(data: bytes) -> None:
            if self._closed:
                return
            if tp.seen and not self._first_copy(tp, index, data):
                return
            log_ns = max(self._clock.now().nanoseconds, self.last_log_ns)
            self.last_log_ns = log_ns
            self.writer.write(tp.conn, log_ns, data)
            self.counts[tp.key] += 1
            if tp.stamped:
                ts = raw_stamp_ns(data)
                self.latest_ns = max(self.latest_ns, ts)
            else:
                ts = 0              # unstamped: the latched run-level graph/parameters
            self.last_stamp_ns[tp.key] = ts
            self.first_stamp_ns.setdefault(tp.key, ts)
        return on_raw

    @staticmethod
    def _first_copy(tp: _Topic, index: int, data: bytes) -> bool:
        """During (and shortly after) an overlap of two subscriptions: False for the second
        copy of a payload already written from the other one."""
        data = bytes(data)
        if len(tp.seen) == 1:                       # overlap over: only the old one's copies wait
            c = tp.seen[0]
            if c[data]:
                c[data] -= 1
                return False
            return True
        mine, other = tp.seen[index], tp.seen[1 - index]
        if other[data]:
            other[data] -= 1
            return False
        mine[data] += 1
        return True

    def matched(self) -> bool:
        """Every subscription matched with every publisher discovered on its topic (a message
        a volatile publisher sends from now on reaches the bag)."""
        for tp in self._topics.values():
            n = self._node.count_publishers(tp.name)
            if n and (not tp.subs or tp.subs[-1][0].get_publisher_count() < n):
                return False
        return True

    def has_stamp(self, topic: str, stamp_ns: int) -> bool:
        return self.last_stamp_ns.get(topic, -1) >= stamp_ns

    def total(self) -> int:
        return sum(self.counts.values())

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.writer.close()
