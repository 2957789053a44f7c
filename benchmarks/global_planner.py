"""Global planning time: Hybrid A* on the truck-trailer model in C++ with the costmap's
traversal cost (ours, the default), the same C++ search without it (the paper's search), and
the paper's search in Python (what the package ran before), on the same queries: the shipped
scenarios' routes and routes on a drawn warehouse (48 x 28 m at 0.05 m: shelves 1 m deep in
rows, 3 m aisles). Each query as navigate plans it (d_safe kept where there is room, else
none). Prints one JSON object: global_plan_ms median and max per side, per query the time,
the path length, its smallest clearance (capsules to obstacles) and whether a path was found.

    python benchmarks/global_planner.py [--python-expansions 20000]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from cartpush.navigation.costmap import Costmap, Inflation
from cartpush.navigation.global_planner import plan_path
from cartpush.navigation.hybrid_astar import NoPathError, plan_clear, plan_python
from cartpush.navigation.maps import FREE, OCCUPIED, OccupancyMap, load_map
from cartpush.navigation.navigate import capsule_clearance
from cartpush.navigation.scenarios import SCENARIOS
from cartpush.planning.geometry import GEOMETRY


def warehouse(width=48.0, height=28.0, res=0.05) -> OccupancyMap:
    """Walls round a hall; five rows of shelves (1 m deep, 16 m long) with 3 m aisles between
    them, a 4 m cross aisle at each end, a second block of shelves beyond a 5 m main aisle."""
    cells = np.full((int(round(height / res)), int(round(width / res))), FREE, dtype=np.int8)

    def box(x0, y0, x1, y1):
        cells[int(y0 / res):int(math.ceil(y1 / res)), int(x0 / res):int(math.ceil(x1 / res))] = OCCUPIED

    box(0, 0, width, 0.2), box(0, height - 0.2, width, height), box(0, 0, 0.2, height), box(width - 0.2, 0, width, height)
    for block_x in (4.0, 25.0):
        for k in range(5):
            y = 4.0 + k * 4.0  # 1 m shelf, 3 m aisle
            box(block_x, y, block_x + 16.0, y + 1.0)
    return OccupancyMap(cells, res, (0.0, 0.0, 0.0), "warehouse")


# (name, start, goal) on the warehouse: cart poses (x, y, theta)
WAREHOUSE_QUERIES = [
    ("aisle_u_turn", (6.0, 6.5, 0.0), (6.0, 10.5, math.pi)),  # down one aisle, round the shelf end, back up the next
    ("cross_hall", (2.5, 2.0, 0.0), (45.0, 25.5, math.pi / 2)),
    ("block_to_block", (8.0, 14.5, 0.0), (38.0, 6.5, math.pi)),
    ("reverse_in_place", (22.5, 14.0, math.pi / 2), (22.5, 14.0, -math.pi / 2)),
]


# the paper's scenarios: the search's; tight_u_turn has no truck-trailer path (see maneuver)
SEARCH_SCENARIOS = ("long_route", "narrow_u_turn", "crowded_hall")


def queries():
    for s in (SCENARIOS[n] for n in SEARCH_SCENARIOS):
        yield f"scenario:{s.name}", load_map(s.map_path), s.start, s.goal
    hall = warehouse()
    for name, start, goal in WAREHOUSE_QUERIES:
        yield f"warehouse:{name}", hall, start, goal


def plan_clear_python(costmap, start, goal, max_expansions):
    """The Python search as navigate ran it: with the margin, then without."""
    try:
        return plan_python(costmap, start, goal, max_expansions=max_expansions, margin=GEOMETRY.d_safe)
    except NoPathError:
        return plan_python(costmap, start, goal, max_expansions=max_expansions)


def timed(fn, costmap) -> dict:
    t0 = time.perf_counter()
    clearance = None
    try:
        path = np.array(fn())
        found, length, why = True, float(np.hypot(*np.diff(path[:, :2], axis=0).T).sum()), None
        clearance = round(float(capsule_clearance(costmap, path[:, :3], GEOMETRY.cart_capsule).min()), 3)
    except NoPathError as err:
        found, length, why = False, None, str(err)
    return {"ms": round((time.perf_counter() - t0) * 1e3, 1), "found": found, "length_m": length,
            "min_clearance_m": clearance, "why": why}


def summary(rows, side) -> dict:
    ms = [r[side]["ms"] for r in rows]
    return {"global_plan_ms_median": round(float(np.median(ms)), 1), "global_plan_ms_max": round(float(np.max(ms)), 1),
            "found": sum(r[side]["found"] for r in rows), "queries": len(rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--python-expansions", type=int, default=20000, help="the Python search's limit (its old default)")
    args = parser.parse_args()
    rows = []
    sides = ("ours_cpp", "cpp_no_cost", "python")
    for name, occupancy, start, goal in queries():
        costmap = Costmap.inflate(occupancy, 0.0)
        no_cost = Costmap.inflate(occupancy, 0.0, Inflation(weight=0.0))
        rows.append({
            "query": name,
            "map_cells": int(occupancy.cells.size),
            "ours_cpp": timed(lambda: plan_clear(costmap, start, goal), costmap),
            "cpp_no_cost": timed(lambda: plan_clear(no_cost, start, goal), costmap),
            "python": timed(lambda: plan_clear_python(no_cost, start, goal, args.python_expansions), costmap),
        })
    scen = [r for r in rows if r["query"].startswith("scenario:")]
    hall = [r for r in rows if r["query"].startswith("warehouse:")]
    tight = SCENARIOS["tight_u_turn"]
    tight_costmap = Costmap.inflate(load_map(tight.map_path), 0.0)
    print(json.dumps({
        "shipped_scenarios": {side: summary(scen, side) for side in sides},
        # the global planner as navigate runs it: the search fails, the maneuver with the arms plans
        "tight_u_turn_plan_path": timed(lambda: plan_path(tight_costmap, tight.start, tight.goal), tight_costmap),
        "warehouse_48x28m": {side: summary(hall, side) for side in sides},
        "queries": rows,
    }, indent=2))


if __name__ == "__main__":
    main()
