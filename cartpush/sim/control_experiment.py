"""The paper's adaptive-control experiment in the MuJoCo simulation: the arms turn the cart
in place (about its axle, the motion its fixed wheels allow: the steering task) while the
base stands still, following a steep step of the cart's yaw; the controller runs at 3 kHz,
its commands reach the motors as MIT impedance commands at the CAN rate (120 Hz default)
and each motor applies kp (q_d - q) + kd (dq_d - dq) + tau_ff, saturated, at the physics
rate. The reference and the error are in theta1, as the paper's figure.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from cartpush.robot import centred_psi
from cartpush.planning.geometry import GEOMETRY
from cartpush.sim.arm_drive import CAN_HZ, CONTROL_HZ, ArmDrive
from cartpush.sim.mujoco_model import IMPACT_AT_S, IMPACT_DURATION_S, CartPushSim, Scenario, apply_impact

STEP_AT_S = 1.0
STEP_BACK_S = 6.0
DURATION_S = 10.0
YAW_STEP = 0.3  # rad of cart yaw


def z_for_cart_yaw(alpha: float) -> np.ndarray:
    """Local coordinates that turn the cart by alpha about its axle centre, base fixed."""
    L1 = GEOMETRY.l1
    d = centred_psi()[2] + L1  # Joint1 -> the cart's axle in the centred pose
    jx, jy = d - L1 * math.cos(alpha), -L1 * math.sin(alpha)  # Joint2
    theta1 = math.atan2(jy, jx)
    return np.array([theta1, alpha - theta1, math.hypot(jx, jy)])


def yaw_reference(t: float) -> float:
    return YAW_STEP if STEP_AT_S <= t < STEP_BACK_S else 0.0


def regulation_reference(t: float) -> float:
    """The regulation task: the cart's yaw between +0.3 and -0.3 rad every 2 s."""
    return YAW_STEP if int(t // 2.0) % 2 == 0 else -YAW_STEP


REGULATION_S = 16.0
PAYLOAD_ON_S, PAYLOAD_OFF_S = 4.0, 10.0  # the 22.2 kg load is put on, then taken off


def max_error_after_impact(t, theta1, theta1_ref) -> float:
    """The largest theta1 error in the second after the impact (IMPACT_AT_S)."""
    after = (t >= IMPACT_AT_S) & (t < IMPACT_AT_S + 1.0)
    return float(np.max(np.abs(np.asarray(theta1) - theta1_ref)[after], initial=0.0))


@dataclass
class ControlRun:
    controller: str
    payload_kg: float
    t: np.ndarray
    theta1: np.ndarray
    theta1_ref: np.ndarray
    diverged: bool
    warnings: list[str] = field(default_factory=list)
    can_updates: int = 0
    tau_ff: np.ndarray | None = None  # (n, 6) feed-forward torque the motors held at each step
    hold_every: int = 1
    wall_s: float = 0.0  # wall-clock time of the run
    task: str = "step"  # "step" (the cart turned in place) or "transport" (see sim.transport)
    extra: dict = field(default_factory=dict)  # task-specific metrics

    def impact_recovery_s(self, tol: float = 0.02) -> float:
        """Time from the impact until theta1 is back within tol of the reference for good
        (until the reference steps back)."""
        window = (self.t >= IMPACT_AT_S) & (self.t < STEP_BACK_S)
        err = np.abs(self.theta1 - self.theta1_ref)[window]
        outside = np.flatnonzero(err > tol)
        if outside.size == 0:
            return 0.0
        if outside[-1] == err.size - 1:
            return float("inf")
        return float(self.t[window][outside[-1] + 1] - IMPACT_AT_S)

    def lag_s(self) -> float:
        """Step task: time to 90 % of the step. Transport: the delay that best aligns theta1
        with its reference (cross-correlation of their changes)."""
        if self.task == "step":
            target = z_for_cart_yaw(YAW_STEP)[0]
            after = (self.t >= STEP_AT_S) & (self.t < STEP_BACK_S)
            reach = np.flatnonzero(after & (np.abs(self.theta1) >= 0.9 * abs(target)))
            return float(self.t[reach[0]] - STEP_AT_S) if reach.size else float("inf")
        dt = float(np.median(np.diff(self.t)))
        a, b = np.diff(self.theta1_ref), np.diff(self.theta1)
        shifts = np.arange(0, int(1.0 / dt))  # up to 1 s
        corr = [np.dot(a[: a.size - k], b[k:]) for k in shifts]
        return float(shifts[int(np.argmax(corr))] * dt)

    def metrics(self) -> dict:
        err = self.theta1 - self.theta1_ref
        finite = bool(np.all(np.isfinite(err)))
        return {
            "ok": bool(finite and not self.diverged and self.extra.get("reached", True)),
            "task": self.task,
            "controller": self.controller,
            "payload_kg": self.payload_kg,
            "rmse_rad": float(np.sqrt(np.mean(err**2))) if finite else float("inf"),
            "max_error_rad": float(np.max(np.abs(err))) if finite else float("inf"),
            "lag_s": self.lag_s() if finite else float("inf"),
            "diverged": self.diverged,
            "can_updates": self.can_updates,
            "real_time_factor": float(self.t[-1] / self.wall_s) if self.wall_s > 0 else None,
            **self.extra,
        }


def run_control(
    controller: str,
    payload_kg: float = 0.0,
    arm_failure: str | None = None,
    impact_n: float = 0.0,
    can_hz: float = CAN_HZ,
    duration_s: float = DURATION_S,
    reference=yaw_reference,
    payload_schedule=None,
    params: dict | None = None,
) -> ControlRun:
    """One run. `reference` maps time to the cart's yaw; `payload_schedule` maps time to the
    payload mass (kg), for a load put on and taken off during the run; `params`: the
    controller's parameters over its defaults."""
    drive = ArmDrive(controller, CONTROL_HZ, can_hz, arm_failure, **(params or {}))  # ValueError: a bad arm, rate, parameter
    if payload_schedule is not None:
        payload_kg = max(payload_kg, 1e-3)  # the payload body must exist to change its mass
    sim = CartPushSim(Scenario(payload_kg=payload_kg))
    model, data = sim.model, sim.data
    model.opt.timestep = 1.0 / CONTROL_HZ
    cart = model.body("cart_cart_link").id
    q = data.qpos[sim.arm_qpos].copy()
    dq = data.qvel[sim.arm_dof].copy()
    drive.reset(q, dq)
    if payload_schedule is not None:
        payload = model.body("payload").id
        unit_inertia = model.body_inertia[payload] / model.body_mass[payload]
    steps = int(duration_s * CONTROL_HZ)
    t_log, th, th_ref = np.zeros(steps), np.zeros(steps), np.zeros(steps)
    ff_log = np.zeros((steps, 6))
    diverged, warnings = False, []
    wall0 = time.perf_counter()
    for k in range(steps):
        t = k / CONTROL_HZ
        q = data.qpos[sim.arm_qpos]
        dq = data.qvel[sim.arm_dof]
        z_ref = z_for_cart_yaw(reference(t))
        if payload_schedule is not None:
            mass = max(payload_schedule(t), 1e-3)
            model.body_mass[payload] = mass
            model.body_inertia[payload] = unit_inertia * mass
        data.ctrl[sim.arm_act] = drive.torque(q, dq, z_ref, centred_psi()[3])
        apply_impact(model, data, cart, impact_n if IMPACT_AT_S <= t < IMPACT_AT_S + IMPACT_DURATION_S else 0.0)
        mujoco.mj_step(model, data)
        t_log[k], th[k], th_ref[k] = t, drive.controller.local_state["psi"][0], z_ref[0]
        ff_log[k] = drive.tau_ff
        if sim.diverged():
            diverged = True
            warnings.append(f"simulation diverged at t = {t:.3f} s (mjWARN_BADQACC)")
            t_log, th, th_ref, ff_log = t_log[: k + 1], th[: k + 1], th_ref[: k + 1], ff_log[: k + 1]
            break
    run = ControlRun(controller, payload_kg, t_log, th, th_ref, diverged, warnings, drive.can_updates, ff_log,
                     drive.hold_every, time.perf_counter() - wall0)
    if impact_n:  # the impact test: how long theta1 takes to come back, and how far it went
        run.extra = {"impact_n": impact_n, "impact_recovery_s": run.impact_recovery_s(),
                     "max_error_after_impact_rad": max_error_after_impact(t_log, th, th_ref)}
    return run


def run_regulation(controller: str, can_hz: float = CAN_HZ, params: dict | None = None) -> ControlRun:
    """The regulation experiment: +/-0.3 rad of cart yaw, 22.2 kg put on at 4 s, off at 10 s."""
    run = run_control(
        controller,
        can_hz=can_hz,
        duration_s=REGULATION_S,
        reference=regulation_reference,
        payload_schedule=lambda t: 22.2 if PAYLOAD_ON_S <= t < PAYLOAD_OFF_S else 0.0,
        params=params,
    )
    run.payload_kg, run.task = 22.2, "regulation"
    return run
