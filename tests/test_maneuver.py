"""Planning with the arms: where the truck-trailer search finds no U-turn, the maneuver on the
leader-follower model does; checked against the walls with the navigation's own clearance
measure, against the wheels' no-slip constraints from the geometry alone, and end to end on
MuJoCo with the default stack in the shipped 3.2 m dead end."""

import json

import numpy as np
import pytest

from cartpush.experiments.corridor_sweep import dead_end, poses
from cartpush.navigation.costmap import Costmap
from cartpush.navigation.global_planner import plan_path
from cartpush.navigation.hybrid_astar import NoPathError, plan_clear
from cartpush.navigation.maneuver import ManeuverError, plan_maneuver
from cartpush.navigation.navigate import capsule_clearance
from cartpush.navigation.scenarios import SCENARIOS
from cartpush.planning.geometry import GEOMETRY, base_from_cart
from cartpush.planning.models import HEADING_MAX, THETA1_MAX, THETA2_MAX
from cartpush.planning.tracking import count_cusps


def _slip(poses_):
    """Sideways travel over travel: 0 for a body whose wheels roll without slipping."""
    d = np.diff(poses_[:, :2], axis=0)
    h = poses_[:-1, 2]
    return np.abs(-np.sin(h) * d[:, 0] + np.cos(h) * d[:, 1]).sum() / np.hypot(*d.T).sum()


@pytest.fixture(scope="module")
def dead_end_3m2():
    costmap = Costmap.inflate(dead_end(3.2))
    start, goal = poses(3.2)
    return costmap, start, goal, plan_maneuver(costmap, start, goal, 60.0)


def test_the_truck_trailer_search_finds_no_u_turn_in_3_2_m(dead_end_3m2):
    costmap, start, goal, _ = dead_end_3m2
    with pytest.raises(NoPathError, match="^no path: every reachable state was searched$"):
        plan_clear(costmap, start, goal)


def test_a_maneuver_with_the_arms_turns_round_in_3_2_m(dead_end_3m2):
    costmap, start, goal, path = dead_end_3m2
    np.testing.assert_allclose(path[0], [*start, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(path[-1, :3], goal, atol=1e-6)
    th1, th2 = path[:, 3], path[:, 4]
    assert np.all(np.abs(th1) <= THETA1_MAX + 1e-6) and np.all(np.abs(th2) <= THETA2_MAX + 1e-6)
    assert np.all(np.abs(th1 + th2) <= HEADING_MAX + 1e-6)
    assert np.abs(th2).max() > 0.5  # the second joint does the work the truck-trailer model lacks
    base = np.array([base_from_cart(p[:3], p[3], p[4]) for p in path])
    cart_capsule, base_capsule = GEOMETRY.capsules
    # both bodies keep the local planner's d_safe from the walls (the navigation's own measure)
    assert capsule_clearance(costmap, path[:, :3], cart_capsule).min() >= GEOMETRY.d_safe
    assert capsule_clearance(costmap, base, base_capsule).min() >= GEOMETRY.d_safe
    # cart and base roll on their wheels (to the discretisation); the straight guess slides
    guess = np.linspace([*start], [goal[0], goal[1], np.pi], len(path))
    assert _slip(path[:, :3]) < 0.05 and _slip(base) < 0.05 and _slip(guess) > 0.5
    assert count_cusps(np.arange(len(path)) * 0.04, path) >= 1  # a multi-point turn


def test_the_global_planner_falls_back_to_a_maneuver_only_where_the_search_fails():
    wide = Costmap.inflate(dead_end(4.8))
    assert plan_path(wide, *poses(4.8)).shape[1] == 4  # the truck-trailer search's states
    assert plan_path(Costmap.inflate(dead_end(3.2)), *poses(3.2)).shape[1] == 5  # with theta2


def test_a_corridor_no_maneuver_turns_round_in_is_refused_naming_both_planners():
    with pytest.raises(NoPathError, match="^no path: every reachable state was searched; no maneuver on the "
                                          "leader-follower model: Infeasible_Problem_Detected$"):
        plan_path(Costmap.inflate(dead_end(2.0)), *poses(2.0))


def test_a_maneuver_further_than_it_plans_is_refused_in_one_line():
    costmap = Costmap.inflate(dead_end(3.2))
    with pytest.raises(ManeuverError, match=r"^start and goal 6\.5 m apart: a maneuver spans at most 6 m$"):
        plan_maneuver(costmap, (0.8, 1.0, 0.0), (7.3, 1.0, 0.0))


@pytest.mark.slow
def test_the_shipped_3_2_m_u_turn_passes_on_mujoco_with_the_default_stack(tmp_path, cli):
    s = SCENARIOS["tight_u_turn"]
    out = tmp_path / "out"
    res = cli("navigate", "--map", s.map_path, "--start", ",".join(map(str, s.start)),
              "--goal", ",".join(map(str, s.goal)), "--out", out)
    m = json.loads((out / "metrics.json").read_text())
    assert res.returncode == 0, (m["failure"], res.stderr[-400:])
    assert (m["simulation"], m["planner"], m["controller"]) == ("mujoco", "lf-mpc", "gob")
    assert m["ok"] and m["reached"] and m["collisions"] == 0, m
    assert m["min_clearance_m"] >= GEOMETRY.d_safe - 0.02, m  # d_safe, up to the CBF's discretisation
    assert m["replans"] == 0 and m["planner_hz_median"] > 100.0 and m["cart_slip_max_mps"] < 0.05, m
