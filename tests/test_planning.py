"""The MPC planners: solver configurations, warm start, failure policy, CBF avoidance."""

from dataclasses import replace

import numpy as np
import pytest

from cartpush.planning.cbf import capsule_sdf_batch
from cartpush.planning.geometry import GEOMETRY
from cartpush.planning.mpc import PLANNERS, MpcPlanner
from cartpush.planning.obstacles import ObstacleSet
from cartpush.planning.ocp import OcpConfig
from cartpush.planning.references import Reference, sharp_sine
from cartpush.planning.tracking import run_tracking, tracking_error

SMALL = OcpConfig(horizon=15, n_obs=2)


def straight(length=3.0, speed=0.3):
    t = np.linspace(0.0, length / speed, 31)
    return Reference("straight", t, np.column_stack([speed * t, 0 * t, 0 * t]))


@pytest.fixture(scope="module", params=["ipopt", "fatrop"])
def lf(request):
    return MpcPlanner("lf-mpc", request.param, config=SMALL)


def test_every_planner_solves_with_both_solvers():
    ref = straight().window(0.0, SMALL.horizon, SMALL.dt)
    for name in PLANNERS:
        for solver in ("ipopt", "fatrop"):
            p = MpcPlanner(name, solver, config=SMALL)
            x = np.zeros(p.model.nx)
            r = p.plan(x, ref)
            assert r.action == "solved", (name, solver, r.status)
            assert r.u[0] > 0.05  # drives forward along the reference


def test_both_solvers_find_the_same_plan():
    ref = sharp_sine().window(2.0, SMALL.horizon, SMALL.dt)
    x = np.array([0.5, 0.3, 0.6, 0.1, -0.1])
    a = MpcPlanner("lf-mpc", "ipopt", config=SMALL).plan(x, ref)
    b = MpcPlanner("lf-mpc", "fatrop", config=SMALL).plan(x, ref)
    np.testing.assert_allclose(a.x_plan, b.x_plan, atol=1e-3)


def test_warm_start_reuses_the_shifted_plan(lf):
    lf.reset()
    ref = straight().window(0.0, SMALL.horizon, SMALL.dt)
    x = np.zeros(5)
    first = lf.plan(x, ref)
    guess = lf.ocp.unpack(lf._initial_guess(first.x_plan[1]))
    np.testing.assert_allclose(guess[0][:-1], np.vstack([first.x_plan[1:-1], first.x_plan[-1:]]), atol=1e-12)


def _fail_with(planner, inject):
    """Runs one good tick, then ticks with `inject` applied; returns the actions seen."""
    planner.reset()
    ref = straight().window(0.0, SMALL.horizon, SMALL.dt)
    x = np.zeros(5)
    assert planner.plan(x, ref).action == "solved"
    actions = []
    with inject(planner):
        for _ in range(planner.max_fallback + 2):
            actions.append(planner.plan(x, ref))
    return actions


class _patch:
    def __init__(self, obj, name, value):
        self.obj, self.name, self.value = obj, name, value

    def __enter__(self):
        self.old = getattr(self.obj, self.name)
        setattr(self.obj, self.name, self.value)

    def __exit__(self, *exc):
        setattr(self.obj, self.name, self.old)


def _check_fallback_then_stop(results, planner):
    actions = [r.action for r in results]
    assert actions[: planner.max_fallback] == ["fallback"] * planner.max_fallback
    assert actions[planner.max_fallback :] == ["stop", "stop"]
    assert np.all(results[-1].u == 0.0)  # a safe stop: zero velocities
    # a fallback executes the previous plan shifted, never the failed solution
    assert np.all(np.isfinite([r.u for r in results]))
    assert not planner._warm  # the next solve starts cold


class _NanSolver:
    """Wraps a solver: reports success, returns NaN."""

    def __init__(self, real):
        self.real = real

    def __call__(self, **kw):
        out = self.real(**kw)
        out["x"] = out["x"] * np.nan
        return out

    def stats(self):
        return self.real.stats()


class _patch_both:
    def __init__(self, planner):
        self.planner = planner

    def __enter__(self):
        self.old = (self.planner.warm_solver, self.planner.cold_solver)
        self.planner.warm_solver = _NanSolver(self.old[0])
        self.planner.cold_solver = _NanSolver(self.old[1])

    def __exit__(self, *exc):
        self.planner.warm_solver, self.planner.cold_solver = self.old


def test_nan_solution_is_never_executed(lf):
    results = _fail_with(lf, _patch_both)
    _check_fallback_then_stop(results, lf)


def test_infeasible_problem_falls_back(lf):
    real = lf.ocp.bounds_from

    def impossible(x0, rec):
        lbw, ubw, lbg, ubg = real(x0, rec)
        row = lf.ocp.heading_rows[1]
        lbg[row] = ubg[row] = 0.85  # theta1 + theta2 = 0.85 after one 0.1 s step: out of reach
        return lbw, ubw, lbg, ubg

    results = _fail_with(lf, lambda p: _patch(p.ocp, "bounds_from", impossible))
    _check_fallback_then_stop(results, lf)
    assert all(r.status not in ("True", "0", "Solve_Succeeded") for r in results)


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
def test_iteration_limit_falls_back(solver):
    planner = MpcPlanner("lf-mpc", solver, config=SMALL)
    ref = straight().window(0.0, SMALL.horizon, SMALL.dt)
    assert planner.plan(np.zeros(5), ref).action == "solved"
    limited = MpcPlanner("lf-mpc", solver, config=SMALL, max_iter=1)
    limited._plan, limited._warm = planner._plan, False
    results = [limited.plan(np.array([0.0, 0.4, 0.5, 0.2, -0.3]), ref) for _ in range(limited.max_fallback + 2)]
    _check_fallback_then_stop(results, limited)


def test_late_solution_is_refused():
    planner = MpcPlanner("lf-mpc", "ipopt", config=SMALL, deadline_ms=1e-6)
    r = planner.plan(np.zeros(5), straight().window(0.0, SMALL.horizon, SMALL.dt))
    assert r.action == "stop" and r.status.startswith("late (")


def test_cbf_keeps_the_cart_and_base_clear_of_an_obstacle_on_the_path():
    ref = straight(length=4.0)
    post = np.array([[1.6, 0.05]])  # a post right on the reference line
    free = run_tracking(ref, MpcPlanner("lf-mpc", "fatrop", config=OcpConfig(horizon=30, n_obs=2)), settle_s=3.0)
    avoid = run_tracking(
        ref, MpcPlanner("lf-mpc", "fatrop", config=OcpConfig(horizon=30, n_obs=2)), ObstacleSet(points=post), settle_s=3.0
    )
    g = GEOMETRY

    def clearance(run):
        cart = min(capsule_sdf_batch(c[:2], c[2], post, g.cap_half_length, g.cart_cap_radius)[0] for c in run.cart)
        base = min(capsule_sdf_batch(b[:2], b[2], post, g.cap_half_length, g.cap_radius)[0] for b in run.base)
        return min(cart, base)

    assert clearance(free) < 0.0  # without the CBF the cart drives through the post
    assert clearance(avoid) >= g.d_safe - 0.02  # with it, d_safe is kept (up to the discretisation)
    assert avoid.error[-1] < 0.3  # and it still ends near the reference's end


def test_fcl_nearest_points_of_points_boxes_and_discs():
    obs = ObstacleSet(points=[[1.0, 0.5]], boxes=[(0.0, 2.0, 0.0, 1.0, 0.5)], discs=[(-1.5, 0.0, 0.3)])
    pts = obs.nearest_points((0.0, 0.0), 0.0, 0.35, 0.2, n=3)
    np.testing.assert_allclose(pts[0], [1.0, 0.5], atol=1e-12)  # point: |(0.65, 0.5)| - 0.2 = 0.62 away
    np.testing.assert_allclose(pts[1], [-1.2, 0.0], atol=1e-6)  # disc: 1.2 - 0.35 - 0.2 = 0.65 away
    # box: its face y = 1.75 runs parallel to the capsule, any x over the segment is nearest
    assert pts[2][1] == pytest.approx(1.75, abs=1e-6) and abs(pts[2][0]) <= 0.35
    assert len(obs.nearest_points((0.0, 0.0), 0.0, 0.35, 0.2, n=2)) == 2


def test_a_points_nearest_point_and_distance_are_fcls():
    """Points are measured in closed form; python-fcl (a 1e-6 m sphere for each point, against
    the capsule) is the independent measure: the same order and the same nearest points."""
    import fcl

    from cartpush.planning.cbf import capsule_sdf_batch
    from cartpush.planning.obstacles import _transform

    rng = np.random.default_rng(7)
    pts = rng.uniform(-2.0, 2.0, (60, 2))
    obs = ObstacleSet(points=pts)
    for _ in range(20):
        centre, heading = rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi, np.pi)
        half, radius = rng.uniform(0.1, 0.5), rng.uniform(0.1, 0.3)
        capsule = fcl.CollisionObject(fcl.Capsule(radius, 2 * half), _transform(*centre, heading, axis_along_x=True))
        theirs = []
        for p in pts:
            request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
            result = fcl.DistanceResult()
            d = fcl.distance(capsule, fcl.CollisionObject(fcl.Sphere(1e-6), _transform(*p, 0.0)), request, result)
            theirs.append(d)
        ours = capsule_sdf_batch(centre, heading, pts, half, radius)
        outside = np.array(theirs) > 0  # FCL's signed distance inside a capsule is not a distance to it
        np.testing.assert_allclose(ours[outside], np.array(theirs)[outside] + 1e-6, atol=1e-5)
        got = obs.nearest_points(centre, heading, half, radius, n=5, reach=10.0, spacing=0.0)
        np.testing.assert_array_equal(got, pts[np.argsort(ours)[:5]])


@pytest.mark.parametrize("name", ["unicycle", "truck_trailer", "leader_follower", "whole_body"])
def test_the_buffered_full_inputs_are_casadis(name):
    from dataclasses import replace

    from cartpush.planning.models import make_model

    model = make_model(name)
    rng = np.random.default_rng(0)
    for _ in range(3):
        x, u = rng.uniform(-0.5, 0.5, model.nx), rng.uniform(-0.5, 0.5, model.nu)
        np.testing.assert_array_equal(model.full_inputs_at(x, u), np.asarray(model.full_inputs(x, u)).ravel())
    assert replace(model, name="other")._full_inputs_call is None  # a copy binds its own


def test_tracking_error_is_the_papers():
    e = tracking_error([1.0, 2.0, 0.5], [0.0, 0.0, 0.0])
    assert e == pytest.approx(2 * 5.0 + 0.5 * 0.25)
    assert tracking_error([0, 0, np.pi - 0.1], [0, 0, -np.pi + 0.1]) == pytest.approx(0.5 * 0.04)


def test_buffered_call_gives_the_dict_call_solution_and_checks_sizes():
    from cartpush.planning.solvers import BufferedSolver

    p = MpcPlanner("lf-mpc", "fatrop", config=SMALL)
    x = np.array([0.5, 0.3, 0.6, 0.1, -0.1])
    ref = sharp_sine().window(2.0, SMALL.horizon, SMALL.dt)
    args = {"x0": p._initial_guess(x), "p": p.ocp.parameters(x, ref, None, None)}
    args.update(zip(("lbx", "ubx", "lbg", "ubg"), p.ocp.bounds_from(x, 0.05)))
    buffered = p.cold_solver
    assert isinstance(buffered, BufferedSolver)
    w = buffered(**args)["x"]
    assert buffered.stats()["success"]
    np.testing.assert_array_equal(w, np.asarray(buffered.fn(**args)["x"]).ravel())
    with pytest.raises(ValueError):
        buffered(**dict(args, p=args["p"][:-1]))
    with pytest.raises(ValueError, match="unknown solver inputs: lbz"):
        buffered(**dict(args, lbz=0.0))


def test_two_buffered_functions_share_their_inputs_only_when_they_have_the_same():
    import casadi as ca

    from cartpush.planning.solvers import BufferedSolver

    x, y = ca.MX.sym("x", 3), ca.MX.sym("y", 2)
    total = BufferedSolver(ca.Function("total", [x, y], [ca.sum1(x) + ca.sum1(y)], ["x", "y"], ["s"]))
    product = BufferedSolver(ca.Function("product", [x, y], [ca.dot(x, x) * y[0]], ["x", "y"], ["s"]))
    product.share_inputs(total)
    total(x=[1.0, 2.0, 3.0], y=[4.0, 5.0])  # the copy into the shared arrays
    assert product.evaluate()["s"][0] == 14.0 * 4.0
    other = BufferedSolver(ca.Function("other", [x, ca.MX.sym("y", 3)], [ca.sum1(x)], ["x", "y"], ["s"]))
    with pytest.raises(ValueError) as err:
        other.share_inputs(total)
    assert str(err.value) == "total has other inputs than other"


@pytest.mark.parametrize("model_name, config, profile", [(spec.model, replace(SMALL, r_reverse=spec.r_reverse), "paper")
                                                         for spec in PLANNERS.values()]
                         + [("leader_follower", OcpConfig(horizon=15, n_obs=2, cbf_horizon=4), "paper")]
                         + [(name, SMALL, "hospital-cart") for name in ("leader_follower", "whole_body")])
def test_assembled_stage_derivatives_equal_casadi_ad(model_name, config, profile):
    """The fast solver's Jacobian (gathered column by column), Lagrangian gradient and Hessian
    (the CBF rows' curvature left out) are assembled from stage functions; they must equal
    CasADi's AD of the NLP, the Jacobian's pattern included (FATROP reads the stages off it).
    The hospital cart: two capsules on the cart, off its axle, a CBF row for each."""
    import casadi as ca

    from cartpush.planning.models import make_model
    from cartpush.planning.ocp import build_ocp, cbf_rows
    from cartpush.planning.solvers import nlp_functions
    from cartpush.profile import load_profile

    ocp = build_ocp(make_model(model_name, load_profile(profile).geometry), config)
    assert cbf_rows(ocp.model, config) == config.n_obs * (3 if profile == "hospital-cart" else 2)
    fs = {f.name(): f for f in nlp_functions(ocp)}
    w, p, f, g = ocp.nlp["x"], ocp.nlp["p"], ocp.nlp["f"], ocp.nlp["g"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    curved = ca.DM(ocp.curvature_rows.astype(float))
    assert not ocp.curvature_rows.all()  # the CBF rows are marked
    ref = ca.Function("ref", [w, p, lam_f, lam_g], [g, ca.jacobian(g, w), ca.gradient(lam_f * f + ca.dot(lam_g, g), w),
                                                   ca.hessian(lam_f * f + ca.dot(lam_g * curved, g), w)[0]])
    rng = np.random.default_rng(1)
    wv, pv = rng.uniform(-0.5, 0.5, w.shape[0]), rng.uniform(-1.0, 1.0, p.shape[0])
    lv = rng.normal(size=g.shape[0])
    g0, j0, gr0, h0 = (np.array(ca.densify(v)) for v in ref(wv, pv, 0.7, lv))
    g1, j1 = (np.array(ca.densify(v)) for v in fs["nlp_jac_g"](wv, pv))
    gr1, h1 = (np.array(ca.densify(v)) for v in fs["nlp_hess_l"](wv, pv, 0.7, lv))
    np.testing.assert_allclose(g1, g0, atol=1e-12)
    np.testing.assert_allclose(j1, j0, atol=1e-12)
    np.testing.assert_allclose(gr1, gr0, atol=1e-12)
    np.testing.assert_allclose(h1, h0, atol=1e-12)
    assert fs["nlp_hess_l"].sparsity_out(1).is_symmetric()
    # every structural nonzero of AD's Jacobian is in the assembled one's pattern, and no more
    # than the stage blocks' (dense path rows, the dynamics' own pattern, the identities)
    ad_pattern = ca.Function("jp", [w, p], [ca.jacobian(g, w)]).sparsity_out(0)
    assembled = fs["nlp_jac_g"].sparsity_out(1)
    assert (ad_pattern + assembled).nnz() == assembled.nnz()


def test_a_run_stopped_at_its_first_tick_still_has_metrics():
    """A robot that fails before its first plan (a stale input, a fault) gives a one-sample run."""
    from cartpush.planning.mpc import MpcPlanner
    from cartpush.planning.references import sharp_sine
    from cartpush.planning.tracking import Stop, run_tracking

    def stop_at_once(*_):
        raise Stop("stopped")

    run = run_tracking(sharp_sine(), MpcPlanner("lf-mpc"), supervisor=stop_at_once)
    m = run.metrics()
    assert len(run.t) == 1 and run.failure == "stopped" and not m["ok"]
    assert m["cart_slip_max_mps"] == 0.0 and m["cusps"] == 0


def test_travel_direction_of_a_reference():
    """+1 along the heading and at rest, -1 moving back along it, 0 at a resting pose close by."""
    from cartpush.planning.ocp import travel_direction

    ahead = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.10, 0.0, 0.0]])
    np.testing.assert_array_equal(travel_direction(ahead), [1, 1, 1])
    back = np.array([[0.0, 0.0, np.pi / 2], [0.0, -0.05, np.pi / 2], [0.0, -0.10, np.pi / 2]])  # heading +y, moving -y
    np.testing.assert_array_equal(travel_direction(back), [-1, -1, -1])
    resting = np.array([[1.0, 1.0, 0.0]] * 3)
    np.testing.assert_array_equal(travel_direction(resting, (0.0, 0.0)), [1, 1, 1])  # far: reach it forward
    np.testing.assert_array_equal(travel_direction(resting, (0.9, 1.1)), [0, 0, 0])  # settling: either way
    arrive = np.vstack([ahead, ahead[-1:]])
    np.testing.assert_array_equal(travel_direction(arrive, (0.08, 0.0)), [1, 1, 0, 0])
    # at a sharp corner the interpolated heading turns ahead of the position, past 90 deg off
    # the step (the noisy corner's reference, seed 8): forward, not a reversal; 130 deg off is one
    corner = np.array([[2.94, 0.0, 1.694], [2.966, 0.0, 1.882], [2.963, 0.03, 1.825]])
    np.testing.assert_array_equal(travel_direction(corner), [1, 1, 1])
    against = np.array([[0.0, 0.0, np.radians(130)], [0.05, 0.0, np.radians(130)]])
    np.testing.assert_array_equal(travel_direction(against), [-1, -1])


@pytest.mark.slow
def test_lf_mpc_turns_noisy_sharp_corners_without_cusps_and_closer_than_nmpc():
    """A 90 deg corner read off a noisy map (waypoints 4 cm off sideways, headings 0.2 rad off),
    20 seeds: LF-MPC never reverses and tracks it closer than NMPC does on each."""
    from cartpush.planning.references import noisy

    lf, nmpc = MpcPlanner("lf-mpc"), MpcPlanner("nmpc")
    for seed in range(20):
        ref = noisy("corner", 0.04, seed, 0.2)
        ours, theirs = (run_tracking(ref, planner).metrics() for planner in (lf, nmpc))
        assert ours["ok"] and ours["cusps"] == 0, (seed, ours)
        assert ours["mean_error"] < theirs["mean_error"], (seed, ours["mean_error"], theirs["mean_error"])


@pytest.mark.parametrize("r_reverse, cusps", [(0.0, 1), (None, 0)])
def test_the_static_u_turn_pose_is_reached_without_reversing(r_reverse, cusps):
    """Under the paper's cost LF-MPC backs up at the start (a cusp); with the reversal penalty
    (LF-MPC's default) the cart drives round forward."""
    from cartpush.planning.mpc import MpcPlanner
    from cartpush.planning.ocp import OcpConfig
    from cartpush.planning.references import u_turn_pose
    from cartpush.planning.tracking import run_tracking

    m = run_tracking(u_turn_pose(), MpcPlanner("lf-mpc", config=OcpConfig(r_reverse=r_reverse))).metrics()
    assert m["ok"] and m["cusps"] == cusps, m


def test_a_reference_that_reverses_is_followed_backward():
    """The penalty is against the reference's direction: a reference moving back along its
    heading (the robot pulling the cart) is tracked backward."""
    from cartpush.planning.mpc import MpcPlanner
    from cartpush.planning.references import Reference
    from cartpush.planning.tracking import run_tracking

    from cartpush.planning.ocp import OcpConfig

    t = np.linspace(0.0, 8.0, 81)
    ref = Reference("pull_back", t, np.column_stack([-0.25 * t, 0.2 * np.sin(0.4 * t), np.zeros_like(t)]))  # heading +x
    run = run_tracking(ref, MpcPlanner("lf-mpc"))
    paper = run_tracking(ref, MpcPlanner("lf-mpc", config=OcpConfig(r_reverse=0.0))).metrics()
    m = run.metrics()
    # as well as under the paper's cost (a penalty blind to the direction: mean error 0.28)
    assert m["ok"] and m["cusps"] == 0 and m["mean_error"] < 1.05 * paper["mean_error"], (m, paper)
    assert run.cart[-1, 0] < -1.8  # it went the 2 m back


def test_after_a_failed_solve_the_next_ticks_plan_with_reversing_free():
    """LF-MPC's reversal penalty yields to a failure: the next REVERSE_RELEASE_TICKS plans get
    no direction of travel (the paper's cost), then the penalty is back."""
    from cartpush.planning.mpc import REVERSE_RELEASE_TICKS

    planner = MpcPlanner("lf-mpc", config=SMALL)
    seen = []
    parameters = planner.ocp.parameters

    def spy(*args, free_reversal=False):
        seen.append(free_reversal)
        return parameters(*args, free_reversal=free_reversal)

    planner.ocp.parameters = spy
    x = np.zeros(5)
    ref = np.column_stack([np.linspace(0.0, 1.0, SMALL.horizon + 1), np.zeros((SMALL.horizon + 1, 2))])
    planner.plan(x, ref)
    planner._fail(0.0, "forced")
    for _ in range(REVERSE_RELEASE_TICKS + 2):
        planner.plan(x, ref)
    assert seen == [False] + [True] * REVERSE_RELEASE_TICKS + [False] * 2
    # free means a zero direction column, the parameters otherwise the same
    p_free, p_dir = parameters(x, ref, None, None, free_reversal=True), parameters(x, ref, None, None)
    direction = np.arange(5, 5 + 4 * (SMALL.horizon + 1)).reshape(-1, 4)[:, 3]  # after x_init, per stage
    assert np.all(p_free[direction] == 0.0) and np.all(p_dir[direction] == 1.0)
    np.testing.assert_array_equal(np.delete(p_free, direction), np.delete(p_dir, direction))


@pytest.mark.slow
def test_the_posts_that_trapped_the_reversal_penalty_are_passed():
    """The planner-speed benchmark's scene: the sharp sine with 40 posts beside it, 10 CBF
    points per capsule. With the penalty never released the cart wedged itself between posts
    (mean error 5.2, the reference's end never reached); released after failed solves it
    passes them and tracks about as under the paper's cost (0.031 against 0.0305), though not
    as cleanly: around the posts where it had crept on, 15 solves fail and the planner stops
    the robot for 5 ticks."""
    from cartpush.planning.obstacles import posts_along

    ref = sharp_sine()
    posts = posts_along(ref, count=40)
    m = run_tracking(ref, MpcPlanner("lf-mpc", config=OcpConfig(n_obs=10)), posts).metrics()
    assert not m["diverged"] and m["mean_error"] < 0.04 and m["final_error"] < 0.05, m
