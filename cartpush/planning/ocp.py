"""One optimal-control-problem builder for all four planners (paper eq. "optimization" and
"optLF"): the cost of the paper (Q = blkdiag(diag(2, 2, 0.5), 0.1 I), R = 0.1 I, N = 50),
input bounds, the arms' bounds, the base-velocity bounds of the paper's intermediate
variables (eliminated, see models.py), and the CBF constraints from N_obs obstacle points per capsule.

Decision variables are ordered x0, u0, x1, u1, ..., x_N and every constraint depends on one
stage (dynamics as x_{k+1} - F(x_k, u_k)), which is the structure FATROP detects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cartpush.planning.cbf import GAMMA, capsule_sdf
from cartpush.planning.models import ReducedModel

FAR = 1.0e3  # where unused obstacle slots are parked (h is large there)
# Each stage's reference: the pose (x, y, theta) and its direction of travel (+1 forward, -1
# backward: the reference moves against its heading, e.g. a global path's reversing segment).
REF_WIDTH = 4
REVERSE_SMOOTHING = 0.05  # m/s: the reversal penalty's corner, rounded (0.01: FATROP fails solves near v = 0)
REVERSE_STEP_M = 1e-3  # a stage's reference moving back more than this along its heading: backward
REVERSE_ANGLE = math.radians(120.0)  # ... and its step more than this off the heading
SETTLE_RADIUS_M = 0.3  # within this of a resting reference pose the cart may reverse (the goal tolerance)
# The stage functions merge common subexpressions: every obstacle point's SDF shares the
# capsule's sin and cos (LF-MPC, 10 points: the stage Jacobian 3946 -> 2901 operations).
CSE = {"cse": True}


@dataclass(frozen=True)
class OcpConfig:
    horizon: int = 50
    dt: float = 0.1
    n_obs: int = 5  # obstacle points per capsule
    # CBF rows on stages 0 .. cbf_horizon - 1 only (None: every stage, the paper's problem and
    # the default). A short CBF horizon is faster (10 points per capsule: 2.9 against 5.5 ms)
    # and fails fewer solves among moving points (the crowded hall: 15 -> 0), but beyond it the
    # plan runs straight through an obstacle on the reference and the cart stops in front of
    # it: a post on a straight line is passed with every stage (N = 30) and not with 10, 15 or
    # 20 (tests/test_planning.py). Measured: benchmarks/planner_speed.py.
    cbf_horizon: int | None = None
    gamma: float = GAMMA
    q_pose: tuple[float, float, float] = (2.0, 2.0, 0.5)
    q_arm: float = 0.1
    r_input: float = 0.1
    # Beyond the paper: r_reverse x |the first input (a speed in every model) against the
    # reference's direction of travel| per stage (smoothed; see travel_direction). A reference
    # that reverses itself is still followed backward. None: the planner's own default
    # (mpc.PLANNERS; build_ocp alone takes it as 0, the paper's cost).
    r_reverse: float | None = None


@dataclass
class Ocp:
    """The transcribed problem: the NLP dict, bounds, and how to read a solution."""

    model: ReducedModel
    config: OcpConfig
    nlp: dict
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    equality: list[bool]
    heading_rows: np.ndarray  # first arm row (theta1 + theta2, then the joints') in g for stages 0..N (empty if none)
    curvature_rows: np.ndarray | None = None  # bool per row of g: False for the CBF rows, whose
    # second derivatives the fast solver leaves out of the Lagrangian Hessian
    # SX functions of one stage (see _stage_derivatives), keyed by whether it has CBF rows
    stage_derivatives: dict | None = None
    _arm_buffer: object = field(default=None, repr=False, compare=False)
    _recovery: tuple | None = field(default=None, repr=False, compare=False)

    @property
    def cbf_stages(self) -> int:
        """How many stages (from the first) carry the CBF rows."""
        h = self.config.cbf_horizon
        return self.config.horizon if h is None else min(h, self.config.horizon)

    def bounds_from(self, x0: np.ndarray, recovery: float) -> tuple[np.ndarray, ...]:
        """(lbw, ubw, lbg, ubg) for a solve from x0. An arm state outside its bounds (a
        push, or integration error at the boundary) would make the problem infeasible: the
        bounds are widened to x0 and close back at `recovery` per stage."""
        lbw, ubw, lbg, ubg = self.lbw.copy(), self.ubw.copy(), self.lbg.copy(), self.ubg.copy()
        w_rows, w_of, w_steps, g_rows, g_of, g_steps = self._recovery_rows()
        lbw[w_rows] = np.minimum(lbw[w_rows], x0[w_of] + recovery * w_steps)
        ubw[w_rows] = np.maximum(ubw[w_rows], x0[w_of] - recovery * w_steps)
        if g_rows.size:  # the arm rows (theta1 + theta2, the joint limits) likewise
            v0 = self._arm_values(x0)[g_of]
            lbg[g_rows] = np.minimum(lbg[g_rows], v0 + recovery * g_steps)
            ubg[g_rows] = np.maximum(ubg[g_rows], v0 - recovery * g_steps)
        return lbw, ubw, lbg, ubg

    def _recovery_rows(self) -> tuple[np.ndarray, ...]:
        """Where bounds_from widens: the rows of w (the arm states of stages 1..N), the state
        each is, its stage; the arm rows of g (stages 0..N), the arm value each is, and its
        stage times its rate (a joint row is a cosine, or the elbow's c2, of the angle: slower
        than it by up to half). Made once: a tick's loop over them cost 40 us."""
        if self._recovery is None:
            nx, n = self.model.nx, self.config.horizon
            ks = np.arange(1, n + 1)
            states = np.arange(3, nx)
            w_rows = (ks[None, :] * (nx + self.model.nu) + states[:, None]).ravel()
            w_of, w_steps = np.repeat(states, n), np.tile(ks, states.size).astype(float)
            names = self.model.arm_row_names if self.heading_rows.size else ()
            k_all = np.arange(n + 1)
            g_rows = np.array([self.heading_rows + j for j in range(len(names))], dtype=int).ravel()
            g_of = np.repeat(np.arange(len(names)), n + 1)
            rates = np.array([1.0 if name == "heading" else 0.5 for name in names])
            g_steps = (rates[:, None] * k_all[None, :]).ravel()
            self._recovery = (w_rows, w_of, w_steps, g_rows, g_of, g_steps)
        return self._recovery

    def _arm_values(self, x0) -> np.ndarray:
        """The arm rows at x0, through a bound buffer (solvers.BufferedSolver): a plain call
        of the CasADi function converts to and from DM, about 70 us a tick."""
        if self._arm_buffer is None:
            from cartpush.planning.solvers import BufferedSolver  # solvers imports this module

            self._arm_buffer = BufferedSolver(self.model.arm_inequality, copies=False)
        return self._arm_buffer(i0=x0)["o0"]

    def stage_pieces(self, w, p) -> tuple[list, list, list, ca.MX, ca.MX]:
        """A symbolic (w, p) as the stages see it: the states (N + 1), inputs (N), references
        (N + 1), and the cart's and the base's obstacle points (n_obs, 2)."""
        nx, nu, n, n_obs = self.model.nx, self.model.nu, self.config.horizon, self.config.n_obs
        nz = nx + nu
        xs = [w[k * nz : k * nz + nx] for k in range(n + 1)]
        us = [w[k * nz + nx : (k + 1) * nz] for k in range(n)]
        refs = [p[nx + REF_WIDTH * k : nx + REF_WIDTH * (k + 1)] for k in range(n + 1)]
        off = nx + REF_WIDTH * (n + 1)
        pc = ca.reshape(p[off : off + 2 * n_obs], 2, n_obs).T
        pb = ca.reshape(p[off + 2 * n_obs : off + 4 * n_obs], 2, n_obs).T
        return xs, us, refs, pc, pb

    @property
    def n_w(self) -> int:
        return self.lbw.size

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Solution vector -> states (N+1, nx), inputs (N, nu)."""
        nx, nu, n = self.model.nx, self.model.nu, self.config.horizon
        w = np.asarray(w, dtype=float).ravel()
        stage = w[: n * (nx + nu)].reshape(n, nx + nu)
        xs = np.vstack([stage[:, :nx], w[n * (nx + nu) :].reshape(1, nx)])
        return xs, stage[:, nx:]

    def pack(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        n = self.config.horizon
        return np.concatenate([np.hstack([xs[:n], us]).ravel(), xs[n]])

    def parameters(self, x_init, ref, cart_points, base_points, free_reversal: bool = False) -> np.ndarray:
        """p = (x_init, reference (N+1, REF_WIDTH): the poses (N+1, 3) with their directions of
        travel, cart points (n_obs, 2), base points (n_obs, 2)). `free_reversal`: no direction
        anywhere, so the reversal penalty costs nothing (the paper's cost)."""
        ref = np.asarray(ref, dtype=float).reshape(-1, 3)
        direction = np.zeros(len(ref)) if free_reversal else travel_direction(ref, np.asarray(x_init, dtype=float)[:2])
        return np.concatenate(
            [
                np.asarray(x_init, dtype=float).ravel(),
                np.column_stack([ref, direction]).ravel(),
                _slots(cart_points, self.config.n_obs),
                _slots(base_points, self.config.n_obs),
            ]
        )


def travel_direction(ref: np.ndarray, cart_xy=None) -> np.ndarray:
    """Per reference pose: -1 where the reference moves back along its heading to the next
    pose, +1 where it moves forward or rests (the last pose keeps the direction it was
    reached in), 0 - no direction, reversing is free - at a resting pose the cart at
    `cart_xy` is within SETTLE_RADIUS_M of: settling onto a goal may take a step back."""
    ref = np.asarray(ref, dtype=float)
    step = np.diff(ref[:, :2], axis=0)
    along = np.sum(step * np.column_stack([np.cos(ref[:-1, 2]), np.sin(ref[:-1, 2])]), axis=1)
    # backward: the step points against the heading (more than REVERSE_ANGLE off it); at a
    # sharp corner the interpolated heading turns ahead of the position, a little past 90 deg
    # off the step, and that is still forward
    d = np.where((along < -REVERSE_STEP_M) & (along < math.cos(REVERSE_ANGLE) * np.hypot(*step.T)), -1.0, 1.0)
    d = np.append(d, d[-1:] if len(d) else 1.0)
    if cart_xy is not None:
        moving = np.hypot(*step.T) > REVERSE_STEP_M
        resting = ~np.append(moving, False)
        near = np.hypot(ref[:, 0] - cart_xy[0], ref[:, 1] - cart_xy[1]) < SETTLE_RADIUS_M
        d[resting & near] = 0.0
    return d


def _slots(points, n) -> np.ndarray:
    out = np.full((n, 2), FAR)
    if points is not None and len(points):
        p = np.asarray(points, dtype=float).reshape(-1, 2)[:n]
        out[: len(p)] = p
    return out.ravel()


def capsule_poses(model: ReducedModel, x):
    """([(centre, heading) of each cart capsule], [... of each base capsule]) for a symbolic
    state: each capsule placed from its body's axle midpoint."""
    g = model.geom
    th1, th2 = model.arms(x)
    thc = x[2]
    phi = thc - th2
    th0 = phi - th1
    base = ca.vertcat(
        x[0] - g.l1 * ca.cos(thc) - g.radius * ca.cos(phi) - g.r_f * ca.cos(th0),
        x[1] - g.l1 * ca.sin(thc) - g.radius * ca.sin(phi) - g.r_f * ca.sin(th0),
    )
    cart_caps, base_caps = g.capsules
    return [c.centre((x[0], x[1], thc)) for c in cart_caps], [c.centre((base[0], base[1], th0)) for c in base_caps]


def cbf_rows(model: ReducedModel, config: OcpConfig) -> int:
    """CBF rows of a stage: each obstacle point of a body against each of its capsules."""
    return config.n_obs * sum(len(body) for body in model.geom.capsules)


def build_ocp(model: ReducedModel, config: OcpConfig = OcpConfig()) -> Ocp:
    if config.cbf_horizon is not None and config.cbf_horizon < 1:
        raise ValueError(f"cbf_horizon must be at least 1 stage (None: all), got {config.cbf_horizon}")
    nx, nu, n, dt = model.nx, model.nu, config.horizon, config.dt
    n_cbf = n if config.cbf_horizon is None else min(config.cbf_horizon, n)
    g = model.geom
    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    # The paper's discretisation x_{k+1} = x_k + f(x_k, u_k) dt (explicit Euler).
    F = ca.Function("F", [x, u], [x + dt * model.f(x, u)])

    # CBF of every obstacle slot, one stage: h(F(x, u)) - (1 - gamma) h(x) >= 0.
    pc = ca.SX.sym("pc", config.n_obs, 2)
    pb = ca.SX.sym("pb", config.n_obs, 2)
    xn = F(x, u)
    now, nxt = capsule_poses(model, x), capsule_poses(model, xn)
    rows = []
    for j in range(config.n_obs):  # per point: the cart's capsules, then the base's
        for body_now, body_next, pts, caps in zip(now, nxt, (pc, pb), g.capsules):
            p = pts[j, :].T
            for (c0, h0), (c1, h1), cap in zip(body_now, body_next, caps):
                h_now = capsule_sdf(c0, h0, p, cap.half_length, cap.radius, g.d_safe)
                h_next = capsule_sdf(c1, h1, p, cap.half_length, cap.radius, g.d_safe)
                rows.append(h_next - (1.0 - config.gamma) * h_now)
    cbf = ca.Function("cbf", [x, u, pc, pb], [ca.vertcat(*rows)])

    q = np.diag(list(config.q_pose) + [config.q_arm] * (nx - 3))
    r = config.r_input * np.eye(nu)

    # One stage as SX functions (generated once, called N times from the MX problem):
    # cost, and the path constraints [theta1 + theta2, (v0, w0), CBF rows].
    xref = ca.SX.sym("xref", REF_WIDTH)
    err = ca.vertcat(xref[:3], ca.DM.zeros(nx - 3)) - x
    stage_cost = ca.mtimes([err.T, q, err]) + ca.mtimes([u.T, r, u])
    # a smoothed |min(0, s)|: linear, not quadratic, so that even a slow reversal costs
    s_fwd = xref[3] * u[0]
    if config.r_reverse:
        stage_cost += 0.5 * config.r_reverse * (ca.sqrt(s_fwd**2 + REVERSE_SMOOTHING**2) - s_fwd)
    path, path_lo, path_hi = [], [], []
    if model.arm_inequality.size1_out(0):  # theta1 + theta2, the joint limits
        path.append(model.arm_inequality(x))
        path_lo += list(model.arm_lower)
        path_hi += list(model.arm_upper)
    if model.derived_base_velocity:
        # the paper's intermediate variables (v0_bar, w0_bar), eliminated: bounded and penalised
        base_vel = model.full_inputs(x, u)[:2]
        path.append(base_vel)
        path_lo += [-model.limits.v_max, -model.limits.w_base_max]
        path_hi += [model.limits.v_max, model.limits.w_base_max]
        stage_cost += config.r_input * ca.sumsqr(base_vel)
    n_cbf_rows = cbf_rows(model, config)
    cbf_lo, cbf_hi = [0.0] * n_cbf_rows, [np.inf] * n_cbf_rows  # close a stage's path block
    L = ca.Function("stage_cost", [x, u, xref], [stage_cost])
    P = ca.Function("stage_path", [x, u], [ca.vertcat(*path) if path else ca.SX(0, 1)])
    terminal = ca.Function("terminal_cost", [x, xref], [ca.mtimes([err.T, q, err])])
    arm_ineq = model.arm_inequality

    x_init = ca.MX.sym("x_init", nx)
    ref = ca.MX.sym("ref", (n + 1) * REF_WIDTH)
    p_cart = ca.MX.sym("p_cart", config.n_obs * 2)
    p_base = ca.MX.sym("p_base", config.n_obs * 2)
    pc_m = ca.reshape(p_cart, 2, config.n_obs).T
    pb_m = ca.reshape(p_base, 2, config.n_obs).T

    xs = [ca.MX.sym(f"x{k}", nx) for k in range(n + 1)]
    us = [ca.MX.sym(f"u{k}", nu) for k in range(n)]
    w, lbw, ubw = [], [], []
    gs, lbg, ubg, eq, curved = [], [], [], [], []
    x_lo, x_hi = model.x_bounds()

    heading_rows = []

    def add(expr, lo, hi, n_cbf=0):
        gs.append(expr)
        curved.extend([True] * (len(lo) - n_cbf) + [False] * n_cbf)
        lbg.extend(lo)
        ubg.extend(hi)
        eq.extend([a == b for a, b in zip(lo, hi)])

    cost = 0
    # Per stage, FATROP's order: the gap-closing row x_{k+1} - F(x_k, u_k) first, then the
    # stage's path constraints (the initial condition is a stage-0 path equality).
    free = [-np.inf] * nx  # x0 is the measurement: bounded only by its equality
    for k in range(n):
        w += [xs[k], us[k]]
        lbw += (free if k == 0 else list(x_lo)) + list(model.u_lower)
        ubw += ([np.inf] * nx if k == 0 else list(x_hi)) + list(model.u_upper)
        cost += L(xs[k], us[k], ref[REF_WIDTH * k : REF_WIDTH * (k + 1)])
        add(xs[k + 1] - F(xs[k], us[k]), [0.0] * nx, [0.0] * nx)
        if k == 0:
            add(xs[0] - x_init, [0.0] * nx, [0.0] * nx)
        if model.arm_inequality.size1_out(0):
            heading_rows.append(len(lbg))  # stage k's path block starts with the arm rows
        if k < n_cbf:
            add(ca.vertcat(P(xs[k], us[k]), cbf(xs[k], us[k], pc_m, pb_m)), path_lo + cbf_lo, path_hi + cbf_hi,
                n_cbf_rows)
        elif path:
            add(P(xs[k], us[k]), path_lo, path_hi)
    w.append(xs[n])
    lbw += list(x_lo)
    ubw += list(x_hi)
    cost += terminal(xs[n], ref[REF_WIDTH * n : REF_WIDTH * (n + 1)])
    if arm_ineq.size1_out(0):
        heading_rows.append(len(lbg))
        add(arm_ineq(xs[n]), list(model.arm_lower), list(model.arm_upper))

    nlp = {
        "x": ca.vertcat(*w),
        "p": ca.vertcat(x_init, ref, p_cart, p_base),
        "f": cost,
        "g": ca.vertcat(*gs),
    }
    no_cbf = ca.Function("no_cbf", [x, u, pc, pb], [ca.SX(0, 1)])
    derivs = {
        True: _stage_derivatives(x, u, xref, pc, pb, F, L, P, cbf, terminal, arm_ineq,
                                 _cbf_jacobian(model, config, x, u, F, pc, pb)),
        False: _stage_derivatives(x, u, xref, pc, pb, F, L, P, no_cbf, terminal, arm_ineq, ca.SX(0, nx + nu)),
    }
    return Ocp(model, config, nlp, np.array(lbw), np.array(ubw), np.array(lbg), np.array(ubg), eq,
               np.array(heading_rows, dtype=int), np.array(curved), derivs)


def _cbf_jacobian(model: ReducedModel, config: OcpConfig, x, u, F, pc, pb):
    """d(CBF rows)/d(x, u) by the chain rule through the capsule poses: per obstacle point only
    the 3 derivatives of h with respect to the capsule's pose are formed, where forward-mode AD
    would carry all nx + nu directions through every point (2.6k -> ~1k operations a stage)."""
    g, nx, nu = model.geom, x.shape[0], u.shape[0]
    xu = ca.vertcat(x, u)
    xn = F(x, u)
    s = ca.SX.sym("s", nx)
    caps = [cap for body in g.capsules for cap in body]  # the cart's, then the base's
    q_s = [ca.vertcat(c, h) for body in capsule_poses(model, s) for c, h in body]
    poses = ca.Function("capsule_poses", [s], q_s + [ca.jacobian(qk, s) for qk in q_s])
    q = ca.SX.sym("q", 3)
    pt = ca.SX.sym("pt", 2)
    # the gradient does not depend on the radius (the SDF is the axis distance minus it)
    dh = [ca.Function("capsule_sdf_grad", [q, pt],
                      [ca.jacobian(capsule_sdf(q[:2], q[2], pt, cap.half_length, 0.0, g.d_safe), q)])
          for cap in caps]
    m = len(caps)
    now, nxt = poses(x), poses(xn)
    jf = ca.jacobian(xn, xu)
    pad = ca.SX(3, nu)
    q0, j0 = now[:m], [ca.horzcat(jk, pad) for jk in now[m:]]
    q1, j1 = nxt[:m], [ca.mtimes(jk, jf) for jk in nxt[m:]]
    n_cart = len(g.cart_capsules)
    rows = []
    for j in range(config.n_obs):  # the order of the cbf rows: per point, the cart's capsules then the base's
        for i in range(m):
            p = (pc if i < n_cart else pb)[j, :].T
            rows.append(ca.mtimes(dh[i](q1[i], p), j1[i]) - (1.0 - config.gamma) * ca.mtimes(dh[i](q0[i], p), j0[i]))
    return ca.vertcat(*rows)


def _stage_derivatives(x, u, xref, pc, pb, F, L, P, cbf, terminal, arm_ineq, cbf_jac) -> dict:
    """First and second derivatives of one stage, as small SX functions: the NLP's Jacobian
    and Lagrangian Hessian are assembled from N calls of these (block-banded and block-
    diagonal), which is much cheaper than CasADi's AD through the MX graph of stage calls.
    The Hessian leaves the CBF rows' curvature out (a Gauss-Newton-like Hessian)."""
    nx = x.shape[0]
    xu = ca.vertcat(x, u)
    path = ca.vertcat(P(x, u), cbf(x, u, pc, pb))
    n_p = P.size1_out(0)
    sigma = ca.SX.sym("sigma")
    lam_gap = ca.SX.sym("lam_gap", nx)
    lam_path = ca.SX.sym("lam_path", n_p)
    lagrangian = sigma * L(x, u, xref) - ca.dot(lam_gap, F(x, u)) + ca.dot(lam_path, P(x, u))
    lam_all = ca.SX.sym("lam_all", path.shape[0])  # every path row, the CBF's included
    full_lagrangian = sigma * L(x, u, xref) - ca.dot(lam_gap, F(x, u)) + ca.dot(lam_all, path)
    lam_head = ca.SX.sym("lam_head", arm_ineq.size1_out(0))
    terminal_lagrangian = sigma * terminal(x, xref) + ca.dot(lam_head, arm_ineq(x))
    return {
        # the gradient of the whole stage Lagrangian by reverse mode: cheaper than J^T lambda
        "grad": ca.Function("stage_grad", [x, u, xref, pc, pb, sigma, lam_gap, lam_all],
                            [ca.gradient(full_lagrangian, xu)], CSE),
        "terminal_grad": ca.Function("terminal_grad", [x, xref, sigma, lam_head],
                                     [ca.gradient(terminal_lagrangian, x)], CSE),
        # the stage's values with their Jacobians (they share most of the work)
        "jac": ca.Function("stage_jac", [x, u, pc, pb],
                           [F(x, u), path, ca.jacobian(F(x, u), xu),
                            ca.densify(ca.vertcat(ca.jacobian(P(x, u), xu), cbf_jac))], CSE),
        "hess": ca.Function("stage_hess", [x, u, xref, sigma, lam_gap, lam_path],
                            [ca.densify(ca.hessian(lagrangian, xu)[0])], CSE),
        "terminal_jac": ca.Function("terminal_jac", [x], [ca.densify(ca.jacobian(arm_ineq(x), x))], CSE),
        "terminal_hess": ca.Function("terminal_hess", [x, xref, sigma, lam_head],
                                     [ca.densify(ca.hessian(terminal_lagrangian, x)[0])], CSE),
    }
