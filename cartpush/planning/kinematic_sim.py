"""Kinematic simulator of the whole chain: the base as a unicycle and the arm angles
integrated from the commands (v0, w0, theta1', theta2'); the cart pose follows from the base
pose and the arms (R, L held). Closes the loop for the planners; optional noise on the pose
the planner measures."""

from __future__ import annotations

import numpy as np

from cartpush.planning.geometry import GEOMETRY, ChainGeometry, cart_from_base, wrap
from cartpush.planning.models import ReducedModel


class KinematicSimulator:
    def __init__(self, base_pose, theta1: float = 0.0, theta2: float = 0.0, geom: ChainGeometry = GEOMETRY):
        self.geom = geom
        self.base = np.asarray(base_pose, dtype=float).copy()
        self.theta1 = float(theta1)
        self.theta2 = float(theta2)
        self.commands = np.zeros(4)  # last (v0, w0, theta1', theta2')
        self.failure: str | None = None  # it cannot fail; the dynamic plant's interface has it

    @classmethod
    def from_cart_pose(cls, cart_pose, theta1=0.0, theta2=0.0, geom: ChainGeometry = GEOMETRY):
        from cartpush.planning.geometry import base_from_cart

        return cls(base_from_cart(cart_pose, theta1, theta2, geom), theta1, theta2, geom)

    @property
    def cart(self) -> np.ndarray:
        return cart_from_base(self.base, self.theta1, self.theta2, self.geom)

    def model_state(self, model: ReducedModel, rng=None, pose_noise: float = 0.0) -> np.ndarray:
        x = model.state_from_chain(self.base, self.theta1, self.theta2)
        if rng is not None and pose_noise > 0:
            x[:2] += rng.normal(0.0, pose_noise, 2)
            x[2] += rng.normal(0.0, pose_noise / 2)
        return x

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

    def execute(self, model: ReducedModel, u, duration: float, substeps: int = 10) -> None:
        """Holds the model input u for `duration`; the low-level layer re-evaluates the
        chain commands from the current configuration at every substep."""
        dt = duration / substeps
        for _ in range(substeps):
            cmd = np.asarray(model.full_inputs(model.state_from_chain(self.base, self.theta1, self.theta2), u)).ravel()
            self.step_commands(*cmd, dt)
