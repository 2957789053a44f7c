"""A robot of the robot interface whose arms are driven by the on-robot C++ runtime (the arm
controller at control_hz, the motor group over a CAN bus at can_hz) and whose base follows
the runtime's base driver; the base pose and the scan come from the robot's inputs (a
localiser and a scanner, or a simulation of them). The hardware-in-the-loop robot and the
ROS 2 node's robot are this class with different inputs.
"""

from __future__ import annotations

import time
from typing import Protocol

import numpy as np

from cartpush.hardware import ArmMotors, RobotConfig, make_runtime
from cartpush.planning.geometry import GEOMETRY, ChainGeometry
from cartpush.planning.models import THETA1_MAX, THETA2_MAX
from cartpush.robot import centred_psi, load_robot
from cartpush.robot_interface import LocalPlan, Observation, chain_state, controller_readout

COMMAND_HZ = 100.0  # the chain commands re-evaluated from the measured state within a tick


class Inputs(Protocol):
    """Where a robot's base pose and scan come from, each with its age (s)."""

    def base_pose(self) -> tuple[np.ndarray, float]: ...

    def scan(self) -> tuple[np.ndarray, float]: ...

    def truth(self): ...


class StaleInput(RuntimeError):
    pass


class RuntimeRobot:
    def __init__(self, name: str, config: RobotConfig, bus, inputs: Inputs, max_input_age_s: float = 0.5,
                 stale_grace_s: float = 2.0, geom: ChainGeometry = GEOMETRY, on_event=None, simulated=None):
        """An input older than `max_input_age_s` stops the robot; the run fails if none comes
        within `stale_grace_s`. `on_event(text)` hears of such stops. `simulated`: the
        simulated motors on `bus`, answering in the bus cycle (see ArmMotors)."""
        self.name, self.inputs, self.geom, self.max_input_age_s = name, inputs, geom, max_input_age_s
        self.stale_grace_s, self.on_event = stale_grace_s, on_event
        self.input_dropouts = 0
        self.failure: str | None = None
        self.arm = load_robot()
        self.group = ArmMotors(bus, config, simulated=simulated)
        self.group.configure()
        self.group.activate(0.0)
        self.runtime, self.base_driver = make_runtime(config, self.group)
        self.z_ref = np.array(centred_psi()[:3], dtype=float)
        self.grasp_width = centred_psi()[3]
        self.max_plan_gap_s = 0.0  # the longest the runtime went without a plan from here
        self._last_plan_t: float | None = None
        self._send(0.0, 0.0)
        self.tick_overruns = 0  # planning ticks that ended after their period
        self.max_input_age_s_seen: dict[str, float] = {}  # the oldest each input was when read
        self._next_tick: float | None = None
        self._closed = False
        self.runtime.start()

    # ------------------------------------------------------------------ inputs
    def _fault(self) -> str | None:
        s = self.runtime.stats
        if not s["stopped_for_fault"]:
            return None
        who = f"motor fault on {s['fault_motor']} (code {s['fault_code']})" if s["fault_motor"] else "motors stopped"
        return f"{who}: {s['fault']}"

    def _fresh(self, what: str, value_age):
        value, age = value_age
        if np.isfinite(age):
            self.max_input_age_s_seen[what] = max(self.max_input_age_s_seen.get(what, 0.0), float(age))
        if age > self.max_input_age_s:
            raise StaleInput(f"stale input: {what} {age:.2f} s old (more than {self.max_input_age_s:g} s)")
        return value

    def _joints(self) -> Observation:
        base = self._fresh("base pose", self.inputs.base_pose())
        q, _ = self.runtime.joint_state  # as the motors reported them over the bus
        return Observation(time.monotonic(), np.asarray(base, dtype=float), q)

    def observe(self) -> Observation:
        while True:
            fault = self._fault()
            if fault is not None:  # the cause first: a dead bus's peer also stops the pose coming
                self._safe_stop(fault)
                return self._last_observation()
            try:
                obs = self._joints()
                scan = self._fresh("scan", self.inputs.scan())
                return Observation(obs.t, obs.base_pose, obs.arm_q, np.asarray(scan, dtype=float).reshape(-1, 2))
            except StaleInput as err:
                if not self._wait_for_inputs(str(err)):
                    return self._last_observation()

    def _last_observation(self) -> Observation:
        """The run ends: the last pose it had stands in the log."""
        return Observation(time.monotonic(), np.asarray(self.inputs.base_pose()[0], dtype=float),
                           self.runtime.joint_state[0])

    def _wait_for_inputs(self, why: str) -> bool:
        """A stale input stops the robot at once (base at rest, arms holding); it goes on if the
        inputs come back within stale_grace_s (a dropout, counted), else fails with `why`."""
        self.stop()
        self.input_dropouts += 1
        if self.on_event is not None:
            self.on_event(f"{why}: stopped, waiting for it")
        deadline = time.monotonic() + self.stale_grace_s
        while time.monotonic() < deadline and self._fault() is None:
            self.stop()  # a fresh (zero) plan: the runtime holds the arms where they are
            time.sleep(0.02)
            try:
                self._fresh("base pose", self.inputs.base_pose())
                self._fresh("scan", self.inputs.scan())
                self._next_tick = None  # the tick schedule starts afresh
                return True
            except StaleInput:
                continue
        fault = self._fault()
        self._safe_stop(f"{why}; then {fault}" if fault else f"{why}; nothing fresh for {self.stale_grace_s:g} s")
        return False

    def truth(self):
        return self.inputs.truth()

    # ------------------------------------------------------------------ commands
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
            self.failure = self._fault()
            now = time.monotonic()
            if self.failure is not None or now >= self._next_tick:
                return
            try:
                x = chain_state(self._joints(), self.arm, self.geom).model_state(plan.model)
            except StaleInput as err:
                if self._wait_for_inputs(str(err)):
                    return  # the plan was made before the dropout: plan afresh
                return
            except ValueError as err:  # JointLimitError, UnreachableError: a safe stop
                self._safe_stop(f"arm forced out of its workspace: {err}")
                return
            v0, w0, w1, w2 = plan.commands(x)
            step = min(period, self._next_tick - now)
            self.z_ref[0] = np.clip(self.z_ref[0] + w1 * step, -THETA1_MAX, THETA1_MAX)
            self.z_ref[1] = np.clip(self.z_ref[1] + w2 * step, -THETA2_MAX, THETA2_MAX)
            self._send(float(v0), float(w0))
            time.sleep(step)

    def _safe_stop(self, why: str) -> None:
        self.failure = self.failure or why
        self.stop()

    def stop(self) -> None:
        self._send(0.0, 0.0)

    def _send(self, v0: float, w0: float) -> None:
        """The runtime's plan: the arm reference and the base twist. A gap longer than the
        runtime's plan timeout is a safe stop there; the longest gap says why one came."""
        now = time.monotonic()
        if self._last_plan_t is not None:
            self.max_plan_gap_s = max(self.max_plan_gap_s, now - self._last_plan_t)
        self._last_plan_t = now
        self.runtime.set_plan(self.z_ref, self.grasp_width, v0, w0)

    def close(self) -> None:
        """Stops the base, then the runtime, and takes the motors out of motor mode."""
        if self._closed:
            return
        self._closed = True
        self.stop()
        time.sleep(0.05)  # a bus cycle or two: the base's zero command goes out
        self.runtime.stop()
        self.group.deactivate()

    def controller_state(self) -> tuple[tuple[str, ...], np.ndarray]:
        """(labels, values): the runtime's controller errors z_d - z and disturbance estimate."""
        return controller_readout(*self.runtime.controller_state)

    @property
    def stats(self) -> dict:
        return {**self.runtime.stats, "tick_overruns": self.tick_overruns, "max_plan_gap_s": self.max_plan_gap_s,
                "input_dropouts": self.input_dropouts,
                "max_input_age_s": dict(self.max_input_age_s_seen)}
