"""The costmap's inflation layer and what reads it: the global search keeps to the middle of an
aisle where there is room and squeezes through a door where it must; unknown space is lethal
unless allowed, for the search, the local planner's points and the clearance."""

import math

import numpy as np
import pytest

from cartpush.navigation.costmap import INFLATION, Costmap, Inflation
from cartpush.navigation.hybrid_astar import plan_clear
from cartpush.navigation.maps import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from cartpush.navigation.navigate import capsule_clearance, map_obstacle_points
from cartpush.planning.geometry import GEOMETRY

RES = 0.05


def test_cost_is_nav2s_inflation_normalised():
    inf = Inflation(inscribed_radius=0.2, inflation_radius=1.0, cost_scaling_factor=3.0)
    d = np.array([0.0, 0.2, 0.3, 0.7, 1.0, 1.01, np.inf])
    expected = [1.0, 1.0, math.exp(-0.3), math.exp(-1.5), math.exp(-2.4), 0.0, 0.0]
    np.testing.assert_allclose(inf.cost(d), expected, rtol=1e-12)
    # Nav2: cost = 252 exp(-k (d - r_inscribed)) between the radii (INSCRIBED_INFLATED_OBSTACLE = 253 - 1)
    assert round(252 * float(inf.cost(0.7))) == round(252 * math.exp(-3.0 * 0.5))


@pytest.mark.parametrize("kwargs, message", [
    ({"inflation_radius": -1.0}, "inflation_radius must be a non-negative number, got -1.0"),
    ({"weight": float("nan")}, "weight must be a non-negative number, got nan"),
    ({"cost_scaling_factor": True}, "cost_scaling_factor must be a non-negative number, got True"),
    ({"inflation_radius": 0.1}, "inflation_radius (0.1) must not be below inscribed_radius (0.25)"),
])
def test_bad_inflation_parameters_are_refused(kwargs, message):
    with pytest.raises(ValueError) as err:
        Inflation(**kwargs)
    assert str(err.value) == message


def corridor(width: float, length: float = 14.0, door: float | None = None) -> OccupancyMap:
    """A corridor `width` m between its walls (y from 0), walled at both ends; optionally a
    cross wall halfway with a door `door` m wide at the corridor's side y = 0."""
    wall = 0.2
    rows, cols = int(round((width + 2 * wall) / RES)), int(round(length / RES))
    cells = np.full((rows, cols), FREE, dtype=np.int8)
    cells[: int(wall / RES)] = cells[-int(wall / RES):] = OCCUPIED
    cells[:, :4] = cells[:, -4:] = OCCUPIED
    if door is not None:
        c = cols // 2
        cells[int((wall + door) / RES):, c - 2:c + 2] = OCCUPIED
    return OccupancyMap(cells, RES, (0.0, -wall, 0.0))


def test_a_path_down_an_aisle_keeps_to_its_middle_with_the_cost_and_hugs_the_wall_without():
    occ = corridor(4.0)
    start, goal = (2.2, 0.6, 0.0), (12.5, 0.6, 0.0)  # both near the wall y = 0
    mid = 2.0
    paths = {w: np.array(plan_clear(Costmap.inflate(occ, 0.0, Inflation(weight=w)), start, goal)) for w in (0.0, 2.0)}
    middle = {w: p[(p[:, 0] > 5.0) & (p[:, 0] < 9.0)] for w, p in paths.items()}
    assert np.all(np.abs(middle[0.0][:, 1] - mid) > 1.0)  # the paper's search: straight along the wall
    assert np.all(np.abs(middle[2.0][:, 1] - mid) < 0.45), middle[2.0][:, 1]  # the costmap's: the aisle's middle
    clear = {w: capsule_clearance(Costmap.inflate(occ), p[:, :3], GEOMETRY.cart_capsule) for w, p in paths.items()}
    assert np.median(clear[2.0]) > np.median(clear[0.0]) + 0.8


def test_a_door_narrower_than_the_inflation_is_squeezed_through():
    occ = corridor(4.0, door=1.0)  # the door: 1.0 m, the capsules 0.4 m wide; inflation reaches 2.5 m
    cm = Costmap.inflate(occ)
    path = np.array(plan_clear(cm, (2.0, 2.0, 0.0), (12.0, 2.0, 0.0)))
    at_door = path[np.abs(path[:, 0] - 7.0) < 0.1]
    assert len(at_door) and np.all(at_door[:, 1] < 1.0)  # through the door
    assert capsule_clearance(cm, path[:, :3], GEOMETRY.cart_capsule).min() > 0.0


def test_unknown_space_is_lethal_by_default_and_free_when_allowed():
    occ = corridor(4.0)
    occ.cells[:, 140:] = np.where(occ.cells[:, 140:] == FREE, UNKNOWN, occ.cells[:, 140:])  # x >= 7 m unexplored
    lethal, allowed = Costmap.inflate(occ), Costmap.inflate(occ, 0.0, Inflation(unknown_is_lethal=False))
    assert INFLATION.unknown_is_lethal
    x = 6.5
    assert lethal.clearance(np.array([x]), np.array([2.0]))[0] == pytest.approx(0.5, abs=RES)
    assert allowed.clearance(np.array([x]), np.array([2.0]))[0] > 1.5
    with pytest.raises(ValueError, match="goal pose is in collision"):
        plan_clear(lethal, (2.0, 2.0, 0.0), (11.0, 2.0, 0.0))
    assert len(plan_clear(allowed, (2.0, 2.0, 0.0), (11.0, 2.0, 0.0)))
    # the local planner's map points: the unknown border across the corridor (x = 7) where
    # unknown is lethal, for a robot with a scanner (which sees the walls itself) or without
    def across(pts):
        return pts[(np.abs(pts[:, 0] - 7.025) < 1e-9) & (pts[:, 1] > 0.0) & (pts[:, 1] < 4.0)]

    for scanner in (False, True):
        assert len(across(map_obstacle_points(lethal, scanner))) == 80  # 4 m of 5 cm cells
    assert len(map_obstacle_points(lethal, True)) == len(across(map_obstacle_points(lethal, True)))
    # ... and none of it when unknown space is allowed
    assert len(map_obstacle_points(allowed, True)) == 0
    assert len(across(map_obstacle_points(allowed, False))) == 0


def test_the_clearance_metric_reads_the_same_costmap():
    occ = corridor(4.0)
    cm = Costmap.inflate(occ)
    # a capsule along the corridor 1 m from the wall y = 0 (its surface at y = 0)
    r = GEOMETRY.cart_cap_radius
    assert capsule_clearance(cm, [[5.0, 1.0, 0.0]], GEOMETRY.cart_capsule)[0] == pytest.approx(1.0 - r, abs=RES)


def test_the_distance_transform_equals_scipys_on_public_maps_and_edge_cases():
    """The costmap's distances (C++, cpp/src/distance_transform.cpp) against scipy.ndimage's
    exact EDT, value for value: navigation2's depot and AWS RoboMaker's small warehouse (not
    drawn here), random clutter, a single row, a single column, one blocked cell, none."""
    from pathlib import Path

    from scipy import ndimage

    from cartpush import _core
    from cartpush.navigation.maps import load_map

    data = Path(__file__).parent / "data"
    rng = np.random.default_rng(7)
    grids = [load_map(data / "nav2_maps" / "depot.yaml").cells == OCCUPIED,
             load_map(data / "aws_small_warehouse" / "map.yaml").cells != FREE,
             rng.random((97, 131)) < 0.02, rng.random((1, 50)) < 0.1, rng.random((40, 1)) < 0.1]
    one = np.zeros((30, 20), bool)
    one[7, 13] = True
    grids.append(one)
    for blocked in grids:
        want = ndimage.distance_transform_edt(~blocked) * 0.05
        np.testing.assert_array_equal(_core.distance_transform(blocked, 0.05), want)
    assert np.all(np.isinf(_core.distance_transform(np.zeros((5, 6), bool), 0.05)))


@pytest.mark.parametrize(("args", "message"), [
    ((np.zeros(5, bool), 0.05), "blocked must be a 2-D grid"),
    ((np.zeros((0, 3), bool), 0.05), "blocked must be a 2-D grid"),
    ((np.zeros((3, 3), bool), 0.0), "resolution must be positive"),
    ((np.zeros((3, 3), bool), math.nan), "resolution must be positive"),
])
def test_bad_distance_transform_inputs_are_refused(args, message):
    from cartpush import _core

    with pytest.raises(ValueError) as err:
        _core.distance_transform(*args)
    assert str(err.value) == message


def test_the_costmap_grids_are_read_only():
    """The global search holds them without a copy (and what it learnt of them)."""
    costmap = Costmap.inflate(corridor(3.0))
    for grid in (costmap.distance, costmap.cost):
        with pytest.raises(ValueError, match="read-only"):
            grid[0, 0] = 1.0


def test_a_robot_that_receives_maps_plans_every_goal_on_one_costmap_per_map():
    """CostmapPerMap (the ROS node's): the same map, the same costmap, and the second goal's
    search to the first goal's cell reuses its heuristic; a new map, a new costmap."""
    from cartpush.navigation.costmap import CostmapPerMap
    from cartpush.navigation.hybrid_astar import plan

    costmaps = CostmapPerMap()
    occupancy = corridor(3.0)
    first = costmaps(occupancy)
    stats = {}
    plan(first, (3.0, 1.5, 0.0), (11.0, 1.5, 0.0), stats=stats)
    assert costmaps(occupancy) is first and not stats["heuristic_reused"]
    again = {}
    plan(costmaps(occupancy), (5.0, 1.5, 0.0), (11.0, 1.5, 0.0), stats=again)
    assert again["heuristic_reused"]
    received = corridor(3.0)  # the same walls, received again: another map
    assert costmaps(received) is not first and costmaps(received).map is received
