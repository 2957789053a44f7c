"""The robot interface: what the planners and the controller need from the world, and
nothing more, as on the paper's robot.

In: the base pose estimate in the map frame, the six arm joint angles (from which the local
coordinates psi and the cart pose follow) and obstacle points from a 2-D scan, in the map
frame. Out: the local plan, which gives the base its twist (v0, w0) and the arm controller
its reference z_d = (theta1, theta2, R); the robot carries it out for one planning period.

Implementations: the kinematic simulator (``cartpush.planning.kinematic_sim``), the MuJoCo
simulation (``cartpush.sim.push_plant``) and the robot, or the MuJoCo robot behind its real CAN
driver (``cartpush.sim.hil``). The navigation and tracking loops see only this interface;
the command line picks the implementation.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from cartpush.planning.geometry import GEOMETRY, ChainGeometry, cart_from_base, resolve
from cartpush.planning.models import ReducedModel


@dataclass(frozen=True)
class Observation:
    t: float  # s, the robot's clock
    base_pose: np.ndarray  # (x, y, theta) of the base axle in the map frame
    arm_q: np.ndarray  # the six arm joint angles, in JOINTS order
    scan: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (n, 2) points, map frame


@dataclass(frozen=True)
class LocalPlan:
    """The planner's first input u of its model, held for `duration`. The low level turns it
    into the chain's commands (v0, w0, theta1', theta2') from the state it measures, at its
    own rate, as the paper's robot does between planning ticks."""

    model: ReducedModel
    u: np.ndarray
    duration: float

    def commands(self, x) -> np.ndarray:
        """(v0, w0, theta1', theta2') at model state x."""
        return self.model.full_inputs_at(x, self.u)


class Robot(Protocol):
    name: str  # "kinematic", "mujoco", "hil", "robot": what metrics.json calls the simulation
    failure: str | None  # why the robot stopped (a fault, a diverged simulation), or None

    def observe(self) -> Observation: ...

    def execute(self, plan: LocalPlan) -> None:
        """Carries the plan out for plan.duration and returns at its end."""

    def stop(self) -> None:
        """Base at rest, arms holding: a safe stop (a re-plan, the end of a run)."""

    def close(self) -> None:
        """Releases the robot at the end of a run: motors out of motor mode, threads joined."""

    def truth(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(cart pose, base pose) as they really are, in a simulation; None on a robot."""


@dataclass(frozen=True)
class ChainState:
    cart: np.ndarray  # (x_c, y_c, theta_c)
    base: np.ndarray  # (x_0, y_0, theta_0)
    psi: np.ndarray  # (theta1, theta2, R, L)

    def model_state(self, model: ReducedModel) -> np.ndarray:
        return np.concatenate([self.cart, self.psi[: model.nx - 3]])


def chain_state(obs: Observation, arm, geom: ChainGeometry = GEOMETRY) -> ChainState:
    """psi from the arm joints (the closed-form arm kinematics), then the cart pose from the
    base pose and the virtual arm's angles. ValueError when the arms are out of reach."""
    psi = np.asarray(arm.q_to_psi(obs.arm_q), dtype=float)
    base = np.asarray(obs.base_pose, dtype=float)
    measured = replace(resolve(geom), radius=float(psi[2]))  # link 1 as the arms hold it now
    return ChainState(cart_from_base(base, psi[0], psi[1], measured), base, psi)


def scan_points(origin, yaw: float, angles, ranges) -> np.ndarray:
    """A 2-D scan's returns as (n, 2) points in the map frame: beams at `angles` from the
    scanner's heading `yaw`, at `origin` (x, y); non-finite ranges are no return."""
    r, a = np.asarray(ranges, dtype=float), yaw + np.asarray(angles, dtype=float)
    hit = np.isfinite(r)
    return np.column_stack([origin[0] + r[hit] * np.cos(a[hit]), origin[1] + r[hit] * np.sin(a[hit])])


def controller_readout(error, disturbance) -> tuple[tuple[str, ...], np.ndarray]:
    """(labels, values) of an arm controller's tracking error z_d - z and disturbance
    estimate, as recordings carry them."""
    xi = np.asarray(disturbance, dtype=float)
    labels = ("e_theta1", "e_theta2", "e_R") + tuple(f"xi_hat_{i}" for i in range(len(xi)))
    return labels, np.concatenate([np.asarray(error, dtype=float), xi])


__all__ = ["ChainState", "LocalPlan", "Observation", "Robot", "chain_state", "controller_readout", "scan_points"]
