"""Recordings a robotics user can open: MCAP files with ROS 2 message encodings (CDR), which
Foxglove and ``ros2 bag`` read, written with ``mcap`` + ``mcap-ros2-support`` alone (no ROS
installation).

The message definitions are the ROS 2 interfaces' fields, restated here (types and names, no
comments); a test checks them against the ``.msg`` files of the ROS 2 wheels when the ``ros``
extra is installed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

#: The ROS 2 message types written, by full name: their fields (ROS 2 Kilted).
MSGDEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "std_msgs/String": "string data",
    "std_msgs/MultiArrayDimension": "string label\nuint32 size\nuint32 stride",
    "std_msgs/MultiArrayLayout": "MultiArrayDimension[] dim\nuint32 data_offset",
    "std_msgs/Float64MultiArray": "MultiArrayLayout layout\nfloat64[] data",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance",
    "geometry_msgs/TwistWithCovariance": "Twist twist\nfloat64[36] covariance",
    "nav_msgs/MapMetaData": ("builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\n"
                             "geometry_msgs/Pose origin"),
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nMapMetaData info\nint8[] data",
    "nav_msgs/Path": "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses",
    "nav_msgs/Odometry": ("std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
                          "geometry_msgs/TwistWithCovariance twist"),
    "sensor_msgs/LaserScan": ("std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n"
                              "float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n"
                              "float32[] ranges\nfloat32[] intensities"),
    "sensor_msgs/JointState": ("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
                               "float64[] effort"),
}
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
               "int64", "uint64", "string", "wstring"}


def _field_types(datatype: str) -> list[str]:
    """The non-primitive field types of a message, as full names."""
    package = datatype.split("/")[0]
    out = []
    for line in MSGDEFS[datatype].splitlines():
        base = line.split()[0].split("[")[0]
        if base not in _PRIMITIVES:
            out.append(base if "/" in base else f"{package}/{base}")
    return out


def msgdef(datatype: str) -> str:
    """The definition with its dependencies appended, as rosbag2 writes ros2msg schemas."""
    seen, order, todo = {datatype}, [], list(_field_types(datatype))
    while todo:
        t = todo.pop(0)
        if t not in seen:
            seen.add(t)
            order.append(t)
            todo += _field_types(t)
    parts = [MSGDEFS[datatype]] + [f"{'=' * 80}\nMSG: {t}\n{MSGDEFS[t]}" for t in order]
    return "\n".join(parts) + "\n"


def stamp(t: float) -> dict:
    sec = math.floor(t)
    return {"sec": int(sec), "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def header(t: float, frame: str = "map") -> dict:
    return {"stamp": stamp(t), "frame_id": frame}


def pose(x: float, y: float, yaw: float) -> dict:
    return {"position": {"x": float(x), "y": float(y), "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}}


def pose_stamped(p, t: float, frame: str = "map") -> dict:
    return {"header": header(t, frame), "pose": pose(*p[:3])}


def path_msg(poses, t: float, frame: str = "map") -> dict:
    return {"header": header(t, frame), "poses": [pose_stamped(p, t, frame) for p in poses]}


def odometry(base, twist, t: float) -> dict:
    zero = [0.0] * 36
    return {"header": header(t), "child_frame_id": "base_link",
            "pose": {"pose": pose(*base[:3]), "covariance": zero},
            "twist": {"twist": {"linear": {"x": float(twist[0]), "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": float(twist[1])}}, "covariance": zero}}


def occupancy_grid(occupancy, t: float = 0.0) -> dict:
    """A map as map_server publishes it: values -1 / 0..100, row-major from the origin."""
    from cartpush.navigation.maps import OCCUPIED, UNKNOWN

    values = occupancy.values
    if values is None:
        values = np.where(occupancy.cells == OCCUPIED, 100, np.where(occupancy.cells == UNKNOWN, -1, 0))
    rows, cols = occupancy.shape
    return {"header": header(t), "info": {"map_load_time": stamp(t), "resolution": float(occupancy.resolution),
                                          "width": cols, "height": rows, "origin": pose(*occupancy.origin)},
            "data": [int(v) for v in np.asarray(values, dtype=np.int8).ravel()]}


def laser_scan(points, base_pose, t: float, beams: int = 720, range_max: float = 12.0) -> dict:
    """A scan's map-frame points as the LaserScan of a 360-degree scanner at the base pose."""
    inc = 2 * math.pi / beams
    ranges = np.full(beams, np.inf, dtype=np.float32)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts):
        d = pts - np.asarray(base_pose[:2])
        ang = np.remainder(np.arctan2(d[:, 1], d[:, 0]) - base_pose[2] + math.pi, 2 * math.pi) - math.pi
        idx = np.clip(np.round((ang + math.pi) / inc).astype(int), 0, beams - 1)
        ranges[idx] = np.hypot(d[:, 0], d[:, 1])
    return {"header": header(t, "base_link"), "angle_min": -math.pi, "angle_max": math.pi - inc, "angle_increment": inc,
            "time_increment": 0.0, "scan_time": 0.1, "range_min": 0.15, "range_max": range_max,
            "ranges": ranges.tolist(), "intensities": []}


def joint_state(names, q, t: float) -> dict:
    return {"header": header(t, ""), "name": list(names), "position": [float(v) for v in q], "velocity": [],
            "effort": []}


def float_array(labels, values) -> dict:
    return {"layout": {"dim": [{"label": ",".join(labels), "size": len(values), "stride": len(values)}],
                       "data_offset": 0}, "data": [float(v) for v in values]}


class Recorder:
    """Writes messages (dicts of the types in MSGDEFS) to an MCAP file, ROS 2 CDR encoded."""

    def __init__(self, path: str | Path):
        from mcap_ros2.writer import Writer

        self.path = Path(path)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file)
        self._schemas: dict[str, object] = {}
        self.topics: dict[str, str] = {}  # topic -> type, as written

    def write(self, topic: str, datatype: str, message: dict, t: float) -> None:
        if datatype not in self._schemas:
            self._schemas[datatype] = self._writer.register_msgdef(datatype, msgdef(datatype))
        ns = int(round(max(t, 0.0) * 1e9))
        self._writer.write_message(topic, self._schemas[datatype], message, log_time=ns, publish_time=ns)
        self.topics[topic] = datatype

    def close(self) -> None:
        self._writer.finish()
        self._file.close()
