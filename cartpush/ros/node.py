"""``cartpush ros --robot CONFIG.toml``: the whole stack on a robot, as a ROS 2 node.

Subscribes ``/map`` (nav_msgs/OccupancyGrid, transient local as map_server publishes it),
``/scan`` (sensor_msgs/LaserScan), the base pose (``/odom`` nav_msgs/Odometry, or with
``pose_type = pose`` a localiser's geometry_msgs/PoseWithCovarianceStamped on ``pose_topic``)
and ``/goal_pose`` (geometry_msgs/PoseStamped, RViz's goal tool: the cart's goal pose).
Publishes ``/cmd_vel`` (the runtime's base command, zero on any stop), ``/plan`` and
``/local_plan`` (nav_msgs/Path), ``/cart_pose``, ``/joint_states`` (the six arm joints, URDF
names), ``/cartpush/footprints`` (visualization_msgs/MarkerArray: the cart's and the base's
capsules) and ``/cartpush/status`` (std_msgs/String, one JSON object per change: ``state``
one of idle, planning, driving, reached, failed, with ``goal``, ``failure`` and the figures
metrics.json reports). The arms are driven by the C++ runtime over the CAN interface the
robot configuration names (``unix:PATH``: the motors of ``cartpush ros-sim``). Parameters:
``robot_config`` (the file, the source of truth), ``planner``, ``pose_topic``, ``pose_type``,
``max_input_age_s``. On shutdown, a fault or a stale pose or scan, the base and the arms stop
and the status says so (a pose or scan back within 2 s: the run goes on; else it fails).
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from collections import deque

import numpy as np

from cartpush.hardware import JOINTS, RobotConfig, open_bus
from cartpush.navigation.costmap import CostmapPerMap, Inflation
from cartpush.navigation.hybrid_astar import PLAN_TIMEOUT_S
from cartpush.navigation.navigate import NavigationSettings
from cartpush.planning.geometry import GEOMETRY, capsule_outline
from cartpush.ros.messages import fill_pose, occupancy_from_grid, planar, scan_points
from cartpush.runtime_robot import RuntimeRobot

CMD_HZ = 50.0
MAP_WAIT_S = 5.0  # a goal that comes before the map waits this long for it
STATES = ("idle", "planning", "driving", "reached", "failed")
STATUS_HISTORY = 10  # status messages kept for late subscribers


POSE_HISTORY_S = 2.0  # how far back a scan's pose is looked up


def stamp_s(stamp) -> float:
    """A builtin_interfaces/Time in seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


class RosInputs:
    """The latest base pose and scan from their topics, each with its age. A scan is placed in
    the map with the base pose at the scan's own stamp (interpolated in the poses received, as
    tf would): the latest pose is up to a scan period and the topics' latency newer, and a base
    turning at 0.5 rad/s in 0.2 s moves a return 3 m away by 0.3 m, which the obstacle layer
    would take for an obstacle the map does not show."""

    def __init__(self):
        self._lock = threading.Lock()
        self._pose, self._pose_t = None, -math.inf
        self._scan, self._scan_t = None, -math.inf
        self._history: deque = deque()  # (stamp s, pose) in the order received
        self._scan_points: np.ndarray | None = None  # the last scan in the map frame, once placed

    def on_pose(self, pose_msg, stamp=None) -> None:
        pose = planar(pose_msg)
        with self._lock:
            self._pose, self._pose_t = pose, time.monotonic()
            if stamp is not None:
                t = stamp_s(stamp)
                self._history.append((t, pose))
                while self._history and self._history[0][0] < t - POSE_HISTORY_S:
                    self._history.popleft()

    def on_scan(self, msg) -> None:
        with self._lock:
            self._scan, self._scan_t = msg, time.monotonic()
            self._scan_points = None

    def pose_at(self, t: float) -> np.ndarray | None:
        """The base pose at stamp t: interpolated between the poses around it, the nearest one
        outside them (never extrapolated); None before any stamped pose."""
        with self._lock:
            history = sorted(self._history, key=lambda h: h[0])  # as stamped, whatever the arrival order
        if not history:
            return None
        times = np.array([h[0] for h in history])
        i = int(np.searchsorted(times, t))
        if i == 0 or i == len(history):
            return history[min(i, len(history) - 1)][1].copy()
        (t0, p0), (t1, p1) = history[i - 1], history[i]
        a = (t - t0) / (t1 - t0) if t1 > t0 else 1.0
        dyaw = math.atan2(math.sin(p1[2] - p0[2]), math.cos(p1[2] - p0[2]))
        return np.array([p0[0] + a * (p1[0] - p0[0]), p0[1] + a * (p1[1] - p0[1]), p0[2] + a * dyaw])

    def base_pose(self):
        with self._lock:
            return (self._pose if self._pose is not None else np.zeros(3)), time.monotonic() - self._pose_t

    def scan(self):
        with self._lock:
            scan, pose, age = self._scan, self._pose, time.monotonic() - self._scan_t
            points = self._scan_points
        if scan is None or pose is None:
            return np.zeros((0, 2)), math.inf
        if points is None:
            at = self.pose_at(stamp_s(scan.header.stamp))
            points = scan_points(scan, at if at is not None else pose)
            with self._lock:
                if self._scan is scan:
                    self._scan_points = points
        return points, age

    def truth(self):
        return None  # a robot knows only its estimate


class RobotOnce:
    """run_navigation's robot factory for a robot that is already there."""

    name = "robot"
    scanner = True
    real_time = True  # the robot moves on while the planner solves
    payload_kg = 0.0

    def __init__(self, robot: RuntimeRobot, controller: str):
        self.robot, self.controller = robot, controller

    def __call__(self, cart_pose) -> RuntimeRobot:
        return self.robot


class CartpushNode:
    def __init__(self, config: RobotConfig, config_path: str, record=None, occupancy=None):
        """`occupancy`: the map, given (then /map and /goal_pose are not subscribed: one run)."""
        import rclpy
        from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
        from nav_msgs.msg import OccupancyGrid, Odometry, Path
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import JointState, LaserScan
        from std_msgs.msg import String
        from visualization_msgs.msg import MarkerArray

        self.msg = {"PoseStamped": PoseStamped, "Twist": Twist, "Path": Path, "JointState": JointState,
                    "String": String, "MarkerArray": MarkerArray}
        self.config, self.record = config, record
        self.node = rclpy.create_node("cartpush")
        p = self.node.declare_parameter
        self.robot_config = p("robot_config", config_path).value
        pose_topic = p("pose_topic", "/odom").value
        pose_type = p("pose_type", "odometry").value
        self.max_input_age_s = float(p("max_input_age_s", 0.5).value)
        self.settings = NavigationSettings(
            planner=p("planner", "lf-mpc").value, plan_timeout_s=float(p("plan_timeout_s", PLAN_TIMEOUT_S).value),
            # Nav2's allow_unknown: plan and drive through the map's unknown cells (default: lethal)
            inflation=Inflation(unknown_is_lethal=not bool(p("allow_unknown", False).value)))
        if pose_type not in ("odometry", "pose"):
            raise ValueError(f"pose_type must be 'odometry' or 'pose', got '{pose_type}'")
        # the robot configuration is the source of truth: a parameter may only agree with it
        controller = p("controller", config.controller).value
        for name, value, truth in (("robot_config", self.robot_config, config_path),
                                   ("controller", controller, config.controller)):
            if value != truth:
                raise ValueError(f"parameter {name} is '{value}' but the robot configuration says '{truth}'")
        self.inputs = RosInputs()
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.occupancy = occupancy
        # the map's costmap, built once per map received: a goal's search, its re-plans and the
        # next goals' searches share it (and the heuristics its search keeps per goal)
        self.costmaps = CostmapPerMap(self.settings.inflation)
        self.goals: queue.Queue = queue.Queue()
        self.last_run = None  # (metrics, tracking run, global path) of the last goal reached or not
        n = self.node
        if occupancy is None:
            n.create_subscription(OccupancyGrid, "/map", self._on_map, latched)
            n.create_subscription(PoseStamped, "/goal_pose", lambda m: self.goals.put(planar(m.pose)), 10)
        n.create_subscription(LaserScan, "/scan", self.inputs.on_scan, qos_profile_sensor_data)
        if pose_type == "odometry":
            n.create_subscription(Odometry, pose_topic, lambda m: self.inputs.on_pose(m.pose.pose, m.header.stamp), 10)
        else:
            n.create_subscription(PoseWithCovarianceStamped, pose_topic,
                                  lambda m: self.inputs.on_pose(m.pose.pose, m.header.stamp), 10)
        self.pub = {
            "cmd_vel": n.create_publisher(Twist, "/cmd_vel", 10),
            "plan": n.create_publisher(Path, "/plan", latched),
            "local_plan": n.create_publisher(Path, "/local_plan", 10),
            "cart_pose": n.create_publisher(PoseStamped, "/cart_pose", 10),
            "joint_states": n.create_publisher(JointState, "/joint_states", 10),
            "footprints": n.create_publisher(MarkerArray, "/cartpush/footprints", 10),
            # the last few changes, latched: a client that joins late (a planning that took 0.3 s)
            # still sees how the run got where it is
            "status": n.create_publisher(String, "/cartpush/status", QoSProfile(
                depth=STATUS_HISTORY, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)),
        }
        self.robot: RuntimeRobot | None = None
        self.state = None
        n.create_timer(1.0 / CMD_HZ, self._publish_cmd)
        self.status("idle", map=occupancy is not None)

    # ------------------------------------------------------------------ topics
    def _on_map(self, msg) -> None:
        first = self.occupancy is None
        self.occupancy = occupancy_from_grid(msg)
        if first and self.state == "idle":
            self.status("idle", map=True)  # ready for goals

    def status(self, state: str, **extra) -> None:
        self.state = state
        text = self.msg["String"]()
        text.data = json.dumps({"state": state, **extra}, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v))
        self.last_status = text.data
        self.pub["status"].publish(text)

    def _publish_cmd(self) -> None:
        """The base follows the runtime's base driver: zero on every stop the runtime makes."""
        twist = self.msg["Twist"]()
        if self.robot is not None:
            v, w = self.robot.base_driver.last_command
            twist.linear.x, twist.angular.z = float(v), float(w)
        self.pub["cmd_vel"].publish(twist)

    def _path(self, poses):
        path = self.msg["Path"]()
        path.header.frame_id = "map"
        path.header.stamp = self.node.get_clock().now().to_msg()
        for x, y, th in np.asarray(poses)[:, :3]:
            ps = self.msg["PoseStamped"]()
            ps.header = path.header
            fill_pose(ps.pose, x, y, th)
            path.poses.append(ps)
        return path

    def _observe_tick(self, t, state, obs, result, robot) -> None:
        """Per planning tick: the local plan, the cart pose, the joints, the footprints."""
        if self.state != "driving":
            self.status("driving", goal=self._goal)
        if result.x_plan is not None:
            self.pub["local_plan"].publish(self._path(result.x_plan))
        cart = self.msg["PoseStamped"]()
        cart.header.frame_id = "map"
        cart.header.stamp = self.node.get_clock().now().to_msg()
        fill_pose(cart.pose, *state.cart)
        self.pub["cart_pose"].publish(cart)
        js = self.msg["JointState"]()
        js.header.stamp = cart.header.stamp
        js.name = list(JOINTS)
        js.position = [float(v) for v in obs.arm_q]
        self.pub["joint_states"].publish(js)
        self.pub["footprints"].publish(self._footprints(state, cart.header))

    def _footprints(self, state, header):
        from geometry_msgs.msg import Point
        from visualization_msgs.msg import Marker

        markers = self.msg["MarkerArray"]()
        g = GEOMETRY
        placed = [(i, cap, body) for i, body in enumerate((state.cart, state.base)) for cap in g.capsules[i]]
        for n, (i, cap, body) in enumerate(placed):  # one line strip per capsule: the cart's, then the base's
            m = Marker()
            m.header, m.ns, m.id = header, "cartpush", n
            m.type, m.action = Marker.LINE_STRIP, Marker.ADD
            m.scale.x = 0.02
            m.color.r, m.color.g, m.color.b, m.color.a = (0.1, 0.7, 0.9, 1.0) if i == 0 else (0.4, 0.4, 0.4, 1.0)
            m.pose.orientation.w = 1.0
            c = cap.centre(np.asarray(body, dtype=float))
            for x, y in capsule_outline(c[:2], c[2], cap.half_length, cap.radius):
                m.points.append(Point(x=float(x), y=float(y), z=0.0))
            markers.markers.append(m)
        return markers

    # ------------------------------------------------------------------ one goal
    def drive_to(self, goal, bus=None) -> dict:
        """One goal: plans from where the cart is and drives there. `bus`: the motors' CAN bus,
        already open (else the configuration's interface is opened). Returns the metrics ({} if
        the run could not start: the status says why); `last_run` keeps the run."""
        from cartpush.navigation.hybrid_astar import NoPathError
        from cartpush.navigation.navigate import global_path, run_navigation
        from cartpush.robot_interface import chain_state

        self._goal = [float(v) for v in goal]
        self.status("planning", goal=self._goal)
        t0 = time.monotonic()
        while self.occupancy is None and time.monotonic() - t0 < MAP_WAIT_S:
            time.sleep(0.05)
        if self.occupancy is None:
            self.status("failed", goal=self._goal, failure="no map received on /map")
            return {}
        self.last_run = None
        try:
            bus = bus if bus is not None else open_bus(self.config)[0]
            self.robot = RuntimeRobot("robot", self.config, bus, self.inputs, self.max_input_age_s,
                                      on_event=lambda text: self.status("driving", goal=self._goal, warning=text))
            obs = self.robot.observe()
            if self.robot.failure:
                raise RuntimeError(self.robot.failure)
            start = chain_state(obs, self.robot.arm).cart
            occupancy = self.occupancy  # one map for the whole goal
            costmap = self.costmaps(occupancy)
            t0 = time.perf_counter()
            path = global_path(occupancy, tuple(start), goal, self.settings.plan_timeout_s,
                               self.settings.inflation, costmap)  # the robot waits, at rest
            plan_ms = (time.perf_counter() - t0) * 1e3
            self.pub["plan"].publish(self._path(path))
            metrics, run, path, _ = run_navigation(
                occupancy, tuple(start), goal, self.settings, robot=RobotOnce(self.robot, self.config.controller),
                path=path, observer=self._observe_tick, record=self.record, costmap=costmap)
            metrics["global_plan_ms"] = plan_ms
            self.last_run = (metrics, run, path)
        except (ValueError, NoPathError, RuntimeError) as err:
            if self.robot is not None:
                self.robot.stop()
                self.robot.close()
            self.status("failed", goal=self._goal, failure=str(err))
            return {}
        finally:
            self.robot = None
        self.status("reached" if metrics["ok"] else "failed", goal=self._goal, **metrics)
        return metrics

    def shutdown(self) -> None:
        if self.robot is not None:
            self.robot.stop()
            self.robot.close()
        self.pub["cmd_vel"].publish(self.msg["Twist"]())  # the base at rest
        self.status("failed" if self.state in ("planning", "driving") else "idle", failure="shutdown")


def _ros_context(ros_args):
    import rclpy
    import rclpy.signals

    rclpy.init(args=["cartpush", "--ros-args", *ros_args] if ros_args else None,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)


def _spin(node: CartpushNode):
    from rclpy.executors import MultiThreadedExecutor

    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(node.node)
    threading.Thread(target=executor.spin, daemon=True).start()
    return executor


def _close(node: CartpushNode, executor) -> None:
    import rclpy

    node.shutdown()
    time.sleep(0.2)  # the last status and zero twist go out
    executor.shutdown()
    node.node.destroy_node()
    rclpy.shutdown()


def _stop_on_signals(node: CartpushNode) -> threading.Event:
    """SIGINT / SIGTERM: set the returned event; a run in progress ends at its next tick, the
    base stopped."""
    import signal

    stop = threading.Event()

    def on_signal(*_):
        stop.set()
        if node.robot is not None:
            node.robot._safe_stop("shutdown")

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    return stop


INPUT_WAIT_S = 10.0  # navigate on a robot: the base pose and a scan must come within this


class NotStarted(RuntimeError):
    """A run on the robot that could not start (no inputs, no path, a fault): why, in one line."""


def _wait_for_inputs(node: CartpushNode, stopped: threading.Event) -> None:
    t0 = time.monotonic()
    while True:
        if stopped.is_set():
            raise NotStarted("shutdown before the run started")
        missing = [what for what, age in (("base pose", node.inputs.base_pose()[1]), ("scan", node.inputs.scan()[1]))
                   if age >= node.max_input_age_s]
        if not missing:
            return
        if time.monotonic() - t0 > INPUT_WAIT_S:
            raise NotStarted(f"no {' and no '.join(missing)} within {INPUT_WAIT_S:g} s: are the robot's "
                             "localiser (or odometry) and scanner publishing?")
        time.sleep(0.05)


def navigate_once(config: RobotConfig, config_path: str, occupancy, goal, record=None, ros_args=None,
                  settings: NavigationSettings | None = None):
    """``cartpush navigate --robot CONFIG.toml`` on a robot: one goal on a map from its file.
    Opens the CAN interface the configuration names (ValueError naming it if it cannot), waits
    for the base pose and a scan on their topics, drives the cart to `goal` and returns
    (metrics, tracking run, global path); the start is where the robot is; `settings` (the
    command line's) replace the node's parameters. SIGINT / SIGTERM
    end the run at its next tick with the base stopped."""
    try:
        bus, _ = open_bus(config)
    except ValueError as err:
        raise ValueError(f"{config_path}: {err}") from None
    _ros_context(ros_args)
    node = CartpushNode(config, config_path, record, occupancy=occupancy)
    if settings is not None:
        node.settings = settings
    executor = _spin(node)
    stopped = _stop_on_signals(node)
    try:
        _wait_for_inputs(node, stopped)
        node.drive_to(goal, bus=bus)
        if node.last_run is None:
            raise NotStarted(json.loads(node.last_status).get("failure") or "the run did not start")
        return node.last_run
    finally:
        _close(node, executor)


def run_node(config: RobotConfig, config_path: str, record=None, ros_args=None) -> int:
    """Runs until SIGINT / SIGTERM, driving to each goal received on /goal_pose. `ros_args`:
    ROS 2 arguments (``-p planner:=nmpc``, remappings)."""
    _ros_context(ros_args)
    node = CartpushNode(config, config_path, record)
    executor = _spin(node)
    stop = _stop_on_signals(node)
    try:
        while not stop.is_set():
            try:
                goal = node.goals.get(timeout=0.1)
            except queue.Empty:
                continue
            node.drive_to(goal)
    finally:
        _close(node, executor)
    return 0
