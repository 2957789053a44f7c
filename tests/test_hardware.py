"""The motor driver from Python: codec, typed faults, configuration files, the runtime."""

import ast
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from cartpush import _core
from cartpush.hardware import ArmMotors, ConfigError, MotorFaultError, load_config, make_runtime, open_bus
from cartpush.robot import load_robot
from pathlib import Path

# Real-time loops: run with the machine to themselves (pytest -m serial).
pytestmark = pytest.mark.serial

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robot.toml"


def test_codec_from_python():
    r = load_config(EXAMPLE).motors[0]["range"]
    data, saturated = _core.encode_command(1, 0.0, 0.0, 0.0, 0.0, 0.0, r)
    assert data == bytes([0x80, 0x00, 0x80, 0x00, 0x00, 0x00, 0x08, 0x00]) and saturated == 0
    data, saturated = _core.encode_command(1, 20.0, 0.0, 0.0, 0.0, 30.0, r)
    assert saturated == 1 | 16  # p and tau saturated, reported
    with pytest.raises(ValueError, match="^p must be finite, got nan$"):
        _core.encode_command(1, float("nan"), 0.0, 0.0, 0.0, 0.0, r)
    assert _core.encode_special(2, "enter") == b"\xff" * 7 + b"\xfc"
    reply = _core.decode_reply(bytes([3, 0x80, 0x00, 0x80, 0x08, 0x00, 40, 0]), r)
    assert reply["id"] == 3 and reply["length"] == 8 and reply["temperature_c"] == 40
    assert abs(reply["p"]) < 1e-3 and abs(reply["tau"]) < 0.01


def test_example_configuration_loads():
    config = load_config(EXAMPLE)
    assert config.interface == "can0" and config.bitrate == 1_000_000
    assert [m["name"] for m in config.motors][:3] == ["left_shoulder", "left_elbow", "left_wrist"]
    assert config.runtime == {"control_hz": 3000.0, "can_hz": 500.0, "plan_timeout_s": 0.3, "thread_priority": 50}


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('bitrate = 1000000', 'bitrate = 999'), "[can] bitrate must be one of 125000, 250000, 500000, 1000000, got 999"),
        (('name = "left_wrist"', 'name = "left_hand"'), "[[motors]] must name each arm joint once: left_shoulder, left_elbow, left_wrist, right_shoulder, right_elbow, right_wrist"),
        (('id = 6', 'id = 5'), "motor 'right_wrist': id 5 is used twice"),
        (('torque_limit = 9.0\nvelocity_limit = 8.0\n\n[[motors]]\nname = "right_shoulder"', 'torque_limit = 16.0\nvelocity_limit = 8.0\n\n[[motors]]\nname = "right_shoulder"'), "motor 'left_wrist': torque_limit must be positive and at most the firmware's torque range (15.000 N m), got 16.000"),
        (('model = "AK60-6"', 'model = "AK10"'), "motor 'left_wrist': model must be one of the [models] tables (AK80-9, AK60-6), got 'AK10'"),
        (('watchdog_timeout_s = 0.05', 'watchdog_timeout_s = -1'), "[safety]: watchdog_timeout_s must be a positive number, got -1"),
        (('watchdog_timeout_s = 0.05', 'watchdog_timout_s = 0.05'), "[safety]: unknown key 'watchdog_timout_s'"),
        (('can_hz = 500.0', 'can_hz = 700.0'), "control_hz must be a whole multiple of can_hz"),
        (('bitrate = 1000000', 'bitrate = 1000000.0'), "[can] bitrate must be one of 125000, 250000, 500000, 1000000, got 1000000.0"),
        (('bitrate = 1000000', 'bitrate = true'), "[can] bitrate must be one of 125000, 250000, 500000, 1000000, got True"),
        (('id = 6', 'id = true'), "motor 'right_wrist': id must be an integer in 1..127, got True"),
        (('id = 6', 'id = 6.0'), "motor 'right_wrist': id must be an integer in 1..127, got 6.0"),
        (('reply_timeout_us = 1500', 'reply_timeout_us = 1500.0'), "[safety]: reply_timeout_us must be an integer, got 1500.0"),
        (('reply_timeout_us = 1500', 'reply_timeout_us = 100000000000000000000'), "motor group: reply_timeout_us must be in 1..1000000, got 100000000000000000000"),
        (('activation_attempts = 3', 'activation_attempts = 0'), "motor group: activation_attempts must be in 1..100, got 0"),
        (('thread_priority = 50', 'thread_priority = 50.0'), "[rates]: thread_priority must be an integer, got 50.0"),
        (('thread_priority = 50', 'thread_priority = 120'), "runtime: thread_priority must be in 0..99, got 120"),
        (('master_id = 0', 'master_id = 4'), "master_id 4 is also a motor's id"),
        (('t_min = -15.0', 't_min = 15.0'), "[models.AK60-6]: t_min must be below t_max, got 15.0 and 15.0"),
        (('t_min = -15.0\n', ''), "[models.AK60-6]: t_min is missing (the firmware's value ranges are required)"),
        (('firmware = "CubeMars AK60-6', 'firmwar = "CubeMars AK60-6'), "[models.AK60-6]: unknown key 'firmwar'"),
        (('torque_limit = 9.0\nvelocity_limit = 8.0\n\n[[motors]]\nname = "right_shoulder"', 'torque_limit = 9.0\nvelocity_limit = 8.0\nkp = 3\n\n[[motors]]\nname = "right_shoulder"'), "motor 'left_wrist': unknown key 'kp'"),
        (('[controller]', '[controler]'), "unknown key 'controler'"),
    ],
)
def test_bad_configuration_is_refused_with_one_line(tmp_path, edit, message):
    text = EXAMPLE.read_text()
    assert edit[0] in text
    bad = tmp_path / "robot.toml"
    bad.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert str(err.value) in (f"{bad}: {message}", f"{bad}: motor {message.split('motor ', 1)[-1]}")
    assert "\n" not in str(err.value)


def test_a_configuration_without_the_firmware_ranges_is_refused(tmp_path):
    text = EXAMPLE.read_text()
    bad = tmp_path / "robot.toml"
    bad.write_text(text[: text.index("[models.AK80-9]")] + text[text.index("[[motors]]"):])
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert str(err.value) == f"{bad}: [models.NAME] tables with each motor model's firmware ranges are missing"


def test_missing_configuration(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_config(tmp_path / "none.toml")
    assert str(err.value) == f"robot configuration not found: {tmp_path / 'none.toml'}"


def test_real_interface_needs_af_can():
    # This kernel has no AF_CAN: opening can0 must fail with a clear message, not hang.
    with pytest.raises(ValueError, match="CAN"):
        _core.CanBus.open("can0")


@pytest.fixture
def rig():
    config = load_config(EXAMPLE)  # as shipped: the simulated motors answer in the bus cycle
    bus, sim = open_bus(config, simulate=True)
    motors = ArmMotors(bus, config, simulated=sim)
    assert sim.in_cycle
    motors.configure()
    motors.activate(0.0)
    return config, motors, sim


def test_motor_fault_is_a_typed_exception(rig):
    config, motors, sim = rig
    sim.inject(2, "error_code", error_code=9)
    motors.set_commands(np.zeros((6, 5)), 0.0)
    with pytest.raises(MotorFaultError) as err:
        motors.cycle(0.0)
    assert err.value.motor == "left_wrist" and err.value.code == 9
    assert str(err.value) == "motor 'left_wrist' fault code 9"
    assert motors.lifecycle == "error"


def test_commands_are_checked_at_the_boundary(rig):
    _, motors, _ = rig
    with pytest.raises(ValueError) as err:
        motors.set_commands(np.zeros((5, 5)), 0.0)
    assert str(err.value) == "commands must have shape (6, 5), got (5, 5)"
    c = np.zeros((6, 5))
    c[1, 4] = np.inf
    with pytest.raises(ValueError) as err:
        motors.set_commands(c, 0.0)
    assert str(err.value) == "commands must be finite, got inf at index 9"


def test_watchdog_trips_from_python(rig):
    _, motors, _ = rig
    motors.set_commands(np.zeros((6, 5)), 0.0)
    assert motors.cycle(0.01)["stop"] == "none"
    report = motors.cycle(0.2)  # 200 ms without a fresh command
    assert report["watchdog"] and report["stop"] == "damping"
    assert motors.cycle(1.0)["stop"] == "zero_torque"


def test_runtime_closed_loop_and_stale_plan_stop(rig):
    config, motors, sim = rig
    sim.set_positions(load_robot().psi_to_q([0.0, 0.0, 0.45, 0.4]))  # gripping the handle
    runtime, base = make_runtime(config, motors)
    runtime.start()
    t_end = time.monotonic() + 1.0
    while time.monotonic() < t_end:
        runtime.set_plan([0.0, 0.0, 0.45], 0.4, 0.2, 0.1)
        time.sleep(0.02)
    moving = base.last_command.copy()
    time.sleep(0.6)  # no plan for 0.6 s > plan_timeout_s 0.3: safe stop
    stats = runtime.stats
    runtime.stop()
    assert np.allclose(moving, [0.2, 0.1])
    assert stats["stopped_for_stale_plan"] and stats["stale_plan_stops"] >= 1
    assert np.allclose(base.last_command, [0.0, 0.0])
    assert stats["control_ticks"] > 1000 and stats["can_cycles"] > 200
    assert stats["control_ticks"] / stats["can_cycles"] == pytest.approx(6.0, rel=0.2)
    assert not stats["stopped_for_fault"] and motors.lifecycle == "active"
    for key in ("control_misses", "can_misses", "max_lateness_us", "missed_replies"):
        assert key in stats


def _may_use_sched_fifo() -> bool:
    """Whether a process of this user may run a thread under SCHED_FIFO (asked of a child)."""
    probe = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))"
    return subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0


@pytest.mark.parametrize("priority", [0, 50])
def test_the_runtime_threads_run_real_time_where_configured_and_allowed(rig, priority):
    config, motors, sim = rig
    sim.set_positions(load_robot().psi_to_q([0.0, 0.0, 0.45, 0.4]))
    config.runtime["thread_priority"] = priority
    runtime, _ = make_runtime(config, motors)
    runtime.set_plan([0.0, 0.0, 0.45], 0.4, 0.0, 0.0)
    runtime.run_for(0.2)
    stats = runtime.stats
    assert stats["realtime"] == (priority > 0 and _may_use_sched_fifo())
    assert stats["control_ticks"] > 100 and not stats["stopped_for_fault"]


def test_serving_in_cycle_is_refused_for_motors_on_another_bus_or_once_active(rig):
    config, motors, sim = rig
    _, other = open_bus(config, simulate=True)
    with pytest.raises(ValueError, match=r"^the simulated motors are not on this group's bus$"):
        motors.serve_in_cycle(other)
    with pytest.raises(ValueError, match=r"^serve_in_cycle must come before the motors are activated$"):
        motors.serve_in_cycle(sim)


EXIT = b"\xff" * 7 + b"\xfd"


def _rig(reply_timeout_us=20_000, **group):
    config = load_config(EXAMPLE)
    config.group.update(reply_timeout_us=reply_timeout_us, **group)
    bus, sim = open_bus(config, simulate=True)
    motors = ArmMotors(bus, config)
    motors.configure()
    return config, motors, sim


def test_late_replies_latch_and_the_motors_are_sent_out_of_motor_mode():
    # A reply at 1.5x the timeout, every cycle: a missed reply each time, never a stale state.
    _, motors, sim = _rig(reply_timeout_us=40_000)  # 20 ms of margin either side for a loaded machine
    motors.activate(0.0)
    sim.inject(2, "late_reply", late_us=60_000)
    with pytest.raises(MotorFaultError) as err:
        for k in range(10):
            motors.set_commands(np.zeros((6, 5)), 0.002 * k)
            report = motors.cycle(0.002 * k)
            assert report["missed"] == 1 and report["received"] == 5
    assert (err.value.motor, err.value.code) == ("left_wrist", 0x81)
    assert k == 2  # the third consecutive miss (max_missed_replies = 3)
    assert motors.states[2]["late"] >= 1
    time.sleep(0.05)
    assert [frame for _, frame in sim.last_frames()] == [EXIT] * 6
    assert sim.enabled() == [False] * 6


def test_activation_retries_the_mode_change():
    _, motors, sim = _rig(activation_attempts=3)
    sim.drop_replies(2)
    motors.activate(0.0)  # answered at the third attempt
    assert motors.lifecycle == "active" and sim.enabled() == [True] * 6
    _, motors, sim = _rig(activation_attempts=2)
    sim.drop_replies(2)
    with pytest.raises(MotorFaultError) as err:
        motors.activate(0.0)
    assert str(err.value) == ("not every motor answered exit-motor-mode (the joints read before motor mode) in 2 "
                              "attempts: 'left_shoulder', 'left_elbow', 'left_wrist', 'right_shoulder', 'right_elbow', "
                              "'right_wrist'")
    time.sleep(0.05)
    assert [frame for _, frame in sim.last_frames()] == [EXIT] * 6  # sent out of motor mode again


def test_commands_at_the_range_tops_keep_the_motors_in_motor_mode():
    config = load_config(EXAMPLE)
    for m in config.motors:  # the limits raised to the firmware ranges
        r = m["range"]
        m.update(torque_limit=r["t_max"], velocity_limit=r["v_max"], p_min=r["p_min"], p_max=r["p_max"])
    config.group["reply_timeout_us"] = 200_000
    bus, sim = open_bus(config, simulate=True)
    motors = ArmMotors(bus, config)
    motors.configure()
    motors.activate(0.0)
    tops = [[m["range"][k] for k in ("p_max", "v_max", "kp_max", "kd_max", "t_max")] for m in config.motors]
    motors.set_commands(np.array(tops), 0.0)
    motors.cycle(0.0)
    assert motors.lifecycle == "active" and sim.enabled() == [True] * 6
    assert all(frame[:7] != b"\xff" * 7 for _, frame in sim.last_frames())


def test_group_configuration_types_are_checked_at_the_boundary():
    config = load_config(EXAMPLE)
    bus, _ = open_bus(config, simulate=True)
    cases = [
        ({"reply_timeout_us": 1.5}, "motor group: reply_timeout_us must be an integer, got 1.5"),
        ({"max_missed_replies": True}, "motor group: max_missed_replies must be an integer, got True"),
        ({"watchdog_timeout_s": "0.05"}, "motor group: watchdog_timeout_s must be a number, got '0.05'"),
        ({"watchdog_timeout_s": 1e300}, "watchdog_timeout_s must be in (0, 10] s"),
        ({"motors": "six"}, "motor group: 'motors' must be a list"),
    ]
    for edit, message in cases:
        with pytest.raises(ValueError) as err:
            _core.MotorGroup(bus, {**config.group_config(), **edit})
        assert str(err.value) == message
    no_range = [dict(m) for m in config.motors]
    del no_range[0]["range"]
    with pytest.raises(ValueError) as err:
        _core.MotorGroup(bus, {"motors": no_range})
    assert str(err.value) == "motor 'left_shoulder': 'range' is missing (the firmware's value ranges)"
    with pytest.raises(ValueError) as err:
        _core.Runtime(load_robot(), ArmMotors(bus, config).group, _core.SimulatedBase(), "gob", {"can_hz": [500]})
    assert str(err.value) == "runtime: can_hz must be a number, got [500]"


def _robot_run(*args):
    script = Path(__file__).resolve().parents[1] / "examples" / "robot_run.py"
    return subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=120)


def test_robot_script_refuses_a_bad_configuration_in_one_line(tmp_path):
    bad = tmp_path / "robot.toml"
    bad.write_text(EXAMPLE.read_text().replace("watchdog_timeout_s = 0.05", "watchdog_timeout = 0.05"))
    res = _robot_run("--config", str(bad), "--simulate")
    assert res.returncode == 2
    assert res.stderr == f"robot_run: error: {bad}: [safety]: unknown key 'watchdog_timeout'\n"



def test_robot_script_runs_clean_on_simulated_motors():
    # The shipped configuration as it is (1.5 ms reply timeout, 3 missed replies latch), for
    # 30 s: the simulated motors are the MuJoCo arms gripping the cart's handle. (On free motor
    # inertias the grasp width drifted until a joint overspeeded, 13-26 s into every run.)
    res = _robot_run("--config", str(EXAMPLE), "--simulate", "--seconds", "30")
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""
    lines = res.stdout.strip().splitlines()
    stats = ast.literal_eval(lines[-1])  # the runtime's stats, printed
    assert not stats["stopped_for_fault"] and stats["missed_replies"] == 0 and stats["can_cycles"] > 7500, stats
    moved, grasp = (float(w) for w in re.fullmatch(
        r"simulated: the cart moved (\S+) m, grasp width (\S+) m", lines[-2]).groups())
    assert moved == pytest.approx(0.05 * 30, rel=0.1)  # the script's creep, 0.05 m/s
    assert grasp == pytest.approx(0.4, abs=0.01)  # the plan's grasp width, held


def test_robot_script_reports_a_fault_latched_while_it_ran():
    # A fault the bus thread latched must be said and fail the script, never end in exit 0
    # with the group in error.
    res = _robot_run("--config", str(EXAMPLE), "--simulate", "--seconds", "2", "--simulate-fault", "0.5")
    assert res.returncode == 1, res.stderr
    assert res.stderr == "robot_run: motor fault on left_elbow (code 5): motor 'left_elbow' fault code 5\n"
    stats = ast.literal_eval(res.stdout.strip().splitlines()[-1])
    assert stats["stopped_for_fault"] and stats["fault_motor"] == "left_elbow", stats


def _started_runtime(rig):
    config, motors, sim = rig
    sim.set_positions(load_robot().psi_to_q([0.0, 0.0, 0.45, 0.4]))  # gripping the handle
    runtime, base = make_runtime(config, motors)
    runtime.start()
    return runtime, base


def _drive(runtime, base, ticks):
    """The planner asking the base to drive every 10 ms; the base poses seen meanwhile."""
    poses = []
    for _ in range(ticks):
        runtime.set_plan([0.0, 0.0, 0.45], 0.4, 0.2, 0.1)
        time.sleep(0.01)
        poses.append(base.pose.copy())
    return np.array(poses)


def test_a_latched_fault_stops_the_base_at_once_and_for_good(rig):
    _, motors, sim = rig
    runtime, base = _started_runtime(rig)
    _drive(runtime, base, 20)
    assert np.allclose(base.last_command, [0.2, 0.1])
    sim.inject(4, "error_code", error_code=7)
    poses = _drive(runtime, base, 30)
    stats = runtime.stats
    runtime.stop()
    assert stats["stopped_for_fault"]
    assert (stats["fault_motor"], stats["fault_code"]) == ("right_elbow", 7)
    assert stats["fault"] == "motor 'right_elbow' fault code 7"
    assert np.allclose(base.last_command, [0.0, 0.0])
    # held at zero from then on: the last 20 poses (200 ms) do not move
    assert np.abs(np.diff(poses[10:], axis=0)).max() == 0.0
    with pytest.raises(MotorFaultError):
        motors.raise_on_fault()


def test_estop_stops_the_base(rig):
    runtime, base = _started_runtime(rig)
    _drive(runtime, base, 10)
    runtime.estop()
    _drive(runtime, base, 10)
    stats = runtime.stats
    runtime.stop()
    assert stats["stopped_for_fault"] and stats["fault"] == "e-stop"
    assert np.allclose(base.last_command, [0.0, 0.0])


class _Inputs:
    """The robot's base pose and scan, each as old as `age` says."""

    def __init__(self):
        self.age = 0.0

    def base_pose(self):
        return np.zeros(3), self.age

    def scan(self):
        return np.zeros((0, 2)), self.age

    def truth(self):
        return None


def _robot_on_simulated_motors():
    """A RuntimeRobot on the example's simulated motors with _Inputs (0.5 s age limit, 0.2 s
    grace): (robot, inputs, the motors' simulation)."""
    from cartpush.runtime_robot import RuntimeRobot

    config = load_config(EXAMPLE)
    bus, sim = open_bus(config, simulate=True)
    sim.set_positions(load_robot().psi_to_q([0.0, 0.0, 0.45, 0.4]))
    inputs = _Inputs()
    return RuntimeRobot("robot", config, bus, inputs, max_input_age_s=0.5, stale_grace_s=0.2, simulated=sim), inputs, sim


def test_a_stale_input_stops_the_base_and_fails_the_run_naming_it():
    robot, inputs, sim = _robot_on_simulated_motors()
    try:
        robot.observe()
        robot._send(0.2, 0.1)
        time.sleep(0.05)
        assert np.allclose(robot.base_driver.last_command, [0.2, 0.1])
        inputs.age = 0.8  # the pose stops coming: the robot stops at once, waits 0.2 s, fails
        robot.observe()
        assert robot.failure == "stale input: base pose 0.80 s old (more than 0.5 s); nothing fresh for 0.2 s"
        time.sleep(0.05)
        assert np.allclose(robot.base_driver.last_command, [0.0, 0.0]) and robot.input_dropouts == 1
    finally:
        robot.close()


def test_a_fault_latched_while_the_inputs_went_stale_is_named_as_the_cause():
    """A simulation killed mid-plan: its motors stop replying and its pose stops coming. When
    the robot next looks (a planning tick later than the input's age limit), the latched
    motor fault is the failure, not the stale pose it led to."""
    robot, inputs, sim = _robot_on_simulated_motors()
    try:
        robot.observe()
        sim.inject(4, "error_code", error_code=7)
        inputs.age = 0.8
        time.sleep(0.05)  # a few bus cycles: the fault latches
        robot.observe()
        assert robot.failure == "motor fault on right_elbow (code 7): motor 'right_elbow' fault code 7"
        assert np.allclose(robot.base_driver.last_command, [0.0, 0.0]) and robot.input_dropouts == 0
    finally:
        robot.close()
