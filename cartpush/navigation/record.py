"""What a navigation run records (``--record FILE.mcap``): the map, the global paths, and per
planning tick the cart and base poses, the local plan, the scan, the arm joints and, where the
robot has one, the arm controller's errors and disturbance estimate; the run's metrics last."""

from __future__ import annotations

import json

import numpy as np

from cartpush import recording as rec
from cartpush.hardware import JOINTS

#: topic -> ROS 2 type of every topic a navigation recording may hold.
TOPICS = {
    "/map": "nav_msgs/OccupancyGrid",
    "/plan": "nav_msgs/Path",
    "/local_plan": "nav_msgs/Path",
    "/cart_pose": "geometry_msgs/PoseStamped",
    "/odom": "nav_msgs/Odometry",
    "/scan": "sensor_msgs/LaserScan",
    "/joint_states": "sensor_msgs/JointState",
    "/cartpush/controller": "std_msgs/Float64MultiArray",
    "/cartpush/status": "std_msgs/String",
}


class NavigationRecorder:
    """The navigation loop's observer (see ``run_tracking``), writing to a Recorder."""

    def __init__(self, recorder: rec.Recorder, occupancy, paths: list):
        self.recorder = recorder
        self.paths = paths  # the supervisor's list of global paths: a new one is written once
        self._written_paths = 0
        self.write("/map", rec.occupancy_grid(occupancy), 0.0)

    def write(self, topic: str, message: dict, t: float) -> None:
        self.recorder.write(topic, TOPICS[topic], message, t)

    def __call__(self, t, state, obs, result, robot) -> None:
        while self._written_paths < len(self.paths):
            self.write("/plan", rec.path_msg(self.paths[self._written_paths], t), t)
            self._written_paths += 1
        self.write("/cart_pose", rec.pose_stamped(state.cart, t), t)
        twist = getattr(robot, "commands", np.zeros(2))[:2]
        self.write("/odom", rec.odometry(state.base, twist, t), t)
        self.write("/joint_states", rec.joint_state(JOINTS, obs.arm_q, t), t)
        if len(obs.scan):
            self.write("/scan", rec.laser_scan(obs.scan, state.base, t), t)
        if result.x_plan is not None:
            self.write("/local_plan", rec.path_msg(np.asarray(result.x_plan)[:, :3], t), t)
        if hasattr(robot, "controller_state"):
            labels, values = robot.controller_state()
            self.write("/cartpush/controller", rec.float_array(labels, values), t)

    def finish(self, metrics: dict, t: float) -> None:
        """The run's outcome; the recorder stays open (its owner closes it)."""
        self.write("/cartpush/status", {"data": json.dumps({"state": "reached" if metrics["ok"] else "failed",
                                                              **metrics}, default=str)}, t)
