"""The real-time iteration: cartpush's Riccati interior-point QP solver against an independent
solver (IPOPT, on the same problem stacked as one sparse QP), its argument checks,
and LF-MPC with one Gauss-Newton step a tick against FATROP's converged solves."""

import casadi as ca
import numpy as np
import pytest

from cartpush import _core


def _random_ocp_qp(n, nx, nu, seed=0):
    """A feasible OCP QP: bounds round a random trajectory, some rows one-sided."""
    rng = np.random.default_rng(seed)
    nz = nx + nu
    ng = [int(v) for v in rng.integers(2, 6, n)] + [2]
    A = np.stack([np.eye(nx) + 0.1 * rng.standard_normal((nx, nx)) for _ in range(n)])
    B = 0.1 * rng.standard_normal((n, nx, nu))
    b = 0.05 * rng.standard_normal((n, nx))
    H = []
    for _ in range(n):
        M = rng.standard_normal((nz, nz))
        H.append(M @ M.T / nz + 0.1 * np.eye(nz))
    M = rng.standard_normal((nx, nx))
    x0 = rng.standard_normal(nx)
    zf, x = np.zeros((n, nz)), x0.copy()
    for k in range(n):
        u = rng.standard_normal(nu)
        zf[k] = np.concatenate([x, u])
        x = A[k] @ x + B[k] @ u + b[k]
    rows = sum(ng[:n])
    G = rng.standard_normal((rows, nz))
    gz = np.concatenate([G[sum(ng[:k]):sum(ng[:k + 1])] @ zf[k] for k in range(n)])
    lg, ug = gz - rng.uniform(0.05, 1, rows), gz + rng.uniform(0.05, 1, rows)
    ug[::3], lg[1::4] = np.inf, -np.inf
    GN = rng.standard_normal((ng[n], nx))
    return dict(ng=ng, x0=x0, A=A, B=B, b=b, H=np.stack(H), h=rng.standard_normal((n, nz)),
                HN=M @ M.T / nx + 0.1 * np.eye(nx), hN=rng.standard_normal(nx), G=G, lg=lg, ug=ug,
                GN=GN, lgN=GN @ x - 0.5, ugN=np.full(ng[n], np.inf), z=np.zeros((n, nz)), zN=np.zeros(nx))


def _reference(q, n, nx, nu):
    """The same QP as one sparse problem for IPOPT: (z_0, ..., z_N), its objective."""
    nz = nx + nu
    zs = [ca.MX.sym(f"z{k}", nz) for k in range(n)] + [ca.MX.sym("zN", nx)]
    f = sum(0.5 * ca.bilin(ca.DM(q["H"][k]), zs[k]) + ca.dot(ca.DM(q["h"][k]), zs[k]) for k in range(n))
    f += 0.5 * ca.bilin(ca.DM(q["HN"]), zs[n]) + ca.dot(ca.DM(q["hN"]), zs[n])
    g, lbg, ubg, r = [zs[0][:nx] - q["x0"]], [np.zeros(nx)], [np.zeros(nx)], 0
    for k in range(n):
        step = ca.DM(q["A"][k]) @ zs[k][:nx] + ca.DM(q["B"][k]) @ zs[k][nx:] + q["b"][k]
        g += [zs[k + 1][:nx] - step, ca.DM(q["G"][r:r + q["ng"][k]]) @ zs[k]]
        lbg += [np.zeros(nx), q["lg"][r:r + q["ng"][k]]]
        ubg += [np.zeros(nx), q["ug"][r:r + q["ng"][k]]]
        r += q["ng"][k]
    g.append(ca.DM(q["GN"]) @ zs[n])
    lbg.append(q["lgN"])
    ubg.append(q["ugN"])
    solver = ca.nlpsol("reference", "ipopt", {"x": ca.vertcat(*zs), "f": f, "g": ca.vertcat(*g)},
                       {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.tol": 1e-12,
                        "ipopt.bound_relax_factor": 0.0})  # IPOPT relaxes bounds by 1e-8 by default
    sol = solver(lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    return np.asarray(sol["x"]).ravel(), ca.Function("f", [ca.vertcat(*zs)], [f])


def _violation(q, z, zn):
    """The largest violation of the dynamics, x0 and the inequalities."""
    nx = q["x0"].size
    xs = np.vstack([z[:, :nx], zn])
    v = np.max(np.abs(xs[0] - q["x0"]))
    for k in range(len(z)):
        v = max(v, np.max(np.abs(xs[k + 1] - q["A"][k] @ xs[k] - q["B"][k] @ z[k, nx:] - q["b"][k])))
    rows = np.cumsum([0] + q["ng"][:-1])
    gz = np.concatenate([q["G"][rows[k]:rows[k + 1]] @ z[k] for k in range(len(z))] + [q["GN"] @ zn])
    lo, hi = np.concatenate([q["lg"], q["lgN"]]), np.concatenate([q["ug"], q["ugN"]])
    return max(v, np.max(np.maximum(lo - gz, 0)), np.max(np.maximum(gz - hi, 0)))


@pytest.mark.parametrize("nx, nu", [(4, 2), (6, 3)])  # a planner's size (fixed-size kernel), and another
def test_the_riccati_qp_solves_an_ocp_qp_as_an_independent_solver_does(nx, nu):
    n = 20
    q = _random_ocp_qp(n, nx, nu)
    qp = _core.RiccatiQp(nx, nu, q["ng"])
    res = qp.solve(**{k: v for k, v in q.items() if k != "ng"})  # tol 1e-7: complementarity, residuals
    assert res["success"] and res["status"] == "solved", res
    ours = np.concatenate([res["z"].ravel(), res["zN"]])
    ref, f = _reference(q, n, nx, nu)
    assert _violation(q, res["z"], res["zN"]) < 1e-9
    assert float(f(ours)) == pytest.approx(float(f(ref)), rel=1e-8)
    assert np.max(np.abs(ours - ref)) < 1e-3  # the objective's accuracy, seen in z (H's smallest eigenvalue ~0.1)
    assert np.allclose(res["z"][0, :nx], q["x0"])  # the first state is the one given


@pytest.mark.parametrize("screen", [0.3, 1e-3])
def test_a_screened_qp_has_the_whole_qps_solution(screen):
    """Sides far from their bounds at the start are left out; the solution is checked against
    them and they are put back when it violates one (at 1e-3 the first solution does)."""
    n, nx, nu = 20, 4, 2
    q = _random_ocp_qp(n, nx, nu, seed=3)
    args = {k: v for k, v in q.items() if k != "ng"}
    qp = _core.RiccatiQp(nx, nu, q["ng"])
    whole = qp.solve(**args)
    res = qp.solve(**args, screen=screen)
    assert res["success"] and whole["rounds"] == 1, res
    assert res["sides"] < whole["sides"] if screen == 0.3 else res["rounds"] > 1
    ours = np.concatenate([res["z"].ravel(), res["zN"]])
    ref, f = _reference(q, n, nx, nu)
    assert _violation(q, res["z"], res["zN"]) < 1e-9
    assert float(f(ours)) == pytest.approx(float(f(ref)), rel=1e-8)


def test_a_qp_array_of_the_wrong_shape_is_refused_by_name():
    q = _random_ocp_qp(5, 4, 2)
    qp = _core.RiccatiQp(4, 2, q["ng"])
    args = {k: v for k, v in q.items() if k != "ng"}
    with pytest.raises(ValueError) as err:
        qp.solve(**{**args, "A": q["A"][:, :, :3]})
    assert str(err.value) == "A must have shape (5, 4, 4), got (5, 4, 3)"
    bad = q["H"].copy()
    bad[2, 1, 1] = np.nan
    with pytest.raises(ValueError) as err:
        qp.solve(**{**args, "H": bad})
    assert str(err.value) == "H must be finite, got nan at index 79"
    with pytest.raises(ValueError) as err:
        qp.solve(**args, screen=0.0)
    assert str(err.value) == "screen must be positive"
    with pytest.raises(ValueError) as err:
        _core.RiccatiQp(0, 2, [1, 1])
    assert str(err.value) == "nx and nu must be at least 1"


def test_an_infeasible_qp_is_not_reported_solved():
    q = _random_ocp_qp(5, 4, 2)
    q["lg"][0], q["ug"][0] = 1.0, np.inf
    q["G"][0] = 0.0  # 0 >= 1
    res = _core.RiccatiQp(4, 2, q["ng"]).solve(**{k: v for k, v in q.items() if k != "ng"}, max_iter=30)
    assert not res["success"] and res["status"] == "max_iter"


@pytest.mark.slow
def test_lf_mpc_with_one_real_time_iteration_a_tick_tracks_as_fatrops_converged_solves_do():
    """The planner-speed benchmark's scene: the sharp sine among 40 posts, 10 CBF points per
    capsule, N = 50, the paper's cost; FATROP solves each tick to convergence, the RTI takes
    one Gauss-Newton step of the same problem."""
    from cartpush.planning.cbf import capsule_sdf_batch
    from cartpush.planning.geometry import GEOMETRY
    from cartpush.planning.mpc import MpcPlanner
    from cartpush.planning.obstacles import posts_along
    from cartpush.planning.ocp import OcpConfig
    from cartpush.planning.references import GENERATORS
    from cartpush.planning.tracking import run_tracking

    ref = GENERATORS["sharp_sine"]()
    posts = posts_along(ref, count=40)
    config = OcpConfig(horizon=50, n_obs=10, r_reverse=0.0)
    runs = {s: run_tracking(ref, MpcPlanner("lf-mpc", s, config=config), posts) for s in ("fatrop", "rti")}
    m = {s: r.metrics() for s, r in runs.items()}
    assert m["rti"]["ok"] and m["rti"]["solver_failures"] == 0, m["rti"]
    assert m["rti"]["mean_error"] == pytest.approx(m["fatrop"]["mean_error"], rel=0.05)
    assert m["rti"]["final_error"] < 0.05
    run = runs["rti"]
    centres = posts.centres[:, :2]  # the posts are points
    clearance = min(
        min(capsule_sdf_batch(c[:2], c[2], centres, GEOMETRY.cap_half_length, GEOMETRY.capsule_radii[0]).min(),
            capsule_sdf_batch(b[:2], b[2], centres, GEOMETRY.cap_half_length, GEOMETRY.capsule_radii[1]).min())
        for c, b in zip(run.cart, run.base))
    assert clearance > GEOMETRY.d_safe / 2  # never at a post (the CBF keeps d_safe)


@pytest.mark.slow
def test_a_rejected_step_is_retried_then_solved_to_convergence_and_the_run_goes_on(monkeypatch):
    """Forced failures: on every 10th tick of the RTI the step's QP fails (the converged
    fall-back solves the tick), on every 7th no step is feasible enough (RETRIES more steps,
    then the fall-back). The run tracks the reference as the RTI alone does, and every forced
    tick is counted as a converged fall-back."""
    from cartpush.planning import rti
    from cartpush.planning.mpc import MpcPlanner
    from cartpush.planning.references import sharp_sine
    from cartpush.planning.tracking import run_tracking

    free = run_tracking(sharp_sine(), MpcPlanner("lf-mpc", "rti")).metrics()
    calls = {"ticks": 0, "steps": 0, "forced": 0, "forced_steps": 0}
    step, solve = rti.RealTimeIteration.step, rti.RealTimeIteration.__call__

    def failing_step(self, w, *args):
        calls["steps"] += 1
        w_new, info = step(self, w, *args)
        return (None, {**info, "return_status": "forced"}) if calls["ticks"] % 10 == 0 else (w_new, info)

    def counted(self, **inputs):
        calls["ticks"] += 1
        forced = calls["ticks"] % 10 == 0 or calls["ticks"] % 7 == 0
        calls["forced"] += forced
        before = calls["steps"]
        if calls["ticks"] % 7 == 0:  # every step of this tick found infeasible
            monkeypatch.setattr(rti, "VIOLATION_TOL", -1.0)
        try:
            return solve(self, **inputs)
        finally:
            monkeypatch.setattr(rti, "VIOLATION_TOL", 1e-3)
            if calls["ticks"] % 7 == 0 and calls["ticks"] % 10:
                calls["forced_steps"] += calls["steps"] - before

    monkeypatch.setattr(rti.RealTimeIteration, "step", failing_step)
    monkeypatch.setattr(rti.RealTimeIteration, "__call__", counted)
    run = run_tracking(sharp_sine(), MpcPlanner("lf-mpc", "rti"))
    m = run.metrics()
    assert m["ok"] and m["solver_failures"] == free["solver_failures"] == 0
    assert calls["forced"] > 20
    assert m["converged_fallbacks"] >= calls["forced"]
    sevenths = sum(1 for k in range(1, calls["ticks"] + 1) if k % 7 == 0 and k % 10)
    assert calls["forced_steps"] == sevenths * (1 + rti.RETRIES)  # each retried, then solved to convergence
    assert m["mean_error"] == pytest.approx(free["mean_error"], rel=0.05)
    assert {"rti", "converged", "cold"} <= set(run.modes)


def test_a_new_reference_mid_run_keeps_the_rti_warm():
    """A re-plan hands the loop a new reference (here at 4 s: a path bending 0.4 rad left from
    where the cart is). The next tick starts from the plan it has (the RTI's step, checked,
    with its fall-back), not from a cold solve: the run's only cold solve is its first, and
    the cart follows the new reference."""
    from cartpush.planning.mpc import MpcPlanner
    from cartpush.planning.references import Reference
    from cartpush.planning.tracking import run_tracking

    t = np.linspace(0.0, 12.0, 121)
    straight = Reference("straight", t, np.column_stack([0.3 * t, np.zeros_like(t), np.zeros_like(t)]))
    handed = {}

    def replan_at_4_s(now, state, obs, t_in_ref, robot):
        if now < 4.0 or handed:
            return None
        x, y, th = state.cart
        s = 0.3 * t
        heading = th + 0.4 * np.minimum(s / 1.5, 1.0)  # bending over its first 1.5 m
        xs = x + np.concatenate([[0.0], np.cumsum(np.cos(heading[:-1]) * np.diff(s))])
        ys = y + np.concatenate([[0.0], np.cumsum(np.sin(heading[:-1]) * np.diff(s))])
        handed["ref"] = Reference("bent", t, np.column_stack([xs, ys, heading]))
        handed["tick"] = int(round(now / 0.1))
        return handed["ref"]

    run = run_tracking(straight, MpcPlanner("lf-mpc", "rti"), supervisor=replan_at_4_s)
    m = run.metrics()
    assert handed and m["solver_failures"] == 0, m
    assert run.modes[0] == "cold" and m["cold_solves"] == 1, [i for i, mode in enumerate(run.modes) if mode == "cold"]
    assert run.modes[handed["tick"] + 1] != "cold"
    end = handed["ref"].poses[-1]
    assert np.hypot(*(run.cart[-1, :2] - end[:2])) < 0.1  # where the new reference ends
