"""The dynamic plant under the planner: the MuJoCo robot pushing the cart (payload, wheels
with friction), the arm controller at 3 kHz with its MIT commands at the CAN rate, the base
on wheel velocity servos. A robot of the robot interface (``cartpush.robot_interface``), as
the kinematic simulator is, so the navigation loop runs on either.

The local plan is turned into the chain's commands (v0, w0, theta1', theta2') from the
measured state, as the kinematic simulator does; the base gets (v0, w0) as wheel speeds, the
arms a desired z = (theta1, theta2, R) that integrates the planned arm rates (held inside the
arm bounds). What the cart does is up to the physics: its fixed wheels do not slide unless
pushed past their friction, so a plan that asks the cart to move sideways is not executed.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from cartpush.planning.geometry import GEOMETRY, ChainGeometry, base_from_cart
from cartpush.planning.models import THETA1_MAX, THETA2_MAX, ReducedModel
from cartpush.robot import centred_psi
from cartpush.robot_interface import LocalPlan, Observation, chain_state, controller_readout
from cartpush.sim.arm_drive import CAN_HZ, CONTROL_HZ, ArmDrive
from cartpush.sim.lidar import Lidar, LidarConfig
from cartpush.sim.mujoco_model import (
    IMPACT_AT_S,
    IMPACT_DURATION_S,
    CartPushSim,
    Scenario,
    apply_impact,
    mj_step_address,
)

COMMAND_EVERY = 10  # control ticks between re-evaluations of the chain commands (300 Hz)


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def place_chain(sim: CartPushSim, cart_pose, geom: ChainGeometry = GEOMETRY) -> None:
    """Puts the robot and the cart, arms centred, with the cart at cart_pose."""
    m, d = sim.model, sim.data
    cart_pose = np.asarray(cart_pose, dtype=float)
    base = base_from_cart(cart_pose, 0.0, 0.0, geom)
    for joint, pose in (("base_free", base), ("cart_free", cart_pose)):
        adr = m.joint(joint).qposadr[0]
        d.qpos[adr : adr + 2] = pose[:2]
        d.qpos[adr + 3 : adr + 7] = _yaw_quat(pose[2])
    mujoco.mj_forward(m, d)


def planar_pose(data, body: int) -> np.ndarray:
    m = data.xmat[body]
    return np.array([data.xpos[body][0], data.xpos[body][1], math.atan2(m[3], m[0])])


class MujocoPushPlant:
    name = "mujoco"

    def __init__(self, cart_pose, controller: str = "gob", payload_kg: float = 0.0, can_hz: float = CAN_HZ,
                 geom: ChainGeometry = GEOMETRY, arm_failure: str | None = None, impact_n: float = 0.0,
                 world=(), lidar: LidarConfig | None = None, params: dict | None = None):
        """`impact_n`: a push on the cart's front, sideways, at IMPACT_AT_S for IMPACT_DURATION_S;
        `world`: the boxes around the robot (cartpush.sim.world); `lidar`: a scanner on the base;
        `params`: the controller's parameters over its defaults."""
        self.geom = geom
        self.impact_n = float(impact_n)
        self.drive = ArmDrive(controller, CONTROL_HZ, can_hz, arm_failure, **(params or {}))
        self.sim = CartPushSim(Scenario(payload_kg=payload_kg, world=tuple(world)))
        m, d = self.sim.model, self.sim.data
        m.opt.timestep = self.drive.dt
        self._base_body = m.body("base_link").id
        self.lidar = Lidar(m, d, self._base_body, lidar) if lidar is not None else None
        self._cart_body = m.body("cart_cart_link").id
        place_chain(self.sim, cart_pose, geom)
        self.drive.reset(d.qpos[self.sim.arm_qpos].copy(), d.qvel[self.sim.arm_dof].copy())
        self.z_ref = np.array(centred_psi()[:3], dtype=float)
        self.grasp_width = centred_psi()[3]
        self.t = 0.0
        self.commands = np.zeros(4)
        self.failure: str | None = None  # why the run stopped, if it did
        self.z_log: list[tuple[float, float, float, float, float]] = []  # (t, theta1_ref, theta1, theta2_ref, theta2)
        self._last_psi = np.asarray(self.drive.arm.q_to_psi(d.qpos[self.sim.arm_qpos]))
        self._psi_t = self.t  # the simulated time _last_psi was measured at
        self._mj_step = mj_step_address()

    # ------------------------------------------------------------------ measurements
    @property
    def cart(self) -> np.ndarray:
        return planar_pose(self.sim.data, self._cart_body)

    @property
    def base(self) -> np.ndarray:
        return planar_pose(self.sim.data, self._base_body)

    def _psi(self) -> np.ndarray:
        """Local coordinates from the arm joints; an arm pushed out of its joint limits or
        its reach stops the run (on the robot: a safe stop), keeping the last good value.
        Measured once per simulated instant (the loop asks for theta1, theta2 and the state)."""
        if self._psi_t == self.t:
            return self._last_psi
        try:
            self._last_psi = np.asarray(self.drive.arm.q_to_psi(self.sim.data.qpos[self.sim.arm_qpos]))
            self._psi_t = self.t
        except ValueError as err:  # JointLimitError, UnreachableError
            self.failure = self.failure or f"arm forced out of its workspace at t = {self.t:.2f} s: {err}"
        return self._last_psi

    @property
    def theta1(self) -> float:
        return float(self._psi()[0])

    @property
    def theta2(self) -> float:
        return float(self._psi()[1])

    def model_state(self, model: ReducedModel) -> np.ndarray:
        """The planner's state as the robot measures it: base pose and arm joints."""
        try:
            return chain_state(self._joints(), self.drive.arm, self.geom).model_state(model)
        except ValueError as err:  # JointLimitError, UnreachableError
            self.failure = self.failure or f"arm forced out of its workspace at t = {self.t:.2f} s: {err}"
            return np.concatenate([self.cart, self._last_psi[: model.nx - 3]])

    def _joints(self) -> Observation:
        return Observation(self.t, self.base, self.sim.data.qpos[self.sim.arm_qpos].copy())

    def observe(self) -> Observation:
        """Base pose (exact: the simulation's localisation is perfect), arm joints, scan."""
        obs = self._joints()
        if self.lidar is None:
            return obs
        return Observation(obs.t, obs.base_pose, obs.arm_q, self.lidar.scan())

    def truth(self):
        return self.cart, self.base

    def controller_state(self) -> tuple[tuple[str, ...], np.ndarray]:
        """(labels, values): the arm controller's tracking errors z_d - z and its disturbance
        estimate, for a recording."""
        return controller_readout(self.z_ref - self._psi()[:3], self.drive.controller.disturbance_estimate)

    def close(self) -> None:
        """Nothing to release."""

    def stop(self) -> None:
        self.sim.data.ctrl[self.sim.wheel_act] = 0.0
        self.commands = np.zeros(4)

    # ------------------------------------------------------------------ actuation
    def execute(self, plan: LocalPlan) -> None:
        """Carries the plan out for its duration of simulated time; stops, with `failure`
        saying why, if MuJoCo's accelerations blow up (mjWARN_BADQACC) or an arm is forced
        out of its workspace."""
        m, d, sim = self.sim.model, self.sim.data, self.sim
        model = plan.model
        dt = self.drive.dt
        steps = int(round(plan.duration / dt))
        k = 0
        while k < steps and self.failure is None:
            if k % COMMAND_EVERY == 0:
                x = self.model_state(model)
                if model.nx == 5:
                    self.z_log.append((self.t, self.z_ref[0], x[3], self.z_ref[1], x[4]))
                v0, w0, w1, w2 = plan.commands(x)
                self.commands = np.array([v0, w0, w1, w2])
                half = 0.5 * sim.wheel_separation * w0
                d.ctrl[sim.wheel_act] = [(v0 - half) / sim.wheel_radius, (v0 + half) / sim.wheel_radius]
                rates = (float(w1), float(w2))
            # the steps to the next command in C++ (the controller, the motors' law, mj_step);
            # one at a time round the impact, whose force follows the cart every step
            n = min(COMMAND_EVERY - k % COMMAND_EVERY, steps - k)
            if self.impact_n and IMPACT_AT_S - n * dt <= self.t < IMPACT_AT_S + IMPACT_DURATION_S + dt:
                n = 1
                push = IMPACT_AT_S <= self.t < IMPACT_AT_S + IMPACT_DURATION_S
                apply_impact(m, d, self._cart_body, self.impact_n if push else 0.0)
            self.t = self.drive.motors.steps(self._mj_step, m._address, d._address, d.qpos, d.qvel, d.ctrl,
                                             sim.arm_qpos, sim.arm_dof, sim.arm_act, self.z_ref, rates,
                                             (THETA1_MAX, THETA2_MAX), self.grasp_width, dt, n, self.t)
            k += n
            # checked at the command rate (~10 us a check): a blow-up is caught within 3 ms
            if (k % COMMAND_EVERY == 0 or k == steps) and sim.diverged():
                self.failure = f"simulation diverged at t = {self.t:.3f} s"

    @property
    def cart_slip(self) -> float:
        """Sideways speed of the cart centre (m/s): its fixed wheels skidding."""
        v = self.sim.data.qvel[self.sim.model.joint("cart_free").dofadr[0] :][:2]
        th = self.cart[2]
        return float(abs(-math.sin(th) * v[0] + math.cos(th) * v[1]))


class PlantFactory:
    """`run_tracking`'s `plant` argument for this plant: makes it at the reference's start pose
    with `settings` (MujocoPushPlant's keywords) and keeps it, as `plant`, for the metrics."""

    name = "mujoco"

    def __init__(self, **settings):
        self.settings = settings
        self.plant: MujocoPushPlant | None = None

    @property
    def controller(self) -> str:
        return self.settings.get("controller", "gob")

    @property
    def payload_kg(self) -> float:
        return float(self.settings.get("payload_kg", 0.0))

    @property
    def scanner(self) -> bool:
        return self.settings.get("lidar") is not None

    def __call__(self, cart_pose) -> MujocoPushPlant:
        self.plant = self.robot = MujocoPushPlant(cart_pose, **self.settings)
        return self.plant
