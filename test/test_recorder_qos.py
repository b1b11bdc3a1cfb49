"""The recorder writes bags that ``ros2 bag play`` replays faithfully (issue #12).

A recorder node and publishers in this process (their own context, a private domain), in
``/car1``: a latched ``graph/parameters`` (transient-local, depth 1, published before the
recorder starts), a transient-local stream (today's graph streams), a volatile reliable
stream and a best-effort one (the QoS by kind of the graph's streams), then a foreign
*volatile* publisher joining the transient-local stream mid-recording (a ``ros2 topic pub``).
The bag is decoded by ``rosbags`` and by ``mcap`` + ``mcap-ros2-support``; checked: the
fully qualified names, ``offered_qos_profiles`` per topic (metadata.yaml and the MCAP channel)
equal to the publishers' QoS, the subscription QoS the recorder chose (rosbag2's rule), log
times non-decreasing and at reception (>= the header stamp, the same clock), every message
of every publisher recorded exactly once, the foreign one's included.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.ros

NS = "/car1"
N_STREAM = 60          # messages per stream publisher
N_FOREIGN = 12


def _joint(cls, stamp, k: int, name: str):
    m = cls()
    m.header.stamp = stamp
    m.name = [name]
    m.position = [float(k)]
    m.velocity = [float("nan")]
    m.effort = [float("nan")]
    return m


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from clutch_ros.launcher import allocate_domain
    from clutch_ros.lockstep import Poller
    from clutch_ros.recorder import BagRecorder

    lease = allocate_domain()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=lease.domain_id)
    bag = tmp_path_factory.mktemp("recorder") / "bag"

    def qos(rel, dur, depth):
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=rel, durability=dur)

    R, BE = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    TL, VOL = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE
    offered = {"graph/parameters": qos(R, TL, 1), "commands": qos(R, TL, 1000),
               "measurements": qos(R, VOL, 50), "timing": qos(BE, VOL, 50)}
    types = {"graph/parameters": "std_msgs/msg/String", "commands": "sensor_msgs/msg/JointState",
             "measurements": "sensor_msgs/msg/JointState", "timing": "diagnostic_msgs/msg/DiagnosticArray"}
    out = {"offered": offered}
    try:
        talker = rclpy.create_node("talker", namespace=NS, context=ctx)
        foreign = rclpy.create_node("foreign_pub", namespace=NS, context=ctx)
        rec_node = rclpy.create_node("recorder", namespace=NS, context=ctx)
        pubs = {t: talker.create_publisher({"std_msgs/msg/String": String, "sensor_msgs/msg/JointState": JointState,
                                            "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray}[types[t]], t, q)
                for t, q in offered.items()}
        pubs["graph/parameters"].publish(String(data="latched: 1"))   # before the recorder exists
        rec = BagRecorder(rec_node, bag, types, depth=1000)
        poller = Poller(rec_node, rec.subscriptions, sigint=False)
        clock = talker.get_clock()

        def spin(seconds, each=None):
            nonlocal poller
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                if each is not None:
                    each()
                poller.spin_once(0.01)
                if rec.refresh():
                    poller.destroy()
                    poller = Poller(rec_node, rec.subscriptions, sigint=False)

        spin(1.5)                                    # discovery; subscriptions made on it
        out["sub_qos"] = {t: [q for _, q in rec._topics[t].subs] for t in types}
        k = {"n": 0}

        def publish_streams():
            if k["n"] >= N_STREAM:
                return
            st = clock.now().to_msg()
            pubs["commands"].publish(_joint(JointState, st, k["n"], "talker"))
            pubs["measurements"].publish(_joint(JointState, st, k["n"], "talker"))
            d = DiagnosticArray()
            d.header.stamp = st
            pubs["timing"].publish(d)
            k["n"] += 1
            time.sleep(0.02)

        spin(0.6, publish_streams)
        # a foreign volatile publisher joins the transient-local stream, the talker goes on
        fpub = foreign.create_publisher(JointState, "commands", qos(R, VOL, 10))
        deadline = time.monotonic() + 5.0
        while fpub.get_subscription_count() < 1 and time.monotonic() < deadline:
            spin(0.05, publish_streams)
        fk = {"n": 0}

        def publish_both():
            publish_streams()
            if fk["n"] < N_FOREIGN:
                fpub.publish(_joint(JointState, clock.now().to_msg(), fk["n"], "foreign"))
                fk["n"] += 1

        spin(3.0, publish_both)
        while k["n"] < N_STREAM:
            publish_streams()
            spin(0.01)
        spin(1.0)
        poller.take_all()
        out["resubscriptions"] = rec.resubscriptions
        out["counts"] = dict(rec.counts)
        out["closed_ns"] = clock.now().nanoseconds
        rec.close()
        poller.destroy()
    finally:
        rclpy.shutdown(context=ctx)
        lease.release()
    out["bag"] = bag
    return out


def _rosbags(bag):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    msgs, qos = [], {}
    with Reader(bag) as r:
        for c in r.connections:
            qos[c.topic] = c.ext.offered_qos_profiles
        for c, t, raw in r.messages():
            msgs.append((c.topic, t, store.deserialize_cdr(raw, c.msgtype)))
    return msgs, qos


def test_topic_names_are_fully_qualified(recorded):
    meta = yaml.safe_load((recorded["bag"] / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    names = {t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]}
    assert names == {f"{NS}/{t}" for t in recorded["offered"]}


def test_offered_qos_per_topic_parses_and_matches_the_publisher_in_metadata_and_mcap(recorded):
    from mcap.reader import make_reader
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    bag = recorded["bag"]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    by_meta = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
               for t in meta["topics_with_message_count"]}
    with open(next(bag.glob("*.mcap")), "rb") as f:
        summary = make_reader(f).get_summary()
    by_mcap = {c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"]) for c in summary.channels.values()}
    _, by_rosbags = _rosbags(bag)
    rel = {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT: "best_effort"}
    dur = {DurabilityPolicy.TRANSIENT_LOCAL: "transient_local", DurabilityPolicy.VOLATILE: "volatile"}
    infinite = {"sec": 9223372036, "nsec": 854775807}
    for topic, q in recorded["offered"].items():
        name = f"{NS}/{topic}"
        assert by_meta[name] == by_mcap[name], name        # the rosbag2 Jazzy list, in both places
        (p,) = by_meta[name]                               # one publisher when the recorder subscribed
        assert (p["reliability"], p["durability"]) == (rel[q.reliability], dur[q.durability]), name
        # DDS discovery carries no history/depth (rosbag2 Jazzy writes the same)
        assert p["history"] == "unknown" and p["depth"] == 0
        assert p["deadline"] == p["lifespan"] == p["liveliness_lease_duration"] == infinite
        assert p["liveliness"] == "automatic" and p["avoid_ros_namespace_conventions"] is False
        (rq,) = by_rosbags[name]
        assert rq.reliability.name.lower() == p["reliability"] and rq.durability.name.lower() == p["durability"]


def test_subscription_qos_is_adapted_to_the_offers_as_rosbag2_does(recorded):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    sub = {t: (qs[0].reliability, qs[0].durability) for t, qs in recorded["sub_qos"].items()}
    R, BE = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    TL, VOL = DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE
    assert sub == {"graph/parameters": (R, TL), "commands": (R, TL), "measurements": (R, VOL), "timing": (BE, VOL)}
    assert recorded["resubscriptions"] == 1     # commands: the foreign volatile publisher


def test_every_publisher_recorded_once_the_latched_and_the_foreign_volatile_one_included(recorded):
    msgs, _ = _rosbags(recorded["bag"])
    by = {}
    for topic, _t, m in msgs:
        by.setdefault(topic, []).append(m)
    assert [m.data for m in by[f"{NS}/graph/parameters"]] == ["latched: 1"]
    for topic in ("commands", "measurements"):
        talker = [int(m.position[0]) for m in by[f"{NS}/{topic}"] if list(m.name) == ["talker"]]
        assert talker == list(range(N_STREAM)), topic      # each once, in order, none lost
    foreign = [int(m.position[0]) for m in by[f"{NS}/commands"] if list(m.name) == ["foreign"]]
    assert foreign == list(range(N_FOREIGN))
    assert len(by[f"{NS}/timing"]) >= 0.9 * N_STREAM    # best effort on one host: all but a few
    assert recorded["counts"]["commands"] == N_STREAM + N_FOREIGN


def test_log_time_is_the_receive_time_non_decreasing_and_after_the_header_stamp(recorded):
    msgs, _ = _rosbags(recorded["bag"])
    log = np.array([t for _, t, _ in msgs], dtype=np.int64)
    assert np.all(np.diff(log) >= 0)
    for topic, t, m in msgs:
        if hasattr(m, "header"):
            st = int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
            # same clock (system time): received after it was stamped, within the recording
            assert st <= t <= recorded["closed_ns"], topic
            assert t - st < 2_000_000_000, topic


def test_mcap_and_mcap_ros2_decode_the_same_messages_as_rosbags(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    msgs, _ = _rosbags(recorded["bag"])
    with open(next(recorded["bag"].glob("*.mcap")), "rb") as f:
        dec = [(ch.topic, m.log_time, d) for _, ch, m, d in
               make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert [(a, b) for a, b, _ in dec] == [(a, b) for a, b, _ in msgs]
    for (_, _, d), (_, _, m) in zip(dec, msgs):
        if hasattr(m, "position"):
            assert list(d.name) == list(m.name) and list(d.position) == list(m.position)


# -- a real-time graph run with a foreign volatile publisher on diagnostics ----------------

FOREIGN_DIAG = """
import sys, time
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
rclpy.init()
node = rclpy.create_node("foreign_diag")
pub = node.create_publisher(DiagnosticArray, "diagnostics",
                            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                       durability=DurabilityPolicy.VOLATILE))
end = time.monotonic() + 10.0
while pub.get_subscription_count() < 1 and time.monotonic() < end:     # the recorder's
    time.sleep(0.05)
for i in range(int(sys.argv[1])):
    a = DiagnosticArray()
    a.header.stamp = node.get_clock().now().to_msg()
    a.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name="foreign_diag", message=str(i))]
    pub.publish(a)
    time.sleep(0.05)
time.sleep(1.0)
print("sent", int(sys.argv[1]), "matched", pub.get_subscription_count(), flush=True)
"""


@pytest.fixture(scope="module")
def realtime_foreign(graph_runs):
    import subprocess
    import sys

    import ros_graph_runs as G

    state = {}

    def on_progress(sim_s, ctl):  # noqa: ARG001
        if sim_s >= 0.5 and "proc" not in state:
            state["proc"] = subprocess.Popen([sys.executable, "-c", FOREIGN_DIAG, str(N_FOREIGN)], env=G.env(),
                                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    res, bag = graph_runs("realtime_foreign_diag", realtime=True, on_progress=on_progress)
    out = state["proc"].communicate(timeout=60)[0] if "proc" in state else ""
    assert res["completed"], G.log_tail(res) + out
    assert f"sent {N_FOREIGN}" in out, out
    return res, bag


def test_realtime_run_records_a_foreign_volatile_publisher_once_per_message(realtime_foreign):
    from clutch_analysis.bag import raw_messages, read_bag

    _, bag = realtime_foreign
    data = read_bag(bag)
    foreign = [d[3] for d in data.diagnostics if d[1] == "foreign_diag"]
    assert foreign == [str(i) for i in range(N_FOREIGN)]
    # while the recorder had two subscriptions on diagnostics (from the foreign publisher's
    # match for at most 2 s, then 1 s of duplicate hold): every graph message once.  (Outside
    # it the plant may publish one report twice at the end: the same bytes, a node's doing.)
    diag = [(t, raw) for topic, _, t, raw in raw_messages(bag) if topic == "diagnostics"]
    t_f = [t for t, raw in diag if b"foreign_diag" in raw]
    window = [raw for t, raw in diag if t_f[0] - 3_000_000_000 <= t <= t_f[-1] + 3_000_000_000]
    assert len(window) > 3 * N_FOREIGN
    assert len(set(window)) == len(window), "diagnostics: a message recorded twice"


def test_realtime_log_time_is_receive_time_never_back_in_time_and_after_the_stamp(realtime_foreign):
    from clutch_analysis.bag import STAMPED_TYPES, cdr_stamp_ns, raw_messages

    _, bag = realtime_foreign
    last: dict[str, int] = {}
    prev = -1
    n = 0
    for topic, typ, t, raw in raw_messages(bag):
        assert t >= prev
        prev = t
        assert t >= last.get(topic, -1)
        last[topic] = t
        if typ in STAMPED_TYPES:
            # received after it was stamped (ROS time: the plant's step deadlines t0 + k dt);
            # the observer's estimate k+1 (stamped t_{k+1}, the state it predicts) and its
            # diagnostics go out within period k, up to one period before their stamp
            early = 10_000_000 if topic.startswith("observer/") or topic == "diagnostics" else 0
            assert t >= cdr_stamp_ns(raw) - early, topic
            n += 1
    assert n > 1000 and {"commands", "diagnostics"} <= set(last)
