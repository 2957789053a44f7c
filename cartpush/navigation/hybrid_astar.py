"""Hybrid A* on the truck-trailer model, the paper's global planner.

The search state is the cart pose and the hitch angle theta1 (theta2 = 0: the TT model);
primitives drive the cart forward or backward along arcs of a few virtual steering angles,
integrating the hitch as ``models.truck_trailer`` does. 0.2 rad is the largest steering with a
steady hitch inside the jackknife limit (the hitch point, Joint1, trails the cart's axle by
L1 + R = 0.8 m); 0.45 rad turns sharper for as long as the hitch stays inside it. A node is kept only if both bodies (the cart's capsule and the
base's) are clear of the inflated map and |theta1| stays within its limit. The heuristic is
the larger of the straight-line distance and an obstacle-aware 2D Dijkstra distance to the
goal (in C++: also, near the goal, the free-space cost of the turns it needs, see
free_space_table); every few expansions a goal shot (a closed-loop steering rollout toward the goal pose,
forward) and, where it fails, the analytic expansion (the cart's Reeds-Shepp path at the
primitives' tightest radius, forward and backward, the hitch integrated along it; in C++
only), each checked like a primitive, may end the search. A time budget
(or an expansion limit) ends the search with NoPathError("no path ..."); a goal the 2-D
distance does not connect to the start is refused before any search.

`plan` runs the search in C++ (the costmap's ``search_grid``, cpp/src/hybrid_astar.cpp, without
the GIL; its obstacle heuristic, cpp/src/obstacle_heuristic.cpp, is the 2-D distance expanded
lazily from the goal only as far as the search asks, and kept per goal, so a re-plan to the
same goal on the same costmap starts from it) and pays the costmap's traversal cost (``cartpush.navigation.costmap``: the inflation
layer's weight x cost per metre of cart travel, the 2-D heuristic weighted alike), so that
paths keep their distance where there is room; `plan_python` is the paper's search in Python
(no traversal cost), kept as the reference the C++ one is tested (with the weight 0) and
benchmarked against (benchmarks/global_planner.py).
"""

from __future__ import annotations

import functools
import heapq
import math

import numpy as np

from cartpush import _core
from cartpush.navigation.costmap import Costmap
from cartpush.planning.geometry import GEOMETRY, PAPER_GEOMETRY, ChainGeometry, base_from_cart, resolve, wrap
from cartpush.planning.models import THETA1_MAX
from cartpush.planning.references import Reference

STEP = 0.02  # m of cart travel per integration step (the hitch is stiff: r_F / |v| is short)
PRIMITIVE = 0.4  # m per primitive
ALPHAS = (-0.45, -0.2, 0.0, 0.2, 0.45)  # rad of virtual steering, the paper cart's (L1 = 0.35 m)
XY_RES, TH_RES, HITCH_RES = 0.15, math.radians(10), 0.15
REVERSE_COST = 2.0
GEAR_CHANGE_COST = 0.5
STEER_COST = 0.2
SHOT_EVERY = 20
# The C++ search's f = g + HEURISTIC_WEIGHT x h (weighted A*): paths within about 10 % of the
# least cost, in a third of the expansions or fewer on the shipped scenarios
HEURISTIC_WEIGHT = 1.1
# m: the obstacle heuristic's cells (Smac downsamples its own): a quarter of a 5 cm map's cells
HEURISTIC_CELL_M = 0.1
# per m of cart travel where the bodies keep less than d_safe (plan_clear): a metre squeezed
# past an obstacle counts as two; the margin is kept wherever that costs less
SQUEEZE_COST = 1.0
MIN_TURN_RADIUS = PAPER_GEOMETRY.l1 / math.tan(ALPHAS[-1])  # of the cart's axle at full virtual steering


def steady_curvature(geom: ChainGeometry, theta1: float = THETA1_MAX) -> float:
    """The curvature (1/m) of the cart's axle path at which the hitch holds still at theta1
    (the TT model's theta1' = 0: kappa = sin(theta1) / (r_F + (L1 + R) cos(theta1))): the
    sharpest turn the chain keeps up without jackknifing. The paper's chain: 0.74 /m; a cart
    pushed from its far end, with its long lever, turns less sharply (the hospital cart: 0.42)."""
    return math.sin(theta1) / (geom.r_f + (geom.l1 + geom.radius) * math.cos(theta1))


def curvature_scale(geom: ChainGeometry = GEOMETRY) -> float:
    """How sharply this chain turns against the paper's (1 on the paper's)."""
    return steady_curvature(geom) / steady_curvature(PAPER_GEOMETRY)


def steering_angles(geom: ChainGeometry = GEOMETRY) -> tuple[float, ...]:
    """The search's virtual steering angles for a cart (w_c = v tan(alpha) / L1): the paper
    cart's set of curvatures scaled by curvature_scale, so that each chain's primitives span
    the same share of the turns it can hold without jackknifing (the hitch's bound and the
    footprint checks still decide each primitive). On the paper's cart: ALPHAS."""
    k = curvature_scale(geom)
    return tuple(math.atan(geom.l1 * k * math.tan(a) / PAPER_GEOMETRY.l1) for a in ALPHAS)


def min_turn_radius(geom: ChainGeometry = GEOMETRY) -> float:
    """The cart axle's tightest turning radius among the search's primitives (the paper
    cart's: MIN_TURN_RADIUS, 0.72 m)."""
    return MIN_TURN_RADIUS / curvature_scale(geom)


class NoPathError(RuntimeError):
    """The search ended without a path."""


class GoalNotConnected(NoPathError):
    """Refused before any search: no margin or budget would find a path."""


def tt_derivative(state, v, alpha, geom: ChainGeometry = GEOMETRY) -> np.ndarray:
    """d/dt of (x_c, y_c, theta_c, theta1) for cart speed v and steering alpha (the TT model);
    state (..., 4) with v and alpha broadcasting against its leading axes."""
    state = np.asarray(state, dtype=float)
    thc, th1 = state[..., 2], state[..., 3]
    w_c = v * np.tan(alpha) / geom.l1
    return np.stack([v * np.cos(thc), v * np.sin(thc), w_c, hitch_rate(th1, v, alpha, geom)], axis=-1)


def hitch_rate(th1, v, alpha, geom: ChainGeometry = GEOMETRY):
    """d theta1 / dt of the TT model: the cart's yaw rate minus the base's (its own alone)."""
    w_c = v * np.tan(alpha) / geom.l1
    w0 = (v * np.sin(th1) - (geom.l1 + geom.radius) * w_c * np.cos(th1)) / geom.r_f
    return w_c - w0


def hitch_step(th1, direction, alpha, ds: float, geom: ChainGeometry = GEOMETRY):
    """RK4 of the hitch angle alone over cart travel ds (the same steps as tt_step)."""
    k1 = hitch_rate(th1, direction, alpha, geom)
    k2 = hitch_rate(th1 + ds / 2 * k1, direction, alpha, geom)
    k3 = hitch_rate(th1 + ds / 2 * k2, direction, alpha, geom)
    k4 = hitch_rate(th1 + ds * k3, direction, alpha, geom)
    return th1 + ds / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def tt_step(state, direction, alpha, ds: float, geom: ChainGeometry = GEOMETRY) -> np.ndarray:
    """RK4 over cart travel ds in `direction` (+1 forward, -1 backward), unit speed; works on
    one state or on a batch (n, 4) with per-row direction and alpha."""
    v = np.asarray(direction, dtype=float)
    s = np.asarray(state, dtype=float)
    k1 = tt_derivative(s, v, alpha, geom)
    k2 = tt_derivative(s + ds / 2 * k1, v, alpha, geom)
    k3 = tt_derivative(s + ds / 2 * k2, v, alpha, geom)
    k4 = tt_derivative(s + ds * k3, v, alpha, geom)
    out = s + ds / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    out[..., 2] = wrap(out[..., 2])
    return out


HITCH_GRID = np.linspace(-THETA1_MAX - 0.1, THETA1_MAX + 0.1, 14001)  # rad, 1e-4 apart


class PrimitiveTable:
    """The search's primitives, precomputed. In the TT model the cart moves on an exact arc
    (its yaw rate v tan(alpha) / L1 does not depend on the hitch) and the hitch angle obeys a
    scalar ODE of itself alone; so each primitive is the arc in closed form plus the hitch's
    trajectory interpolated from a table over its initial value, integrated once as tt_step
    does. The grid is fine (1e-4 rad) because backing up the hitch is unstable and magnifies
    the interpolation error some 50-fold over a primitive (still ~1e-6 rad)."""

    def __init__(self, motions, geom: ChainGeometry = GEOMETRY):
        self.motions = list(motions)
        steps = int(round(PRIMITIVE / STEP))
        self.s = np.arange(steps + 1) * STEP  # cart travel along the primitive
        self.dirs = np.array([d for d, _ in self.motions], dtype=float)
        self.kappa = np.tan(np.array([a for _, a in self.motions])) / geom.l1  # yaw per metre
        grid = HITCH_GRID
        table = np.empty((len(self.motions), grid.size, steps + 1))
        for m, (d, a) in enumerate(self.motions):
            h = grid.copy()
            table[m, :, 0] = h
            for k in range(steps):
                h = hitch_step(h, float(d), a, STEP, geom)
                table[m, :, k + 1] = h
        self.table = table

    def trajectories(self, state) -> np.ndarray:
        """(motions, steps + 1, 4) states of every primitive from `state`."""
        x, y, th, h = state
        pos = (np.clip(h, HITCH_GRID[0], HITCH_GRID[-1]) - HITCH_GRID[0]) / (HITCH_GRID[1] - HITCH_GRID[0])
        i = min(int(pos), HITCH_GRID.size - 2)
        f = pos - i
        hitch = (1.0 - f) * self.table[:, i, :] + f * self.table[:, i + 1, :]
        ds = self.dirs[:, None] * self.s[None, :]  # signed travel
        k = self.kappa[:, None]
        yaw = th + k * ds
        straight = np.abs(k) < 1e-12
        ks = np.where(straight, 1.0, k)
        px = np.where(straight, x + ds * np.cos(th), x + (np.sin(yaw) - np.sin(th)) / ks)
        py = np.where(straight, y + ds * np.sin(th), y - (np.cos(yaw) - np.cos(th)) / ks)
        return np.stack([px, py, wrap(yaw), hitch], axis=-1)


def footprints_clear(costmap: Costmap, states, geom: ChainGeometry = GEOMETRY, margin: float = 0.0) -> bool:
    """Both capsules (the cart's at C, the base's at its axle) clear of the map's obstacles,
    for every state in `states`: (n, 4) of the truck-trailer model (theta2 = 0, link 1 along
    the cart) or (n, 5) with theta2 (a maneuver's), checked in one vectorised look-up. The
    costmap's distances run between cell centres; an obstacle's surface is up to half a cell
    nearer (what a scanner sees), so half a cell is kept besides the margin."""
    st = np.atleast_2d(np.asarray(states, dtype=float))
    x, y, thc, th1 = st.T[:4]
    bx, by, th0 = base_from_cart((x, y, thc), th1, st[:, 4] if st.shape[1] > 4 else 0.0, geom)
    keep = margin + 0.5 * costmap.map.resolution
    for (px, py, th), caps in zip(((x, y, thc), (bx, by, th0)), geom.capsules):
        c, s = np.cos(th)[:, None], np.sin(th)[:, None]
        for cap in caps:
            a = cap.offset + np.linspace(-cap.half_length, cap.half_length, 5)  # along the axis from the axle
            d = costmap.clearance((px[:, None] + a * c - cap.lateral * s).ravel(),
                                  (py[:, None] + a * s + cap.lateral * c).ravel())
            if not np.all(d > cap.radius + keep):
                return False
    return True


def footprint_clear(costmap: Costmap, state, geom: ChainGeometry = GEOMETRY, margin: float = 0.0) -> bool:
    """Both capsules of one state clear of the map's obstacles."""
    return footprints_clear(costmap, [state], geom, margin)


def _dijkstra(costmap: Costmap, goal_xy) -> np.ndarray:
    """Obstacle-aware distance (m) from every cell to the goal's cell, 8-connected."""
    blocked = costmap.distance <= GEOMETRY.cart_half_width  # the cart's centre line
    rows, cols = blocked.shape
    dist = np.full(blocked.shape, np.inf)
    r0, c0 = (int(v) for v in costmap.map.world_to_cell(*goal_xy))
    if not (0 <= r0 < rows and 0 <= c0 < cols):
        return dist
    dist[r0, c0] = 0.0
    heap = [(0.0, r0, c0)]
    res = costmap.map.resolution
    moves = [(dr, dc, res * math.hypot(dr, dc)) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    while heap:
        d, r, c = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        for dr, dc, w in moves:
            rr, cc = r + dr, c + dc
            if 0 <= rr < rows and 0 <= cc < cols and not blocked[rr, cc] and d + w < dist[rr, cc]:
                dist[rr, cc] = d + w
                heapq.heappush(heap, (d + w, rr, cc))
    return dist


@functools.lru_cache(maxsize=None)
def _primitive_table(motions: tuple, geom: ChainGeometry) -> PrimitiveTable:
    return PrimitiveTable(motions, geom)


def check_endpoints(costmap: Costmap, start, goal) -> None:
    """ValueError naming the pose whose footprint (cart or base, hitch straight) is in collision."""
    if not footprint_clear(costmap, np.array([*start, 0.0], dtype=float)):
        raise ValueError("start pose is in collision")
    if not footprint_clear(costmap, np.array([*goal, 0.0], dtype=float)):
        raise ValueError("goal pose is in collision")


PLAN_TIMEOUT_S = 10.0  # the default search budget
MAX_EXPANSIONS = 2_000_000  # beyond any budget on a map of a few million cells


def search_params(margin: float = 0.0, goal_tol=(0.25, 0.25), max_expansions: int = MAX_EXPANSIONS,
                  time_budget_s: float = PLAN_TIMEOUT_S, analytic: bool = True,
                  squeeze_cost: float = 0.0) -> "_core.SearchParams":
    """This module's search constants as the C++ search takes them; `analytic`: the
    Reeds-Shepp expansion at the primitives' tightest radius (the Python search has none);
    `squeeze_cost`: per m where the bodies keep less than `margin` (0: the margin is a must)."""
    p = _core.SearchParams()
    p.step, p.primitive, p.alphas = STEP, PRIMITIVE, list(steering_angles())
    p.xy_res, p.th_res, p.hitch_res = XY_RES, TH_RES, HITCH_RES
    p.reverse_cost, p.gear_change_cost, p.steer_cost = REVERSE_COST, GEAR_CHANGE_COST, STEER_COST
    p.shot_every, p.margin, p.squeeze_cost = SHOT_EVERY, float(margin), float(squeeze_cost)
    p.heuristic_weight, p.heuristic_cell = HEURISTIC_WEIGHT, HEURISTIC_CELL_M
    p.rs_radius = min_turn_radius() if analytic else 0.0
    p.goal_tol_xy, p.goal_tol_th = float(goal_tol[0]), float(goal_tol[1])
    p.max_expansions, p.time_budget_s = int(max_expansions), float(time_budget_s)
    return p


def chain_shape(geom: ChainGeometry = GEOMETRY) -> "_core.ChainShape":
    c = _core.ChainShape()
    c.l1, c.radius, c.r_f, c.theta1_max = geom.l1, geom.radius, geom.r_f, THETA1_MAX
    cart, base = geom.capsules
    c.cart_capsules = [(k.offset, k.lateral, k.half_length, k.radius) for k in cart]
    c.base_capsules = [(k.offset, k.lateral, k.half_length, k.radius) for k in base]
    c.cart_half_width = geom.cart_half_width
    return c


FREE_SPACE_REACH_M = 5.0  # the free-space heuristic's table covers goals this near (each axis)


def free_space_table(geom: ChainGeometry = GEOMETRY) -> "_core.FreeSpaceTable":
    """The free-space heuristic's table for a chain and this module's search constants
    (cpp/include/cartpush/free_space_heuristic.hpp): built once per chain (some 0.2 s), kept
    in this process and in $CARTPUSH_CACHE (a 0.7 MB file), so a robot builds it once."""
    return _free_space_table(resolve(geom))


@functools.lru_cache(maxsize=8)
def _free_space_table(geom: ChainGeometry) -> "_core.FreeSpaceTable":
    import contextlib
    import hashlib
    import io

    from cartpush.planning.solvers import cache_dir
    from cartpush.report.files import write_bytes_atomic

    shape, params = chain_shape(geom), search_params()
    params.alphas = list(steering_angles(geom))
    key = repr((shape.l1, shape.radius, shape.r_f, shape.theta1_max, params.step, params.primitive,
                tuple(params.alphas), params.reverse_cost, params.gear_change_cost, params.steer_cost,
                FREE_SPACE_REACH_M, _core.FreeSpaceTable.lattice)).encode()
    path = cache_dir() / f"free_space_{hashlib.sha256(key).hexdigest()[:16]}.npy"
    table = _read_free_space_table(path)
    if table is None:
        table = _core.FreeSpaceTable.build(shape, params, FREE_SPACE_REACH_M)
        buffer = io.BytesIO()
        np.save(buffer, table.values)
        with contextlib.suppress(OSError):  # a cache that cannot be written: kept in this process only
            write_bytes_atomic(path, buffer.getvalue())
    return table


def _read_free_space_table(path) -> "_core.FreeSpaceTable | None":
    """The table kept at `path`, or None where there is none (or a file that is not one)."""
    try:
        return _core.FreeSpaceTable(FREE_SPACE_REACH_M, np.load(path))
    except (OSError, ValueError):
        return None


def plan(costmap: Costmap, start, goal, max_expansions: int = MAX_EXPANSIONS, goal_tol=(0.25, 0.25),
         margin: float = 0.0, time_budget_s: float = PLAN_TIMEOUT_S, analytic: bool = True,
         stats: dict | None = None, free_space: bool = True, squeeze_cost: float = 0.0) -> list[np.ndarray]:
    """States (x_c, y_c, theta_c, theta1) from the start to the goal cart pose, hitch straight
    at the start, both bodies `margin` clear of the obstacles beyond their capsules (the start
    and goal only need to be clear; with a `squeeze_cost` per m, closer where keeping the
    margin would cost more than that), searched in C++ for at most `time_budget_s`, paying the
    costmap's traversal cost (its inflation layer's weight x cost per metre), with the
    Reeds-Shepp analytic expansion unless `analytic` is False and the free-space heuristic
    (free_space_table) near the goal unless `free_space` is False. The obstacle heuristic is the
    costmap's search grid's, kept for the goal: a later search to the same goal on the same
    costmap reuses it. `stats` (a dict) is given the search's counts (expansions, the
    heuristic's closed cells, whether it was reused), added to what it holds. Raises
    ValueError for a start or goal in collision, NoPathError otherwise."""
    check_endpoints(costmap, start, goal)
    params = search_params(margin, goal_tol, max_expansions, time_budget_s, analytic, squeeze_cost)
    params.cost_weight = costmap.inflation.weight
    out = costmap.search_grid.plan([*start, 0.0], goal, chain_shape(), params,
                                   free_space_table() if free_space else None)
    if stats is not None:
        stats["searches"] = stats.get("searches", 0) + 1
        stats["expansions"] = stats.get("expansions", 0) + out["expansions"]
        stats["heuristic_cells"] = out["heuristic_cells"]  # closed so far for this goal
        stats["heuristic_reused"] = stats.get("heuristic_reused", False) or out["heuristic_reused"]
    if not out["found"]:
        raise (GoalNotConnected if out["disconnected"] else NoPathError)(out["message"])
    return list(out["path"])


def plan_python(costmap: Costmap, start, goal, max_expansions: int = 20000, goal_tol=(0.25, 0.25),
                margin: float = 0.0) -> list[np.ndarray]:
    """States (x_c, y_c, theta_c, theta1) from the start to the goal cart pose, hitch straight
    at the start, both bodies `margin` clear of the obstacles beyond their capsules (the start
    and goal only need to be clear). Raises ValueError for a start or goal in collision,
    NoPathError otherwise."""
    check_endpoints(costmap, start, goal)
    start = np.array([*start, 0.0], dtype=float)
    goal = np.asarray(goal, dtype=float)
    h2d = _dijkstra(costmap, goal[:2])

    def heuristic(s):
        r, c = (int(v) for v in costmap.map.world_to_cell(s[0], s[1]))
        inside = 0 <= r < h2d.shape[0] and 0 <= c < h2d.shape[1]
        # obstacle-aware distance, plus the arc the heading still has to turn through
        turn = min_turn_radius() * abs(wrap(goal[2] - s[2]))
        return max(math.hypot(s[0] - goal[0], s[1] - goal[1]), h2d[r, c] if inside else math.inf) + 0.5 * turn

    def key(s):
        return (round(s[0] / XY_RES), round(s[1] / XY_RES), round(wrap(s[2]) / TH_RES), round(s[3] / HITCH_RES))

    def at_goal(s):
        return math.hypot(s[0] - goal[0], s[1] - goal[1]) < goal_tol[0] and abs(wrap(s[2] - goal[2])) < goal_tol[1]

    alphas = steering_angles()
    motions = [(d, a) for d in (1, -1) for a in alphas]
    primitives = _primitive_table(tuple(motions), resolve(GEOMETRY))

    def expand(s):
        """Every primitive from s at once: (direction, alpha, states) of the admissible ones."""
        traj = primitives.trajectories(s)  # (motions, steps + 1, 4)
        out = []
        for m, (d, a) in enumerate(motions):
            seg = traj[m]
            if np.any(np.abs(seg[:, 3]) > THETA1_MAX):  # jackknife
                continue
            # both bodies every 4 cm of cart travel (the map's cells are coarser), one look-up
            if footprints_clear(costmap, seg[2::2], margin=margin):
                out.append((d, a, list(seg)))
        return out

    def shot(s):
        """Pure pursuit of a point behind the goal along its heading, forward only; the
        footprints are checked once, at the end, in one look-up."""
        path = [s]
        ds = 2.5 * STEP
        for _ in range(int(8.0 / ds)):
            d_goal = math.hypot(goal[0] - s[0], goal[1] - s[1])
            look = goal[:2] - min(0.8, d_goal) * np.array([math.cos(goal[2]), math.sin(goal[2])])
            if d_goal < 0.5:
                look = goal[:2]
            ang = wrap(math.atan2(look[1] - s[1], look[0] - s[0]) - s[2])
            if abs(ang) > math.pi / 2:
                return None
            dist = max(math.hypot(look[0] - s[0], look[1] - s[1]), 0.05)
            alpha = float(np.clip(math.atan(2 * GEOMETRY.l1 * math.sin(ang) / dist), alphas[0], alphas[-1]))
            s = tt_step(s, 1, alpha, ds)
            if abs(s[3]) > THETA1_MAX:
                return None
            path.append(s)
            if at_goal(s):
                return path if footprints_clear(costmap, np.array(path[1:]), margin=margin) else None
        return None

    nodes = [(0.0, tuple(start), -1, 1)]  # (g, state, parent, direction)
    segments = {0: [start]}
    heap = [(heuristic(start), 0)]
    closed = set()
    expansions = 0
    while heap and expansions < max_expansions:
        _, i = heapq.heappop(heap)
        g, state, _, direction_in = nodes[i]
        s = np.array(state)
        k = key(s)
        if k in closed:
            continue
        closed.add(k)
        expansions += 1
        tail = [] if at_goal(s) else (shot(s) if expansions % SHOT_EVERY == 1 else None)
        if tail is not None:
            path = list(tail[1:])
            j = i
            while j >= 0:
                path = list(segments[j][1:] if nodes[j][2] >= 0 else segments[j]) + path
                j = nodes[j][2]
            return path
        for direction, alpha, seg in expand(s):
            if key(seg[-1]) in closed:
                continue
            g2 = g + PRIMITIVE * (1.0 if direction > 0 else REVERSE_COST) + STEER_COST * abs(alpha)
            g2 += GEAR_CHANGE_COST if direction != direction_in else 0.0
            nodes.append((g2, tuple(seg[-1]), i, direction))
            segments[len(nodes) - 1] = seg
            heapq.heappush(heap, (g2 + heuristic(seg[-1]), len(nodes) - 1))
    if heap:
        raise NoPathError(f"no path found within {max_expansions} expansions")
    raise NoPathError("no path: every reachable state was searched")


def plan_clear(costmap: Costmap, start, goal, time_budget_s: float = PLAN_TIMEOUT_S,
               stats: dict | None = None) -> list[np.ndarray]:
    """`plan` keeping the local planner's safety distance (the CBF's d_safe) where the map has
    room for it, so that the local planner can follow the path without leaving it, and
    squeezing through with less only where it must: one search, in which a primitive that
    keeps less than d_safe (but clears) costs SQUEEZE_COST more per metre."""
    return plan(costmap, start, goal, margin=GEOMETRY.d_safe, time_budget_s=time_budget_s, stats=stats,
                squeeze_cost=SQUEEZE_COST)


def to_reference(path: list[np.ndarray], spacing: float = 0.25, speed: float = 0.3) -> Reference:
    """The path sampled sparsely into timed waypoints of the cart pose (direction changes kept)."""
    pts = np.array([p[:3] for p in path])
    seg = np.hypot(*np.diff(pts[:, :2], axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.unique(np.append(np.searchsorted(s, np.arange(0.0, s[-1], spacing)), len(s) - 1))
    t = s[keep] / speed
    return Reference("hybrid_astar", t - t[0], pts[keep], start=pts[0])
