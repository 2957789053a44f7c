"""Kinematic simulator of the whole chain: the base as a unicycle and the arm angles
integrated from the commands (v0, w0, theta1', theta2'); the cart pose follows from the base
pose and the arms (R, L held). Closes the loop for the planners through the robot interface
(its arm joints from the arm's inverse kinematics, as encoders would give them; no scanner)."""

from __future__ import annotations

import numpy as np

from cartpush.planning.geometry import GEOMETRY, ChainGeometry, cart_from_base, wrap
from cartpush.robot import centred_psi, load_robot
from cartpush.robot_interface import LocalPlan, Observation


class KinematicSimulator:
    name = "kinematic"

    def __init__(self, base_pose, theta1: float = 0.0, theta2: float = 0.0, geom: ChainGeometry = GEOMETRY):
        self.geom = geom
        self.base = np.asarray(base_pose, dtype=float).copy()
        self.theta1 = float(theta1)
        self.theta2 = float(theta2)
        self.t = 0.0
        self.commands = np.zeros(4)  # last (v0, w0, theta1', theta2')
        self.failure: str | None = None  # set only when the arms leave their reach
        self._arm = load_robot()

    @classmethod
    def from_cart_pose(cls, cart_pose, theta1=0.0, theta2=0.0, geom: ChainGeometry = GEOMETRY):
        from cartpush.planning.geometry import base_from_cart

        return cls(base_from_cart(cart_pose, theta1, theta2, geom), theta1, theta2, geom)

    @property
    def cart(self) -> np.ndarray:
        return cart_from_base(self.base, self.theta1, self.theta2, self.geom)

    def observe(self) -> Observation:
        psi = (self.theta1, self.theta2, self.geom.radius, centred_psi()[3])
        try:
            q = np.asarray(self._arm.psi_to_q(psi))
        except ValueError as err:  # the planner's arm bounds keep it in reach; say so if not
            self.failure = self.failure or f"arms out of reach at t = {self.t:.2f} s: {err}"
            q = np.asarray(self._arm.psi_to_q(centred_psi()))
        return Observation(self.t, self.base.copy(), q)

    def truth(self):
        return self.cart, self.base.copy()

    def close(self) -> None:
        """Nothing to release."""

    def stop(self) -> None:
        self.commands = np.zeros(4)

    def step_commands(self, v0, w0, w1, w2, dt: float) -> None:
        """Integrates one step of constant commands exactly (arc of the unicycle)."""
        x, y, th = self.base
        if abs(w0) > 1e-9:
            x += v0 / w0 * (np.sin(th + w0 * dt) - np.sin(th))
            y -= v0 / w0 * (np.cos(th + w0 * dt) - np.cos(th))
        else:
            x += v0 * dt * np.cos(th)
            y += v0 * dt * np.sin(th)
        self.base = np.array([x, y, wrap(th + w0 * dt)])
        self.theta1 += w1 * dt
        self.theta2 += w2 * dt
        self.commands = np.array([v0, w0, w1, w2], dtype=float)

    def execute(self, plan: LocalPlan, substeps: int = 10) -> None:
        """Carries the plan out for its duration; the low-level layer re-evaluates the chain
        commands from the current configuration at every substep."""
        dt = plan.duration / substeps
        for _ in range(substeps):
            self.step_commands(*plan.commands(plan.model.state_from_chain(self.base, self.theta1, self.theta2)), dt)
        self.t += plan.duration


class KinematicFactory:
    """The navigation loop's robot factory for this simulator: no controller, no scanner."""

    name = "kinematic"
    controller = None
    scanner = False
    payload_kg = 0.0

    def __call__(self, cart_pose) -> KinematicSimulator:
        self.robot = KinematicSimulator.from_cart_pose(cart_pose)
        return self.robot
