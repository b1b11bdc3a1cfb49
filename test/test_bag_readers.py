"""The graph's bag is a standard rosbag2: rosbags and the independent mcap + mcap-ros2-support
readers read the same messages; ``clutch analyze`` reads only the bag and refuses a broken one.
"""

import json

import numpy as np
import pytest
import yaml

import ros_graph_runs as G

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def bag(graph_runs):
    res, path = graph_runs("closed_loop_a")        # shared with test_ros_graph.py
    assert res["completed"], G.log_tail(res)
    return path


def test_bag_is_rosbag2_metadata_version_9_with_one_mcap_file(bag):
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    files = meta["relative_file_paths"]
    assert len(files) == 1 and files[0].endswith(".mcap") and (bag / files[0]).is_file()
    topics = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    # /clock every graph.clock_every_steps (10) steps, k = 0, 10, ..., 840, and at the end (845)
    assert topics["measurements"] == 845 and topics["/clock"] == 85 + 1
    assert meta["message_count"] == sum(topics.values())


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
    store = get_typestore(Stores.ROS2_JAZZY)
    by_rosbags = {}
    with Reader(bag) as r:
        for conn, t, raw in r.messages():
            by_rosbags.setdefault(conn.topic, []).append((t, store.deserialize_cdr(raw, conn.msgtype)))
    assert {k: len(v) for k, v in by_mcap.items()} == {k: len(v) for k, v in by_rosbags.items()}
    # spot-check decoded values field by field on the control topics
    for topic in ("measurements", "commands", "truth/driveline", "truth/clutch_state", "observer/estimate"):
        a = sorted(by_mcap[topic], key=lambda x: x[0])
        b = sorted(by_rosbags[topic], key=lambda x: x[0])
        for (ta, ma), (tb, mb) in zip(a[::97], b[::97]):
            assert ta == tb
            assert list(ma.name) == list(mb.name)
            np.testing.assert_array_equal(np.asarray(ma.position), np.asarray(mb.position))
            np.testing.assert_array_equal(np.asarray(ma.velocity), np.asarray(mb.velocity))
            np.testing.assert_array_equal(np.asarray(ma.effort), np.asarray(mb.effort))
    ta, ma = by_mcap["observer/interface_temp_mean"][-1]
    tb, mb = by_rosbags["observer/interface_temp_mean"][-1]
    assert ma.temperature == mb.temperature and ma.header.stamp.sec == mb.header.stamp.sec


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
