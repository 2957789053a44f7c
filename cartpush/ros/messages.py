"""Between ROS 2 messages and the arrays the planners use: poses, maps, scans."""

from __future__ import annotations

import math

import numpy as np

from cartpush.navigation.maps import FREE, LETHAL, OCCUPIED, UNKNOWN, OccupancyMap
from cartpush.robot_interface import scan_points as robot_scan_points


def yaw_of(q) -> float:
    """Heading of a quaternion (x, y, z, w fields) about z."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def planar(pose) -> np.ndarray:
    """(x, y, yaw) of a geometry_msgs/Pose."""
    return np.array([pose.position.x, pose.position.y, yaw_of(pose.orientation)])


def fill_pose(msg_pose, x: float, y: float, yaw: float) -> None:
    msg_pose.position.x, msg_pose.position.y, msg_pose.position.z = float(x), float(y), 0.0
    msg_pose.orientation.x = msg_pose.orientation.y = 0.0
    msg_pose.orientation.z, msg_pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)


def occupancy_from_grid(msg) -> OccupancyMap:
    """A nav_msgs/OccupancyGrid as the map the planners read (values -1 unknown, >= 100
    lethal, as Nav2 reads them)."""
    info = msg.info
    values = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width).astype(np.int16)
    cells = np.full(values.shape, FREE, dtype=np.int8)
    cells[values < 0] = UNKNOWN
    cells[values >= LETHAL] = OCCUPIED
    origin = planar(info.origin)
    return OccupancyMap(cells, float(info.resolution), (float(origin[0]), float(origin[1]), float(origin[2])),
                        "ros_map", values)


def scan_points(msg, sensor_pose) -> np.ndarray:
    """A sensor_msgs/LaserScan's returns as (n, 2) points in the map frame, the scanner at
    sensor_pose (x, y, yaw)."""
    r = np.asarray(msg.ranges, dtype=float)
    r[(r < msg.range_min) | (r > msg.range_max)] = np.inf  # out of range: no return
    return robot_scan_points(sensor_pose[:2], sensor_pose[2], msg.angle_min + msg.angle_increment * np.arange(len(r)), r)
