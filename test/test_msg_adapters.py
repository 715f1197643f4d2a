"""numpy state ↔ ROS 2 messages, without a ROS graph."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("geometry_msgs.msg", reason="ROS 2 message packages (the 'ros' extra)")

from msg_adapters.cloud import CLOUD_FIELDS, cloud_arrays, flagellum_cloud, flagellum_marker  # noqa: E402
from msg_adapters.stamps import from_time, to_time  # noqa: E402
from msg_adapters.state import odometry, path, pose_arrays, pose_stamped, twist_stamped  # noqa: E402


def test_stamps_are_nanosecond_exact_and_negative_time_is_refused():
    stamp = to_time(12.345678901)
    assert (stamp.sec, stamp.nanosec) == (12, 345678901)
    assert from_time(stamp) == pytest.approx(12.345678901, abs=1e-12)
    with pytest.raises(ValueError, match="time = -1"):
        to_time(-1.0)


def test_pose_and_odometry_round_trip_with_rep105_frames():
    x = np.array([1e-5, -2e-6, 3.5e-5])
    q = np.array([0.5, 0.5, -0.5, 0.5])
    msg = pose_stamped(1.5, x, q)
    assert msg.header.frame_id == "odom"
    px, pq = pose_arrays(msg)
    assert np.array_equal(px, x) and np.array_equal(pq, q)
    odo = odometry(1.5, x, q, np.array([1e-6, 0, 0]), np.array([0, 0, 3.0]))
    assert (odo.header.frame_id, odo.child_frame_id) == ("odom", "base_link")
    assert odo.twist.twist.angular.z == 3.0
    assert np.array_equal(pose_arrays(odo)[0], x)
    tw = twist_stamped(1.5, np.array([1.0, 2.0, 3.0]), np.zeros(3))
    assert tw.header.frame_id == "base_link" and tw.twist.linear.y == 2.0


def test_path_keeps_positions_and_stamps_in_order():
    pos = np.arange(12.0).reshape(4, 3)
    msg = path(3.0, pos, stamps=np.array([0.0, 1.0, 2.0, 3.0]))
    assert [p.pose.position.z for p in msg.poses] == [2.0, 5.0, 8.0, 11.0]
    assert [from_time(p.header.stamp) for p in msg.poses] == [0.0, 1.0, 2.0, 3.0]


def test_point_cloud_has_seven_float32_fields_and_round_trips():
    rng = np.random.default_rng(1)
    pts, s, f = rng.normal(size=(50, 3)) * 1e-5, np.linspace(0, 1e-4, 50), rng.normal(size=(50, 3))
    msg = flagellum_cloud(2.0, pts, s, f)
    assert [fld.name for fld in msg.fields] == list(CLOUD_FIELDS)
    assert msg.point_step == 28 and msg.row_step == 28 * 50 and msg.width == 50
    back = cloud_arrays(msg)
    assert np.allclose(back["x"], pts[:, 0].astype(np.float32))
    assert np.allclose(back["fz"], f[:, 2].astype(np.float32))
    assert np.allclose(back["s"], s.astype(np.float32))


def test_messages_survive_cdr_serialisation():
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import PointCloud2

    msg = flagellum_cloud(2.0, np.ones((5, 3)), np.arange(5.0), np.zeros((5, 3)))
    data = serialize_message(msg)
    assert data[:4] == b"\x00\x01\x00\x00"  # CDR little-endian
    back = deserialize_message(data, PointCloud2)
    assert np.array_equal(cloud_arrays(back)["s"], np.arange(5.0))


def test_marker_is_a_line_strip_through_the_points():
    msg = flagellum_marker(0.0, np.array([[0.0, 0, 0], [1e-6, 0, 0], [2e-6, 1e-6, 0]]))
    from visualization_msgs.msg import Marker

    assert msg.type == Marker.LINE_STRIP and len(msg.points) == 3
    assert msg.points[2].y == 1e-6


def test_msg_adapters_use_only_message_packages():
    code = ("import sys, msg_adapters.state, msg_adapters.cloud; "
            "sys.exit(1 if 'rclpy' in sys.modules else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_clock_and_transform_and_diagnostics_messages():
    from msg_adapters.stamps import clock, time_from_ns
    from msg_adapters.state import transform_stamped

    ns = 1_700_000_000_990_000_001
    assert clock(ns=ns).clock == time_from_ns(ns)
    assert (clock(ns=ns).clock.sec, clock(ns=ns).clock.nanosec) == (1_700_000_000, 990_000_001)
    assert clock(1.5).clock == to_time(1.5)
    with pytest.raises(ValueError, match="allowed ns >= 0"):
        time_from_ns(-1)
    tf = transform_stamped(2.0, np.array([1e-6, 2e-6, 3e-6]), np.array([0.0, 1.0, 0.0, 0.0]))
    assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
    assert tf.transform.translation.z == 3e-6 and tf.transform.rotation.x == 1.0
    diagnostics = pytest.importorskip("msg_adapters.diagnostics")
    arr = diagnostics.diagnostic_array(1.0, "swimmer", "warn", "late", {"rate": 199.96, "n": 3})
    (status,) = arr.status
    assert status.level == diagnostics.LEVELS["warn"]
    assert {kv.key: kv.value for kv in status.values} == {"rate": "199.96", "n": "3"}
