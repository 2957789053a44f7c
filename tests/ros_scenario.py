"""A two-process ROS 2 run, driven from outside as a user would: starts ``cartpush ros-sim``
and ``cartpush ros``, sends a goal on /goal_pose, collects /cartpush/status and /cmd_vel, and
optionally kills the simulation mid-run. Meant to run inside a private network namespace
(tests/test_ros.py starts it with ``unshare -n``). Prints one JSON object."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--map", required=True)
    ap.add_argument("--start", required=True)
    ap.add_argument("--goal", required=True)
    ap.add_argument("--config", required=True)
    ap.add_argument("--socket", required=True)
    ap.add_argument("--record", default=None)
    ap.add_argument("--kill-sim-after", type=float, default=None, help="s of driving, then SIGKILL the sim")
    ap.add_argument("--timeout", type=float, default=150.0)
    ap.add_argument("--navigate", default=None, metavar="OUT",
                    help="instead of the node and a goal topic: cartpush navigate --robot CONFIG --goal ... --out OUT")
    args = ap.parse_args()
    cartpush = [sys.executable, "-m", "cartpush"]
    if os.path.exists(args.socket):  # a killed simulation leaves its socket behind
        os.unlink(args.socket)
    logs = tempfile.mkdtemp(prefix="ros_scenario_")  # each process's stderr, for the report of a run gone wrong
    sim_err = open(os.path.join(logs, "sim.err"), "w")
    sim = subprocess.Popen([*cartpush, "ros-sim", "--map", args.map, f"--start={args.start}", "--robot", args.config],
                           stderr=sim_err)
    t0 = time.monotonic()
    while not os.path.exists(args.socket) and time.monotonic() - t0 < 30:
        time.sleep(0.1)
    if args.navigate:  # one run on "the robot": the goal and the map on the command line
        node_cmd = [*cartpush, "navigate", "--map", args.map, f"--goal={args.goal}", "--robot", args.config,
                    "--out", args.navigate]
    else:
        node_cmd = [*cartpush, "ros", "--robot", args.config]
    node_err = open(os.path.join(logs, "node.err"), "w")
    node = subprocess.Popen(node_cmd + (["--record", args.record] if args.record else []), stderr=node_err)
    rclpy.init()
    client = rclpy.create_node("cartpush_test_client")
    latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    statuses, twists = [], []
    client.create_subscription(String, "/cartpush/status", lambda m: statuses.append(json.loads(m.data)), latched)
    client.create_subscription(Twist, "/cmd_vel", lambda m: twists.append((time.monotonic(), m.linear.x, m.angular.z)), 10)
    goal_pub = client.create_publisher(PoseStamped, "/goal_pose", 10)
    gx, gy, gth = (float(v) for v in args.goal.split(","))
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x, goal.pose.position.y = gx, gy
    goal.pose.orientation.z, goal.pose.orientation.w = __import__("math").sin(gth / 2), __import__("math").cos(gth / 2)
    sent_at = killed_at = driving_since = end = None
    deadline = time.monotonic() + args.timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(client, timeout_sec=0.05)
        states = [s["state"] for s in statuses]
        ready = any(st["state"] == "idle" and st.get("map") for st in statuses)
        if node.poll() is not None:  # navigate ends by itself, the ROS node only if it crashed
            break
        if not args.navigate and sent_at is None and ready:
            goal_pub.publish(goal)  # once the node is up and has the map
            sent_at = time.monotonic()
        elif (not args.navigate and sent_at is not None and "planning" not in states
              and time.monotonic() - sent_at > 2.0):
            goal_pub.publish(goal)  # discovery may have missed the first
            sent_at = time.monotonic()
        if states and states[-1] == "driving" and driving_since is None:
            driving_since = time.monotonic()
        if (args.kill_sim_after is not None and killed_at is None and driving_since is not None
                and time.monotonic() - driving_since > args.kill_sim_after):
            sim.send_signal(signal.SIGKILL)
            killed_at = time.monotonic()
        if states and states[-1] in ("reached", "failed") and end is None:
            end = time.monotonic()
            if not args.navigate:  # navigate ends by itself, after its figures
                break
    end = end if end is not None else time.monotonic()
    while time.monotonic() - end < 1.0:  # what the node sends the base after it stopped
        rclpy.spin_once(client, timeout_sec=0.05)
    if node.poll() is None:
        node.send_signal(signal.SIGINT)
    try:
        node_rc = node.wait(timeout=20)
    except subprocess.TimeoutExpired:
        node.kill()
        node_rc = None
    if sim.poll() is None:
        sim.send_signal(signal.SIGINT)
        try:
            sim.wait(timeout=20)
        except subprocess.TimeoutExpired:
            sim.kill()
    after = [tw for tw in twists if tw[0] > end]
    sim_err.close(), node_err.close()

    def tail(name):
        with open(os.path.join(logs, name)) as f:
            return f.read()[-2000:]

    since = (lambda t: None if t is None else round(t - t0, 2))
    print(json.dumps({
        "states": [s["state"] for s in statuses],
        "final": statuses[-1] if statuses else None,
        "killed": killed_at is not None,
        "cmd_after_end": [[v, w] for _, v, w in after],
        "node_rc": node_rc,
        "sim_rc": sim.returncode,
        # seconds from the simulation's start: when the node was seen driving, the sim killed, the run ended
        "driving_at_s": since(driving_since), "killed_at_s": since(killed_at), "end_at_s": since(end),
        "node_stderr": tail("node.err"), "sim_stderr": tail("sim.err"),
    }))
    client.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
