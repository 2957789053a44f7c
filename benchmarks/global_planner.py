"""Global planning time: Hybrid A* on the truck-trailer model in C++ with the costmap's
traversal cost (ours, the default), the same C++ search without it (the paper's search), and
the paper's search in Python (what the package ran before), on the same queries: the shipped
scenarios' routes and routes on a drawn warehouse (48 x 28 m at 0.05 m: shelves 1 m deep in
rows, 3 m aisles). Each query as navigate plans it (d_safe kept wherever that costs less than
squeezing past), ours --repeats times on costmaps built for it (the run of median time), the
Python search once. Prints one JSON object: global_plan_ms median and max per side, per query
the time, the path length, its smallest clearance (capsules to obstacles) and whether a path
was found.

With --maps DIR (the public ROS maps of ../shared/maps: navigation2's depot and warehouse,
AWS RoboMaker's small warehouses, Willow Garage), routes on those maps: per route the map's
cells, the costmap's build time, our search (--repeats times, each on a fresh costmap: nothing
cached; the run of median time) with its expansions and the heuristic's closed cells, a re-plan to the same goal from half way along
the path on the same costmap (the cached heuristic) beside a fresh search from there, and
(--python) the paper's search in Python. --fine adds one map at a finer cell (Willow Garage
at 1.5 cm: 12 M cells) and its 5 cm original, each in a process of its own that reports its
peak memory.

    python benchmarks/global_planner.py [--repeats 5] [--python-expansions 20000] [--maps ../shared/maps [--python] [--fine]]
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cartpush.navigation.costmap import Costmap, Inflation
from cartpush.navigation.global_planner import plan_path
from cartpush.navigation.hybrid_astar import NoPathError, free_space_table, plan_clear, plan_python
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


# (map file under --maps, start, goal) cart poses (x, y, theta): down aisles, along corridors,
# round shelf ends, and heading reversals (the cart turns round: the hard ones for the search)
PUBLIC_ROUTES = [
    ("nav2_depot/depot.yaml", (3.5, 7.5, 0.0), (12.0, 2.5, -math.pi / 2)),
    ("nav2_depot/depot.yaml", (3.5, 7.5, 0.0), (10.0, 9.0, math.pi)),
    ("aws_warehouse_005/map.yaml", (1.0, -8.0, math.pi / 2), (-4.0, -2.0, -math.pi / 2)),
    ("aws_warehouse_005/map.yaml", (1.0, -8.0, math.pi / 2), (1.0, -8.0, -math.pi / 2)),
    ("willow/willow.yaml", (22.0, 17.45, 0.0), (40.0, 17.5, 0.0)),
    ("willow/willow.yaml", (22.0, 17.45, 0.0), (47.55, 21.0, math.pi / 2)),
    ("nav2_warehouse/warehouse.yaml", (-12.0, 0.0, 0.0), (10.0, 2.0, 0.0)),
    ("nav2_warehouse/warehouse.yaml", (-12.0, 0.0, 0.0), (-5.5, -15.0, -math.pi / 2)),
    ("nav2_warehouse/warehouse.yaml", (-12.0, 12.0, 0.0), (12.0, 14.0, 0.0)),
    ("aws_warehouse_002/map.yaml", (2.0, -7.0, 0.0), (10.0, -7.0, 0.0)),
    ("aws_warehouse_002/map.yaml", (-1.0, -7.0, 0.0), (8.0, 0.5, math.pi)),
]
FINE_ROUTE = ("willow/willow.yaml", (22.0, 17.45, 0.0), (47.55, 21.0, math.pi / 2))
FINE_CELL_M = 0.015


def plan_clear_python(costmap, start, goal, max_expansions):
    """The Python search as navigate ran it: with the margin, then without."""
    try:
        return plan_python(costmap, start, goal, max_expansions=max_expansions, margin=GEOMETRY.d_safe)
    except NoPathError:
        return plan_python(costmap, start, goal, max_expansions=max_expansions)


def timed(fn, costmap, paths: list | None = None) -> dict:
    """fn's time, whether it found a path, its length and clearance; the path appended to `paths`."""
    t0 = time.perf_counter()
    clearance = None
    try:
        path = np.array(fn())
        if paths is not None:
            paths.append(path)
        ms = (time.perf_counter() - t0) * 1e3
        found, length, why = True, float(np.hypot(*np.diff(path[:, :2], axis=0).T).sum()), None
        clearance = round(float(capsule_clearance(costmap, path[:, :3], GEOMETRY.cart_capsule).min()), 3)
    except NoPathError as err:
        ms = (time.perf_counter() - t0) * 1e3
        found, length, why = False, None, str(err)
    return {"ms": round(ms, 1), "found": found, "length_m": length, "min_clearance_m": clearance, "why": why}


def timed_fresh(fn, occupancy, repeats: int, inflation: Inflation | None = None) -> dict:
    """`timed` of fn(costmap) `repeats` times, each on a costmap built for it (nothing cached
    from the run before; its build not timed): the run of median time, with every run's time."""
    runs = []
    for _ in range(repeats):
        costmap, _ = built_costmap(occupancy, inflation)
        runs.append(timed(lambda: fn(costmap), costmap))
    runs.sort(key=lambda r: r["ms"])
    return {**runs[len(runs) // 2], "ms_runs": [r["ms"] for r in runs]}


def built_costmap(occupancy, inflation: Inflation | None = None) -> tuple[Costmap, float]:
    """The costmap as a robot keeps it per map (the ROS node does): distances, traversal cost
    and the search's grid, built once; (costmap, ms)."""
    t0 = time.perf_counter()
    costmap = Costmap.inflate(occupancy, 0.0, inflation)
    costmap.search_grid  # noqa: B018 (the cost grid with it)
    return costmap, (time.perf_counter() - t0) * 1e3


def summary(rows, side) -> dict:
    ms = [r[side]["ms"] for r in rows]
    return {"global_plan_ms_median": round(float(np.median(ms)), 1), "global_plan_ms_max": round(float(np.max(ms)), 1),
            "found": sum(r[side]["found"] for r in rows), "queries": len(rows)}


def public_route(maps: Path, name: str, start, goal, python_expansions: int | None, repeats: int) -> dict:
    """One route: our search `repeats` times, each on a costmap built for it (the run of median
    time, with every run's time), a re-plan from half way on that run's costmap (its heuristic
    cached) and on a fresh one, and the paper's Python search if asked."""
    occupancy = load_map(maps / name)
    runs = []
    for _ in range(repeats):
        costmap, costmap_ms = built_costmap(occupancy)
        stats, paths = {}, []
        run = timed(lambda: plan_clear(costmap, start, goal, stats=stats), costmap, paths)
        runs.append((run, stats, paths, costmap, costmap_ms))
    runs.sort(key=lambda r: r[0]["ms"])
    first, stats, paths, costmap, costmap_ms = runs[len(runs) // 2]
    first = {**first, "ms_runs": [r[0]["ms"] for r in runs], "search": stats}
    row = {"route": f"{name}: {start} -> {goal}", "map_cells": int(occupancy.cells.size),
           "costmap_ms": round(costmap_ms, 1), "ours": first}
    if first["found"]:
        mid = tuple(float(v) for v in paths[0][len(paths[0]) // 2, :3])
        cached_stats, fresh_stats = {}, {}
        cached = timed(lambda: plan_clear(costmap, mid, goal, stats=cached_stats), costmap)
        fresh_costmap, _ = built_costmap(occupancy)
        fresh = timed(lambda: plan_clear(fresh_costmap, mid, goal, stats=fresh_stats), fresh_costmap)
        cached["search"], fresh["search"] = cached_stats, fresh_stats
        row["replan_from_half_way"] = {"cached_heuristic": cached, "fresh": fresh}
    if python_expansions:
        no_cost = Costmap.inflate(occupancy, 0.0, Inflation(weight=0.0))
        row["python"] = timed(lambda: plan_clear_python(no_cost, start, goal, python_expansions), costmap)
    return row


def fine_map(maps: Path, cell_m: float | None) -> dict:
    """One route on one map, at its own cell or resampled to `cell_m` (nearest), in this
    process: the costmap's build, the search, and the process's peak memory."""
    from scipy import ndimage

    name, start, goal = FINE_ROUTE
    occupancy = load_map(maps / name)
    if cell_m is not None:
        factor = occupancy.resolution / cell_m
        occupancy = OccupancyMap(ndimage.zoom(occupancy.cells, factor, order=0), cell_m, occupancy.origin, name)
    costmap, costmap_ms = built_costmap(occupancy)
    first = timed(lambda: plan_clear(costmap, start, goal), costmap)
    again = timed(lambda: plan_clear(costmap, start, goal), costmap)
    return {"route": f"{name}: {start} -> {goal}", "cell_m": occupancy.resolution, "map_cells": int(occupancy.cells.size),
            "costmap_ms": round(costmap_ms, 1), "ours": first, "again_same_costmap": again,
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--python-expansions", type=int, default=20000, help="the Python search's limit (its old default)")
    parser.add_argument("--maps", type=Path, help="the public maps' folder (../shared/maps): routes on them")
    parser.add_argument("--python", action="store_true", help="with --maps: the paper's Python search on them too")
    parser.add_argument("--fine", action="store_true", help="with --maps: one map at 1.5 cm (12 M cells) and at 5 cm")
    parser.add_argument("--repeats", type=int, default=5, help="our searches per query (the median's reported)")
    parser.add_argument("--fine-one", default=None, help=argparse.SUPPRESS)  # a child process: 'native' or a cell size
    args = parser.parse_args()
    free_space_table()  # loaded (or built) once a process, as a robot does at its start: no route's time
    if args.fine_one is not None:
        print(json.dumps(fine_map(args.maps, None if args.fine_one == "native" else float(args.fine_one))))
        return
    if args.maps is not None:
        rows = [public_route(args.maps, name, start, goal, args.python_expansions if args.python else None,
                             args.repeats)
                for name, start, goal in PUBLIC_ROUTES if (args.maps / name).exists()]
        small = [r["ours"]["ms"] for r in rows if r["map_cells"] < 1_000_000]
        large = [r["ours"]["ms"] for r in rows if r["map_cells"] >= 1_000_000]
        replans = [r["replan_from_half_way"]["cached_heuristic"]["ms"] for r in rows if "replan_from_half_way" in r]
        out = {"public_maps": {
            "under_1M_cells_ms_median": round(float(np.median(small)), 1) if small else None,
            "over_1M_cells_ms_median": round(float(np.median(large)), 1) if large else None,
            "replan_same_goal_ms_median": round(float(np.median(replans)), 1) if replans else None,
            "found": sum(r["ours"]["found"] for r in rows), "routes": len(rows)}, "routes": rows}
        if args.fine:
            out["fine_map"] = [json.loads(subprocess.run(
                [sys.executable, __file__, "--maps", str(args.maps), "--fine-one", which],
                check=True, capture_output=True, text=True).stdout) for which in ("native", str(FINE_CELL_M))]
        print(json.dumps(out, indent=2))
        return
    rows = []
    sides = ("ours_cpp", "cpp_no_cost", "python")
    for name, occupancy, start, goal in queries():
        # the search's grid is the costmap's, once per map: not the search's time; ours a few
        # times (a search of a few ms shows the VM's slow stretches), the paper's once
        no_cost, _ = built_costmap(occupancy, Inflation(weight=0.0))
        rows.append({
            "query": name,
            "map_cells": int(occupancy.cells.size),
            "ours_cpp": timed_fresh(lambda cm: plan_clear(cm, start, goal), occupancy, args.repeats),
            "cpp_no_cost": timed_fresh(lambda cm: plan_clear(cm, start, goal), occupancy, args.repeats,
                                       Inflation(weight=0.0)),
            "python": timed(lambda: plan_clear_python(no_cost, start, goal, args.python_expansions), no_cost),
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
