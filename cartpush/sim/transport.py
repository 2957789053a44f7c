"""The paper's motion-execution experiment under payloads, on the whole stack: LF-MPC pushes
the cart through 10 sparse waypoints of a zig-zag (sharp turns load the cart's steering
through the arms) on the MuJoCo robot, and the arm controller under test tracks the planned
local coordinates. The score is the RMSE of theta1 (and theta2) against the planner's desired
values, as the paper's single-arm transport experiment measures it; ``arm_failure`` switches
one arm off."""

from __future__ import annotations

import numpy as np

from cartpush.planning.mpc import MpcPlanner
from cartpush.planning.references import Reference, _from_path
from cartpush.planning.tracking import run_tracking
from cartpush.sim.push_plant import MujocoPushPlant

WAYPOINTS = 10


def transport_reference() -> Reference:
    """10 waypoints, 0.5 m apart, zig-zagging +/-0.35 m: turns of about 70 degrees."""
    x = np.arange(WAYPOINTS) * 0.5
    y = np.where(np.arange(WAYPOINTS) % 2 == 0, 0.0, 0.35)
    ref = _from_path("transport", np.column_stack([x, y]), 0.0, 0, speed=0.25)
    return Reference(ref.name, ref.t, ref.poses, start=np.array([0.0, 0.0, 0.0]))


def run_transport(controller: str, payload_kg: float = 0.0, arm_failure: str | None = None,
                  planner: MpcPlanner | None = None) -> dict:
    plants = []

    def make(cart_pose):
        plants.append(MujocoPushPlant(cart_pose, controller, payload_kg, arm_failure=arm_failure))
        return plants[-1]

    planner = planner or MpcPlanner("lf-mpc")
    run = run_tracking(transport_reference(), planner, settle_s=3.0, plant=make)
    plant = plants[0]
    z = np.array(plant.z_log)
    e1, e2 = z[:, 2] - z[:, 1], z[:, 4] - z[:, 3]
    m = run.metrics()
    return {
        "ok": bool(plant.failure is None and m["ok"] and np.all(np.isfinite(z))),
        "controller": controller,
        "payload_kg": payload_kg,
        "arm_failure": arm_failure,
        "rmse_rad": float(np.sqrt(np.mean(e1**2))),
        "max_error_rad": float(np.max(np.abs(e1))),
        "rmse_theta2_rad": float(np.sqrt(np.mean(e2**2))),
        "cart_mean_error": m["mean_error"],
        "cart_final_error": m["final_error"],
        "failure": plant.failure,
        "trace": z,
    }
