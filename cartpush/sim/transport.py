"""The paper's motion-execution experiment under payloads, on the whole stack: LF-MPC pushes
the cart through 10 sparse waypoints of a zig-zag (its sharp turns load the cart's steering
through the arms) on the MuJoCo robot, and the arm controller under test tracks the planned
local coordinates, at 3 kHz with MIT commands at the CAN rate. The score is theta1 against
the planner's desired theta1 (the reference the controller is given), as the paper's
single-arm transport experiment measures it; ``arm_failure`` switches one arm off."""

from __future__ import annotations

import time

import numpy as np

from cartpush.planning.mpc import MpcPlanner
from cartpush.planning.references import Reference, _from_path
from cartpush.planning.tracking import run_tracking
from cartpush.sim.control_experiment import ControlRun, max_error_after_impact
from cartpush.sim.push_plant import PlantFactory

WAYPOINTS = 10


def transport_reference() -> Reference:
    """10 waypoints, 0.5 m apart, zig-zagging by 0.35 m: turns of about 70 degrees."""
    x = np.arange(WAYPOINTS) * 0.5
    y = np.where(np.arange(WAYPOINTS) % 2 == 0, 0.0, 0.35)
    ref = _from_path("transport", np.column_stack([x, y]), 0.0, 0, speed=0.25)
    return Reference(ref.name, ref.t, ref.poses, start=np.array([0.0, 0.0, 0.0]))


def run_transport(controller: str, payload_kg: float = 0.0, arm_failure: str | None = None,
                  can_hz: float | None = None, planner: MpcPlanner | None = None, impact_n: float = 0.0,
                  params: dict | None = None) -> ControlRun:
    """One transport run; `impact_n` pushes the cart sideways at IMPACT_AT_S (the largest
    theta1 error in the second after it is reported); `params`: the controller's parameters
    over its defaults."""
    make = PlantFactory(controller=controller, payload_kg=payload_kg, arm_failure=arm_failure, impact_n=impact_n,
                        params=params, **({} if can_hz is None else {"can_hz": can_hz}))
    wall0 = time.perf_counter()
    run = run_tracking(transport_reference(), planner or MpcPlanner("lf-mpc"), settle_s=3.0, plant=make)
    plant = make.plant
    z = np.array(plant.z_log)  # (t, theta1_ref, theta1, theta2_ref, theta2)
    m = run.metrics()
    e2 = z[:, 4] - z[:, 3]
    # why the run ended early: the plant's own stop, or the loop's (the arms out of reach)
    stopped = [f for f in dict.fromkeys((plant.failure, run.failure)) if f]
    out = ControlRun(controller, payload_kg, z[:, 0], z[:, 2], z[:, 1], plant.failure is not None,
                     stopped, plant.drive.can_updates, None, plant.drive.hold_every,
                     time.perf_counter() - wall0, task="transport")
    out.extra = {"arm_failure": arm_failure, "rmse_theta2_rad": float(np.sqrt(np.mean(e2**2))),
                 "cart_mean_error": m["mean_error"], "cart_final_error": m["final_error"],
                 "reached": bool(m["ok"]), "impact_n": impact_n}
    if impact_n:
        out.extra["max_error_after_impact_rad"] = max_error_after_impact(z[:, 0], z[:, 2], z[:, 1])
    return out
