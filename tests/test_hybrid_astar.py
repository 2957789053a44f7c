"""Hybrid A* on the truck-trailer model, in the spirit of a trailer planner's tests."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cartpush.navigation.hybrid_astar import (
    NoPathError,
    footprint_clear,
    plan,
    to_reference,
    tt_derivative,
    tt_step,
)
from cartpush.navigation.maps import FREE, OCCUPIED, Costmap, OccupancyMap
from cartpush.planning.geometry import wrap
from cartpush.planning.models import make_model


def room(width_m=10.0, height_m=6.0, wall_col=None):
    cells = np.full((int(height_m / 0.1), int(width_m / 0.1)), FREE, dtype=np.int8)
    cells[0, :] = cells[-1, :] = OCCUPIED
    cells[:, 0] = cells[:, -1] = OCCUPIED
    if wall_col is not None:
        cells[:, wall_col] = OCCUPIED
    return Costmap.inflate(OccupancyMap(cells, 0.1, (0.0, 0.0, 0.0)), 0.0)


def test_primitive_matches_solve_ivp_and_the_tt_model():
    s0 = np.array([1.0, 2.0, 0.3, 0.1])
    alpha, length = 0.15, 0.8
    s = s0.copy()
    for _ in range(40):
        s = tt_step(s, 1, alpha, length / 40)
    ref = solve_ivp(lambda t, y: tt_derivative(y, 1.0, alpha), (0.0, length), s0, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(s[:2], ref.y[:2, -1], atol=1e-7)
    assert abs(wrap(s[2] - ref.y[2, -1])) < 1e-7 and abs(s[3] - ref.y[3, -1]) < 1e-7
    # the same vector field as the planner's truck-trailer model at v_c = 1
    tt = make_model("truck_trailer")
    np.testing.assert_allclose(tt_derivative(s0, 1.0, alpha), np.asarray(tt.f(s0, [1.0, alpha])).ravel(), atol=1e-12)


def test_reaches_a_goal_that_needs_the_right_cart_heading():
    cost = room()
    goal = (5.5, 4.0, math.pi / 2)
    path = plan(cost, (2.0, 1.5, 0.0), goal, max_expansions=4000)
    end = path[-1]
    assert math.hypot(end[0] - goal[0], end[1] - goal[1]) < 0.25
    assert abs(wrap(end[2] - goal[2])) < 0.25  # turned to face +y
    assert all(abs(s[3]) <= 0.6 for s in path)  # no jackknife
    assert all(footprint_clear(cost, s) for s in path[::5])
    ref = to_reference(path)
    assert np.all(np.diff(ref.t) > 0) and np.hypot(*np.diff(ref.poses[:, :2], axis=0).T).max() < 0.35


def test_both_bodies_are_checked():
    cost = room()
    # cart in the open, but the base (1.25 m behind the cart's centre) inside the left wall
    assert footprint_clear(cost, (3.0, 3.0, 0.0, 0.0))
    assert not footprint_clear(cost, (1.0, 3.0, 0.0, 0.0))
    assert footprint_clear(cost, (1.0, 3.0, math.pi, 0.0))  # turned round, the base is in the room
    with pytest.raises(ValueError, match="^start pose is in collision$"):
        plan(cost, (1.0, 3.0, 0.0), (5.0, 3.0, 0.0))


def test_no_path_through_a_wall():
    cost = room(wall_col=50)
    with pytest.raises(NoPathError):
        plan(cost, (3.0, 3.0, 0.0), (8.0, 3.0, 0.0), max_expansions=800)


def test_tabulated_primitives_equal_integrated_ones():
    """Closed-form arcs plus the interpolated hitch: the same states as RK4 on the TT model."""
    from cartpush.navigation.hybrid_astar import ALPHAS, PRIMITIVE, STEP, PrimitiveTable

    motions = [(d, a) for d in (1, -1) for a in ALPHAS]
    table = PrimitiveTable(motions)
    rng = np.random.default_rng(4)
    for _ in range(20):
        s0 = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-np.pi, np.pi), rng.uniform(-0.55, 0.55)])
        traj = table.trajectories(s0)
        for m, (d, a) in enumerate(motions):
            s = s0.copy()
            for k in range(int(round(PRIMITIVE / STEP))):
                s = tt_step(s, d, a, STEP)
                err = traj[m, k + 1] - s
                err[2] = wrap(err[2])
                assert np.max(np.abs(err[:3])) < 1e-8 and abs(err[3]) < 1e-4, (m, k, err)
