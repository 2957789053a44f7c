"""``cartpush ros-sim``: the MuJoCo robot and cart as a process of their own, on the topics a
robot's drivers use. Publishes ``/map`` (transient local, as map_server does), ``/scan`` (the
simulated LiDAR, 10 Hz), ``/odom`` (a perfect localiser, 50 Hz) and ``/clock``; takes
``/cmd_vel`` (zero when older than CMD_TIMEOUT_S). Its six arm motors are simulated MIT
motors answering on a Unix socket of ``can_frame``s (the robot configuration's
``interface = "unix:PATH"``), which the ``cartpush ros`` process's CAN bus connects to, so the
two processes talk as the robot and its computer do. A simulation that blows up ends the
process (exit 1, why on stderr) at once: MuJoCo resets such a state to the model's, and its
pose (the base at the map's origin) must not reach the robot computer as the robot's.
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time

from cartpush.hardware import RobotConfig
from cartpush.ros.messages import fill_pose
from cartpush.sim.hil import SimWorld
from cartpush.sim.world import wall_boxes

CMD_TIMEOUT_S = 0.5
ODOM_HZ, SCAN_HZ, CLOCK_HZ = 50.0, 10.0, 100.0


def unix_path(config: RobotConfig) -> str:
    if not config.interface.startswith("unix:"):
        raise ValueError(f"ros-sim serves the motors on a Unix socket: [can] interface must be 'unix:PATH', "
                         f"got '{config.interface}'")
    return config.interface[len("unix:"):]


class SimNode:
    def __init__(self, occupancy, start, config: RobotConfig, obstacles=()):
        import rclpy
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import OccupancyGrid, Odometry
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import LaserScan

        from cartpush import recording as rec

        self.config = config
        self.node = rclpy.create_node("cartpush_sim")
        self._cmd = (0.0, 0.0)
        self._cmd_t = -math.inf
        self.world = SimWorld(start, self._base_command, wall_boxes(occupancy) + tuple(obstacles))
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.pub_map = self.node.create_publisher(OccupancyGrid, "/map", latched)
        self.pub_odom = self.node.create_publisher(Odometry, "/odom", 10)
        self.pub_scan = self.node.create_publisher(LaserScan, "/scan", 10)
        self.pub_clock = self.node.create_publisher(Clock, "/clock", 10)
        self.node.create_subscription(Twist, "/cmd_vel", self._on_cmd, 10)
        self._types = (Odometry, LaserScan, Clock)
        grid = OccupancyGrid()
        m = rec.occupancy_grid(occupancy)
        grid.header.frame_id = "map"
        grid.info.resolution = m["info"]["resolution"]
        grid.info.width, grid.info.height = m["info"]["width"], m["info"]["height"]
        fill_pose(grid.info.origin, *occupancy.origin)
        grid.data = m["data"]
        self.pub_map.publish(grid)
        self.node.create_timer(1.0 / ODOM_HZ, self._publish_odom)
        self.node.create_timer(1.0 / SCAN_HZ, self._publish_scan)
        self.node.create_timer(1.0 / CLOCK_HZ, self._publish_clock)
        self._server = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        path = unix_path(config)
        if os.path.exists(path):
            os.unlink(path)
        self._server.bind(path)
        self._server.listen(1)
        self._path = path
        threading.Thread(target=self._serve_motors, name="motor-socket", daemon=True).start()
        self.world.start()

    def _serve_motors(self) -> None:
        """Each connection is the robot computer's CAN bus: the motors answer on it."""
        while True:
            try:
                conn, _ = self._server.accept()
            except OSError:
                return
            self.world.connect_motors(self.config, fd=os.dup(conn.fileno()))
            conn.close()

    def _on_cmd(self, msg) -> None:
        self._cmd = (float(msg.linear.x), float(msg.angular.z))
        self._cmd_t = time.monotonic()

    def _base_command(self):
        return self._cmd if time.monotonic() - self._cmd_t < CMD_TIMEOUT_S else (0.0, 0.0)

    def _stamp(self, msg) -> None:
        msg.header.stamp = self.node.get_clock().now().to_msg()

    def _publish_odom(self) -> None:
        Odometry = self._types[0]
        pose, _ = self.world.base_pose()
        v, w = self.world.base_twist()
        if self.world.failure:  # read after the pose: a blown-up world's reset state is no pose
            return
        msg = Odometry()
        self._stamp(msg)
        msg.header.frame_id, msg.child_frame_id = "map", "base_link"
        fill_pose(msg.pose.pose, *pose)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v), float(w)
        self.pub_odom.publish(msg)

    def _publish_scan(self) -> None:
        LaserScan = self._types[1]
        lidar = self.world.lidar
        c = lidar.config
        msg = LaserScan()
        self._stamp(msg)
        msg.header.frame_id = "base_link"  # the scanner sits above the base axle
        msg.angle_min = float(lidar.angles[0])
        msg.angle_increment = float(c.resolution_rad)
        msg.angle_max = float(lidar.angles[-1])
        msg.scan_time = 1.0 / SCAN_HZ
        msg.range_min, msg.range_max = float(c.range_min_m), float(c.range_max_m)
        msg.ranges = [float(r) for r in self.world.ranges()]
        if self.world.failure:
            return
        self.pub_scan.publish(msg)

    def _publish_clock(self) -> None:
        Clock = self._types[2]
        msg = Clock()
        t = self.world.t
        msg.clock.sec, msg.clock.nanosec = int(t), int((t - int(t)) * 1e9)
        self.pub_clock.publish(msg)

    def close(self) -> None:
        self.world.stop()
        self._server.close()
        if os.path.exists(self._path):
            os.unlink(self._path)
        self.node.destroy_node()


def serve(sim: SimNode, stop: threading.Event) -> str | None:
    """Publishes and serves the motors until `stop` is set (None) or the simulation fails
    (why). A failed world is gone, its motors with it: the process ends, as a robot's
    drivers would, and the robot computer sees its motors and inputs stop."""
    import rclpy.executors

    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(sim.node)
    try:
        while not stop.is_set() and not sim.world.failure:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
    return sim.world.failure


def run_sim(occupancy, start, config: RobotConfig, obstacles=()) -> str | None:
    """Runs until SIGINT / SIGTERM (None) or the simulation fails (why)."""
    import signal

    import rclpy
    import rclpy.signals

    rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    sim = SimNode(occupancy, start, config, obstacles)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        return serve(sim, stop)
    finally:
        sim.close()
        rclpy.shutdown()
