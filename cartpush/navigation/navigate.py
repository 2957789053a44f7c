"""``cartpush navigate``: a ROS map, the inflated costmap, Hybrid A* on the truck-trailer
model for the global path, and LF-MPC with CBF constraints from the map's obstacle points
(python-fcl) tracking it, closed loop in the kinematic simulator.

Pedestrians are seeded random walkers crossing the path, seen as obstacle points. Not yet
here (see the issue): the MuJoCo plant with the adaptive controller below the planner, the
shipped scenarios and their bench table.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cartpush.navigation.hybrid_astar import plan, to_reference
from cartpush.navigation.maps import Costmap, OccupancyMap
from cartpush.navigation.pedestrians import RADIUS as PED_RADIUS
from cartpush.navigation.pedestrians import Pedestrians
from cartpush.planning.cbf import capsule_sdf_batch
from cartpush.planning.geometry import GEOMETRY
from cartpush.planning.mpc import MpcPlanner
from cartpush.planning.obstacles import ObstacleSet
from cartpush.planning.tracking import run_tracking

GOAL_TOLERANCE_M, GOAL_TOLERANCE_RAD = 0.3, 0.35


def capsule_clearance(costmap: Costmap, centres_headings) -> np.ndarray:
    """Clearance (m) of capsules (x, y, heading) to the map's obstacles, per row."""
    s = np.linspace(-GEOMETRY.cap_half_length, GEOMETRY.cap_half_length, 7)
    ch = np.asarray(centres_headings, dtype=float)
    px = ch[:, 0:1] + s * np.cos(ch[:, 2:3])
    py = ch[:, 1:2] + s * np.sin(ch[:, 2:3])
    d = costmap.clearance(px.ravel(), py.ravel()).reshape(px.shape)
    return d.min(axis=1) - GEOMETRY.cap_radius


def run_navigation(occupancy: OccupancyMap, start, goal, planner: str = "lf-mpc", pedestrians: int = 0,
                   seed: int = 0, progress=None):
    costmap = Costmap.inflate(occupancy, 0.0)
    path = plan(costmap, start, goal)  # ValueError (in collision) or NoPathError
    reference = to_reference(path)
    obstacles = ObstacleSet(points=occupancy.occupied_points())
    mpc = MpcPlanner(planner)
    walkers = Pedestrians(costmap, np.array(path), pedestrians, seed)
    log = []

    def moving(t):
        p = walkers.advance_to(t)
        log.append(p)
        return p

    run = run_tracking(reference, mpc, obstacles, settle_s=8.0, progress=progress, moving=moving)
    clear = np.minimum(capsule_clearance(costmap, run.cart), capsule_clearance(costmap, run.base))
    if pedestrians:
        g = GEOMETRY
        for k, ped in enumerate(log):  # the pedestrians as discs of RADIUS
            for body in (run.cart[k], run.base[k]):
                d = capsule_sdf_batch(body[:2], body[2], ped, g.cap_half_length, g.cap_radius) - PED_RADIUS
                clear[k] = min(clear[k], float(d.min()))
    end = run.cart[-1]
    reached = bool(math.hypot(end[0] - goal[0], end[1] - goal[1]) < GOAL_TOLERANCE_M
                   and abs(math.remainder(end[2] - goal[2], 2 * math.pi)) < GOAL_TOLERANCE_RAD)
    collisions = int((clear[0] < 0) + np.sum((clear[1:] < 0) & (clear[:-1] >= 0)))
    m = run.metrics()
    metrics = {
        "ok": bool(reached and collisions == 0),
        "reached": reached,
        "collisions": collisions,
        "min_clearance_m": float(clear.min()),
        "duration_s": float(run.t[-1]),
        "path_length_m": float(np.sum(np.hypot(*np.diff(run.cart[:, :2], axis=0).T))),
        "global_path_length_m": float(np.sum(np.hypot(*np.diff(np.array(path)[:, :2], axis=0).T))),
        "planner": planner,
        "planner_hz_median": float(1e3 / np.median(run.solve_ms)),
        "solver_failures": m["solver_failures"],
        "simulation": "kinematic",
        "pedestrians": pedestrians,
        "seed": seed,
    }
    return metrics, run, np.array(path)


def plot_navigation(occupancy: OccupancyMap, run, path, out_dir: Path) -> Path:
    from cartpush.report.plots import PLANNER_COLOURS, _save, draw_run, plt

    fig, ax = plt.subplots(figsize=(8, 6))
    pts = occupancy.occupied_points()
    ax.plot(pts[:, 0], pts[:, 1], "s", color="0.2", ms=2)
    ax.plot(path[:, 0], path[:, 1], "k--", lw=1, label="Hybrid A* (TT) path")
    draw_run(ax, run, PLANNER_COLOURS.get(run.planner, "tab:cyan"), poses_every_s=3.0)
    ax.set_aspect("equal")
    ax.legend(fontsize=8, loc="best")
    ax.set_title("navigation: global path, cart (solid), base (dotted), footprints every 3 s")
    return _save(fig, Path(out_dir) / "navigation.png", 120)
