"""``cartpush demo``: the narrow-space U-turn of the paper, end to end on the default stack.

The shipped ``narrow_u_turn`` map (a dead-end corridor with a pillar): Hybrid A* on the
truck-trailer model plans the global path, LF-MPC (FATROP) with CBF constraints from the
nearest points (python-fcl) of the robot's simulated 2-D scan replans every 0.1 s, and the
GOB controller at 3 kHz
drives the arms of the MuJoCo robot pushing the cart, its commands reaching the motors at the
CAN rate. Writes metrics.json, navigation.png and navigation.gif.
"""

from __future__ import annotations

from pathlib import Path

from cartpush.navigation.maps import load_map
from cartpush.navigation.navigate import run_navigation
from cartpush.navigation.scenarios import SCENARIOS
from cartpush.sim.robots import robot_factory

SCENARIO = "narrow_u_turn"


def run_demo(out: Path, progress=None, status=None) -> dict:
    from cartpush.navigation.figures import navigation_figures
    from cartpush.report.files import write_metrics

    scenario = SCENARIOS[SCENARIO]
    occupancy = load_map(scenario.map_path)
    start, goal = scenario.route()
    metrics, run, path, peds = run_navigation(occupancy, start, goal, progress=progress,
                                               status=status, robot=robot_factory("mujoco", occupancy))
    metrics = {"scenario": SCENARIO, **metrics}
    out.mkdir(parents=True, exist_ok=True)
    metrics["figures"] = [p.name for p in navigation_figures(occupancy, run, path, out, metrics, goal, peds)]
    write_metrics(out, metrics)
    return metrics
