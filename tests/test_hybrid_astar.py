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
from cartpush.navigation.costmap import INFLATION, Costmap, Inflation
from cartpush.navigation.maps import FREE, OCCUPIED, OccupancyMap
from cartpush.planning.geometry import wrap
from cartpush.planning.models import make_model


def room(width_m=10.0, height_m=6.0, wall_col=None, inflation=INFLATION):
    cells = np.full((int(height_m / 0.1), int(width_m / 0.1)), FREE, dtype=np.int8)
    cells[0, :] = cells[-1, :] = OCCUPIED
    cells[:, 0] = cells[:, -1] = OCCUPIED
    if wall_col is not None:
        cells[:, wall_col] = OCCUPIED
    return Costmap.inflate(OccupancyMap(cells, 0.1, (0.0, 0.0, 0.0)), 0.0, inflation)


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


# ---------------------------------------------------------------------- the C++ search
@pytest.mark.slow
def test_cpp_primitives_equal_rk4_of_the_python_tt_model():
    """Every C++ primitive (the arc in closed form, the hitch tabulated over its initial value
    from RK4) against tt_step, RK4 of the whole truck-trailer state in Python, step by step;
    and the end against solve_ivp."""
    from cartpush import _core
    from cartpush.navigation.hybrid_astar import ALPHAS, PRIMITIVE, STEP, chain_shape, search_params
    from cartpush.planning.models import THETA1_MAX

    shape, params = chain_shape(), search_params()
    rng = np.random.default_rng(7)
    for _ in range(20):
        s0 = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-np.pi, np.pi), rng.uniform(-0.55, 0.55)])
        for d in (1, -1):
            for a in ALPHAS:
                traj = _core.tt_primitive(s0, d, a, shape, params)
                assert traj.shape == (int(round(PRIMITIVE / STEP)) + 1, 4)
                kept = np.all(np.abs(traj[:, 3]) <= THETA1_MAX)  # a primitive the search keeps
                s = s0.copy()
                for k in range(traj.shape[0] - 1):
                    s = tt_step(s, d, a, STEP)
                    err = traj[k + 1] - s
                    err[2] = wrap(err[2])
                    assert np.max(np.abs(err[:3])) < 1e-9, (d, a, k, err)
                    # the table's interpolation, magnified by the unstable hitch backing up (4.5e-6 seen)
                    assert not kept or abs(err[3]) < 1e-5, (d, a, k, err)
                ref = solve_ivp(lambda t, y: tt_derivative(y, float(d), a), (0.0, PRIMITIVE), s0, rtol=1e-11, atol=1e-12)
                end = ref.y[:, -1]
                assert np.max(np.abs(traj[-1, :2] - end[:2])) < 1e-7 and abs(wrap(traj[-1, 2] - end[2])) < 1e-7
                # and RK4's own error at 2 cm (1.3e-6 seen)
                assert not kept or abs(traj[-1, 3] - end[3]) < 1e-5, (d, a, traj[-1, 3], end[3])


def test_cpp_and_python_searches_find_the_same_path():
    """The same search (the C++ one without the traversal cost, the Reeds-Shepp expansion, the
    free-space heuristic, the weight on its heuristic and the heuristic's coarse cells, as the
    paper's): on the room with a heading-reversal goal both return the same states."""
    from cartpush.navigation.hybrid_astar import chain_shape, plan_python, search_params

    cost = room(inflation=Inflation(weight=0.0))
    goal = (5.5, 4.0, math.pi / 2)
    params = search_params(analytic=False)
    params.heuristic_weight, params.heuristic_cell = 1.0, 0.0
    out = cost.search_grid.plan([2.0, 1.5, 0.0, 0.0], goal, chain_shape(), params)
    assert out["found"]
    a = out["path"]
    b = np.array(plan_python(cost, (2.0, 1.5, 0.0), goal, max_expansions=4000))
    assert a.shape == b.shape
    np.testing.assert_allclose(a, b, atol=1e-4)  # the Python hitch is tabulated (~1e-6 rad)


def test_a_goal_facing_the_other_way_in_an_open_room_is_found():
    cost = room(14.0, 10.0)
    goal = (4.0, 5.0, math.pi)  # the start faces +x: the cart must turn round
    path = np.array(plan(cost, (4.0, 5.0, 0.0), goal))
    assert math.hypot(*(path[-1, :2] - goal[:2])) < 0.25 and abs(wrap(path[-1, 2] - math.pi)) < 0.25
    assert all(footprint_clear(cost, s) for s in path[::5])


def test_a_goal_in_a_closed_pocket_is_refused_at_once():
    """The 2-D distance does not reach the start: refused before any search (well under a
    second; the search's own clock says how long)."""
    from cartpush import _core
    from cartpush.navigation.hybrid_astar import chain_shape, search_params

    cost = room(wall_col=50)
    start, goal = (2.5, 3.0, 0.0), (8.0, 3.0, 0.0)
    out = _core.hybrid_astar(cost.distance, cost.map.resolution, cost.map.origin, [*start, 0.0], goal,
                             chain_shape(), search_params())
    assert not out["found"] and out["expansions"] == 0 and out["elapsed_ms"] < 1000.0
    assert out["message"].startswith("no path: the goal is not connected to the start")
    with pytest.raises(NoPathError, match="^no path: the goal is not connected to the start"):
        plan(cost, start, goal)


def test_the_search_stops_at_its_time_budget():
    cost = room(14.0, 10.0)
    with pytest.raises(NoPathError, match=r"^no path found within the 0\.001 s budget \(\d+ expansions\)$"):
        plan(cost, (2.0, 2.0, 0.0), (12.0, 8.0, math.pi), time_budget_s=0.001, margin=0.0)


def test_a_search_after_others_in_its_thread_finds_what_one_in_a_fresh_thread_finds():
    """The search keeps its working memory in its thread between searches: what a search
    leaves there (a longer search, one cut off by its budget) does not change the next one."""
    import threading

    cost = room(14.0, 10.0, wall_col=70)
    query = ((2.0, 2.0, 0.0), (3.0, 7.0, math.pi))
    fresh = {}
    worker = threading.Thread(target=lambda: fresh.update(path=np.array(plan(cost, *query))))
    worker.start()
    worker.join()
    with pytest.raises(NoPathError):
        plan(cost, (2.0, 2.0, 0.0), (12.0, 8.0, math.pi), time_budget_s=0.001)
    plan(cost, (2.0, 5.0, math.pi / 2), (5.0, 2.0, 0.0))
    np.testing.assert_array_equal(np.array(plan(cost, *query)), fresh["path"])


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"distance": np.zeros(5)}, "distance must be a 2-D grid"),
    ({"distance": np.full((4, 4), np.nan)}, "distance must be non-negative (inf: no obstacle)"),
    ({"resolution": 0.0}, "resolution must be positive"),
    ({"origin": [0.0, 0.0]}, "origin must have 3 values"),
    ({"start": [1.0, 1.0, 0.0]}, "start must have 4 values"),
    ({"goal": [1.0, np.inf, 0.0]}, "goal must be finite"),
    ({"cost": np.zeros((3, 3))}, "cost must have the distance grid's shape"),
    ({"cost": np.full((4, 4), 2.0)}, "cost must be within [0, 1]"),
])
def test_cpp_search_inputs_are_checked(kwargs, message):
    from cartpush import _core
    from cartpush.navigation.hybrid_astar import chain_shape, search_params

    args = {"distance": np.ones((4, 4)), "resolution": 0.1, "origin": [0.0, 0.0, 0.0], "start": [0.1, 0.1, 0.0, 0.0],
            "goal": [0.2, 0.2, 0.0], "shape": chain_shape(), "params": search_params(), **kwargs}
    with pytest.raises(ValueError) as err:
        _core.hybrid_astar(**args)
    assert str(err.value) == message


@pytest.mark.parametrize(("field", "value", "message"), [
    ("heuristic_weight", 0.9, "heuristic_weight must be finite and at least 1"),
    ("heuristic_weight", math.inf, "heuristic_weight must be finite and at least 1"),
    ("squeeze_cost", -1.0, "squeeze_cost must be finite and non-negative"),
    ("squeeze_cost", math.nan, "squeeze_cost must be finite and non-negative"),
    ("heuristic_cell", -0.1, "heuristic_cell must be within [0, 10] m"),
    ("heuristic_cell", 11.0, "heuristic_cell must be within [0, 10] m"),
    ("alphas", [0.0] * 1001, "alphas must be at most 1000 steering angles"),
])
def test_cpp_search_params_are_checked(field, value, message):
    from cartpush.navigation.hybrid_astar import chain_shape, search_params

    params = search_params()
    setattr(params, field, value)
    with pytest.raises(ValueError) as err:
        room().search_grid.plan([2.0, 2.0, 0.0, 0.0], (5.0, 2.0, 0.0), chain_shape(), params)
    assert str(err.value) == message


def test_the_cpp_footprint_check_equals_pythons_for_carts_of_several_capsules_off_their_axles():
    """The search's check (C++) and footprints_clear (Python) on the same random states in a
    cluttered room, for the hospital cart (two capsules, 0.45 m behind its axle) and the MP-500
    base (two capsules behind its axle): they agree state by state, and both reject states
    the paper's one-capsule footprint would pass."""
    from cartpush import _core
    from cartpush.navigation.hybrid_astar import chain_shape, footprints_clear
    from cartpush.profile import load_profile

    cost = room()
    cells = cost.map.cells.copy()
    rng = np.random.default_rng(3)
    for r, c in rng.integers(5, 55, size=(25, 2)):  # pillars
        cells[r : r + 3, c : c + 3] = OCCUPIED
    cost = Costmap.inflate(OccupancyMap(cells, 0.1, (0.0, 0.0, 0.0)), 0.0)
    states = np.column_stack([rng.uniform(0.5, 9.5, 600), rng.uniform(0.5, 5.5, 600), rng.uniform(-np.pi, np.pi, 600),
                              rng.uniform(-0.6, 0.6, 600)])
    paper = [footprints_clear(cost, s) for s in states]
    for name in ("hospital-cart", "mp500-long-arms"):
        geom = load_profile(name).geometry
        shape = chain_shape(geom)
        py = [footprints_clear(cost, s, geom) for s in states]
        cpp = [_core.footprints_clear(cost.distance, 0.1, (0.0, 0.0, 0.0), [s], shape) for s in states]
        assert py == cpp
        assert 50 < sum(py) < 550  # both kinds among the states
        assert any(p and not q for p, q in zip(paper, py))  # a body the paper's footprint misses


def test_plan_clear_squeezes_through_the_door_that_needs_it_and_keeps_d_safe_elsewhere():
    """A corridor with two doorways: A (0.65 m) lets the cart through only closer to its frame
    than d_safe, B (0.85 m, off the straight line) has room for d_safe. One search keeps d_safe
    wherever it costs less than squeezing: closer only at A, not at B, where the search
    without a margin (what a fall-back to it would plan for the whole route) cuts past B's
    frame."""
    from cartpush.navigation.hybrid_astar import plan_clear
    from cartpush.navigation.navigate import capsule_clearance
    from cartpush.planning.geometry import GEOMETRY, base_from_cart

    res = 0.05
    cells = np.full((int(4.0 / res), int(14.0 / res)), FREE, dtype=np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = OCCUPIED
    for x, door_y, door_w in ((5.0, 2.0, 0.65), (9.0, 2.5, 0.85)):  # 20 cm walls
        c = int(x / res)
        cells[:, c:c + 4] = OCCUPIED
        cells[int((door_y - door_w / 2) / res):int((door_y + door_w / 2) / res), c:c + 4] = FREE
    # no traversal cost: nothing but the margin keeps the path off the frames
    costmap = Costmap.inflate(OccupancyMap(cells, res, (0.0, 0.0, 0.0)), 0.0, Inflation(weight=0.0))
    start, goal = (1.5, 2.0, 0.0), (12.5, 2.0, 0.0)
    cart_capsule, base_capsule = GEOMETRY.capsules

    def clearance(path):
        base = np.array([base_from_cart(s[:3], s[3], 0.0) for s in path])
        return np.minimum(capsule_clearance(costmap, path[:, :3], cart_capsule), capsule_clearance(costmap, base, base_capsule))

    with pytest.raises(NoPathError):  # d_safe everywhere: no way through A
        plan(costmap, start, goal, margin=GEOMETRY.d_safe)
    path = np.array(plan_clear(costmap, start, goal))
    assert math.hypot(*(path[-1, :2] - goal[:2])) < 0.25
    cl = clearance(path)
    at_a, at_b = np.abs(path[:, 0] - 5.1) < 1.2, np.abs(path[:, 0] - 9.1) < 1.2
    near_start = path[:, 0] < 2.5  # the start pose itself is closer to the end wall
    assert cl[at_a].min() < GEOMETRY.d_safe  # squeezed through A (it must be)
    assert cl[~at_a & ~near_start].min() >= GEOMETRY.d_safe, cl[~at_a & ~near_start].min()
    no_margin = np.array(plan(costmap, start, goal))
    assert clearance(no_margin)[np.abs(no_margin[:, 0] - 9.1) < 1.2].min() < GEOMETRY.d_safe
