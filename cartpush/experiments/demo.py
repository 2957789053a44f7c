"""``cartpush demo``: the narrow-space U-turn of the paper, end to end on the default stack.

A 3.2 m wide dead-end corridor; the cart starts facing the dead end and must end turned
around, 1.4 m to the side: a U-turn of 0.7 m radius, tighter than the 1.8 m robot-cart chain
could make rigidly. The reference is that path, sparse; LF-MPC (FATROP) with CBF constraints
from the walls' nearest points (python-fcl) plans every 0.1 s; the kinematic simulator
executes. (The global path comes from Hybrid A* once the navigation pipeline lands.)
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cartpush.planning.cbf import capsule_sdf_batch
from cartpush.planning.geometry import GEOMETRY
from cartpush.planning.mpc import MpcPlanner
from cartpush.planning.obstacles import ObstacleSet
from cartpush.planning.references import Reference, _from_path
from cartpush.planning.tracking import run_tracking, tracking_error

# Walls as boxes (cx, cy, yaw, size_x, size_y): the corridor y in [-0.9, 2.3], dead end at x = 3.2.
WALLS = [
    (1.0, -1.0, 0.0, 8.0, 0.2),
    (1.0, 2.4, 0.0, 8.0, 0.2),
    (3.3, 0.7, 0.0, 0.2, 3.6),
]
START = np.array([0.0, 0.0, 0.0])
GOAL = np.array([0.0, 1.4, math.pi])
TURN_CENTRE = (1.6, 0.7)
TURN_RADIUS = 0.7
GOAL_TOLERANCE = 0.15  # tracking error e at the goal


def u_turn_reference() -> Reference:
    """Out along y = 0, a half circle about TURN_CENTRE, back along y = 1.2 to the goal."""
    cx, cy = TURN_CENTRE
    out = np.column_stack([np.linspace(0.0, cx, 40, endpoint=False), np.zeros(40)])
    a = np.linspace(-math.pi / 2, math.pi / 2, 60, endpoint=False)
    arc = np.column_stack([cx + TURN_RADIUS * np.cos(a), cy + TURN_RADIUS * np.sin(a)])
    back = np.column_stack([np.linspace(cx, GOAL[0], 40), np.full(40, GOAL[1])])
    ref = _from_path("narrow_u_turn", np.vstack([out, arc, back]), 0.0, 0, speed=0.25)
    poses = ref.poses.copy()
    poses[-1] = GOAL  # end exactly at the goal pose
    return Reference(ref.name, ref.t, poses, start=START)


def wall_samples(step: float = 0.05) -> np.ndarray:
    """Points along the walls' inner faces (for clearance and drawing)."""
    pts = []
    for cx, cy, _, sx, sy in WALLS:
        xs = np.arange(cx - sx / 2, cx + sx / 2 + 1e-9, step)
        ys = np.arange(cy - sy / 2, cy + sy / 2 + 1e-9, step)
        for x in xs:
            pts += [(x, cy - sy / 2), (x, cy + sy / 2)]
        for y in ys:
            pts += [(cx - sx / 2, y), (cx + sx / 2, y)]
    return np.array(pts)


def clearance(run, points) -> np.ndarray:
    """Signed distance from the cart and base capsules to the walls, per time step."""
    g = GEOMETRY
    out = []
    for c, b in zip(run.cart, run.base):
        d_c = capsule_sdf_batch(c[:2], c[2], points, g.cap_half_length, g.cap_radius).min()
        d_b = capsule_sdf_batch(b[:2], b[2], points, g.cap_half_length, g.cap_radius).min()
        out.append(min(d_c, d_b))
    return np.array(out)


def run_demo(out: Path, progress=None) -> dict:
    from cartpush.report.files import write_metrics
    from cartpush.report.plots import plot_demo

    ref = u_turn_reference()
    planner = MpcPlanner("lf-mpc")
    obstacles = ObstacleSet(boxes=WALLS)
    run = run_tracking(ref, planner, obstacles, settle_s=6.0, progress=progress)
    walls = wall_samples()
    clear = clearance(run, walls)
    to_goal = tracking_error(GOAL, run.cart)
    inside = to_goal < GOAL_TOLERANCE
    reached = bool(inside[-1])
    # the time from which the cart stays at the goal
    reached_at = np.flatnonzero(~inside)[-1] + 1 if not inside.all() else 0
    collisions = int(np.sum((clear[1:] < 0.0) & (clear[:-1] >= 0.0)) + (clear[0] < 0.0))
    ticks_ms = np.asarray(run.solve_ms)
    metrics = {
        "ok": bool(reached and collisions == 0),
        "scenario": "narrow_u_turn",
        "simulation": "kinematic",
        "planner": "lf-mpc",
        "solver": planner.solver_name,
        "reached": reached,
        "collisions": collisions,
        "min_clearance_m": float(clear.min()),
        "duration_s": float(run.t[min(reached_at, len(run.t) - 1)]) if reached else float(run.t[-1]),
        "path_length_m": float(np.sum(np.hypot(*np.diff(run.cart[:, :2], axis=0).T))),
        "planner_hz_median": float(1e3 / np.median(ticks_ms)),
        "final_goal_error": float(to_goal[-1]),
        "cusps": run.metrics()["cusps"],
        "solver_failures": run.metrics()["solver_failures"],
    }
    out.mkdir(parents=True, exist_ok=True)
    metrics["figures"] = [p.name for p in plot_demo(run, walls, clear, out)]
    write_metrics(out, metrics)
    return metrics
