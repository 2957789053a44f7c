"""Reeds-Shepp paths (cpp/src/reeds_shepp.cpp) against an independent implementation's
shortest lengths (tests/data/reeds_shepp/SOURCE.md), their segments integrated here to the
goal, and the global search's analytic expansion that uses them."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cartpush import _core
from cartpush.navigation.costmap import Costmap
from cartpush.navigation.hybrid_astar import MIN_TURN_RADIUS, chain_shape, plan, search_params
from cartpush.navigation.maps import FREE, OCCUPIED, OccupancyMap

REFERENCE = json.loads((Path(__file__).parent / "data" / "reeds_shepp" / "pythonrobotics_shortest.json").read_text())


def drive(start, segments, radius):
    """The pose after the segments, integrated in small steps (not in closed form)."""
    x, y, th = start
    for turn, length in segments:
        n = max(1, int(abs(length) / 1e-4))
        ds = length / n
        k = {"L": 1.0, "R": -1.0, "S": 0.0}[turn] / radius
        for _ in range(n):  # midpoint rule
            mid = th + 0.5 * k * ds
            x, y, th = x + ds * math.cos(mid), y + ds * math.sin(mid), th + k * ds
    return x, y, th


@pytest.mark.parametrize("case", REFERENCE, ids=[f"{i}-{c['modes']}" for i, c in enumerate(REFERENCE)])
def test_shortest_length_equals_the_independent_implementations(case):
    radius = 1.0 / case["curvature"]
    length, segments = _core.reeds_shepp(case["start"], case["goal"], radius)
    assert length == pytest.approx(case["length"], abs=1e-6)
    assert sum(abs(v) for _, v in segments) == pytest.approx(length, abs=1e-9)
    x, y, th = drive(case["start"], segments, radius)
    gx, gy, gth = case["goal"]
    assert math.hypot(x - gx, y - gy) < 1e-3 and abs(math.remainder(th - gth, 2 * math.pi)) < 1e-3


def test_a_turn_in_place_and_a_bad_radius():
    length, segments = _core.reeds_shepp([0, 0, 0], [0, 0, math.pi], 1.0)
    assert length == pytest.approx(math.pi)  # three arcs of pi / 3, forward, back, forward
    assert [t for t, _ in segments] == ["L", "R", "L"] and segments[1][1] < 0
    with pytest.raises(ValueError) as err:
        _core.reeds_shepp([0, 0, 0], [1, 0, 0], 0.0)
    assert str(err.value) == "radius must be positive"


def room() -> Costmap:
    cells = np.full((60, 100), FREE, dtype=np.int8)
    cells[0, :] = cells[-1, :] = OCCUPIED
    cells[:, 0] = cells[:, -1] = OCCUPIED
    return Costmap.inflate(OccupancyMap(cells, 0.1, (0.0, 0.0, 0.0)))


def test_the_analytic_expansion_backs_straight_into_a_goal_behind():
    """A goal 2 m straight behind the cart: the forward goal shot cannot reach it; the
    Reeds-Shepp expansion at the first node can (backing up straight, the hitch stays 0)."""
    cost, start, goal = room(), (5.0, 3.0, 0.0), (3.0, 3.0, 0.0)
    out = _core.hybrid_astar(cost.distance, 0.1, cost.map.origin, [*start, 0.0], goal, chain_shape(),
                             search_params(analytic=True), cost.cost)
    assert out["found"] and out["expansions"] == 1
    path = out["path"]
    assert np.all(np.diff(path[:, 0]) < 0) and np.allclose(path[:, 1:], [3.0, 0.0, 0.0], atol=1e-9)
    without = _core.hybrid_astar(cost.distance, 0.1, cost.map.origin, [*start, 0.0], goal, chain_shape(),
                                 search_params(analytic=False), cost.cost)
    assert without["found"] and without["expansions"] > 1
    assert len(plan(cost, start, goal)) == len(path)


def test_the_expansion_uses_the_primitives_tightest_radius():
    assert search_params().rs_radius == pytest.approx(MIN_TURN_RADIUS)
    assert search_params(analytic=False).rs_radius == 0.0
