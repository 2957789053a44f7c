"""The shipped navigation scenarios: the maps are what the module draws, the start and goal
poses are free, and the global planner finds every route."""

import numpy as np
import pytest

from cartpush.navigation.global_planner import plan_path
from cartpush.navigation.hybrid_astar import footprint_clear
from cartpush.navigation.costmap import Costmap
from cartpush.navigation.maps import load_map
from cartpush.navigation.scenarios import SCENARIOS, write_scenario_maps


def test_shipped_maps_are_the_drawn_ones(tmp_path):
    write_scenario_maps(tmp_path)
    for s in SCENARIOS.values():
        for ext in ("yaml", "pgm"):
            assert (tmp_path / f"{s.name}.{ext}").read_bytes() == s.map_path.with_suffix(f".{ext}").read_bytes(), s.name


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_scenario_has_a_global_path(name):
    s = SCENARIOS[name]
    occupancy = load_map(s.map_path)
    costmap = Costmap.inflate(occupancy, 0.0)
    assert footprint_clear(costmap, [*s.start, 0.0]) and footprint_clear(costmap, [*s.goal, 0.0])
    path = plan_path(costmap, s.start, s.goal)  # the tight U-turn's: a maneuver with the arms
    assert np.hypot(*(path[-1, :2] - s.goal[:2])) < 0.3
    assert np.all(np.abs(path[:, 3]) <= 0.6)  # no jackknife


def test_the_u_turn_corridor_is_too_narrow_for_a_rigid_turn():
    """The chain turning rigidly (arms centred) at the truck-trailer model's steady radius
    sweeps more than the corridor's width: the U-turn needs the arms."""
    from cartpush.planning.geometry import GEOMETRY as G

    s = SCENARIOS["narrow_u_turn"]
    width = s.size[1] - 2 * 0.2
    radius = G.l1 / np.tan(0.2)  # the cart's turning radius at the steady steering limit
    swept = 2 * np.hypot(radius + G.cart_cap_radius, G.cap_half_length + G.cart_cap_radius)
    assert swept > width - 1.0


# The other two shipped scenarios run through the command line with the same checks: the
# narrow U-turn is the demo's (tests/test_commands.py), the tight one the maneuver's
# (tests/test_maneuver.py).
THROUGH_THE_CLI = ("narrow_u_turn", "tight_u_turn")


@pytest.mark.parametrize("name", [n for n in SCENARIOS if n not in THROUGH_THE_CLI])
@pytest.mark.slow
def test_the_proposed_stack_runs_each_scenario(name):
    """Hybrid A* -> LF-MPC with CBF from the simulated scan -> GOB on the MuJoCo robot, from
    the shipped files."""
    from cartpush.navigation.navigate import NavigationSettings, run_navigation
    from cartpush.sim.robots import robot_factory

    s = SCENARIOS[name]
    occupancy = load_map(s.map_path)
    m, run, path, peds = run_navigation(occupancy, s.start, s.goal, NavigationSettings(pedestrians=s.pedestrians),
                                        robot=robot_factory("mujoco", occupancy))
    assert m["ok"] and m["reached"] and m["collisions"] == 0 and m["failure"] is None, m
    assert m["simulation"] == "mujoco" and m["replans"] == 0
    assert m["planner_hz_median"] > 100.0 and m["cart_slip_max_mps"] < 0.05
    assert peds.shape == (len(run.t), s.pedestrians, 2)
