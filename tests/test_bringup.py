"""Bringing up a robot's motors: each motor's direction, reduction and offset, calibration,
the start-up limit check, the temperature byte and the over-temperature fault."""

import os
import re
import socket
import struct
import threading
from pathlib import Path

import numpy as np
import pytest

from cartpush import _core
from cartpush.hardware import JOINTS, ArmMotors, ConfigError, MotorFaultError, load_config, make_runtime, open_bus

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robot.toml"
RANGES = ("p_min", "p_max", "v_min", "v_max", "kp_min", "kp_max", "kd_min", "kd_max", "t_min", "t_max")
AK80 = dict(p_min=-12.5, p_max=12.5, v_min=-50.0, v_max=50.0, kp_min=0.0, kp_max=500.0, kd_min=0.0, kd_max=5.0,
            t_min=-18.0, t_max=18.0)
CODE = 25.0 / 65535  # one position code of the AK80's 16-bit range


def robot_toml(motors: list[dict], interface: str = "can0", safety: str = "", calibration: str = "",
               temperature_offset: int = 0) -> str:
    """A robot configuration: `motors` per joint (JOINTS order) with its model's ranges under
    "range" and any per-motor keys (direction, gear_ratio, offset, ...). The reply timeout is
    the ros-sim's (200 ms): motors served on a thread of their own share the CPUs with the
    tests running beside them."""
    out = [f'[can]\ninterface = "{interface}"\nbitrate = 1000000\n',
           "[rates]\ncontrol_hz = 3000.0\ncan_hz = 500.0\nplan_timeout_s = 10.0\n",
           f"[safety]\nreply_timeout_us = 200000\n{safety}\n", calibration]
    for j, m in enumerate(motors):
        r = m.get("range", AK80)
        out.append(f'[models.m{j}]\nfirmware = "test"\ntemperature_offset = {temperature_offset}\n'
                   + "".join(f"{k} = {float(r[k])!r}\n" for k in RANGES))
    for j, (name, m) in enumerate(zip(JOINTS, motors)):
        keys = {"torque_limit": 9.0, "velocity_limit": 8.0, **{k: v for k, v in m.items() if k != "range"}}
        out.append(f'[[motors]]\nname = "{name}"\nid = {j + 1}\nmodel = "m{j}"\n'
                   + "".join(f"{k} = {v!r}\n" for k, v in keys.items()))
    return "\n".join(out)


# A little off symmetric: in a symmetric range zero falls between two codes, which a motor
# mounted mirrored rounds the other way (a joint at rest reads +-1 code of velocity).
OFF_SYMMETRIC = {**AK80, "p_max": 12.6, "v_max": 50.5, "t_max": 18.3}


def seen_through(mounting: dict, r: dict = OFF_SYMMETRIC) -> dict:
    """The firmware ranges of a motor mounted so, whose codes are those of a straight motor
    with ranges `r` (mirrored where the direction is -1)."""
    s, g, off = mounting["direction"] * mounting["gear_ratio"], mounting["gear_ratio"], mounting["offset"]
    p = sorted((off + s * r["p_min"], off + s * r["p_max"]))
    v = sorted((s * r["v_min"], s * r["v_max"]))
    t = sorted((r["t_min"] / s, r["t_max"] / s))
    return dict(p_min=p[0], p_max=p[1], v_min=v[0], v_max=v[1], kp_min=0.0, kp_max=r["kp_max"] / g**2, kd_min=0.0,
                kd_max=r["kd_max"] / g**2, t_min=t[0], t_max=t[1])


MOUNTINGS = [dict(direction=-1, gear_ratio=2.0, offset=0.7), dict(direction=1, gear_ratio=2.0, offset=-1.3),
             dict(direction=-1, gear_ratio=1.0, offset=2.1), dict(direction=1, gear_ratio=1.0, offset=0.0),
             dict(direction=-1, gear_ratio=2.0, offset=-0.4), dict(direction=1, gear_ratio=2.0, offset=3.0)]


def _straight_and_mounted(folder: Path) -> tuple[Path, Path]:
    """Two configurations: motors mounted straight, and motors mounted as MOUNTINGS whose
    ranges and limits are the straight ones' seen through their mounting."""
    straight, mounted = folder / "straight.toml", folder / "mounted.toml"
    straight.write_text(robot_toml([{"range": OFF_SYMMETRIC} for _ in JOINTS]))
    mounted.write_text(robot_toml([{"range": seen_through(m), **m, "torque_limit": 9.0 / m["gear_ratio"],
                                    "velocity_limit": 8.0 * m["gear_ratio"]} for m in MOUNTINGS]))
    return straight, mounted


def _lockstep_trajectory(path: Path, q0) -> np.ndarray:
    config = load_config(path)
    bus, sim = open_bus(config, simulate=True)
    motors = ArmMotors(bus, config, simulated=sim)
    sim.set_positions(q0)
    motors.configure()
    motors.activate(0.0)
    runtime, base = make_runtime(config, motors)
    runtime.set_plan([0.15, 0.05, 0.47], 0.4, 0.2, 0.1)
    traj = []
    for _ in range(40):  # 2 s, read every 50 ms
        runtime.run_lockstep(0.05)
        traj.append(runtime.joint_state[0])
    assert runtime.stats["missed_replies"] == 0 and not runtime.stats["stopped_for_fault"]
    return np.array(traj)


def test_mirrored_geared_and_offset_motors_give_the_straight_motors_joint_trajectories(tmp_path):
    """The runtime's closed loop (GOB at 3 kHz, the bus at 500 Hz, in lockstep) over motors
    mounted mirrored, behind 2:1 stages and off their zeros, against motors mounted straight.
    Each mounted motor's firmware ranges are the straight one's seen through its mounting, so
    that every frame carries the same codes: the two runs differ by rounding only."""
    from cartpush.robot import load_robot

    straight, mounted = _straight_and_mounted(tmp_path)
    q0 = load_robot().psi_to_q([0.0, 0.0, 0.45, 0.4])  # gripping the handle
    a, b = _lockstep_trajectory(straight, q0), _lockstep_trajectory(mounted, q0)
    assert np.abs(a - q0).max() > 0.05  # the joints moved
    assert np.abs(a - b).max() < 1e-9


def _serve_motors(path: str, config, true_offsets, joints):
    """Simulated motors on a Unix socket at `path` (as cartpush ros-sim has them), mounted
    with `true_offsets`, their joints at `joints`; returns (thread, holder of the motors): they
    answer while the holder is kept."""
    server = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    server.bind(path)
    server.listen(1)
    held = {}

    def serve():
        conn, _ = server.accept()
        # at their positions from the first frame: the host may have sent before they were built
        held["motors"] = _core.SimulatedMotors(config.group_config(), fd=os.dup(conn.fileno()), offsets=true_offsets,
                                               positions=joints)
        held["ready"].set()
        conn.close()
        server.close()

    held["ready"] = threading.Event()
    t = threading.Thread(target=serve, daemon=True)
    t.start()
    return t, held


def test_simulated_motors_power_up_at_the_positions_given(tmp_path):
    config = load_config(EXAMPLE)
    q = np.array([0.3, -1.1, 0.8, 2.0, -0.2, -2.4])
    np.testing.assert_allclose(_core.SimulatedMotors(config.group_config(), positions=q).positions(), q)
    for name in ("positions", "offsets"):
        with pytest.raises(ValueError) as err:
            _core.SimulatedMotors(config.group_config(), **{name: q[:5]})
        assert str(err.value) == f"{name} must have shape (6,), got (5,)"
    with pytest.raises(ValueError) as err:
        _core.SimulatedMotors(config.group_config(), positions=[0.0, np.nan, 0.0, 0.0, 0.0, 0.0])
    assert str(err.value) == "positions must be finite, got nan at index 1"


def test_calibration_writes_the_true_offsets_and_they_hold_without_set_zero(tmp_path, cli):
    sock = str(tmp_path / "motors.sock")
    robot = tmp_path / "robot.toml"
    robot.write_text(robot_toml([{} for _ in JOINTS], interface=f"unix:{sock}"))
    config = load_config(robot)
    true = -12.5 + (32768 + np.array([1000, -2000, 15000, -800, 3, 7000])) * CODE  # on the code grid: read exactly
    _, held = _serve_motors(sock, config, true, np.zeros(6))  # held in the reference pose (and served while held)
    out = tmp_path / "calibrated.toml"
    r = cli("calibrate", "--robot", robot, "--out", out)
    assert r.returncode == 0, r.stderr
    written = load_config(out)
    assert np.abs(np.array([m["offset"] for m in written.motors]) - true).max() < 1e-9
    text = out.read_text()  # the old file with an offset line in each [[motors]] table, nothing else
    assert len(re.findall(r"^offset = ", text, re.M)) == 6
    assert re.sub(r"^offset = .*\n", "", text, flags=re.M) == robot.read_text()
    # A power cycle: new motors, the same mounting, the joints anywhere within their limits.
    # The new configuration reads them as they are, with no set-zero ever sent.
    config = load_config(out)
    q = np.array([0.3, -1.1, 0.8, 2.0, -0.2, -2.4])
    motors = _core.SimulatedMotors(config.group_config(), offsets=true)
    motors.set_positions(q)
    group = ArmMotors(motors.bus, config, simulated=motors)
    group.configure()
    group.activate(0.0)
    assert np.abs(np.array([s["p"] for s in group.states]) - q).max() <= CODE / 2 + 1e-12
    assert all(frame[-1] != 0xFE for _, frame in motors.last_frames())  # set-zero: FF .. FE


def test_calibration_at_a_reference_pose_of_mirrored_and_geared_motors(tmp_path, cli):
    sock = str(tmp_path / "motors.sock")
    robot = tmp_path / "robot.toml"
    pose = [0.5, -1.0, 0.0, 1.5, 0.25, -0.75]
    calibration = "[calibration]\nreference_pose = { " + ", ".join(f"{j} = {v}" for j, v in zip(JOINTS, pose)) + " }\n"
    mounts = [{k: v for k, v in m.items() if k != "offset"} for m in MOUNTINGS]
    robot.write_text(robot_toml([{**m, "range": {**AK80, "p_min": -12.5, "p_max": 12.5}} for m in mounts],
                                interface=f"unix:{sock}", calibration=calibration))
    config = load_config(robot)
    assert config.reference_pose == tuple(pose)
    true = np.array([0.3, -1.0, 2.0, -0.5, 1.25, -4.0])
    _, held = _serve_motors(sock, config, true, np.array(pose))  # served while held
    out = tmp_path / "calibrated.toml"
    r = cli("calibrate", "--robot", robot, "--out", out)
    assert r.returncode == 0, r.stderr
    got = np.array([m["offset"] for m in load_config(out).motors])
    assert np.abs(got - true).max() <= CODE / 2 + 1e-12  # one reading's rounding


def test_calibration_never_writes_over_a_file(tmp_path, cli):
    robot = tmp_path / "robot.toml"
    robot.write_text(EXAMPLE.read_text())
    before = robot.read_text()
    r = cli("calibrate", "--robot", robot, "--out", robot)
    assert (r.returncode, r.stderr) == (2, f"cartpush calibrate: error: {robot} exists: calibration writes a new "
                                           "configuration, never over a file\n")
    assert robot.read_text() == before


def test_calibration_of_motors_that_do_not_answer_names_them_and_writes_nothing(tmp_path, cli):
    sock = str(tmp_path / "motors.sock")
    robot = tmp_path / "robot.toml"
    robot.write_text(robot_toml([{} for _ in JOINTS], interface=f"unix:{sock}"))
    server = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    server.bind(sock)
    server.listen(1)  # accepted by the kernel, never answered
    out = tmp_path / "calibrated.toml"
    r = cli("calibrate", "--robot", robot, "--out", out, "--samples", "2")
    server.close()
    assert r.returncode == 2
    assert r.stderr == ("cartpush calibrate: error: cannot read the motors: no reply to exit-motor-mode in 3 attempts: "
                        "'left_shoulder', 'left_elbow', 'left_wrist', 'right_shoulder', 'right_elbow', "
                        "'right_wrist'\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["motors.sock", "robot.toml"]  # nothing written


def test_a_joint_outside_its_limits_at_start_up_is_refused_by_name():
    config = load_config(EXAMPLE)
    motors = _core.SimulatedMotors(config.group_config(), offsets=[0.0, 3.0, 0.0, 0.0, 0.0, 0.0])
    arm = ArmMotors(motors.bus, config, simulated=motors)  # the elbow's motor is 3 rad off its zero
    arm.configure()
    with pytest.raises(MotorFaultError) as err:
        arm.activate(0.0)
    assert (err.value.motor, err.value.code) == ("left_elbow", 0x84)
    assert str(err.value) == ("joint 'left_elbow' reads 3.000 rad, outside its limits [-2.600, 2.600]: a wrong offset "
                              "or direction, or a motor on the wrong id; not entering motor mode")
    assert motors.enabled() == [False] * 6  # none was ever put in motor mode


@pytest.mark.parametrize(("key", "value", "message"), [
    ("direction", "2", "direction must be 1 or -1, got 2"),
    ("direction", "-1.0", "direction must be 1 or -1, got -1.0"),
    ("gear_ratio", "0", "gear_ratio must be a number in (0, 1000] (motor turns per joint turn), got 0"),
    ("gear_ratio", "-2.0", "gear_ratio must be a number in (0, 1000] (motor turns per joint turn), got -2.0"),
    ("offset", "nan", "offset must be a number (rad: the motor's reading at the joint's zero), got nan"),
    ("gear", "2.0", "unknown key 'gear'"),
])
def test_a_bad_mounting_is_refused_in_one_line_naming_the_key(tmp_path, cli, key, value, message):
    robot = tmp_path / "robot.toml"
    robot.write_text(EXAMPLE.read_text().replace('name = "left_elbow"\n', f'name = "left_elbow"\n{key} = {value}\n'))
    with pytest.raises(ConfigError) as err:
        load_config(robot)
    assert str(err.value) == f"{robot}: motor 'left_elbow': {message}"
    r = cli("calibrate", "--robot", robot, "--out", tmp_path / "new.toml")
    assert (r.returncode, r.stderr) == (2, f"cartpush calibrate: error: {robot}: motor 'left_elbow': {message}\n")
    assert not (tmp_path / "new.toml").exists()


def test_an_offset_that_puts_the_joint_range_outside_the_motors_is_refused(tmp_path):
    robot = tmp_path / "robot.toml"
    robot.write_text(EXAMPLE.read_text().replace('name = "left_elbow"\n', 'name = "left_elbow"\noffset = 11.0\n'))
    with pytest.raises(ConfigError) as err:
        load_config(robot)
    assert str(err.value) == (f"{robot}: motor 'left_elbow': the joint limits [-2.600, 2.600] rad are motor positions "
                              "[8.400, 13.600], outside the motor's position range")


def _can_frame(can_id: int, data: bytes) -> bytes:
    return struct.pack("<IB3x8s", can_id, len(data), data.ljust(8, b"\0"))


def _code(x: float, lo: float, hi: float, bits: int) -> int:
    return int(round((min(max(x, lo), hi) - lo) / (hi - lo) * ((1 << bits) - 1)))


def _reply(motor_id: int, p: float, v: float, tau: float, temperature_byte: int, r=AK80) -> bytes:
    """An 8-byte MIT reply (CubeMars AK, MIT mode) encoded here, independently of the C++ codec."""
    pc, vc, tc = _code(p, r["p_min"], r["p_max"], 16), _code(v, r["v_min"], r["v_max"], 12), \
        _code(tau, r["t_min"], r["t_max"], 12)
    return bytes([motor_id, pc >> 8, pc & 0xFF, vc >> 4, ((vc & 0xF) << 4) | (tc >> 8), tc & 0xFF,
                  temperature_byte, 0])


def test_the_temperature_byte_is_scaled_per_motor_model_and_an_over_temperature_latches(tmp_path):
    """Motors whose firmware sends the temperature as raw + 40 (temperature_offset = -40),
    played by this test over a socketpair with replies it encodes itself."""
    robot = tmp_path / "robot.toml"
    robot.write_text(robot_toml([{} for _ in JOINTS], safety="max_temperature_c = 80.0", temperature_offset=-40))
    config = load_config(robot)
    host, motor_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    temperature_bytes = [75, 75, 110, 75, 75, 75]  # 35 and 70 deg C
    stop = threading.Event()

    def motors():
        while not stop.is_set():
            try:
                frame = motor_end.recv(16)
            except OSError:
                return
            if len(frame) < 16:
                return
            can_id = struct.unpack_from("<I", frame)[0]
            try:
                motor_end.send(_can_frame(0, _reply(can_id, 0.25 * can_id, 0.0, 0.0, temperature_bytes[can_id - 1])))
            except OSError:  # the test has closed its end
                return

    t = threading.Thread(target=motors, daemon=True)
    t.start()
    arm = ArmMotors(_core.CanBus.from_fd(os.dup(host.fileno())), config)
    host.close()
    arm.configure()
    arm.activate(0.0)
    arm.set_commands(np.zeros((6, 5)), 0.0)
    arm.cycle(0.0)
    assert [s["temperature_c"] for s in arm.states] == [35, 35, 70, 35, 35, 35]
    assert np.abs(np.array([s["p"] for s in arm.states]) - 0.25 * np.arange(1, 7)).max() <= CODE / 2 + 1e-12
    temperature_bytes[2] = 121  # 81 deg C
    arm.set_commands(np.zeros((6, 5)), 0.002)
    with pytest.raises(MotorFaultError) as err:
        arm.cycle(0.002)
    stop.set()
    motor_end.close()
    assert (err.value.motor, err.value.code) == ("left_wrist", 0x83)
    assert str(err.value) == "motor 'left_wrist' fault code 131"


def test_an_over_temperature_stops_the_base_and_the_arms_like_the_other_faults():
    from cartpush.robot import load_robot

    config = load_config(EXAMPLE)
    bus, sim = open_bus(config, simulate=True)
    motors = ArmMotors(bus, config, simulated=sim)
    sim.set_positions(load_robot().psi_to_q([0.0, 0.0, 0.45, 0.4]))
    motors.configure()
    motors.activate(0.0)
    runtime, base = make_runtime(config, motors)
    runtime.set_plan([0.0, 0.0, 0.45], 0.4, 0.2, 0.1)
    runtime.run_lockstep(0.1)
    assert np.allclose(base.last_command, [0.2, 0.1]) and sim.enabled() == [True] * 6
    sim.set_temperature(4, 95.0)  # the default limit: 80 deg C
    runtime.run_lockstep(0.1)
    stats = runtime.stats
    assert stats["stopped_for_fault"] and (stats["fault_motor"], stats["fault_code"]) == ("right_elbow", 0x83)
    assert stats["fault_cycle"] == stats["base_stop_cycle"] == 50
    assert np.allclose(base.last_command, [0.0, 0.0])
    assert sim.enabled() == [False] * 6


def test_motors_driven_by_a_physics_simulation_apply_the_same_joint_torques_through_any_mounting(tmp_path):
    """External motors (the MuJoCo and ROS simulations' own): the torque each applies at the
    joint, and its impedance law seen at the joint, do not depend on how it is mounted."""
    straight, mounted = _straight_and_mounted(tmp_path)
    q, dq = np.array([0.31, -0.52, 0.13, 1.07, -0.88, 0.45]), np.array([0.2, -0.1, 0.05, 0.3, -0.25, 0.1])
    joint_commands = np.column_stack([q + 0.1, np.full(6, 0.05), np.full(6, 20.0), np.full(6, 0.5),
                                      np.linspace(-1.0, 1.0, 6)])  # p, v, kp, kd, tau at the joints
    out = {}
    for name, path in (("straight", straight), ("mounted", mounted)):
        config = load_config(path)
        motors = _core.SimulatedMotors(config.group_config(), external=True)
        motors.exchange(q, dq)
        group = ArmMotors(motors.bus, config, simulated=motors)
        group.configure()
        group.activate(0.0)
        group.set_commands(joint_commands, 0.0)
        group.cycle(0.0)
        out[name] = motors.exchange(q, dq), motors.impedance()
    (tau_a, law_a), (tau_b, law_b) = out["straight"], out["mounted"]
    assert np.abs(tau_a).min() > 0.1  # the law acts
    assert np.abs(tau_a - tau_b).max() < 1e-9
    assert np.abs(law_a - law_b).max() < 1e-9
