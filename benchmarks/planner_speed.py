"""LF-MPC solve time, the paper's configuration (CasADi + IPOPT) against ours (FATROP on
compiled functions), on the same closed-loop run and the same problem (CBF rows on every
stage), one row per number of CBF points per capsule: N = 50; with 5 per capsule (the
paper's setting) 10 posts beside the path, with 10 per capsule (what a scan gives: many
points) 40 posts. Beside them, ours with the CBF rows on the first 10 stages only (the
`cbf_horizon` option: faster, but it cannot plan round an obstacle on the reference, see
ocp.OcpConfig). Prints one JSON object.

    python benchmarks/planner_speed.py [--reference sharp_sine] [--n-obs 5,10]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from cartpush.planning.mpc import MpcPlanner
from cartpush.planning.obstacles import ObstacleSet
from cartpush.planning.ocp import OcpConfig
from cartpush.planning.references import GENERATORS
from cartpush.planning.solvers import DEFAULT_SOLVER, PAPER_SOLVER
from cartpush.planning.tracking import run_tracking


def obstacles_along(ref, count=10, offset=1.1, seed=3) -> ObstacleSet:
    """`count` posts beside the reference path, alternately left and right of it."""
    rng = np.random.default_rng(seed)
    idx = np.linspace(2, len(ref.poses) - 3, count).astype(int)
    pts = []
    for j, i in enumerate(idx):
        x, y, th = ref.poses[i]
        side = 1 if j % 2 == 0 else -1
        d = offset + rng.uniform(-0.1, 0.1)
        pts.append([x - side * d * np.sin(th), y + side * d * np.cos(th)])
    return ObstacleSet(points=pts)


POSTS = {5: 10, 10: 40}  # CBF points per capsule -> posts beside the path
SHORT_CBF_HORIZON = 10  # stages


def measure(solver: str, ref, obstacles, horizon: int, n_obs: int, cbf_horizon) -> dict:
    config = OcpConfig(horizon=horizon, n_obs=n_obs, cbf_horizon=cbf_horizon)
    planner = MpcPlanner("lf-mpc", solver, config=config)
    run = run_tracking(ref, planner, obstacles)
    m = run.metrics()
    return {
        "solver": solver,
        "cbf_stages": planner.ocp.cbf_stages,
        "median_ms": round(float(np.median(run.solve_ms)), 3),
        "p95_ms": round(float(np.percentile(run.solve_ms, 95)), 3),
        "mean_error": m["mean_error"],
        "solver_failures": m["solver_failures"],
        "ticks": len(run.solve_ms),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reference", default="sharp_sine", choices=list(GENERATORS))
    parser.add_argument("--horizon", type=int, default=50)
    parser.add_argument("--n-obs", default="5,10", help="CBF points per capsule, one row each")
    args = parser.parse_args()
    ref = GENERATORS[args.reference]()
    rows = []
    for n_obs in (int(v) for v in args.n_obs.split(",")):
        obstacles = obstacles_along(ref, count=POSTS.get(n_obs, 4 * n_obs))
        ours = measure(DEFAULT_SOLVER, ref, obstacles, args.horizon, n_obs, OcpConfig.cbf_horizon)
        ours_short = measure(DEFAULT_SOLVER, ref, obstacles, args.horizon, n_obs, SHORT_CBF_HORIZON)
        paper = measure(PAPER_SOLVER, ref, obstacles, args.horizon, n_obs, None)
        rows.append({
            "cbf_points_per_capsule": n_obs,
            "obstacle_points": len(obstacles),
            "ours": ours,
            f"ours_cbf_horizon_{SHORT_CBF_HORIZON}": ours_short,
            "paper": paper,
            "speedup": round(paper["median_ms"] / ours["median_ms"], 2),
            "error_ratio": round(ours["mean_error"] / paper["mean_error"], 4),
        })
    print(json.dumps({"horizon": args.horizon, "reference": args.reference, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
