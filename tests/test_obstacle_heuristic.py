"""The global search's obstacle heuristic (cpp/src/obstacle_heuristic.cpp): expanded lazily,
kept per goal on a costmap's search grid. Checked against an independent shortest-path
solver (scipy's Dijkstra on the same 8-connected graph) on navigation2's depot map, and by
what caching must not change: a re-plan to the same goal finds the path a fresh search finds."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from cartpush.navigation.costmap import Costmap
from cartpush.navigation.hybrid_astar import HEURISTIC_CELL_M, HEURISTIC_WEIGHT, free_space_table, plan
from cartpush.navigation.maps import FREE, OCCUPIED, OccupancyMap, load_map
from cartpush.planning.geometry import GEOMETRY

DEPOT = Path(__file__).parent / "data" / "nav2_maps" / "depot.yaml"
START, GOAL = (3.5, 7.5, 0.0), (12.0, 2.5, -math.pi / 2)  # across the depot, between its pillars


def reference_distances(costmap: Costmap, goal_cell, weight: float, factor: int = 1) -> np.ndarray:
    """The heuristic's definition solved by scipy, at each map cell: from the goal's cell over
    the cells the cart's centre line may cross (farther than cart_half_width from an
    obstacle), 8-connected, each step's length x (1 + weight x the mean cost of its two cells);
    on cells of factor x factor map cells, each crossable if one of its cells is, at the least
    cost of those."""
    free = costmap.distance > GEOMETRY.cart_half_width
    free[goal_cell] = True  # the search starts from the goal's cell whatever it is
    cost = np.where(free, costmap.cost, np.inf)
    rows, cols = -(-free.shape[0] // factor), -(-free.shape[1] // factor)
    pad = ((0, rows * factor - free.shape[0]), (0, cols * factor - free.shape[1]))
    # the coarse cells: blocks of factor x factor map cells (the last row and column of blocks
    # cut by the map's edge)
    cost = np.pad(cost, pad, constant_values=np.inf).reshape(rows, factor, cols, factor).min(axis=(1, 3))
    free = np.isfinite(cost)
    cost = np.where(free, cost, 0.0).ravel()
    src, dst, w = [], [], []
    index = np.arange(rows * cols).reshape(rows, cols)
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        # every pair of cells (r, c), (r + dr, c + dc) on the grid
        a = index[:rows - dr, max(0, -dc):cols - max(0, dc)].ravel()
        b = index[dr:, max(0, dc):cols - max(0, -dc)].ravel()
        keep = free.ravel()[a] & free.ravel()[b]
        step = factor * costmap.map.resolution * math.hypot(dr, dc)
        a, b = a[keep], b[keep]
        src.append(a), dst.append(b), w.append(step * (1.0 + weight * 0.5 * (cost[a] + cost[b])))
    src, dst, w = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
    graph = coo_matrix((w, (src, dst)), shape=(rows * cols, rows * cols)).tocsr()
    goal = (goal_cell[0] // factor) * cols + goal_cell[1] // factor
    coarse = dijkstra(graph, directed=False, indices=goal).reshape(rows, cols)
    r, c = np.indices(costmap.distance.shape)
    return coarse[r // factor, c // factor]


@pytest.mark.parametrize("weight, cell", [(0.0, 0.0), (2.0, 0.0), (2.0, HEURISTIC_CELL_M)])
def test_the_lazy_heuristic_equals_scipys_dijkstra_on_the_nav2_depot(weight, cell):
    costmap = Costmap.inflate(load_map(DEPOT))
    goal_cell = tuple(int(v) for v in costmap.map.world_to_cell(*GOAL[:2]))
    factor = max(1, round(cell / costmap.map.resolution))
    assert factor == (2 if cell else 1)  # the depot's cells are 5 cm
    expected = reference_distances(costmap, goal_cell, weight, factor)
    rng = np.random.default_rng(3)
    rows, cols = expected.shape
    # the start's cell first (the expansion is aimed there), then cells all over the map:
    # reachable ones, walled-off ones and obstacles
    cells = np.vstack([costmap.map.world_to_cell(*START[:2]),
                       np.column_stack([rng.integers(0, rows, 3000), rng.integers(0, cols, 3000)])])
    got = costmap.search_grid.obstacle_heuristic(GOAL[:2], cells, GEOMETRY.cart_half_width, weight, cell)
    want = expected[cells[:, 0], cells[:, 1]]
    assert np.isfinite(want).sum() > 1000 and np.isinf(want).sum() > 100  # both kinds are asked for
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-12)


@pytest.mark.parametrize("weight", [0.0, 2.0])
def test_the_coarse_heuristic_stays_near_the_map_cells_one(weight):
    """What the coarse cells cost in accuracy, on navigation2's depot: every cell the map-cell
    heuristic reaches is reached; no value is above the map-cell distance by more than a
    coarse cell's diagonal (an overestimate costs the search optimality), and none is below
    what the search's weight on its heuristic gives up anyway (1 / HEURISTIC_WEIGHT of it,
    less that diagonal)."""
    costmap = Costmap.inflate(load_map(DEPOT))
    goal_cell = tuple(int(v) for v in costmap.map.world_to_cell(*GOAL[:2]))
    fine, coarse = reference_distances(costmap, goal_cell, weight), reference_distances(costmap, goal_cell, weight, 2)
    reached = np.isfinite(fine)
    assert np.isfinite(coarse[reached]).all()
    fine, coarse = fine[reached], coarse[reached]
    diagonal = 2 * costmap.map.resolution * math.sqrt(2.0)
    assert (coarse <= fine + diagonal).all(), (coarse - fine).max()
    assert (coarse >= fine / HEURISTIC_WEIGHT - diagonal).all(), (coarse - fine / HEURISTIC_WEIGHT).min()


def test_a_replan_to_the_same_goal_reuses_the_heuristic_and_finds_what_a_fresh_search_finds():
    costmap = Costmap.inflate(load_map(DEPOT))
    first = costmap.search_grid.plan([*START, 0.0], GOAL, *_search(costmap), free_space_table())
    assert first["found"] and not first["heuristic_reused"]
    # from a point half way along the first path (as after a stall), on the same costmap
    mid = first["path"][len(first["path"]) // 2]
    again = costmap.search_grid.plan([*mid[:3], 0.0], GOAL, *_search(costmap), free_space_table())
    fresh_map = Costmap.inflate(load_map(DEPOT))
    fresh = fresh_map.search_grid.plan([*mid[:3], 0.0], GOAL, *_search(fresh_map), free_space_table())
    assert again["heuristic_reused"] and not fresh["heuristic_reused"]
    assert again["found"] and again["expansions"] == fresh["expansions"]
    np.testing.assert_array_equal(again["path"], fresh["path"])
    assert costmap.search_grid.cached_goals == 1
    # the same start again: nothing more to expand, the same path
    repeat = costmap.search_grid.plan([*START, 0.0], GOAL, *_search(costmap), free_space_table())
    assert repeat["heuristic_cells"] == again["heuristic_cells"]
    np.testing.assert_array_equal(repeat["path"], first["path"])


def _search(costmap):
    from cartpush.navigation.hybrid_astar import chain_shape, search_params

    params = search_params(GEOMETRY.d_safe)
    params.cost_weight = costmap.inflation.weight
    return chain_shape(), params


def test_a_short_route_on_a_large_map_expands_the_route_not_the_map():
    """A 6 m route in one corner of a 100 x 100 m hall (4 M cells): the heuristic closes a
    few thousand cells, not the map's millions, and the path is the one found on a map cut
    down to the corner."""
    res = 0.05
    n = int(100.0 / res)
    cells = np.full((n, n), FREE, dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = OCCUPIED
    big = Costmap.inflate(OccupancyMap(cells, res, (0.0, 0.0, 0.0)))
    start, goal = (2.0, 2.0, 0.0), (8.0, 3.0, 0.0)
    out = big.search_grid.plan([*start, 0.0], goal, *_search(big))
    assert out["found"] and out["heuristic_cells"] < 0.01 * cells.size, out["heuristic_cells"]
    path = np.array(plan(big, start, goal))
    assert math.hypot(*(path[-1, :2] - goal[:2])) < 0.25


def test_the_free_space_heuristic_turns_the_cart_round_in_far_fewer_expansions():
    """navigation2's depot, a goal facing back across the hall: the obstacle heuristic alone
    does not know the cart must loop round (54 k expansions); with the free-space table the
    search finds as good a path, with the same margin, in a tenth of them."""
    goal = (10.0, 9.0, math.pi)
    runs = {}
    for name, table in (("without", None), ("with", free_space_table())):
        costmap = Costmap.inflate(load_map(DEPOT))
        runs[name] = costmap.search_grid.plan([*START, 0.0], goal, *_search(costmap), table)
        assert runs[name]["found"], name
    assert runs["with"]["expansions"] * 10 < runs["without"]["expansions"], runs
    lengths = {k: float(np.hypot(*np.diff(r["path"][:, :2], axis=0).T).sum()) for k, r in runs.items()}
    assert lengths["with"] < 1.1 * lengths["without"], lengths


def test_the_free_space_table_is_kept_on_disk_and_rebuilt_from_a_bad_file(tmp_path, monkeypatch):
    from cartpush import _core
    from cartpush.navigation import hybrid_astar

    monkeypatch.setenv("CARTPUSH_CACHE", str(tmp_path))
    hybrid_astar._free_space_table.cache_clear()
    built = hybrid_astar.free_space_table()
    files = list(tmp_path.glob("free_space_*.npy"))
    assert len(files) == 1
    hybrid_astar._free_space_table.cache_clear()
    np.testing.assert_array_equal(hybrid_astar.free_space_table().values, built.values)  # read back
    files[0].write_bytes(b"not a table")
    hybrid_astar._free_space_table.cache_clear()
    np.testing.assert_array_equal(hybrid_astar.free_space_table().values, built.values)  # built again
    assert built.at(0.0, 0.0, math.pi) > 2 * math.pi * 1.0  # turning round on the spot costs a loop
    assert math.isinf(built.at(6.0, 0.0, 0.0))  # beyond its reach
    hybrid_astar._free_space_table.cache_clear()
    with pytest.raises(ValueError, match="^a free-space table needs a positive reach and side x side x 36 values$"):
        _core.FreeSpaceTable(5.0, np.zeros(10))
    with pytest.raises(ValueError, match=r"^reach must be in \(0, 20\] m$"):
        _core.FreeSpaceTable.build(hybrid_astar.chain_shape(), hybrid_astar.search_params(), 0.0)


def test_a_heuristic_cell_out_of_range_is_refused():
    costmap = Costmap.inflate(load_map(DEPOT))
    with pytest.raises(ValueError) as err:
        costmap.search_grid.obstacle_heuristic(GOAL[:2], np.array([[10, 10]]), GEOMETRY.cart_half_width, 0.0, -1.0)
    assert str(err.value) == "cell must be within [0, 10] m"
