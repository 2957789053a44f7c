"""MCAP recordings with ROS 2 encodings: the message definitions are the ROS 2 interfaces'
(checked against the .msg files of the ROS 2 wheels), the bytes decode with ROS 2's own type
support (rclpy), and a recorded navigation holds every topic it promises."""

import json
import math
import re
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from cartpush import recording as rec
from cartpush.navigation.record import TOPICS


def _fields(text: str) -> list[tuple[str, str]]:
    """(type, name) of each field of a .msg text: comments, constants and defaults left out."""
    out = []
    for line in text.splitlines():
        parts = line.split("#")[0].split()
        if len(parts) < 2 or "=" in parts[1] or (len(parts) > 2 and parts[2].startswith("=")):
            continue  # blank, comment or constant
        out.append((re.sub(r"<=\d+", "", parts[0]), parts[1]))
    return out


def _short(datatype: str) -> str:
    return datatype.split("/")[-1]


def _share() -> Path:
    """Where the ROS 2 wheels put the interfaces' files (<prefix>/share/PACKAGE/msg)."""
    return Path(sysconfig.get_paths()["data"]) / "share"


def test_the_message_definitions_are_the_ros2_interfaces():
    share = _share()
    for datatype, text in rec.MSGDEFS.items():
        package, name = datatype.split("/")
        ros = _fields((share / package / "msg" / f"{name}.msg").read_text())
        ours = _fields(text)
        # ROS writes package-local types short (Pose) or qualified (geometry_msgs/Pose): compare the names
        assert [(_short(t), n) for t, n in ours] == [(_short(t), n) for t, n in ros], datatype


def test_recorded_bytes_decode_with_ros2_type_support(tmp_path):
    from mcap.reader import make_reader
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import LaserScan

    f = tmp_path / "t.mcap"
    r = rec.Recorder(f)
    r.write("/odom", "nav_msgs/Odometry", rec.odometry([1.5, -2.0, 0.7], [0.3, -0.2], 12.25), 12.25)
    r.write("/scan", "sensor_msgs/LaserScan", rec.laser_scan([[2.5, -2.0]], [1.5, -2.0, 0.0], 12.25), 12.25)
    r.close()
    with open(f, "rb") as stream:
        messages = {ch.topic: (sch.encoding, m.data) for sch, ch, m in make_reader(stream).iter_messages()}
    assert messages["/odom"][0] == "ros2msg"
    odom = deserialize_message(messages["/odom"][1], Odometry)
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (12, 250_000_000)
    assert odom.pose.pose.position.x == 1.5 and odom.pose.pose.position.y == -2.0
    assert 2 * math.atan2(odom.pose.pose.orientation.z, odom.pose.pose.orientation.w) == pytest.approx(0.7)
    assert odom.twist.twist.linear.x == pytest.approx(0.3) and odom.child_frame_id == "base_link"
    scan = deserialize_message(messages["/scan"][1], LaserScan)
    ranges = np.array(scan.ranges)
    hit = np.flatnonzero(np.isfinite(ranges))
    assert len(ranges) == 720 and hit.tolist() == [360] and ranges[360] == pytest.approx(1.0)
    assert scan.angle_min + 360 * scan.angle_increment == pytest.approx(0.0, abs=1e-6)  # ahead (float32)


@pytest.mark.slow
def test_a_recorded_navigation_holds_every_topic(tmp_path, pgm_map, room, cli):
    from mcap_ros2.reader import read_ros2_messages

    world = tmp_path / "world.yaml"
    world.write_text("boxes:\n  - {x: 6.0, y: 1.0, size_x: 0.4, size_y: 0.4, height: 0.9}\n")
    out, record = tmp_path / "out", tmp_path / "run.mcap"
    res = cli("navigate", "--map", pgm_map(room(40, 80)), "--start", "2.0,2.0,0", "--goal", "5.0,2.0,0",
              "--world-obstacles", world, "--record", record, "--out", out)
    assert res.returncode == 0, res.stderr
    seen: dict[str, list] = {}
    for m in read_ros2_messages(str(record)):
        seen.setdefault(m.channel.topic, []).append(m.ros_msg)
        assert m.schema.name == TOPICS[m.channel.topic]
    assert set(seen) == set(TOPICS)
    assert len(seen["/map"]) == 1 and seen["/map"][0].info.width == 80
    ticks = len(seen["/cart_pose"])
    assert ticks > 50 and all(len(seen[t]) == ticks for t in ("/odom", "/joint_states", "/scan", "/local_plan"))
    assert list(seen["/joint_states"][0].name)[:3] == ["left_shoulder", "left_elbow", "left_wrist"]
    assert len(seen["/cartpush/controller"][0].data) == 3 + len(seen["/cartpush/controller"][0].data[3:])
    status = json.loads(seen["/cartpush/status"][-1].data)
    assert status["state"] == "reached" and status["collisions"] == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["recording"] == str(record)


def test_a_record_path_that_cannot_be_written_is_refused_before_the_run(tmp_path, pgm_map, room, cli):
    out = tmp_path / "out"
    res = cli("navigate", "--map", pgm_map(room(40, 80)), "--start", "2.0,2.0,0", "--goal", "5.0,2.0,0",
              "--record", tmp_path / "missing" / "run.mcap", "--out", out)
    assert res.returncode == 2 and not out.exists()
    assert res.stderr == f"cartpush navigate: error: --record {tmp_path / 'missing' / 'run.mcap'}: " \
                         f"{tmp_path / 'missing'} is not a writable directory\n"
