"""The MuJoCo plant's physics steps between two planner commands: in C++ (``ArmDrive.steps``,
what the plant runs) beside the per-step loop in Python it replaced (the controller and the
motors' MIT law written out in numpy, ``mujoco.mj_step`` once a step), on one plan from one
start, interleaved, with the floor beside them: ``mujoco.mj_step`` alone, the physics without
a controller. Reports ms of wall time per simulated second (real time is 1000). Prints JSON.

    python benchmarks/mujoco_plant.py [--seconds S] [--repeats R]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import mujoco
import numpy as np

from cartpush.planning.models import THETA1_MAX, THETA2_MAX, make_model
from cartpush.robot_interface import LocalPlan
from cartpush.sim.push_plant import COMMAND_EVERY, MujocoPushPlant

START = (0.0, 0.0, 0.3)
PLAN = (np.array([0.25, 0.3]), 0.1)  # leader-follower inputs (v, w) for 0.1 s: a turning push


class PythonDrive:
    """The drive's law step by step in numpy, as the plant's Python loop had it."""

    def __init__(self, controller, hold_every, limits, dead):
        self.c, self.hold_every, self.limits, self.dead = controller, hold_every, limits, dead
        self.ticks, self.mit = 0, None

    def torque(self, q, dq, z, length, dt):
        self.c.step(q, dq, z, length, dt, observe_command=False)
        if self.ticks % self.hold_every == 0:
            imp = self.c.impedance
            self.mit = (imp["q_d"], imp["dq_d"], imp["kp"], imp["kd"], imp["tau_ff"])
        self.ticks += 1
        q_d, dq_d, kp, kd, tau_ff = self.mit
        tau = np.minimum(np.maximum(kp * (q_d - q) + kd * (dq_d - dq) + tau_ff, -self.limits), self.limits)
        tau[self.dead] = 0.0
        self.c.observe(tau, dt)
        return tau


def python_steps(plant: MujocoPushPlant, drive: PythonDrive, plan: LocalPlan) -> None:
    """`plant.execute(plan)` as the Python loop did it: every physics step from here."""
    m, d, sim, dt = plant.sim.model, plant.sim.data, plant.sim, plant.drive.dt
    for k in range(int(round(plan.duration / dt))):
        if k % COMMAND_EVERY == 0:
            v0, w0, w1, w2 = plan.commands(plant.model_state(plan.model))
            half = 0.5 * sim.wheel_separation * w0
            d.ctrl[sim.wheel_act] = [(v0 - half) / sim.wheel_radius, (v0 + half) / sim.wheel_radius]
        z = plant.z_ref
        z[0] = min(max(z[0] + float(w1) * dt, -THETA1_MAX), THETA1_MAX)
        z[1] = min(max(z[1] + float(w2) * dt, -THETA2_MAX), THETA2_MAX)
        d.ctrl[sim.arm_act] = drive.torque(d.qpos[sim.arm_qpos], d.qvel[sim.arm_dof], z, plant.grasp_width, dt)
        mujoco.mj_step(m, d)
        plant.t += dt


def python_plant() -> tuple[MujocoPushPlant, PythonDrive]:
    plant = MujocoPushPlant(START)
    drv = plant.drive
    return plant, PythonDrive(drv.controller, drv.hold_every, np.asarray(drv.limits), np.zeros(6, dtype=bool))


def _ms_per_s(run, seconds: float) -> float:
    t0 = time.perf_counter()
    run()
    return (time.perf_counter() - t0) * 1e3 / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=3.0, help="simulated seconds a run")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    plan = LocalPlan(make_model("leader_follower"), *PLAN)
    ticks = int(round(args.seconds / plan.duration))
    times = {"cpp_steps": [], "python_steps": [], "mj_step_alone": []}
    for _ in range(args.repeats):  # interleaved: the machine's speed drifts
        ours = MujocoPushPlant(START)
        times["cpp_steps"].append(_ms_per_s(lambda: [ours.execute(plan) for _ in range(ticks)], args.seconds))
        theirs, drive = python_plant()
        times["python_steps"].append(
            _ms_per_s(lambda: [python_steps(theirs, drive, plan) for _ in range(ticks)], args.seconds))
        bare = MujocoPushPlant(START)
        n = int(round(args.seconds / bare.drive.dt))
        times["mj_step_alone"].append(_ms_per_s(lambda: mujoco.mj_step(bare.sim.model, bare.sim.data, nstep=n),
                                                args.seconds))
        same = np.array_equal(ours.sim.data.qpos, theirs.sim.data.qpos)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(json.dumps({
        "simulated_s_per_run": args.seconds, "repeats": args.repeats,
        "baseline": "python_steps: the per-step loop in Python the plant had before ArmDrive.steps",
        "ms_per_simulated_s": {k: round(v, 1) for k, v in med.items()},
        "runs_ms_per_simulated_s": {k: [round(x, 1) for x in v] for k, v in times.items()},
        "speedup": round(med["python_steps"] / med["cpp_steps"], 2),
        "controller_and_law_ms_per_simulated_s": {
            "cpp": round(med["cpp_steps"] - med["mj_step_alone"], 1),
            "python": round(med["python_steps"] - med["mj_step_alone"], 1)},
        "same_trajectory": bool(same),
    }, indent=2))


if __name__ == "__main__":
    main()
