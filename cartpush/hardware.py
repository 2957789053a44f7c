"""The robot side: the six MIT-protocol arm motors on SocketCAN, their safety, and the
on-robot runtime, configured from one TOML file.

On the robot: ``open_bus(config)`` opens the interface named in the file (needs AF_CAN);
elsewhere ``open_bus(config, simulate=True)`` puts simulated motors on a socketpair.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cartpush import _core
from cartpush.robot import load_robot

#: The arm joints in motor order (the order of q).
JOINTS = ("left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist")
#: MIT-protocol value ranges of the motor models the robot uses (firmware defaults).
MOTOR_MODELS = {
    "AK80-9": {"p_min": -12.5, "p_max": 12.5, "v_min": -50.0, "v_max": 50.0, "kp_min": 0.0, "kp_max": 500.0,
               "kd_min": 0.0, "kd_max": 5.0, "t_min": -18.0, "t_max": 18.0},
    "AK60-6": {"p_min": -12.5, "p_max": 12.5, "v_min": -45.0, "v_max": 45.0, "kp_min": 0.0, "kp_max": 500.0,
               "kd_min": 0.0, "kd_max": 5.0, "t_min": -9.0, "t_max": 9.0},
}
BITRATES = (125_000, 250_000, 500_000, 1_000_000)


class ConfigError(ValueError):
    """A robot configuration file that cannot be used; one line naming the problem."""


class MotorFaultError(RuntimeError):
    """A motor fault latched by the motor group: `motor` (name) and `code` (motor-reported
    1..127, or the host's: 0x81 reply timeout, 0x82 overspeed)."""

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

    def group_config(self) -> dict:
        return {"motors": self.motors, **self.group}


def _number(table: dict, key: str, where: str, positive: bool = True) -> float:
    v = table.get(key)
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or (positive and v <= 0):
        raise ConfigError(f"{where}: {key} must be a {'positive ' if positive else ''}number, got {v!r}")
    return float(v)


def load_config(path: str | Path) -> RobotConfig:
    """Reads and validates a robot configuration (see examples/robot.toml)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"robot configuration not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from None
    can = data.get("can", {})
    interface = can.get("interface")
    if not isinstance(interface, str) or not interface or len(interface) > 15:
        raise ConfigError(f"{path}: [can] interface must be a network interface name such as 'can0'")
    bitrate = can.get("bitrate")
    if bitrate not in BITRATES:
        raise ConfigError(f"{path}: [can] bitrate must be one of {', '.join(map(str, BITRATES))}, got {bitrate!r}")
    rates = data.get("rates", {})
    runtime = {k: _number(rates, k, f"{path}: [rates]") for k in ("control_hz", "can_hz", "plan_timeout_s") if k in rates}
    safety = data.get("safety", {})
    group = {}
    for k in ("watchdog_timeout_s", "damping_duration_s", "damping_kd"):
        if k in safety:
            group[k] = _number(safety, k, f"{path}: [safety]", positive=k != "damping_kd")
    if "reply_timeout_us" in safety:
        group["reply_timeout_us"] = int(_number(safety, "reply_timeout_us", f"{path}: [safety]"))
    motors_in = data.get("motors", [])
    names = [m.get("name") for m in motors_in]
    if sorted(map(str, names)) != sorted(JOINTS) or len(names) != 6:
        raise ConfigError(f"{path}: [[motors]] must name each arm joint once: {', '.join(JOINTS)}")
    motors = []
    for joint in JOINTS:  # motor order = joint order of q
        m = motors_in[names.index(joint)]
        where = f"{path}: motor '{joint}'"
        model = m.get("model")
        if model not in MOTOR_MODELS:
            raise ConfigError(f"{where}: model must be one of {', '.join(MOTOR_MODELS)}, got {model!r}")
        mid = m.get("id")
        if not isinstance(mid, int) or not 1 <= mid <= 127:
            raise ConfigError(f"{where}: id must be an integer in 1..127, got {mid!r}")
        motors.append(
            {
                "name": joint,
                "id": mid,
                "range": MOTOR_MODELS[model],
                "torque_limit": _number(m, "torque_limit", where),
                "velocity_limit": _number(m, "velocity_limit", where),
            }
        )
    controller = data.get("controller", {}).get("name", "gob")
    if controller not in _core.CONTROLLER_NAMES:
        raise ConfigError(f"{path}: [controller] name must be one of {', '.join(_core.CONTROLLER_NAMES)}")
    config = RobotConfig(interface, bitrate, motors, group, runtime, controller)
    try:  # the C++ checks too: limits against the motor ranges, ids unique, ...
        _core.MotorGroup(_core.SimulatedMotors([1]).bus, config.group_config())
    except ValueError as err:
        raise ConfigError(f"{path}: {err}") from None
    return config


class ArmMotors:
    """The motor group with its faults raised as MotorFaultError."""

    def __init__(self, bus, config: RobotConfig):
        self.group = _core.MotorGroup(bus, config.group_config())

    def __getattr__(self, name):
        return getattr(self.group, name)

    def _raise_on_fault(self) -> None:
        if self.group.lifecycle in ("error", "finalized"):
            for s in self.group.states:
                if s["fault"]:
                    raise MotorFaultError(self.group.last_error, s["name"], s["fault"])
            raise MotorFaultError(self.group.last_error, "", 0)

    def activate(self, now: float) -> None:
        if not self.group.activate(now):
            self._raise_on_fault()
            raise RuntimeError(f"cannot activate the motors from state '{self.group.lifecycle}'")

    def cycle(self, now: float) -> dict:
        report = self.group.cycle(now)
        self._raise_on_fault()
        return report


def open_bus(config: RobotConfig, simulate: bool = False):
    """(bus, simulated motors or None). The real interface must be up at the configured
    bitrate (``ip link set can0 up type can bitrate 1000000``)."""
    if simulate:
        sim = _core.SimulatedMotors([m["id"] for m in config.motors])
        return sim.bus, sim
    return _core.CanBus.open(config.interface), None


def make_runtime(config: RobotConfig, motors: ArmMotors, base=None):
    """The on-robot runtime for a configuration; `base` is the base driver (simulated if None)."""
    base = base if base is not None else _core.SimulatedBase()
    return _core.Runtime(load_robot(), motors.group, base, config.controller, config.runtime), base


__all__ = [
    "ArmMotors",
    "ConfigError",
    "JOINTS",
    "MOTOR_MODELS",
    "MotorFaultError",
    "RobotConfig",
    "load_config",
    "make_runtime",
    "open_bus",
]
