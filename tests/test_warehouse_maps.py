"""Navigation on warehouse maps, on the MuJoCo robot with the default stack (costmap ->
Hybrid A* in C++ -> LF-MPC with CBF from the simulated scan -> GOB): a warehouse-like map drawn
here (2.6 m and 5 m aisles between long shelves: down one aisle, round the shelf's end and back
up the next), and navigation2's depot map (not drawn here: tests/data/nav2_maps/SOURCE.md), a
goal that needs the cart to face the other way."""

import math
from pathlib import Path

import numpy as np
import pytest

from cartpush.navigation.costmap import Costmap
from cartpush.navigation.maps import FREE, OCCUPIED, OccupancyMap, load_map
from cartpush.navigation.navigate import capsule_clearance, run_navigation
from cartpush.planning.geometry import GEOMETRY
from cartpush.sim.robots import robot_factory

RES = 0.05
WALL = 0.2
# (y_min, y_max) of the shelves, all from x = 3 m to x = 13 m: aisles of 2.6 m (y 0.2 - 2.8),
# 5 m (y 3.8 - 8.8) and 3 m (9.8 - 12.8) between them; a 4.6 m cross aisle at each end
SHELVES = ((2.8, 3.8), (8.8, 9.8))
SIZE = (17.8, 13.0)


def warehouse() -> OccupancyMap:
    cols, rows = (int(round(v / RES)) for v in SIZE)
    x = (np.arange(cols) + 0.5) * RES
    y = (np.arange(rows) + 0.5) * RES
    occupied = np.zeros((rows, cols), dtype=bool)
    boxes = [(0, 0, SIZE[0], WALL), (0, SIZE[1] - WALL, SIZE[0], SIZE[1]), (0, 0, WALL, SIZE[1]),
             (SIZE[0] - WALL, 0, SIZE[0], SIZE[1])]
    boxes += [(3.0, y0, 13.0, y1) for y0, y1 in SHELVES]
    for x0, y0, x1, y1 in boxes:
        occupied |= ((y[:, None] >= y0) & (y[:, None] <= y1)) & ((x[None, :] >= x0) & (x[None, :] <= x1))
    return OccupancyMap(np.where(occupied, OCCUPIED, FREE).astype(np.int8), RES, (0.0, 0.0, 0.0), "warehouse")


@pytest.mark.slow
def test_down_a_narrow_aisle_round_the_shelf_end_and_back_up_the_wide_one_on_mujoco():
    occupancy = warehouse()
    start = (9.0, 1.5, 0.0)  # in the 2.6 m aisle, facing the shelves' east end
    goal = (9.0, 6.3, math.pi)  # in the 5 m aisle, facing back
    m, run, path, _ = run_navigation(occupancy, start, goal, robot=robot_factory("mujoco", occupancy))
    assert m["ok"] and m["reached"] and m["collisions"] == 0 and m["failure"] is None, m
    assert m["min_clearance_m"] > GEOMETRY.d_safe, m["min_clearance_m"]
    assert m["global_plan_ms"] is not None and m["replans"] == 0
    # round the shelf's end, not through it: the path passes x > 13 m between the aisles
    between = path[(path[:, 1] > 3.0) & (path[:, 1] < 3.6)]
    assert len(between) and np.all(between[:, 0] > 13.0 + GEOMETRY.cart_cap_radius)
    # the global path keeps its distance where there is room: in the 5 m aisle the cart's
    # centre stays within 0.6 m of the aisle's middle (y = 6.3) once out of the turn
    back = path[(path[:, 0] < 11.5) & (path[:, 1] > 3.8)]
    assert len(back) and np.all(np.abs(back[:, 1] - 6.3) < 0.6), back[:, 1]
    assert capsule_clearance(Costmap.inflate(occupancy), path[:, :3], GEOMETRY.cart_capsule).min() > GEOMETRY.d_safe


@pytest.mark.slow
def test_a_heading_reversal_across_the_nav2_depot_on_mujoco():
    """The depot as navigation2 ships it (the walls and pillars become 1327 MuJoCo boxes):
    the cart turns round between the pillars to a goal facing back."""
    occupancy = load_map(Path(__file__).parent / "data" / "nav2_maps" / "depot.yaml")
    start, goal = (3.5, 7.5, 0.0), (10.0, 9.0, math.pi)
    m, run, path, _ = run_navigation(occupancy, start, goal, robot=robot_factory("mujoco", occupancy))
    assert m["ok"] and m["reached"] and m["collisions"] == 0 and m["failure"] is None, m
    assert m["min_clearance_m"] > GEOMETRY.d_safe and m["replans"] == 0
    assert abs(math.remainder(run.cart[-1, 2] - math.pi, 2 * math.pi)) < 0.35  # it faces back
