"""Beyond the paper: planning with the arms. Where the truck-trailer search finds no path (it
holds the second arm joint straight, theta2 = 0), a maneuver is optimised on the
leader-follower model, whose theta2 lets the base swing out while the cart turns tighter:
one trajectory optimisation (IPOPT) of the whole maneuver from start to goal, both capsules
kept out of the map's obstacles through a smooth (B-spline) interpolation of the costmap's
distance grid, multi-point turns allowed. It is local (start and goal at most
MAX_DISTANCE_M apart: a dead end's U-turn, a tight corner) and its guess is the straight
line from start to goal with the heading turning along it, nothing drawn for the map at hand.

The result is checked as the global search's paths are (both capsules, densely, with the
local planner's d_safe) and handed on as a path of states (x_c, y_c, theta_c, theta1,
theta2); LF-MPC then follows its cart poses, reversing where the maneuver does.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cartpush.navigation.costmap import Costmap
from cartpush.navigation.hybrid_astar import NoPathError, footprints_clear
from cartpush.planning.geometry import GEOMETRY, wrap
from cartpush.planning.models import make_model
from cartpush.planning.ocp import capsule_poses

MAX_DISTANCE_M = 6.0  # start to goal: beyond this a straight-line guess is no guide
DISTANCE_CAP_M = 2.0  # the distance grid is clipped here: only what is near matters
CROP_M = 4.0  # the distance grid is taken this far round start and goal


def cart_reach_m(geom) -> float:
    """Farther than this from the cart's axle no point of either capsule lies (arms within
    their limits: the chain at full length bounds it)."""
    cart, base = geom.capsules
    return max(max(c.reach for c in cart), geom.l1 + geom.radius + geom.r_f + max(c.reach for c in base))


@dataclass(frozen=True)
class ManeuverConfig:
    duration_s: float = 24.0  # the maneuver's time (re-timed by arc length afterwards)
    stages: int = 60
    # clearance each capsule keeps: the local planner's d_safe (0.1) and a cell, since the
    # capsules are constrained at 5 points along their axes and the grid is 0.05 m
    margin_m: float = 0.15
    rate_weight: float = 5.0  # on input changes: a smooth maneuver, few cusps
    arm_weight: float = 0.1  # on theta1, theta2 away from centred


class ManeuverError(NoPathError):
    """No maneuver found: the message says why."""


def plan_maneuver(costmap: Costmap, start, goal, time_budget_s: float = 10.0,
                  config: ManeuverConfig = ManeuverConfig()) -> np.ndarray:
    """(n, 5) states (x_c, y_c, theta_c, theta1, theta2) from start (arms centred) to the goal
    cart pose, both capsules clear by d_safe; ManeuverError if none is found in the budget."""
    start, goal = np.asarray(start, dtype=float)[:3], np.asarray(goal, dtype=float)[:3]
    dist = math.hypot(*(goal[:2] - start[:2]))
    if dist > MAX_DISTANCE_M:
        raise ManeuverError(f"start and goal {dist:.1f} m apart: a maneuver spans at most {MAX_DISTANCE_M:g} m")
    t0 = time.monotonic()
    model = make_model("leader_follower")
    geom, n, dt = model.geom, config.stages, config.duration_s / config.stages
    nx, nu = model.nx, model.nu
    sdf, xy_lo, xy_hi = _distance_function(costmap, start, goal)
    # one NLP in SX (the spline enters as call nodes): IPOPT's exact Hessian stays cheap
    X, U = ca.SX.sym("X", nx, n + 1), ca.SX.sym("U", nu, n)
    lo, hi = model.x_bounds()
    g, lbg, ubg = [], [], []

    def bound(expr, low, high):
        g.append(expr)
        lbg.extend(np.broadcast_to(low, expr.shape[0]).tolist())
        ubg.extend(np.broadcast_to(high, expr.shape[0]).tolist())

    lim = model.limits
    cost = 0
    for k in range(n):
        bound(X[:, k + 1] - (X[:, k] + dt * model.f(X[:, k], U[:, k])), 0.0, 0.0)
        base = model.full_inputs(X[:, k], U[:, k])
        bound(base[:2], [-lim.v_max, -lim.w_base_max], [lim.v_max, lim.w_base_max])
        cost += ca.sumsqr(U[:, k]) + config.arm_weight * ca.sumsqr(X[3:, k])
        if k:
            cost += config.rate_weight * ca.sumsqr(U[:, k] - U[:, k - 1])
    for k in range(n + 1):
        x = X[:, k]
        bound(model.arm_inequality(x), model.arm_lower, model.arm_upper)
        for body, caps in zip(capsule_poses(model, x), geom.capsules):
            for (centre, heading), cap in zip(body, caps):
                axis = ca.vertcat(ca.cos(heading), ca.sin(heading))
                for off in np.linspace(-cap.half_length, cap.half_length, 5):
                    bound(sdf(centre + off * axis), cap.radius + config.margin_m, np.inf)
    end = [goal[0], goal[1], start[2] + _turn(start[2], goal[2])]
    # bounds: x0 fixed (arms centred), the final cart pose fixed, the arms within their limits
    x_lo = np.tile(np.asarray(lo, dtype=float)[:, None], (1, n + 1))
    x_hi = np.tile(np.asarray(hi, dtype=float)[:, None], (1, n + 1))
    x_lo[:2], x_hi[:2] = xy_lo[:, None], xy_hi[:, None]  # on the distance grid's crop
    x_lo[:, 0] = x_hi[:, 0] = [*start, 0.0, 0.0]
    x_lo[:3, n] = x_hi[:3, n] = end
    u_lo = np.tile(np.asarray(model.u_lower, dtype=float)[:, None], (1, n))
    u_hi = np.tile(np.asarray(model.u_upper, dtype=float)[:, None], (1, n))
    w = ca.vertcat(ca.vec(X), ca.vec(U))
    s = np.linspace(0.0, 1.0, n + 1)
    guess = np.vstack([start[0] + s * (end[0] - start[0]), start[1] + s * (end[1] - start[1]),
                       start[2] + s * (end[2] - start[2]), 0 * s, 0 * s])
    budget = time_budget_s - (time.monotonic() - t0)
    if budget <= 0.5:
        raise ManeuverError("no time left in the planning budget for a maneuver")
    solver = ca.nlpsol("maneuver", "ipopt", {"x": w, "f": cost, "g": ca.vertcat(*g)},
                       {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "max_iter": 1000,
                                                       "max_wall_time": budget}})
    sol = solver(x0=np.concatenate([guess.ravel(order="F"), np.zeros(nu * n)]),
                 lbx=np.concatenate([x_lo.ravel(order="F"), u_lo.ravel(order="F")]),
                 ubx=np.concatenate([x_hi.ravel(order="F"), u_hi.ravel(order="F")]), lbg=lbg, ubg=ubg)
    if not solver.stats()["success"]:
        raise ManeuverError(f"no maneuver on the leader-follower model: {solver.stats()['return_status']}")
    xs = np.asarray(sol["x"]).ravel()[: nx * (n + 1)].reshape(n + 1, nx)
    path = _densify(xs, 10)
    path[:, 2] = wrap(path[:, 2])
    if not footprints_clear(costmap, path, geom, margin=geom.d_safe):
        raise ManeuverError("the maneuver found does not keep d_safe between its stages")
    return path


def _turn(a: float, b: float) -> float:
    """b - a wrapped to (-pi, pi]; a reversal turns left."""
    return float(wrap(b - a))


def _distance_function(costmap: Costmap, start, goal) -> tuple[ca.Function, np.ndarray, np.ndarray]:
    """Distance (m) to the nearest obstacle's surface at a point, as a B-spline of the grid
    within CROP_M of start and goal (the spline over the whole of a 604 x 307 map took 18 s
    to build), and the bounds (lo, hi) that keep the cart's centre where its capsules stay
    on that crop (open where the crop is the map's own edge)."""
    m = costmap.map
    if abs(m.origin[2]) > 1e-12:
        raise ManeuverError("a maneuver needs a map without an origin yaw")
    rows, cols = m.cells.shape
    ends = np.array([start[:2], goal[:2]])
    cell_lo = np.floor((ends.min(axis=0) - CROP_M - m.origin[:2]) / m.resolution).astype(int)
    cell_hi = np.ceil((ends.max(axis=0) + CROP_M - m.origin[:2]) / m.resolution).astype(int)
    c0, r0 = np.maximum(cell_lo, 0)
    c1, r1 = np.minimum(cell_hi, [cols, rows])
    xs = m.origin[0] + (np.arange(c0, c1) + 0.5) * m.resolution
    ys = m.origin[1] + (np.arange(r0, r1) + 0.5) * m.resolution
    d = np.minimum(costmap.distance[r0:r1, c0:c1] - 0.5 * m.resolution, DISTANCE_CAP_M)  # centres -> surfaces
    reach = cart_reach_m(GEOMETRY)
    lo = np.where([c0 > 0, r0 > 0], [xs[0] + reach, ys[0] + reach], -np.inf)
    hi = np.where([c1 < cols, r1 < rows], [xs[-1] - reach, ys[-1] - reach], np.inf)
    return ca.interpolant("distance", "bspline", [xs, ys], d.T.ravel(order="F")), lo, hi


def _densify(states: np.ndarray, k: int) -> np.ndarray:
    """k states per stage, linearly between the optimised ones (the collision check's)."""
    t = np.arange(len(states))
    fine = np.linspace(0.0, len(states) - 1, (len(states) - 1) * k + 1)
    return np.column_stack([np.interp(fine, t, states[:, j]) for j in range(states.shape[1])])
