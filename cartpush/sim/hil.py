"""Hardware in the loop: the MuJoCo robot behind the real driver path.

The arms' six motors are simulated MIT motors (``_core.SimulatedMotors``, external) whose
positions, velocities and torques are MuJoCo's joints: they answer the motor group's frames
over a socket of ``can_frame``s, in the group's own bus cycle (as a motor's microcontroller
would, however loaded the machine; see ``ArmMotors``), and the torque each applies is its impedance law on the last
command, evaluated at every physics step. Above them everything is what runs on the robot
(``cartpush.runtime_robot``): the C++ motor group with its safety, and the runtime with the
arm controller at control_hz and the bus at can_hz, in real time, on their own threads. The
base follows a velocity command on MuJoCo's wheel servos. The physics (``SimWorld``) runs on
a thread of its own, paced by the wall clock, so a run takes as long as it would on the
robot; ``cartpush ros-sim`` runs the same world in a process of its own.
"""

from __future__ import annotations

import threading
import time

import mujoco
import numpy as np

from cartpush import _core
from cartpush.hardware import RobotConfig
from cartpush.planning.geometry import GEOMETRY, ChainGeometry
from cartpush.runtime_robot import RuntimeRobot
from cartpush.sim.lidar import Lidar, LidarConfig
from cartpush.sim.mujoco_model import CartPushSim, Scenario
from cartpush.sim.push_plant import place_chain, planar_pose

PHYSICS_HZ = 3000.0
CHUNK_STEPS = 3  # physics steps per command update: 1 ms, twice the bus's rate (500 Hz)
# Physics further behind the wall clock than this skips ahead (counted in physics_skipped_s)
# rather than catch up: a burst of chunks runs the plant several times faster than real time
# against a controller that runs in real time, as if its bus rate had dropped for that while,
# which can shake a stiff loop (an overspeed). Two chunks: one bus period.
MAX_CATCH_UP_S = 2 * CHUNK_STEPS / PHYSICS_HZ


def _as_slice(index: np.ndarray) -> slice:
    """Consecutive indices as a slice: numpy then gives a view, which the physics loop writes
    through (a fancy index would give a copy, and the writes would be lost)."""
    index = np.asarray(index)
    if not (len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index)))):
        raise ValueError(f"indices must be consecutive, got {index.tolist()}")
    return slice(int(index[0]), int(index[0]) + len(index))


class SimWorld:
    """The MuJoCo robot, cart and world, stepped in real time on a thread of its own. The
    arms take the torques of `motors` (external simulated MIT motors; none: no torque) and the
    base follows `base_command()` -> (v, w)."""

    def __init__(self, cart_pose, base_command, world=(), lidar: LidarConfig | None = LidarConfig(),
                 payload_kg: float = 0.0, geom: ChainGeometry = GEOMETRY):
        self.sim = CartPushSim(Scenario(payload_kg=payload_kg, world=tuple(world)))
        m, d = self.sim.model, self.sim.data
        m.opt.timestep = 1.0 / PHYSICS_HZ
        place_chain(self.sim, cart_pose, geom)
        self._base_body = m.body("base_link").id
        self._cart_body = m.body("cart_cart_link").id
        self.lidar = Lidar(m, d, self._base_body, lidar) if lidar is not None else None
        self.base_command = base_command
        self.motors = None
        self.failure: str | None = None
        self.physics_skipped_s = 0.0  # time the physics could not keep up with and skipped
        self.t = 0.0  # simulated time
        self._wheel_ctrl = self.sim.data.ctrl[_as_slice(self.sim.wheel_act)]
        self.lock = threading.Lock()  # MuJoCo's data, between the physics thread and readers
        self._running = False
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()

    @property
    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        d, sim = self.sim.data, self.sim
        return d.qpos[sim.arm_qpos].copy(), d.qvel[sim.arm_dof].copy()

    def connect_motors(self, config: RobotConfig, fd: int = -1):
        """The arms' motors: external simulated MIT motors on a socketpair (``.bus``), or
        serving the connection `fd`, built at the arms' state, so that a host which asks before
        the physics has set them (a robot computer's activation reads the joints at once)
        reads where the arms are, and attached."""
        with self.lock:
            q, _ = self.arm_state
        motors = _core.SimulatedMotors(config.group_config(), external=True, fd=fd, positions=q)
        self._attach(motors)
        return motors

    def _attach(self, motors) -> None:
        """The motors now drive the arms; they start at the arms' state. Each arm actuator
        becomes the motor's impedance law, tau = kp (p_cmd - q) + kd (v_cmd - dq) + tau_ff
        saturated at the motor's limit: an affine actuator (ctrl = kp p_cmd + kd v_cmd + tau_ff,
        bias -kp q - kd dq) that MuJoCo evaluates at every step (the kd term implicitly),
        so the law's parameters are set once a chunk of steps, not the torque once a step."""
        m, d, sim = self.sim.model, self.sim.data, self.sim
        act = _as_slice(sim.arm_act)
        with self.lock:
            motors.exchange(*self.arm_state)
            limit = np.minimum(np.asarray(motors.torque_limits), m.actuator_ctrlrange[act, 1])
            m.actuator_gaintype[act] = mujoco.mjtGain.mjGAIN_FIXED
            m.actuator_gainprm[act, 0] = 1.0
            m.actuator_biastype[act] = mujoco.mjtBias.mjBIAS_AFFINE
            m.actuator_biasprm[act, :3] = 0.0
            m.actuator_ctrllimited[act] = 0
            m.actuator_forcelimited[act] = 1
            m.actuator_forcerange[act] = np.column_stack([-limit, limit])
            # views into MuJoCo's arrays, made once: the physics loop only writes through them
            self._arm_bias, self._arm_ctrl = m.actuator_biasprm[act, 1:3], d.ctrl[act]
            self._arm_q, self._arm_dq = d.qpos[_as_slice(sim.arm_qpos)], d.qvel[_as_slice(sim.arm_dof)]
            self.motors = motors

    def start(self) -> None:
        self._running = True
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._physics, name="sim-physics", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join()

    def _set_commands(self) -> None:
        """The motors' impedance laws and the base's wheel speeds, as they stand now."""
        d, sim = self.sim.data, self.sim
        if self.motors is not None:
            law = self.motors.impedance()  # rows (kp, kd, p_cmd, v_cmd, tau_ff)
            np.negative(law[:, :2], out=self._arm_bias)
            self._arm_ctrl[:] = law[:, 0] * law[:, 2] + law[:, 1] * law[:, 3] + law[:, 4]
        else:
            d.ctrl[sim.arm_act] = 0.0
        v, w = self.base_command()
        half = 0.5 * self.sim.wheel_separation * w
        self._wheel_ctrl[:] = (v - half) / self.sim.wheel_radius, (v + half) / self.sim.wheel_radius

    def _physics(self) -> None:
        """Steps the physics in chunks of CHUNK_STEPS with the commands of the chunk's start:
        MuJoCo steps a chunk without the GIL, and Python runs once a chunk, not once a step,
        which leaves the interpreter to the planner."""
        m, d, sim = self.sim.model, self.sim.data, self.sim
        dt = m.opt.timestep
        good_qpos, good_qvel = d.qpos.copy(), d.qvel.copy()  # the state before each chunk
        start = time.monotonic()
        while self._running:
            behind = time.monotonic() - start - self.t
            if behind < CHUNK_STEPS * dt:
                time.sleep(CHUNK_STEPS * dt - max(behind, 0.0))
                continue
            if behind > MAX_CATCH_UP_S:  # a long stall (the machine busy elsewhere): skip, counted
                self.physics_skipped_s += behind - MAX_CATCH_UP_S
                start += behind - MAX_CATCH_UP_S
                behind = MAX_CATCH_UP_S
            with self.lock:
                for _ in range(int(behind / (CHUNK_STEPS * dt))):
                    self._set_commands()
                    np.copyto(good_qpos, d.qpos), np.copyto(good_qvel, d.qvel)
                    mujoco.mj_step(m, d, nstep=CHUNK_STEPS)
                    self.t += CHUNK_STEPS * dt
                    # every chunk (8 us), before anything reads the state: MuJoCo resets a blown-up
                    # state to the model's (the base at the origin, the arms at 0), which neither
                    # the motors' replies nor a reader may take for the world: the world stops at
                    # its last good state, and says why
                    if sim.diverged():
                        self.failure = self.failure or f"simulation diverged at t = {self.t:.3f} s"
                        np.copyto(d.qpos, good_qpos), np.copyto(d.qvel, good_qvel)
                        mujoco.mj_forward(m, d)
                        self._running = False
                        break
                    if self.motors is not None:  # the state the motors' replies carry
                        self.motors.exchange(self._arm_q, self._arm_dq)

    # ------------------------------------------------------------------ what the robot senses
    def base_pose(self) -> tuple[np.ndarray, float]:
        """(pose, age): a perfect localiser."""
        with self.lock:
            return planar_pose(self.sim.data, self._base_body), 0.0

    def base_twist(self) -> np.ndarray:
        """(v, w) of the base in its own frame."""
        with self.lock:
            d = self.sim.data
            adr = self.sim.model.joint("base_free").dofadr[0]
            yaw = planar_pose(d, self._base_body)[2]
            vx, vy = d.qvel[adr], d.qvel[adr + 1]
            return np.array([np.cos(yaw) * vx + np.sin(yaw) * vy, d.qvel[adr + 5]])

    def scan(self) -> tuple[np.ndarray, float]:
        if self.lidar is None:
            return np.zeros((0, 2)), 0.0
        with self.lock:
            return self.lidar.scan(), 0.0

    def ranges(self) -> np.ndarray:
        with self.lock:
            return self.lidar.ranges()

    def truth(self):
        with self.lock:
            return planar_pose(self.sim.data, self._cart_body), planar_pose(self.sim.data, self._base_body)

    @property
    def real_time_factor(self) -> float:
        return self.t / max(time.monotonic() - self._t0, 1e-9)


def simulated_arms(config: RobotConfig, base_command, cart_pose=(0.0, 0.0, 0.0), world=(),
                   lidar: LidarConfig | None = None, payload_kg: float = 0.0, geom: ChainGeometry = GEOMETRY):
    """(world, motors): the MuJoCo robot gripping the cart's handle, its arms behind simulated
    MIT motors on a socketpair (``motors.bus``), which start at the arms' state. The base
    follows `base_command()` -> (v, w). Start the world when the runtime starts."""
    sim_world = SimWorld(cart_pose, base_command, world, lidar, payload_kg, geom)
    return sim_world, sim_world.connect_motors(config)


class HilRobot(RuntimeRobot):
    """A robot of the robot interface: the simulated world, the real driver path."""

    def __init__(self, cart_pose, config: RobotConfig, world=(), lidar: LidarConfig | None = LidarConfig(),
                 payload_kg: float = 0.0, geom: ChainGeometry = GEOMETRY):
        self.world, self.motors = simulated_arms(config, lambda: self.base_driver.last_command, cart_pose, world,
                                                 lidar, payload_kg, geom)
        super().__init__("hil", config, self.motors.bus, self.world, geom=geom, simulated=self.motors)
        self.world.start()

    def execute(self, plan) -> None:
        super().execute(plan)
        self.failure = self.failure or self.world.failure

    def close(self) -> None:
        super().close()
        self.world.stop()

    @property
    def stats(self) -> dict:
        return {**super().stats, "physics_skipped_s": self.world.physics_skipped_s,
                "real_time_factor": self.world.real_time_factor}


class HilFactory:
    """The navigation loop's robot factory for a hardware-in-the-loop run."""

    name = "hil"
    scanner = True
    real_time = True  # the bus and the physics run on the wall clock: the planner has a deadline

    def __init__(self, config: RobotConfig, world=(), lidar: LidarConfig = LidarConfig(), payload_kg: float = 0.0):
        self.config, self.world, self.lidar, self.payload_kg = config, tuple(world), lidar, float(payload_kg)
        self.robot: HilRobot | None = None

    @property
    def controller(self) -> str:
        return self.config.controller

    def __call__(self, cart_pose) -> HilRobot:
        self.robot = HilRobot(cart_pose, self.config, self.world, self.lidar, self.payload_kg)
        return self.robot
