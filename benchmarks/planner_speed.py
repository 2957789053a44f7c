"""LF-MPC solve time, the paper's configuration (CasADi + IPOPT) against ours (the default,
the checked real-time iteration, and FATROP on compiled functions), on the same closed-loop run and the same problem (CBF rows on every
stage), one row per number of CBF points per capsule: N = 50; with 5 per capsule (the
paper's setting) 10 posts beside the path, with 10 per capsule (what a scan gives: many
points) 40 posts. Beside them, ours with the CBF rows on the first 10 stages only (the
`cbf_horizon` option: faster, but it cannot plan round an obstacle on the reference, see
ocp.OcpConfig), and ours as a real-time iteration (`rti`: one Gauss-Newton step a tick on
the same problem, its QP solved by cartpush's Riccati interior-point solver; see
planning/rti.py). Every row solves the paper's cost (r_reverse = 0): with LF-MPC's reversal
penalty the cart is trapped among these posts (sharp sine, 10 points per capsule: 225 of 540
solves fail and the mean error is 5.2 against 0.03), which would time failing solves, not
the solver. Ours are measured `--repeats` times (3), interleaved (fatrop, its short CBF
horizon, rti, fatrop, ...), and each row reports the median of the runs' medians beside every
run's: the 2-core machine's speed drifts by up to 1.7x within minutes (the same RTI run took
1.6 and 2.7 ms median an hour apart), and one run of ours lasts about a second. The paper's
IPOPT, minutes a run, is measured once. Prints one JSON object.

    python benchmarks/planner_speed.py [--reference sharp_sine] [--n-obs 5,10] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cartpush.planning.mpc import MpcPlanner
from cartpush.planning.obstacles import posts_along
from cartpush.planning.ocp import OcpConfig
from cartpush.planning.references import GENERATORS
from cartpush.planning.solvers import DEFAULT_SOLVER, PAPER_SOLVER
from cartpush.planning.tracking import run_tracking


POSTS = {5: 10, 10: 40}  # CBF points per capsule -> posts beside the path
SHORT_CBF_HORIZON = 10  # stages
PAPER_COST = 0.0  # OcpConfig.r_reverse: no reversal penalty


class _Timed:
    """A callable (or an object's `solve` or `evaluate`) that adds each call's wall time to a
    list; anything else is the inner object's."""

    def __init__(self, inner, times: list):
        self.inner, self.times = inner, times

    def _timed(self, fn, *args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        self.times.append((time.perf_counter() - t0) * 1e3)
        return out

    def __call__(self, *args, **kwargs):
        return self._timed(self.inner, *args, **kwargs)

    def solve(self, *args, **kwargs):
        return self._timed(self.inner.solve, *args, **kwargs)

    def evaluate(self, *args, **kwargs):
        return self._timed(self.inner.evaluate, *args, **kwargs)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def measure(solver: str, ref, obstacles, horizon: int, n_obs: int, cbf_horizon) -> dict:
    config = OcpConfig(horizon=horizon, n_obs=n_obs, cbf_horizon=cbf_horizon, r_reverse=PAPER_COST)
    planner = MpcPlanner("lf-mpc", solver, config=config)
    parts = {"linearisation": [], "qp": [], "check": []}
    if solver == "rti":  # the floor: each piece of a step timed alone
        rti = planner.warm_solver
        rti.linearize = _Timed(rti.linearize, parts["linearisation"])
        rti.qp = _Timed(rti.qp, parts["qp"])
        rti.check = _Timed(rti.check, parts["check"])
    run = run_tracking(ref, planner, obstacles)
    m = run.metrics()
    out = {
        "solver": solver,
        "cbf_stages": planner.ocp.cbf_stages,
        "median_ms": round(float(np.median(run.solve_ms)), 3),
        "p95_ms": round(float(np.percentile(run.solve_ms, 95)), 3),
        "p99_ms": round(float(np.percentile(run.solve_ms, 99)), 3),
        "mean_error": m["mean_error"],
        "solver_failures": m["solver_failures"],
        "ticks": len(run.solve_ms),
    }
    if solver == "rti":
        rti_ticks = [t for t, mode in zip(run.solve_ms, run.modes) if mode == "rti"]
        out["modes"] = {mode: run.modes.count(mode) for mode in sorted(set(run.modes))}
        out["rti_tick_median_ms"] = round(float(np.median(rti_ticks)), 3)
        out["floor_median_ms"] = {k: round(float(np.median(v)), 3) for k, v in parts.items() if v}
        # one step's floor: its linearisation and its QP, nothing else
        out["floor_median_ms"]["step"] = round(out["floor_median_ms"]["linearisation"]
                                               + out["floor_median_ms"]["qp"], 3)
    return out


def repeated(runs: list[dict]) -> dict:
    """One row of ours from interleaved runs: the median of their medians, each run's beside."""
    first = runs[0]
    assert all(np.isclose(r["mean_error"], first["mean_error"], rtol=1e-9) for r in runs), "the runs differ"
    return {**first, "median_ms": round(float(np.median([r["median_ms"] for r in runs])), 3),
            "p95_ms": round(float(np.median([r["p95_ms"] for r in runs])), 3),
            "p99_ms": round(float(np.median([r["p99_ms"] for r in runs])), 3),
            "runs_median_ms": [r["median_ms"] for r in runs]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reference", default="sharp_sine", choices=list(GENERATORS))
    parser.add_argument("--horizon", type=int, default=50)
    parser.add_argument("--n-obs", default="5,10", help="CBF points per capsule, one row each")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved runs of each of ours (at least 1)")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    ref = GENERATORS[args.reference]()
    rows = []
    for n_obs in (int(v) for v in args.n_obs.split(",")):
        obstacles = posts_along(ref, count=POSTS.get(n_obs, 4 * n_obs))
        variants = {"fatrop": ("fatrop", OcpConfig.cbf_horizon), "short": ("fatrop", SHORT_CBF_HORIZON),
                    "rti": ("rti", OcpConfig.cbf_horizon)}
        runs = {k: [] for k in variants}
        for _ in range(args.repeats):
            for k, (solver, cbf_horizon) in variants.items():
                runs[k].append(measure(solver, ref, obstacles, args.horizon, n_obs, cbf_horizon))
        fatrop, fatrop_short, rti = (repeated(runs[k]) for k in variants)
        paper = measure(PAPER_SOLVER, ref, obstacles, args.horizon, n_obs, None)
        rows.append({
            "cbf_points_per_capsule": n_obs,
            "obstacle_points": len(obstacles),
            "ours_rti": rti,
            "ours_fatrop": fatrop,
            f"ours_fatrop_cbf_horizon_{SHORT_CBF_HORIZON}": fatrop_short,
            "paper": paper,
            "rti_speedup": round(paper["median_ms"] / rti["median_ms"], 2),
            "rti_error_ratio": round(rti["mean_error"] / paper["mean_error"], 4),
            "fatrop_speedup": round(paper["median_ms"] / fatrop["median_ms"], 2),
            "fatrop_error_ratio": round(fatrop["mean_error"] / paper["mean_error"], 4),
        })
    print(json.dumps({"horizon": args.horizon, "reference": args.reference, "default_solver": DEFAULT_SOLVER,
                      "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
