"""The motor driver from Python: codec, typed faults, configuration files, the runtime."""

import time

import numpy as np
import pytest

from cartpush import _core
from cartpush.hardware import ArmMotors, ConfigError, MotorFaultError, load_config, make_runtime, open_bus
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robot.toml"


def test_codec_from_python():
    data, saturated = _core.encode_command(1, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert data == bytes([0x80, 0x00, 0x80, 0x00, 0x00, 0x00, 0x08, 0x00]) and saturated == 0
    data, saturated = _core.encode_command(1, 20.0, 0.0, 0.0, 0.0, 30.0)
    assert saturated == 1 | 16  # p and tau saturated, reported
    with pytest.raises(ValueError, match="^MIT command values must be finite$"):
        _core.encode_command(1, float("nan"), 0.0, 0.0, 0.0, 0.0)
    assert _core.encode_special(2, "enter") == b"\xff" * 7 + b"\xfc"
    reply = _core.decode_reply(bytes([3, 0x80, 0x00, 0x80, 0x08, 0x00, 40, 0]))
    assert reply["id"] == 3 and reply["extended"] and reply["temperature_c"] == 40
    assert abs(reply["p"]) < 1e-3 and abs(reply["tau"]) < 0.01


def test_example_configuration_loads():
    config = load_config(EXAMPLE)
    assert config.interface == "can0" and config.bitrate == 1_000_000
    assert [m["name"] for m in config.motors][:3] == ["left_shoulder", "left_elbow", "left_wrist"]
    assert config.runtime == {"control_hz": 3000.0, "can_hz": 500.0, "plan_timeout_s": 0.3}


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('bitrate = 1000000', 'bitrate = 999'), "[can] bitrate must be one of 125000, 250000, 500000, 1000000, got 999"),
        (('name = "left_wrist"', 'name = "left_hand"'), "[[motors]] must name each arm joint once: left_shoulder, left_elbow, left_wrist, right_shoulder, right_elbow, right_wrist"),
        (('id = 6', 'id = 5'), "motor 'right_wrist': id 5 is used twice"),
        (('torque_limit = 9.0\nvelocity_limit = 8.0\n\n[[motors]]\nname = "right_shoulder"', 'torque_limit = 12.0\nvelocity_limit = 8.0\n\n[[motors]]\nname = "right_shoulder"'), "motor 'left_wrist': torque_limit must be positive and within the motor's torque range"),
        (('model = "AK60-6"', 'model = "AK10"'), "motor 'left_wrist': model must be one of AK80-9, AK60-6, got 'AK10'"),
        (('watchdog_timeout_s = 0.05', 'watchdog_timeout_s = -1'), "[safety]: watchdog_timeout_s must be a positive number, got -1"),
        (('can_hz = 500.0', 'can_hz = 700.0'), "control_hz must be a whole multiple of can_hz"),
    ],
)
def test_bad_configuration_is_refused_with_one_line(tmp_path, edit, message):
    text = EXAMPLE.read_text()
    assert edit[0] in text
    bad = tmp_path / "robot.toml"
    bad.write_text(text.replace(edit[0], edit[1], 1))
    if "whole multiple" in message:  # rates are checked when the runtime is made
        config = load_config(bad)
        bus, sim = open_bus(config, simulate=True)
        motors = ArmMotors(bus, config)
        with pytest.raises(ValueError) as err:
            make_runtime(config, motors)
        assert str(err.value) == message
        return
    with pytest.raises(ConfigError) as err:
        load_config(bad)
    assert str(err.value) in (f"{bad}: {message}", f"{bad}: motor {message.split('motor ', 1)[-1]}")
    assert "\n" not in str(err.value)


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
    config = load_config(EXAMPLE)
    config.group["reply_timeout_us"] = 200_000  # logic, not timing: a loaded CI box stalls
    bus, sim = open_bus(config, simulate=True)
    motors = ArmMotors(bus, config)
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
    for key in ("control_misses", "can_misses", "max_lateness_us", "missed_replies"):
        assert key in stats
