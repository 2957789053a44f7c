"""The actuation path of the real robot, in simulation: the arm controller runs at its rate,
its impedance command reaches the motors as an MIT frame (p, v, kp, kd, tau_ff) only at CAN
ticks, and each motor applies kp (p - q) + kd (v - dq) + tau_ff, saturated at its torque
limit, at every physics step. A switched-off arm's motors give no torque."""

from __future__ import annotations

import numpy as np

from cartpush import _core
from cartpush.robot import load_robot

CONTROL_HZ = 3000.0
CAN_HZ = 120.0


class ArmDrive:
    """The controller and the motors' MIT law (``_core.ArmDrive``), with what it was made from."""

    def __init__(self, controller: str, control_hz: float = CONTROL_HZ, can_hz: float = CAN_HZ,
                 arm_failure: str | None = None, **params: float):
        if arm_failure not in (None, "left", "right"):
            raise ValueError("arm_failure must be 'left' or 'right'")
        if not (np.isfinite(can_hz) and 0 < can_hz <= control_hz):
            raise ValueError(f"CAN rate must be in (0, {control_hz}] Hz, got {can_hz}")
        self.arm = load_robot()
        if arm_failure is not None:
            params.setdefault("eta", 0.0 if arm_failure == "left" else 1.0)
        self.controller = _core.Controller(controller, self.arm, **params)
        self.dt = 1.0 / control_hz
        self.limits = self.arm.effort_limit
        dead = np.zeros(6, dtype=bool)
        if arm_failure == "left":
            dead[:3] = True
        elif arm_failure == "right":
            dead[3:] = True
        self.motors = _core.ArmDrive(self.controller, max(1, int(round(control_hz / can_hz))), self.limits, dead)

    def reset(self, q, dq) -> None:
        self.controller.reset(q, dq)
        self.motors.reset()

    def torque(self, q, dq, z_ref, length: float) -> np.ndarray:
        """One control tick: the joint torques the motors apply until the next tick. The
        observers are told those torques (the held command at the current state), not the
        controller's new command, which reaches the motors only at a CAN tick."""
        return self.motors.torque(q, dq, z_ref, length, self.dt)

    @property
    def hold_every(self) -> int:
        return self.motors.hold_every

    @property
    def can_updates(self) -> int:
        return self.motors.can_updates

    @property
    def tau_ff(self) -> np.ndarray:
        return self.motors.tau_ff
