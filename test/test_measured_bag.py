"""Measured data from a rosbag2 with the project's ``measurements`` topic; a truncated bag
is one line naming the problem."""

import numpy as np
import pytest

from clutch_analysis.measured import load_measured
from clutch_core.errors import MeasuredDataError

rosbags = pytest.importorskip("rosbags")


def _write_bag(path, n=400, topic="/measurements", log_ns=None):
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    with Writer(path, version=9) as w:
        conn = w.add_connection(topic, JointState.__msgtype__, typestore=ts)
        for k in range(n):
            t_ns = 10_000_000 * (k + 1)
            u = min(1.0, k / 200.0)
            msg = JointState(
                header=Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id=""),
                name=["engine", "clutch_disc", "actuator", "gearbox"],
                position=np.array([np.nan, np.nan, 0.0085 * u, 1.0]),
                velocity=np.array([150.0, 150.0 * u, np.nan, np.nan]),
                effort=np.array([90.0, np.nan, np.nan, np.nan]))
            w.write(conn, t_ns if log_ns is None else log_ns(k, t_ns), ts.serialize_cdr(msg, JointState.__msgtype__))


def test_bag_with_the_measurements_topic_loads_every_required_channel(tmp_path):
    bag = tmp_path / "run"
    _write_bag(bag)
    d = load_measured(bag)
    assert d.n == 400
    np.testing.assert_allclose(d.channels["omega_engine_rad_s"], 150.0)
    np.testing.assert_allclose(d.channels["engine_torque_nm"], 90.0)
    assert d.channels["actuator_pos_m"].max() == pytest.approx(0.0085)
    assert d.t_s[1] - d.t_s[0] == pytest.approx(0.01)
    assert set(np.unique(d.channels["gear"])) == {1.0}


def test_samples_are_timed_by_header_stamp_not_receive_time_under_a_namespace(tmp_path):
    """A bag of the recorder (issue #12): fully qualified name in a namespace, log time = the
    receive time (here: late by a varying delay, several samples received at one instant, as
    in lockstep with /clock every 10 steps); the series is on the header stamps."""
    bag = tmp_path / "run"
    _write_bag(bag, topic="/car1/measurements", log_ns=lambda k, t: (k // 10 + 1) * 100_000_000 + 5_000_000)
    d = load_measured(bag)
    assert d.n == 400
    np.testing.assert_allclose(np.diff(d.t_s), 0.01, atol=1e-12)
    u = np.minimum(1.0, np.arange(400) / 200.0)
    np.testing.assert_allclose(d.channels["actuator_pos_m"], 0.0085 * u)


def test_truncated_bag_is_a_one_line_error(tmp_path):
    bag = tmp_path / "run"
    _write_bag(bag)
    storage = next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
    data = storage.read_bytes()
    storage.write_bytes(data[: len(data) // 3])
    with pytest.raises(MeasuredDataError) as exc:
        load_measured(bag)
    msg = str(exc.value)
    assert "\n" not in msg and str(bag) in msg
    assert "truncated or corrupt bag" in msg
