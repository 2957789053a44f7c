"""The robot side: the six MIT-protocol arm motors on SocketCAN, their safety, and the
on-robot runtime, configured from one TOML file.

On the robot: ``open_bus(config)`` opens the interface named in the file (needs AF_CAN);
elsewhere ``open_bus(config, simulate=True)`` puts simulated motors on a socketpair.
"""

from __future__ import annotations

import math
import os
import socket
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cartpush import _core
from cartpush.documents import read_document
from cartpush.robot import load_robot

#: The arm joints in motor order (the order of q).
JOINTS = ("left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist")
#: The MIT-protocol values a motor model's table must give (its firmware's ranges).
RANGE_KEYS = ("p_min", "p_max", "v_min", "v_max", "kp_min", "kp_max", "kd_min", "kd_max", "t_min", "t_max")
BITRATES = (125_000, 250_000, 500_000, 1_000_000)

# Every table and key a robot configuration may hold: anything else is a typo, refused.
_TABLES = {
    "can": {"interface", "bitrate", "master_id"},
    "rates": {"control_hz", "can_hz", "plan_timeout_s", "thread_priority"},
    "safety": {"watchdog_timeout_s", "damping_kd", "damping_duration_s", "reply_timeout_us", "max_missed_replies",
               "activation_attempts", "max_temperature_c"},
    "controller": {"name", "params"},
    "calibration": {"reference_pose"},
}
_MOTOR_KEYS = {"name", "id", "model", "torque_limit", "velocity_limit", "direction", "gear_ratio", "offset"}
#: Bounds of the mounting and temperature keys (the C++ motor group's own: motor_group.hpp).
MAX_GEAR_RATIO = 1000.0
MAX_TEMPERATURE_OFFSET = 100
_INTEGER_KEYS = {"reply_timeout_us", "max_missed_replies", "activation_attempts", "thread_priority"}


class ConfigError(ValueError):
    """A robot configuration file that cannot be used; one line naming the problem."""


class MotorFaultError(RuntimeError):
    """A motor fault latched by the motor group: `motor` (name) and `code` (motor-reported
    1..127, or the host's: 0x81 reply timeout, 0x82 overspeed, 0x83 over-temperature, 0x84 a
    joint outside its limits at activation)."""

    def __init__(self, message: str, motor: str, code: int):
        super().__init__(message)
        self.motor = motor
        self.code = code


@dataclass
class RobotConfig:
    interface: str
    bitrate: int
    motors: list[dict]
    group: dict = field(default_factory=dict)
    runtime: dict = field(default_factory=dict)
    controller: str = "gob"
    models: dict = field(default_factory=dict)  # model name -> {"firmware": ..., ranges}
    profile: str | None = None  # the cart and robot profile it names (cartpush.profile), if any
    reference_pose: tuple = (0.0,) * 6  # rad per joint (JOINTS order): where calibration holds the arms
    controller_params: dict = field(default_factory=dict)  # [controller] params: its file's, over the defaults

    def group_config(self) -> dict:
        """The motor group's configuration: the motors with their joints' position limits
        from the active profile's arms (the URDF's, or the profile's overrides)."""
        arms = load_robot()
        motors = [{**m, "p_min": lo, "p_max": hi} for m, lo, hi in zip(self.motors, arms.lower, arms.upper)]
        return {"motors": motors, **self.group}


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(table: dict, key: str, where: str, positive: bool = True) -> float:
    v = table.get(key)
    if not _is_number(v) or not math.isfinite(v) or (positive and v <= 0):
        raise ConfigError(f"{where}: {key} must be a {'positive ' if positive else ''}number, got {v!r}")
    return float(v)


def _integer(table: dict, key: str, where: str) -> int:
    v = table.get(key)
    if not isinstance(v, int) or isinstance(v, bool):
        raise ConfigError(f"{where}: {key} must be an integer, got {v!r}")
    return v


def _table(data: dict, key: str, where: str) -> dict:
    v = data.get(key, {})
    if not isinstance(v, dict):
        raise ConfigError(f"{where}: [{key}] must be a table")
    return v


def _known(table: dict, known, where: str) -> None:
    for key in table:
        if key not in known:
            raise ConfigError(f"{where}: unknown key '{key}'")


UNIX_PREFIX = "unix:"  # [can] interface = "unix:PATH": a Unix socket of can_frames (cartpush ros-sim)


def _interface_name(v) -> bool:
    if not isinstance(v, str) or not v:
        return False
    if v.startswith(UNIX_PREFIX):  # sun_path holds 107 bytes
        p = v[len(UNIX_PREFIX):]
        return p.startswith("/") and len(p.encode()) <= 107 and "\0" not in p
    return len(v) <= 15 and "/" not in v and not v.isspace()


def _models(data: dict, path: Path) -> dict:
    models = _table(data, "models", str(path))
    if not models:
        raise ConfigError(f"{path}: [models.NAME] tables with each motor model's firmware ranges are missing")
    out = {}
    for name, table in models.items():
        where = f"{path}: [models.{name}]"
        if not isinstance(table, dict):
            raise ConfigError(f"{where} must be a table")
        _known(table, {"firmware", "temperature_offset", *RANGE_KEYS}, where)
        firmware = table.get("firmware")
        if not isinstance(firmware, str) or not firmware.strip():
            raise ConfigError(f"{where}: firmware must name the firmware the ranges come from")
        for key in RANGE_KEYS:
            if key not in table:
                raise ConfigError(f"{where}: {key} is missing (the firmware's value ranges are required)")
        ranges = {key: _number(table, key, where, positive=False) for key in RANGE_KEYS}
        for lo, hi in zip(RANGE_KEYS[::2], RANGE_KEYS[1::2]):
            if not ranges[lo] < ranges[hi]:
                raise ConfigError(f"{where}: {lo} must be below {hi}, got {ranges[lo]} and {ranges[hi]}")
        temperature_offset = table.get("temperature_offset", 0)
        if (not isinstance(temperature_offset, int) or isinstance(temperature_offset, bool)
                or abs(temperature_offset) > MAX_TEMPERATURE_OFFSET):
            raise ConfigError(f"{where}: temperature_offset must be an integer in -{MAX_TEMPERATURE_OFFSET}.."
                              f"{MAX_TEMPERATURE_OFFSET} (deg C added to the reply's byte), got {temperature_offset!r}")
        out[name] = {"firmware": firmware, "temperature_offset": temperature_offset, **ranges}
    return out


def _mounting(m: dict, where: str) -> dict:
    """A motor's direction, gear_ratio and offset (motor = offset + direction * gear_ratio * joint)."""
    direction = m.get("direction", 1)
    if direction not in (1, -1) or isinstance(direction, bool) or not isinstance(direction, int):
        raise ConfigError(f"{where}: direction must be 1 or -1, got {direction!r}")
    gear_ratio = m.get("gear_ratio", 1.0)
    if not _is_number(gear_ratio) or not math.isfinite(gear_ratio) or not 0 < gear_ratio <= MAX_GEAR_RATIO:
        raise ConfigError(f"{where}: gear_ratio must be a number in (0, {MAX_GEAR_RATIO:g}] (motor turns per "
                          f"joint turn), got {gear_ratio!r}")
    offset = m.get("offset", 0.0)
    if not _is_number(offset) or not math.isfinite(offset):
        raise ConfigError(f"{where}: offset must be a number (rad: the motor's reading at the joint's zero), "
                          f"got {offset!r}")
    return {"direction": direction, "gear_ratio": float(gear_ratio), "offset": float(offset)}


def _reference_pose(table: dict, where: str) -> tuple:
    pose = table.get("reference_pose", {})
    if not isinstance(pose, dict):
        raise ConfigError(f"{where}: reference_pose must be a table of joint = rad, got {pose!r}")
    _known(pose, JOINTS, f"{where}: reference_pose")
    for joint, v in pose.items():
        if not _is_number(v) or not math.isfinite(v):
            raise ConfigError(f"{where}: reference_pose: {joint} must be a number (rad), got {v!r}")
    return tuple(float(pose.get(j, 0.0)) for j in JOINTS)


def configured_profile(path: str | Path) -> str | None:
    """The profile a robot configuration names (a shipped name or an absolute FILE.toml)."""
    return load_config(path).profile


def load_config(path: str | Path) -> RobotConfig:
    """Reads and validates a robot configuration (see examples/robot.toml). Every problem is
    a ConfigError with one line naming the file, the table and the key."""
    path = Path(path)
    data = read_document(path, tomllib.loads, (tomllib.TOMLDecodeError,), "TOML", ConfigError, "robot configuration",
                         "robot configuration")
    _known(data, {*_TABLES, "models", "motors", "profile"}, str(path))
    profile = data.get("profile")
    if profile is not None:
        if not isinstance(profile, str) or not profile.strip():
            raise ConfigError(f"{path}: profile must name a shipped profile or a FILE.toml, got {profile!r}")
        if profile.endswith(".toml"):  # relative to the configuration's folder
            profile = str((path.parent / profile).resolve())
    tables = {}
    for name, known in _TABLES.items():
        tables[name] = _table(data, name, str(path))
        _known(tables[name], known, f"{path}: [{name}]")
    can = tables["can"]
    interface = can.get("interface")
    if not _interface_name(interface):
        raise ConfigError(f"{path}: [can] interface must be a network interface name such as 'can0', "
                          f"or unix:/absolute/path of a socket (cartpush ros-sim), got {interface!r}")
    bitrate = can.get("bitrate")
    if not isinstance(bitrate, int) or isinstance(bitrate, bool) or bitrate not in BITRATES:
        raise ConfigError(f"{path}: [can] bitrate must be one of {', '.join(map(str, BITRATES))}, got {bitrate!r}")
    group = {}
    if "master_id" in can:
        group["master_id"] = _integer(can, "master_id", f"{path}: [can]")
    rates = tables["rates"]
    runtime = {k: (_integer if k in _INTEGER_KEYS else _number)(rates, k, f"{path}: [rates]")
               for k in sorted(_TABLES["rates"]) if k in rates}
    safety = tables["safety"]
    for k in sorted(_TABLES["safety"]):
        if k in safety:
            where = f"{path}: [safety]"
            group[k] = _integer(safety, k, where) if k in _INTEGER_KEYS else _number(safety, k, where, positive=k != "damping_kd")
    models = _models(data, path)
    motors_in = data.get("motors", [])
    if not isinstance(motors_in, list) or not all(isinstance(m, dict) for m in motors_in):
        raise ConfigError(f"{path}: [[motors]] must be an array of tables")
    names = [m.get("name") for m in motors_in]
    if sorted(map(str, names)) != sorted(JOINTS) or len(names) != 6:
        raise ConfigError(f"{path}: [[motors]] must name each arm joint once: {', '.join(JOINTS)}")
    motors = []
    for joint in JOINTS:  # motor order = joint order of q
        m = motors_in[names.index(joint)]
        where = f"{path}: motor '{joint}'"
        _known(m, _MOTOR_KEYS, where)
        model = m.get("model")
        if model not in models:
            raise ConfigError(f"{where}: model must be one of the [models] tables ({', '.join(models)}), got {model!r}")
        mid = m.get("id")
        if not isinstance(mid, int) or isinstance(mid, bool) or not 1 <= mid <= 127:
            raise ConfigError(f"{where}: id must be an integer in 1..127, got {mid!r}")
        motors.append(
            {
                "name": joint,
                "id": mid,
                "range": {k: models[model][k] for k in RANGE_KEYS},
                "torque_limit": _number(m, "torque_limit", where),
                "velocity_limit": _number(m, "velocity_limit", where),
                **_mounting(m, where),
                "temperature_offset": models[model]["temperature_offset"],
            }
        )
    controller = tables["controller"].get("name", "gob")
    if controller not in _core.CONTROLLER_NAMES:
        raise ConfigError(f"{path}: [controller] name must be one of {', '.join(_core.CONTROLLER_NAMES)}")
    reference_pose = _reference_pose(tables["calibration"], f"{path}: [calibration]")
    params = {}
    if "params" in tables["controller"]:  # a JSON file (cartpush tune's best.json), beside the configuration
        from cartpush.control import load_params

        file = tables["controller"]["params"]
        if not isinstance(file, str) or not file:
            raise ConfigError(f"{path}: [controller] params must name a JSON file, got {file!r}")
        try:
            params = load_params(Path(path).parent / file, controller)
        except ValueError as err:
            raise ConfigError(f"{path}: [controller] params: {err}") from None
    config = RobotConfig(interface, bitrate, motors, group, runtime, controller, models, profile, reference_pose,
                         params)
    try:  # what the C++ core checks as well: limits within the ranges, ids, the rate relation, ...
        _core.validate_robot_config(config.group_config(), config.runtime)
    except ValueError as err:
        raise ConfigError(f"{path}: {err}") from None
    return config


class ArmMotors:
    """The motor group with its faults raised as MotorFaultError. `simulated`: the simulated
    motors on `bus` (``open_bus(config, simulate=True)``), which then answer in the group's own
    bus cycle (``MotorGroup.serve_in_cycle``), so that a loaded machine without a real-time
    kernel cannot make them miss the reply timeout the robot's motors are held to."""

    def __init__(self, bus, config: RobotConfig, simulated=None):
        self.group = _core.MotorGroup(bus, config.group_config())
        if simulated is not None:
            self.group.serve_in_cycle(simulated)

    def __getattr__(self, name):
        return getattr(self.group, name)

    def raise_on_fault(self) -> None:
        """MotorFaultError naming the motor and code if the group has latched a fault."""
        if self.group.lifecycle in ("error", "finalized"):
            for s in self.group.states:
                if s["fault"]:
                    raise MotorFaultError(self.group.last_error, s["name"], s["fault"])
            raise MotorFaultError(self.group.last_error, "", 0)

    def activate(self, now: float) -> None:
        if not self.group.activate(now):
            self.raise_on_fault()
            raise RuntimeError(f"cannot activate the motors from state '{self.group.lifecycle}'")

    def cycle(self, now: float) -> dict:
        report = self.group.cycle(now)
        self.raise_on_fault()
        return report


def open_bus(config: RobotConfig, simulate: bool = False):
    """(bus, simulated motors or None). The real interface must be up at the configured
    bitrate (``ip link set can0 up type can bitrate 1000000``); ``unix:PATH`` connects to the
    simulated motors of ``cartpush ros-sim``."""
    if simulate:  # the same ids, ranges, limits and master id as the real motors
        sim = _core.SimulatedMotors(config.group_config())
        return sim.bus, sim
    if config.interface.startswith(UNIX_PREFIX):  # the motors of cartpush ros-sim
        path = config.interface[len(UNIX_PREFIX):]
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            sock.connect(path)
        except OSError as err:
            sock.close()
            raise ValueError(f"cannot connect to the motors at {config.interface}: {err.strerror}") from None
        bus = _core.CanBus.from_fd(os.dup(sock.fileno()))
        sock.close()
        return bus, None
    try:
        return _core.CanBus.open(config.interface), None
    except ValueError as err:
        raise ValueError(f"cannot open CAN interface '{config.interface}': {err}") from None


def make_runtime(config: RobotConfig, motors: ArmMotors, base=None):
    """The on-robot runtime for a configuration; `base` is the base driver (simulated if None)."""
    base = base if base is not None else _core.SimulatedBase()
    return _core.Runtime(load_robot(), motors.group, base, config.controller, config.runtime,
                         config.controller_params), base


__all__ = [
    "ArmMotors",
    "ConfigError",
    "JOINTS",
    "RANGE_KEYS",
    "MotorFaultError",
    "RobotConfig",
    "load_config",
    "make_runtime",
    "open_bus",
]
