"""Hardware in the loop: the MuJoCo arms behind simulated MIT motors on a socket of
can_frames, the C++ motor group and runtime in real time, a whole navigation on top; a
motor fault mid-run stops the base in the bus cycle that saw it and ends the run naming
the motor; the three robots (kinematic, MuJoCo, HIL) give the same global path and similar
local plans."""

import json
import re
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cartpush import _core
from cartpush.hardware import ArmMotors, load_config
from cartpush.navigation.maps import load_map
from cartpush.navigation.navigate import global_path, run_navigation
from cartpush.navigation.scenarios import SCENARIOS
from cartpush.robot import CENTRED_PSI, load_robot
from cartpush.sim.hil import HilFactory, SimWorld
from cartpush.sim.push_plant import planar_pose
from cartpush.sim.robots import robot_factory
from cartpush.sim.world import wall_boxes

# The real-time loops run with the machine to themselves (pytest -m serial).
serial = pytest.mark.serial

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robot.toml"
SCENARIO = SCENARIOS["narrow_u_turn"]
SHORT_GOAL = (4.4, 1.2, 0.0)  # a short drive down the dead end, past the pillar (6.5 s, the U-turn 30 s)


def _pose(p):
    return ",".join(f"{v:g}" for v in p)


def test_external_motors_apply_their_impedance_law_at_the_state_they_are_given():
    config = load_config(EXAMPLE)
    sim = _core.SimulatedMotors(config.group_config(), external=True)
    q = np.asarray(load_robot().psi_to_q(CENTRED_PSI))
    dq = np.full(6, 0.05)
    np.testing.assert_array_equal(sim.exchange(q, dq), np.zeros(6))  # not in motor mode: no torque
    motors = ArmMotors(sim.bus, config, simulated=sim)
    motors.configure()
    motors.activate(0.0)
    cmd = np.column_stack([q + 0.1, np.full(6, 0.2), np.full(6, 5.0), np.full(6, 0.3), np.full(6, 0.4)])
    assert motors.set_commands(cmd, 0.01)
    motors.cycle(0.01)
    expected = 5.0 * 0.1 + 0.3 * (0.2 - 0.05) + 0.4  # kp (p - q) + kd (v - dq) + tau_ff
    np.testing.assert_allclose(sim.exchange(q, dq), expected, atol=0.02)  # within the MIT codes' steps
    motors.cycle(0.012)  # the replies carry the state MuJoCo set
    np.testing.assert_allclose([s["p"] for s in motors.states], q, atol=1e-3)
    motors.deactivate()
    np.testing.assert_array_equal(sim.exchange(q, dq), np.zeros(6))
    with pytest.raises(ValueError, match=r"^q must have shape \(6,\), got \(5,\)$"):
        sim.exchange(q[:5], dq)


def test_external_motors_answer_with_the_joints_they_were_built_at_until_the_physics_sets_them():
    config = load_config(EXAMPLE)
    q = np.asarray(load_robot().psi_to_q(CENTRED_PSI))
    sim = _core.SimulatedMotors(config.group_config(), external=True, positions=q)
    motors = ArmMotors(sim.bus, config, simulated=sim)
    motors.configure()
    motors.activate(0.0)  # reads the joints before anything set them
    np.testing.assert_allclose([s["p"] for s in motors.states], q, atol=1e-3)
    motors.deactivate()


def test_motors_connected_to_the_world_read_the_arms_state_before_the_physics_has_set_them(monkeypatch):
    """ros-sim builds the motors when the robot computer connects and the host asks at once,
    while the physics thread may hold the world: seen in CI as joints read at 0, link 1 at
    0.68 m instead of 0.45, the cart 0.23 m ahead of where it was and "in collision"."""
    config = load_config(EXAMPLE)
    world = SimWorld(SCENARIO.start, lambda: (0.0, 0.0), wall_boxes(load_map(SCENARIO.map_path)))
    monkeypatch.setattr(world, "_attach", lambda motors: None)  # the host asks before the physics took them
    sim = world.connect_motors(config)
    motors = ArmMotors(sim.bus, config, simulated=sim)
    motors.configure()
    motors.activate(0.0)
    np.testing.assert_allclose([s["p"] for s in motors.states], world.arm_state[0], atol=1e-3)
    motors.deactivate()


@serial
def test_a_hil_navigation_reaches_the_goal_with_no_fault(tmp_path, cli):
    """With the shipped configuration as it is (1.5 ms reply timeout, 3 missed replies latch),
    through the command line; the U-turn on the same robot is test_kinematic_mujoco_and_hil_runs_agree's."""
    out = tmp_path / "out"
    res = cli("navigate", "--map", SCENARIO.map_path, "--start", _pose(SCENARIO.start), "--goal", _pose(SHORT_GOAL),
              "--robot", EXAMPLE, "--simulate", "--out", out)
    m = json.loads((out / "metrics.json").read_text())
    print(json.dumps(m["runtime"]))  # whole, in the captured output of a failure (the message is cut short)
    why = (m["failure"], m["runtime"], m.get("replans"), res.stderr[-400:])  # what a failed run says first
    assert res.returncode == 0, why
    assert m["ok"] and m["reached"] and m["collisions"] == 0 and m["failure"] is None, why
    assert (m["simulation"], m["controller"]) == ("hil", "gob")
    rt = m["runtime"]
    assert not rt["stopped_for_fault"] and rt["fault_code"] == 0 and rt["stale_plan_stops"] == 0, why
    # both loops ran at their configured rates: 3 kHz control over a 500 Hz bus
    assert rt["control_ticks"] / rt["can_cycles"] == pytest.approx(6.0, rel=0.05)


@serial
def test_a_motor_fault_during_a_hil_run_stops_the_base_and_names_the_motor():
    occupancy = load_map(SCENARIO.map_path)
    factory = HilFactory(load_config(EXAMPLE), world=wall_boxes(occupancy))

    def inject_at_3_s(done, total):
        if done == 30:  # 3 s into the run, the base driving: motor 2 reports error code 5
            factory.robot.motors.inject(1, "error_code", error_code=5)

    m, run, _, _ = run_navigation(occupancy, SCENARIO.start, SCENARIO.goal, progress=inject_at_3_s, robot=factory)
    assert not m["ok"] and not m["reached"]
    assert m["failure"].startswith("motor fault on left_elbow (code 5): "), m["failure"]
    rt = m["runtime"]
    assert rt["stopped_for_fault"] and rt["fault_motor"] == "left_elbow" and rt["fault_code"] == 5
    assert rt["fault_cycle"] >= 0 and rt["base_stop_cycle"] == rt["fault_cycle"]  # the same bus cycle
    np.testing.assert_array_equal(factory.robot.base_driver.last_command, [0.0, 0.0])
    assert 3.0 <= run.t[-1] < 3.5  # the run ended at the fault, not at the goal


def _agrees_with_the_kinematic_run(name: str, factory) -> None:
    """The same global path as the kinematic robot's; a local plan that tracks it alike."""
    occupancy = load_map(SCENARIO.map_path)
    path = global_path(occupancy, SCENARIO.start, SCENARIO.goal)
    runs = {}
    for which, make in (("kinematic", robot_factory("kinematic", occupancy)), (name, factory(occupancy))):
        m, run, used, _ = run_navigation(occupancy, SCENARIO.start, SCENARIO.goal, robot=make)
        assert m["ok"] and m["replans"] == 0, (which, m["failure"], m["replans"], m.get("runtime"), m)
        np.testing.assert_array_equal(used, path)
        runs[which] = run
    ref, run = runs["kinematic"], runs[name]
    k = min(len(run.t), len(ref.t))
    gap = np.hypot(*(run.cart[:k, :2] - ref.cart[:k, :2]).T)
    assert np.max(gap) < 0.35 and np.mean(gap) < 0.12, (name, float(np.max(gap)), float(np.mean(gap)))


@serial
def test_the_hil_run_agrees_with_the_kinematic_one():
    _agrees_with_the_kinematic_run("hil", lambda occ: robot_factory("mujoco", occ, robot_config=load_config(EXAMPLE)))


@pytest.mark.slow  # no real-time loop: with the other tests, not in the serial step
def test_the_mujoco_run_agrees_with_the_kinematic_one():
    _agrees_with_the_kinematic_run("mujoco", lambda occ: robot_factory("mujoco", occ))


def test_the_arm_actuators_apply_the_motors_impedance_law_at_every_physics_step():
    """MuJoCo's affine actuators against the simulated motors' own evaluation of the law."""
    config = load_config(EXAMPLE)
    world = SimWorld(SCENARIO.start, lambda: (0.0, 0.0), wall_boxes(load_map(SCENARIO.map_path)))
    sim = world.connect_motors(config)
    motors = ArmMotors(sim.bus, config, simulated=sim)
    motors.configure()
    motors.activate(0.0)
    q0, _ = world.arm_state
    kp, kd = np.array([5.0, 8.0, 3.0, 5.0, 8.0, 100.0]), np.full(6, 0.4)
    cmd = np.column_stack([q0 + [0.3, -0.2, 0.1, 0.2, 0.4, 0.3], np.full(6, 0.5), kp, kd, np.full(6, 0.2)])
    # the motors saturate at their own limits, the joints at the URDF's efforts
    limit = np.minimum(sim.torque_limits, load_robot().effort_limit)
    assert motors.set_commands(cmd, 0.01)
    motors.cycle(0.01)
    m, d = world.sim.model, world.sim.data
    for _ in range(4):  # the law at four states the arms pass through
        world._set_commands()
        mujoco.mj_step(m, d, nstep=5)
        mujoco.mj_forward(m, d)
        q, dq = world.arm_state
        expected = np.clip(sim.exchange(q, dq), -limit, limit)  # the motors' law at this state
        np.testing.assert_allclose(d.actuator_force[world.sim.arm_act], expected, atol=1e-9)
    assert abs(expected[5]) == limit[5] == 9.0  # the last joint's 30 N m saturates at its effort
    motors.deactivate()


def test_a_world_that_blows_up_stops_at_its_last_good_state_and_says_why():
    """MuJoCo resets a blown-up state to the model's (the base at the origin, the arms at 0):
    the robot must not read that as where it is, nor its motors answer with it."""
    config = load_config(EXAMPLE)
    world = SimWorld(SCENARIO.start, lambda: (0.0, 0.0), wall_boxes(load_map(SCENARIO.map_path)))
    motors = world.connect_motors(config)
    world.start()
    try:
        time.sleep(0.2)
        with world.lock:  # the world as it was, then blown up
            before, q_before = planar_pose(world.sim.data, world._base_body), world.arm_state[0]
            world.sim.data.qvel[:] = 1e12  # past MuJoCo's 1e10: mjWARN_BADQVEL, and it resets the state
        time.sleep(0.2)
    finally:
        world.stop()
    assert re.fullmatch(r"simulation diverged at t = \d+\.\d{3} s", world.failure or ""), world.failure
    np.testing.assert_allclose(world.base_pose()[0], before, atol=1e-3)  # not the origin
    np.testing.assert_allclose(world.arm_state[0], q_before, atol=1e-3)
    host = ArmMotors(motors.bus, config, simulated=motors)
    host.configure()
    host.activate(0.0)  # the motors answer with the arms as they were, not at 0
    np.testing.assert_allclose([s["p"] for s in host.states], q_before, atol=2e-3)
    host.deactivate()


@serial
def test_a_stalled_physics_skips_ahead_instead_of_running_faster_than_real_time():
    """Held off for 0.2 s (here by the lock a sensor read takes), the physics skips all but
    one bus period of the stall, counted: it does not run the plant several times faster than
    the wall clock against a controller that runs in real time."""
    world = SimWorld(SCENARIO.start, lambda: (0.0, 0.0), wall_boxes(load_map(SCENARIO.map_path)))
    world.start()
    try:
        time.sleep(0.1)
        with world.lock:
            t0 = time.monotonic()
            time.sleep(0.2)
            held = time.monotonic() - t0
        time.sleep(0.1)
    finally:
        world.stop()
    assert world.physics_skipped_s >= held - 0.005, (world.physics_skipped_s, held)
    assert world.t > 0.1  # it ran before and after the stall
