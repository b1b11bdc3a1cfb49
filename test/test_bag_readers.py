"""The graph's bag is a standard rosbag2: rosbags and the independent mcap + mcap-ros2-support
readers read the same messages; ``clutch analyze`` reads only the bag and refuses a broken one.
Its topic names are fully qualified, every topic has the offered QoS of its publishers, and
its log times are the recorder's receive time (in lockstep: simulated time, the last
``/clock``); the readers map the names back to the graph's and read the bags of the earlier
layout (relative names, log time = stamp: the shipped bags) the same way.
"""

import json

import numpy as np
import pytest
import yaml

import ros_graph_runs as G

ros = pytest.mark.ros
REPO = G.REPO


@pytest.fixture(scope="module")
def bag(graph_runs):
    res, path = graph_runs("closed_loop_a")        # shared with test_ros_graph.py
    assert res["completed"], G.log_tail(res)
    return path


@ros
def test_bag_is_rosbag2_metadata_version_9_with_one_mcap_file(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    files = meta["relative_file_paths"]
    assert len(files) == 1 and files[0].endswith(".mcap") and (bag / files[0]).is_file()
    topics = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    # /clock every graph.clock_every_steps (10) steps, k = 0, 10, ..., 840, and at the end (845)
    assert topics["/measurements"] == 845 and topics["/clock"] == 85 + 1
    assert meta["message_count"] == sum(topics.values())


@ros
def test_mcap_and_rosbags_readers_see_the_same_messages(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    mcap_file = next(bag.glob("*.mcap"))
    by_mcap = {}
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            by_mcap.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert all(t.startswith("/") for t in by_mcap)
    store = get_typestore(Stores.ROS2_JAZZY)
    by_rosbags = {}
    with Reader(bag) as r:
        for conn, t, raw in r.messages():
            by_rosbags.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw, conn.msgtype)))
    assert {k: len(v) for k, v in by_mcap.items()} == {k: len(v) for k, v in by_rosbags.items()}
    # spot-check decoded values field by field on the control topics
    for topic in ("/measurements", "/commands", "/truth/driveline", "/truth/clutch_state", "/observer/estimate"):
        a = by_mcap[topic]
        b = by_rosbags[topic]
        for (ta, ma), (tb, mb) in zip(a[::97], b[::97]):
            assert ta == tb
            assert list(ma.name) == list(mb.name)
            np.testing.assert_array_equal(np.asarray(ma.position), np.asarray(mb.position))
            np.testing.assert_array_equal(np.asarray(ma.velocity), np.asarray(mb.velocity))
            np.testing.assert_array_equal(np.asarray(ma.effort), np.asarray(mb.effort))
    ta, ma = by_mcap["/observer/interface_temp_mean"][-1]
    tb, mb = by_rosbags["/observer/interface_temp_mean"][-1]
    assert ma.temperature == mb.temperature and ma.header.stamp.sec == mb.header.stamp.sec


@ros
def test_clutch_analyze_reads_only_the_bag_and_writes_the_figures(bag, tmp_path):
    out = tmp_path
    r = G.clutch("analyze", str(bag), "--plots", str(out), "--json", timeout=120)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    (e,) = rep["engagements"]
    assert rep["steps"] == 845 and rep["scenario"] == "launch1" and rep["mode"] == "lockstep"
    # numbers against the series the analysis itself reads (same code path as clutch simulate)
    from clutch_analysis.bag import read_bag
    from clutch_analysis.metrics import engagement_metrics
    m = engagement_metrics(read_bag(bag).series)[0]
    assert e["slip_time_s"] == m["slip_time_s"] and e["energy_j"] == m["energy_j"]
    assert e["interface_peak_truth_k"] == m["interface_peak_k"]
    for key in ("interface_peak_est_k", "observer_error_max_k", "tracking_rms_rad_s", "lockup_jerk_m_s3"):
        assert e[key] is not None and np.isfinite(e[key]), key
    assert e["missed_deadlines"] == 0 and e["commands_missing"] == 0
    assert abs(e["interface_peak_est_k"] - e["interface_peak_truth_k"]) <= e["observer_error_max_k"] + 1e-9
    names = sorted(p.name for p in out.iterdir())
    assert names == ["clutch_torque.png", "heat.png", "observer.png", "speeds.png", "temperatures.png"]
    assert all((out / n).stat().st_size > 10_000 for n in names)


@ros
@pytest.mark.parametrize("damage", ["truncated", "garbage", "missing"])
def test_clutch_analyze_refuses_a_broken_bag_with_one_line(bag, damage, tmp_path):
    d = tmp_path / "bag"
    if damage != "missing":
        d.mkdir()
        (d / "metadata.yaml").write_text((bag / "metadata.yaml").read_text())
        src = next(bag.glob("*.mcap")).read_bytes()
        data = src[: len(src) // 2] if damage == "truncated" else b"\x89MCAP0\r\n" + b"\x00garbage" * 1000
        (d / next(bag.glob("*.mcap")).name).write_bytes(data)
    r = G.clutch("analyze", str(d), timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(d) in lines[0] and "Traceback" not in r.stderr, r.stderr


@ros
def test_graph_bag_has_absolute_names_offered_qos_and_receive_log_times(bag):
    from rosbags.rosbag2 import Reader

    from clutch_analysis.bag import STAMPED_TYPES, cdr_stamp_ns, graph_names
    from clutch_core import topics as T

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    tm = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    assert all(n.startswith("/") for n in tm)
    assert set(graph_names(tm).values()) == set(T.TOPIC_TYPES)
    for name, m in tm.items():
        offers = m["offered_qos_profiles"]
        assert offers, f"{name}: no offered QoS"
        assert all(o["reliability"] == "reliable" for o in offers), name
    # the latched run-level message: transient-local (a late subscriber of the replay gets it)
    assert [o["durability"] for o in tm["/graph/parameters"]["offered_qos_profiles"]] == ["transient_local"]
    total_ns = 845 * 10_000_000
    last = -1
    stamps_after_log = 0
    with Reader(bag) as r:
        for c, t, raw in r.messages():
            assert t >= last
            last = t
            assert 0 <= t <= total_ns          # lockstep: simulated time (the recorder's /clock)
            if c.msgtype in STAMPED_TYPES:
                stamps_after_log += cdr_stamp_ns(raw) > t
    # receive time, not the stamp: with /clock every 10 steps most samples arrive "before" it
    assert stamps_after_log > 0


def test_graph_names_take_the_namespace_off_and_keep_clock():
    from clutch_analysis.bag import graph_names

    ns = graph_names(["/car1/truth/driveline", "/car1/commands", "/clock", "/rosout"])
    assert ns == {"/car1/truth/driveline": "truth/driveline", "/car1/commands": "commands", "/clock": "/clock",
                  "/rosout": "/rosout"}
    assert graph_names(["/truth/driveline", "/commands", "/clock"]) == {
        "/truth/driveline": "truth/driveline", "/commands": "commands", "/clock": "/clock"}
    old = ["truth/driveline", "commands", "/clock"]           # the earlier layout: relative names
    assert graph_names(old) == {n: n for n in old}


def test_a_shipped_bag_of_the_earlier_layout_still_reads():
    """bags/launch1: relative names, log time = header stamp (regenerated after this change)."""
    from clutch_analysis.bag import raw_messages, read_bag

    path = REPO / "bags" / "launch1"
    names = {t for t, *_ in raw_messages(path)}
    d = read_bag(path)
    assert {"measurements", "commands", "/clock"} <= set(d.counts)
    assert names == set(d.counts)
    assert d.series["t_s"].size == int(d.parameters["total_steps"])
    assert np.all(d.series["command_received"])
