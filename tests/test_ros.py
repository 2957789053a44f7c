"""cartpush on ROS 2: ``cartpush ros-sim`` and ``cartpush ros`` as two processes on the same
topics, the motors answering over a Unix socket of can_frames. ROS traffic stays on this
machine: discovery is limited to localhost and both processes run in a private network
namespace with only loopback (``unshare -n``)."""

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from cartpush.navigation.scenarios import SCENARIOS

# The two processes' real-time loops run with the machine to themselves (pytest -m serial).
serial = pytest.mark.serial

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "robot_ros_sim.toml"
SCENARIO = SCENARIOS["narrow_u_turn"]
# A short drive down the dead end, past the pillar (6.5 s, where the U-turn takes 30 s): these
# tests check the processes, topics and faults, not the turn (tests/test_hil.py and
# test_scenarios.py drive it).
ROUTE = (SCENARIO.start, (4.4, 1.2, 0.0))


def _pose(p):
    return ",".join(f"{v:g}" for v in p)


def _ros_config(tmp_path) -> tuple[Path, Path]:
    """The shipped ros-sim configuration and the socket it names."""
    from cartpush.hardware import load_config

    return EXAMPLE, Path(load_config(EXAMPLE).interface.removeprefix("unix:"))


def _in_private_network(tmp_path, *scenario_args) -> dict:
    if shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.fail("the ROS tests need unshare -n (root) to keep ROS traffic off the network")
    config, sock = _ros_config(tmp_path)
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "MPLBACKEND": "Agg"}
    script = (f"ip link set lo up && exec {sys.executable} {ROOT / 'tests' / 'ros_scenario.py'} "
              f"--map {SCENARIO.map_path} --start={_pose(ROUTE[0])} --goal={_pose(ROUTE[1])} "
              f"--config {config} --socket {sock} " + " ".join(map(str, scenario_args)))
    # run away from the source tree: `python -m cartpush` must find the installed package
    res = subprocess.run(["unshare", "-n", "sh", "-c", script], capture_output=True, text=True, env=env, timeout=240,
                         cwd=tempfile.gettempdir())
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1])


def _report(out: dict) -> str:
    """What a failed run's assertion prints: pytest would cut `out` short before the stderr."""
    final = out["final"] or {}
    when = {k: out[k] for k in ("driving_at_s", "killed_at_s", "end_at_s")}
    return (f"states {_without_repeats(out['states'])}, failure {final.get('failure')!r}, at {when}, "
            f"node rc {out['node_rc']}, sim rc {out['sim_rc']}\n--- sim stderr:\n{out['sim_stderr']}"
            f"\n--- node stderr:\n{out['node_stderr']}")


def _without_repeats(states):
    out = []
    for s in states:
        if not out or out[-1] != s:
            out.append(s)
    return out


@serial
def test_a_goal_sent_to_the_node_is_reached_on_the_simulated_robot(tmp_path):
    record = tmp_path / "run.mcap"
    out = _in_private_network(tmp_path, "--record", record)
    assert _without_repeats(out["states"]) == ["idle", "planning", "driving", "reached"], _report(out)
    final = out["final"]
    assert final["collisions"] == 0 and final["reached"] and final["failure"] is None
    assert final["goal"] == pytest.approx(list(ROUTE[1]))
    assert out["cmd_after_end"] and all(v == 0.0 and w == 0.0 for v, w in out["cmd_after_end"])
    assert out["node_rc"] == 0
    from mcap_ros2.reader import read_ros2_messages

    from cartpush.navigation.record import TOPICS

    topics = {m.channel.topic for m in read_ros2_messages(str(record))}
    assert topics == set(TOPICS)  # the controller's errors and disturbance estimate from the runtime too


@serial
def test_a_dead_simulation_stops_the_base_and_fails_naming_the_lost_motors(tmp_path):
    """The simulation's motors die with it: the bus's sends fail at once (the socket's peer
    is gone), each a missed reply, and the reply-timeout fault latches in three bus cycles,
    long before its pose and scan are stale (0.5 s; tests/test_hardware.py has that case)."""
    out = _in_private_network(tmp_path, "--kill-sim-after", "1")
    # seen once each in CI: a pose 3 s old at the kill (the simulation's pose stream, or the
    # node, had stalled before it), and a start "in collision" before driving (the likeliest
    # cause, a blown-up simulation's reset state published as the pose, is now refused; not
    # reproduced in 30 runs); the report has both processes' stderr for the next time
    assert out["killed"], _report(out)  # else the run ended before the simulation was killed
    assert _without_repeats(out["states"])[:3] == ["idle", "planning", "driving"], _report(out)
    assert out["states"][-1] == "failed", _report(out)
    failure = out["final"]["failure"]
    assert re.fullmatch(r"motor fault on (\w+) \(code 129\): motor '\1' fault code 129", failure), _report(out)
    assert out["final"]["collisions"] == 0  # the last pose it had, not a made-up one
    assert out["cmd_after_end"] and all(v == 0.0 and w == 0.0 for v, w in out["cmd_after_end"])


@serial
def test_navigate_on_the_robot_opens_the_configured_interface_and_reaches_the_goal(tmp_path):
    """``cartpush navigate --robot CONFIG.toml`` without --simulate, as on a robot: the motors
    over the interface the file names (here the ros-sim's socket), pose and scan from topics,
    no --start (the cart is where it is), the figures and metrics.json of any navigate run."""
    out_dir = tmp_path / "nav"
    out = _in_private_network(tmp_path, "--navigate", out_dir)
    assert out["node_rc"] == 0
    m = json.loads((out_dir / "metrics.json").read_text())
    assert m["ok"] and m["reached"] and m["collisions"] == 0 and m["failure"] is None
    assert not m["runtime"]["stopped_for_fault"] and m["runtime"]["fault_code"] == 0
    assert m["global_plan_ms"] > 0
    assert sorted(m["figures"]) == ["navigation.gif", "navigation.png"]
    assert all((out_dir / f).stat().st_size > 0 for f in m["figures"])
    assert _without_repeats(out["states"])[:3] == ["idle", "planning", "driving"] and "reached" in out["states"]
    assert out["cmd_after_end"] and all(v == 0.0 and w == 0.0 for v, w in out["cmd_after_end"])


def test_navigate_on_a_robot_whose_interface_cannot_be_opened_is_one_line(tmp_path, cli):
    out = tmp_path / "out"
    res = cli("navigate", "--map", SCENARIO.map_path, "--goal", _pose(SCENARIO.goal), "--robot",
              ROOT / "examples" / "robot.toml", "--out", out)
    assert res.returncode == 2
    # this machine has no AF_CAN; a robot without can0 up says "No such device"
    prefix = f"cartpush navigate: error: {ROOT / 'examples' / 'robot.toml'}: cannot open CAN interface 'can0': "
    assert res.stderr.startswith(prefix) and res.stderr.count("\n") == 1, res.stderr
    assert not out.exists()


def test_a_scan_is_placed_with_the_pose_at_its_own_stamp():
    """The base turns at 1 rad/s; a scan stamped 0.5 s, read after the pose of 1.0 s came,
    is placed with the pose of 0.5 s: a wall's returns land on the wall."""
    import math
    from types import SimpleNamespace as NS

    from cartpush.ros.node import RosInputs

    def stamp(t):
        return NS(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))

    def pose(x, yaw):
        return NS(position=NS(x=x, y=0.0, z=0.0), orientation=NS(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))

    inputs = RosInputs()
    for k in range(11):  # 0 .. 1 s at 10 Hz, moving 0.2 m/s and turning 1 rad/s
        inputs.on_pose(pose(0.2 * 0.1 * k, 0.1 * k), stamp(0.1 * k))
    np.testing.assert_allclose(inputs.pose_at(0.55), [0.11, 0.0, 0.55], atol=1e-12)  # between two poses
    np.testing.assert_allclose(inputs.pose_at(7.0), [0.2, 0.0, 1.0], atol=1e-12)  # never extrapolated
    # the wall x = 3 seen from (0.1, 0) with yaw 0.5: beams at -0.5 .. 0.3 rad from the heading
    yaw, x0 = 0.5, 0.1
    angles = np.linspace(-0.5, 0.3, 9)
    ranges = (3.0 - x0) / np.cos(yaw + angles)
    inputs.on_scan(NS(header=NS(stamp=stamp(0.5)), ranges=list(ranges), range_min=0.1, range_max=12.0,
                      angle_min=float(angles[0]), angle_increment=float(angles[1] - angles[0])))
    points, age = inputs.scan()
    assert age < 1.0 and points.shape == (9, 2)
    np.testing.assert_allclose(points[:, 0], 3.0, atol=1e-9)
    latest = inputs.base_pose()[0]  # the latest pose would have put them up to 0.9 m off the wall
    assert latest[2] == pytest.approx(1.0)


def test_bad_ros_input_is_one_line(tmp_path, cli):
    res = cli("ros", "--robot", tmp_path / "none.toml")
    assert res.returncode == 2 and res.stderr == f"cartpush ros: error: robot configuration not found: {tmp_path / 'none.toml'}\n"
    res = cli("ros-sim", "--map", SCENARIO.map_path, "--start", "2.2,1.2,0", "--robot", ROOT / "examples" / "robot.toml")
    assert res.returncode == 2
    assert res.stderr == ("cartpush ros-sim: error: ros-sim serves the motors on a Unix socket: [can] interface must be "
                          "'unix:PATH', got 'can0'\n")
    res = cli("ros-sim", "--map", SCENARIO.map_path, "--start", "2.2,1.2")
    assert res.returncode == 2
    assert res.stderr == "cartpush ros-sim: error: --start must be X,Y,THETA (three finite numbers), got '2.2,1.2'\n"


@pytest.mark.parametrize("interface", ["unix:relative.sock", "unix:", "can0/x", "a-very-long-interface-name"])
def test_a_can_interface_is_a_name_or_an_absolute_socket_path(tmp_path, interface):
    from cartpush.hardware import ConfigError, load_config

    bad = tmp_path / "robot.toml"
    bad.write_text(EXAMPLE.read_text().replace('"unix:/tmp/cartpush-ros-sim.sock"', f'"{interface}"'))
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert str(err.value) == (f"{bad}: [can] interface must be a network interface name such as 'can0', "
                              f"or unix:/absolute/path of a socket (cartpush ros-sim), got '{interface}'")


def test_no_simulation_on_the_socket_is_a_clear_error(tmp_path):
    from cartpush.hardware import load_config, open_bus

    config = tmp_path / "robot.toml"
    config.write_text(EXAMPLE.read_text().replace("unix:/tmp/cartpush-ros-sim.sock", f"unix:{tmp_path / 'm.sock'}"))
    with pytest.raises(ValueError) as err:
        open_bus(load_config(config))
    assert str(err.value) == f"cannot connect to the motors at unix:{tmp_path / 'm.sock'}: No such file or directory"


def test_a_parameter_contradicting_the_configuration_is_refused(tmp_path):
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    record = tmp_path / "run.mcap"
    cmd = f"ip link set lo up && exec {sys.executable} -m cartpush ros --robot {EXAMPLE} --record {record} " \
          f"--ros-args -p controller:=pd"
    res = subprocess.run(["unshare", "-n", "sh", "-c", cmd], capture_output=True, text=True, env=env, timeout=60,
                         cwd=tempfile.gettempdir())
    assert res.returncode == 2
    assert res.stderr == "cartpush ros: error: parameter controller is 'pd' but the robot configuration says 'gob'\n"
    assert not record.exists() and not any(tmp_path.iterdir())


_BLOW_UP = """
import json, sys, threading, time
import rclpy, rclpy.executors
from nav_msgs.msg import Odometry
from cartpush.hardware import load_config
from cartpush.navigation.maps import load_map
from cartpush.ros.sim_node import SimNode, serve

rclpy.init()
sim = SimNode(load_map(sys.argv[1]), tuple(map(float, sys.argv[2].split(","))), load_config(sys.argv[3]))
probe = rclpy.create_node("probe")
poses, at = [], {}
probe.create_subscription(Odometry, "/odom", lambda m: poses.append(
    (time.monotonic(), m.pose.pose.position.x, m.pose.pose.position.y)), 10)
executor = rclpy.executors.SingleThreadedExecutor()
executor.add_node(probe)
threading.Thread(target=executor.spin, daemon=True).start()
stop = threading.Event()

def blow_up():
    time.sleep(1.5)
    with sim.world.lock:  # past MuJoCo's 1e10: mjWARN_BADQVEL, and it resets the state
        sim.world.sim.data.qvel[:] = 1e12
    at["blown"] = time.monotonic()
    time.sleep(5.0)
    stop.set()  # had serve not returned

threading.Thread(target=blow_up, daemon=True).start()
failure = serve(sim, stop)
at["ended"] = time.monotonic()
# its timers 0.5 s on, as if the process had not ended: the publishers say nothing either
own = rclpy.executors.SingleThreadedExecutor()
own.add_node(sim.node)
while time.monotonic() < at["ended"] + 0.5:
    own.spin_once(timeout_sec=0.05)
own.shutdown()
sim.close()
print(json.dumps({"failure": failure, "poses": poses, **at}))
"""


def test_a_simulation_that_blows_up_stops_publishing_and_ends_naming_it(tmp_path):
    """MuJoCo resets a blown-up state to the model's, the base at the map's origin: the
    simulation must not publish that as the robot's pose (a robot computer would plan from a
    start in the wall) but stop, so that its pose, scan and motors go with it."""
    config = tmp_path / "robot.toml"
    config.write_text(EXAMPLE.read_text().replace("unix:/tmp/cartpush-ros-sim.sock", f"unix:{tmp_path / 'm.sock'}"))
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    probe = tmp_path / "blow_up.py"
    probe.write_text(_BLOW_UP)
    script = f"ip link set lo up && exec {sys.executable} {probe} {SCENARIO.map_path} {_pose(SCENARIO.start)} {config}"
    res = subprocess.run(["unshare", "-n", "sh", "-c", script], capture_output=True, text=True, env=env, timeout=120,
                         cwd=tempfile.gettempdir())
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert re.fullmatch(r"simulation diverged at t = \d+\.\d{3} s", out["failure"]), out["failure"]
    assert out["ended"] - out["blown"] < 1.0  # serve returned on the failure, not on the fallback stop
    poses = np.array(out["poses"])
    assert len(poses) > 20 and np.all(poses[:, 0] < out["ended"] + 0.1), "the pose stream must stop"
    from cartpush.planning.geometry import GEOMETRY, base_from_cart

    base = base_from_cart(np.array(SCENARIO.start), 0.0, 0.0, GEOMETRY)
    np.testing.assert_allclose(poses[:, 1:], np.tile(base[:2], (len(poses), 1)), atol=0.01)  # never the reset pose


def test_ros_sim_whose_simulation_failed_exits_1_naming_why(monkeypatch, capsys):
    from cartpush import cli
    from cartpush.ros import sim_node

    monkeypatch.setattr(sim_node, "run_sim", lambda *args: "simulation diverged at t = 1.234 s")
    rc = cli.main(["ros-sim", "--map", str(SCENARIO.map_path), "--start", "2.2,1.2,0", "--robot", str(EXAMPLE)])
    assert rc == 1 and capsys.readouterr().err == "cartpush ros-sim: error: simulation diverged at t = 1.234 s\n"
