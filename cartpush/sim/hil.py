"""Hardware in the loop: the MuJoCo robot behind the real driver path.

The arms' six motors are simulated MIT motors (``_core.SimulatedMotors``, external) whose
positions, velocities and torques are MuJoCo's joints: they answer the motor group's frames
over a socket of ``can_frame``s, and the torque each applies is its impedance law on the last
command, evaluated at every physics step. Above them everything is what runs on the robot:
the C++ motor group with its safety, and the runtime with the arm controller at control_hz
and the bus at can_hz, in real time, on their own threads. The base follows the runtime's
base driver (its last velocity command) on MuJoCo's wheel servos. The physics runs on a
thread of its own, paced by the wall clock; the navigation loop plans at 10 Hz, as on the
robot, so a run takes as long as it would on the robot.
"""

from __future__ import annotations

import threading
import time

import mujoco
import numpy as np

from cartpush import _core
from cartpush.hardware import ArmMotors, RobotConfig, make_runtime
from cartpush.planning.geometry import GEOMETRY, ChainGeometry
from cartpush.planning.models import THETA1_MAX, THETA2_MAX
from cartpush.robot import CENTRED_PSI, load_robot
from cartpush.robot_interface import LocalPlan, Observation, chain_state
from cartpush.sim.lidar import Lidar, LidarConfig
from cartpush.sim.mujoco_model import WHEEL_RADIUS, CartPushSim, Scenario
from cartpush.sim.push_plant import WHEEL_SEPARATION, place_chain, planar_pose

PHYSICS_HZ = 3000.0
COMMAND_HZ = 100.0  # the chain commands re-evaluated from the measured state within a tick
MAX_CATCH_UP_S = 0.05  # physics further behind the wall clock than this skips ahead (counted)


class HilRobot:
    """A robot of the robot interface: the simulated world, the real driver path."""

    name = "hil"

    def __init__(self, cart_pose, config: RobotConfig, world=(), lidar: LidarConfig | None = LidarConfig(),
                 payload_kg: float = 0.0, geom: ChainGeometry = GEOMETRY):
        self.geom = geom
        self.failure: str | None = None
        self.sim = CartPushSim(Scenario(payload_kg=payload_kg, world=tuple(world)))
        m, d = self.sim.model, self.sim.data
        m.opt.timestep = 1.0 / PHYSICS_HZ
        place_chain(self.sim, cart_pose, geom)
        self._base_body = m.body("base_link").id
        self._cart_body = m.body("cart_cart_link").id
        self.lidar = Lidar(m, d, self._base_body, lidar) if lidar is not None else None
        self.arm = load_robot()
        self.motors = _core.SimulatedMotors(config.group_config(), external=True)
        self.motors.exchange(d.qpos[self.sim.arm_qpos], d.qvel[self.sim.arm_dof])
        self.group = ArmMotors(self.motors.bus, config)
        self.group.configure()
        self.group.activate(0.0)
        self.runtime, self.base_driver = make_runtime(config, self.group)
        self.z_ref = np.array(CENTRED_PSI[:3], dtype=float)
        self.runtime.set_plan(self.z_ref, CENTRED_PSI[3], 0.0, 0.0)
        self.physics_skipped_s = 0.0  # time the physics could not keep up with and skipped
        self.tick_overruns = 0  # planning ticks that ended after their period
        self._lock = threading.Lock()  # MuJoCo's data, between the physics thread and observe()
        self._running = True
        self._sim_t = 0.0
        self._next_tick: float | None = None
        self.runtime.start()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._physics, name="hil-physics", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ physics
    def _physics(self) -> None:
        m, d, sim = self.sim.model, self.sim.data, self.sim
        dt = m.opt.timestep
        start = time.monotonic()
        while self._running:
            behind = time.monotonic() - start - self._sim_t
            if behind < dt:
                time.sleep(dt)
                continue
            if behind > MAX_CATCH_UP_S:  # a long stall (the planner holding the GIL): skip, counted
                self.physics_skipped_s += behind - MAX_CATCH_UP_S
                start += behind - MAX_CATCH_UP_S
                behind = MAX_CATCH_UP_S
            with self._lock:
                for _ in range(int(behind / dt)):
                    d.ctrl[sim.arm_act] = self.motors.exchange(d.qpos[sim.arm_qpos], d.qvel[sim.arm_dof])
                    v, w = self.base_driver.last_command
                    half = 0.5 * WHEEL_SEPARATION * w
                    d.ctrl[sim.wheel_act] = [(v - half) / WHEEL_RADIUS, (v + half) / WHEEL_RADIUS]
                    mujoco.mj_step(m, d)
                    self._sim_t += dt
                    if sim.diverged():
                        self.failure = self.failure or f"simulation diverged at t = {self._sim_t:.3f} s"
                        self._running = False
                        break

    # ------------------------------------------------------------------ the robot interface
    def _fault(self) -> str | None:
        s = self.runtime.stats
        if not s["stopped_for_fault"]:
            return None
        who = f"motor fault on {s['fault_motor']} (code {s['fault_code']})" if s["fault_motor"] else "motors stopped"
        return f"{who}: {s['fault']}"

    def _joints(self) -> Observation:
        with self._lock:
            base = planar_pose(self.sim.data, self._base_body)
            t = self._sim_t
        q, _ = self.runtime.joint_state  # as the motors reported them over the bus
        return Observation(t, base, q)

    def observe(self) -> Observation:
        obs = self._joints()
        if self.lidar is None:
            return obs
        with self._lock:
            scan = self.lidar.scan()
        return Observation(obs.t, obs.base_pose, obs.arm_q, scan)

    def truth(self):
        with self._lock:
            return planar_pose(self.sim.data, self._cart_body), planar_pose(self.sim.data, self._base_body)

    def execute(self, plan: LocalPlan) -> None:
        """Holds the plan until the end of this planning tick (wall clock), re-evaluating the
        chain commands at COMMAND_HZ from the measured state and handing the runtime the base
        twist and the arm reference z_d, which integrates the planned arm rates."""
        now = time.monotonic()  # a tick runs from the previous one's end: planning is part of it
        self._next_tick = (now if self._next_tick is None else self._next_tick) + plan.duration
        if now >= self._next_tick:  # planning took the whole period: start afresh, counted
            self.tick_overruns += 1
            self._next_tick = now + plan.duration
        period = 1.0 / COMMAND_HZ
        while self.failure is None:
            self.failure = self._fault() or self.failure
            now = time.monotonic()
            if self.failure is not None or now >= self._next_tick:
                return
            try:
                x = chain_state(self._joints(), self.arm, self.geom).model_state(plan.model)
            except ValueError as err:  # JointLimitError, UnreachableError: a safe stop
                self.failure = f"arm forced out of its workspace: {err}"
                self.stop()
                return
            v0, w0, w1, w2 = plan.commands(x)
            step = min(period, self._next_tick - now)
            self.z_ref[0] = np.clip(self.z_ref[0] + w1 * step, -THETA1_MAX, THETA1_MAX)
            self.z_ref[1] = np.clip(self.z_ref[1] + w2 * step, -THETA2_MAX, THETA2_MAX)
            self.runtime.set_plan(self.z_ref, CENTRED_PSI[3], float(v0), float(w0))
            time.sleep(step)

    def stop(self) -> None:
        self.runtime.set_plan(self.z_ref, CENTRED_PSI[3], 0.0, 0.0)

    def close(self) -> None:
        """Stops the base and the arms' motors, the runtime and the physics."""
        self.stop()
        time.sleep(0.05)
        self.runtime.stop()
        self.group.deactivate()
        self._running = False
        self._thread.join()

    @property
    def stats(self) -> dict:
        s = dict(self.runtime.stats)
        s.update(physics_skipped_s=self.physics_skipped_s, tick_overruns=self.tick_overruns,
                 real_time_factor=self._sim_t / max(time.monotonic() - self._t0, 1e-9))
        return s


class HilFactory:
    """The navigation loop's robot factory for a hardware-in-the-loop run."""

    name = "hil"
    scanner = True

    def __init__(self, config: RobotConfig, world=(), lidar: LidarConfig = LidarConfig(), payload_kg: float = 0.0):
        self.config, self.world, self.lidar, self.payload_kg = config, tuple(world), lidar, float(payload_kg)
        self.robot: HilRobot | None = None

    @property
    def controller(self) -> str:
        return self.config.controller

    def __call__(self, cart_pose) -> HilRobot:
        self.robot = HilRobot(cart_pose, self.config, self.world, self.lidar, self.payload_kg)
        return self.robot
