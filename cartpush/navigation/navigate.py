"""``cartpush navigate``: a ROS map, the inflated costmap, Hybrid A* on the truck-trailer
model for the global path (where it finds none, a maneuver with the arms on the
leader-follower model: ``global_planner``), and the local planner (LF-MPC by default) with CBF constraints
from the N_obs nearest obstacle points (python-fcl) of what the robot sees (its 2-D scan; a
robot without a scanner, the kinematic simulator, sees the border of the map's occupied and
unknown space) and of the pedestrians, replanning every 0.1 s. The global path is re-planned
from where the cart is when the scan shows it blocked or progress stops.

The loop drives a robot of the robot interface (``cartpush.robot_interface``), made by a
factory the caller picks: the kinematic simulator (the default), the MuJoCo robot with its
arm controller at 3 kHz, or the robot itself. This module knows none of them.

The frameworks of the paper's navigation experiments are planner + controller pairs
(FRAMEWORKS): the proposed LF-MPC + GOB, and the baselines NMPC + PD and WB-MPC + PD.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from cartpush.navigation.global_planner import plan_path
from cartpush.navigation.hybrid_astar import PLAN_TIMEOUT_S, check_endpoints, to_reference
from cartpush.navigation.clearance import WorldGeometry
from cartpush.navigation.costmap import Costmap, Inflation
from cartpush.navigation.maps import OccupancyMap
from cartpush.navigation.pedestrians import RADIUS as PED_RADIUS
from cartpush.navigation.pedestrians import Pedestrians
from cartpush.navigation.record import NavigationRecorder
from cartpush.navigation.replanning import Replanner
from cartpush.planning.cbf import capsule_sdf_batch
from cartpush.planning.geometry import GEOMETRY, Capsule
from cartpush.planning.kinematic_sim import KinematicFactory
from cartpush.planning.mpc import REAL_TIME_MAX_ITER, MpcPlanner
from cartpush.planning.obstacles import ObstacleSet
from cartpush.planning.solvers import DEFAULT_SOLVER
from cartpush.planning.tracking import run_tracking
from cartpush.sim.world import wall_boxes

GOAL_TOLERANCE_M, GOAL_TOLERANCE_RAD = 0.3, 0.35
#: The paper's navigation frameworks: name -> (local planner, arm controller).
FRAMEWORKS = {"lf-mpc+gob": ("lf-mpc", "gob"), "nmpc+pd": ("nmpc", "pd"), "wb-mpc+pd": ("wb-mpc", "pd")}


@dataclass(frozen=True)
class NavigationSettings:
    """What a navigation run is asked to do, apart from the map, the poses and the robot: one
    object the command line, the ROS node and the studies build and hand to run_navigation."""

    planner: str = "lf-mpc"  # planning.mpc.PLANNERS
    solver: str = DEFAULT_SOLVER  # planning.solvers.SOLVER_NAMES
    pedestrians: int = 0  # walkers of navigation.pedestrians
    seed: int = 0  # their seed
    plan_timeout_s: float = PLAN_TIMEOUT_S  # of each global search, the first and every re-plan
    inflation: Inflation | None = None  # the costmap's inflation layer (None: Inflation(), the active cart)


def capsule_clearance(costmap: Costmap, poses, capsules: Capsule | tuple[Capsule, ...]) -> np.ndarray:
    """Clearance (m) of a body (its capsule, or the union of its capsules) to the map's
    obstacles, per row of its poses (x, y, heading)."""
    if not isinstance(capsules, Capsule):
        return np.min([capsule_clearance(costmap, poses, c) for c in capsules], axis=0)
    capsule = capsules
    s = np.linspace(-capsule.half_length, capsule.half_length, 7)
    ch = capsule.centres(poses)
    radius = capsule.radius
    px = ch[:, 0:1] + s * np.cos(ch[:, 2:3])
    py = ch[:, 1:2] + s * np.sin(ch[:, 2:3])
    d = costmap.clearance(px.ravel(), py.ravel()).reshape(px.shape)
    return d.min(axis=1) - radius


def body_clearance(occupancy: OccupancyMap, costmap: Costmap, run, world=None) -> np.ndarray:
    """Per tick, the least clearance of the cart's and the base's capsules: against the world's
    geometry (the map's walls as boxes, and the boxes of `world`) when `world` is given (a
    tuple, maybe empty), else against the costmap's cells."""
    cart_caps, base_caps = GEOMETRY.capsules
    if world is None:
        return np.minimum(capsule_clearance(costmap, run.cart, cart_caps), capsule_clearance(costmap, run.base, base_caps))
    geometry = WorldGeometry(wall_boxes(occupancy) + tuple(world))
    return np.minimum(geometry.clearance(run.cart, cart_caps), geometry.clearance(run.base, base_caps))


def map_costmap(occupancy: OccupancyMap, inflation: Inflation | None = None, costmap: Costmap | None = None) -> Costmap:
    """`costmap` if it is this map's with this inflation (a caller's, kept per map), else the
    map's costmap built now; ValueError for a costmap of another map or inflation."""
    if costmap is None:
        return Costmap.inflate(occupancy, 0.0, inflation)
    if costmap.map is not occupancy or costmap.inflation != (inflation if inflation is not None else Inflation()):
        raise ValueError("costmap must be the occupancy map's, with the settings' inflation")
    return costmap


def global_path(occupancy: OccupancyMap, start, goal, plan_timeout_s: float = PLAN_TIMEOUT_S,
                inflation: Inflation | None = None, costmap: Costmap | None = None) -> np.ndarray:
    """The global path (Hybrid A* on the TT model, else a maneuver with the arms) from start to
    goal on the map's costmap (`costmap`, kept by the caller, or one built now); ValueError (in
    collision) or NoPathError."""
    return plan_path(map_costmap(occupancy, inflation, costmap), start, goal, plan_timeout_s)


def map_obstacle_points(costmap: Costmap, scanner: bool) -> np.ndarray:
    """The local planner's obstacle points from the map: a robot without a scanner sees the
    border of the costmap's lethal space; one with a scanner sees the obstacles itself, but no
    scanner sees unknown space: where that is lethal, its border is added to the scan."""
    return costmap.unknown_points() if scanner else costmap.obstacle_points()


def run_navigation(occupancy: OccupancyMap, start, goal, settings: NavigationSettings = NavigationSettings(), *,
                   robot=None, path: np.ndarray | None = None, progress=None, status=None,
                   world=(), record=None, observer=None, costmap: Costmap | None = None):
    """One navigation run with `settings` on the robot `robot(start_cart_pose)` makes (a
    factory with `name`, `controller` and `scanner`; the kinematic simulator if None). `path`
    reuses a global path already planned for start and goal; `status(text)` hears when the
    (slow) global search starts, once the poses are accepted; `world`: the boxes the map does
    not show (a simulation's unmapped obstacles). For a robot that sees with a scanner,
    clearance and collisions are measured on the bodies' capsules against the world's
    geometry (the map's walls as the boxes the simulation is built from, and `world`); for one
    that plans on the map's cells (the kinematic robot), against the costmap's cells. `record`
    (a cartpush.recording.Recorder) gets the run as ROS 2 messages, `observer` sees every planning tick (see run_tracking). One costmap (with
    the settings' inflation) serves the global search, the local planner's map points and the
    metrics: `costmap`, when the caller keeps the map's (map_costmap: built once per map, its
    search's heuristics kept for re-plans to the same goal), else one built here.
    Returns (metrics, tracking run, global path, pedestrian positions per tick)."""
    planner, pedestrians, seed = settings.planner, settings.pedestrians, settings.seed
    plan_timeout_s, inflation = settings.plan_timeout_s, settings.inflation
    robot = robot if robot is not None else KinematicFactory()
    costmap = map_costmap(occupancy, inflation, costmap)
    global_plan_ms = None  # a path handed in was planned elsewhere
    if path is None:
        check_endpoints(costmap, start, goal)  # ValueError before anything is said
        if status is not None:
            status("global path (Hybrid A* on the truck-trailer model, else a maneuver with the arms) ...")
        t0 = time.perf_counter()
        path = plan_path(costmap, start, goal, plan_timeout_s)
        global_plan_ms = (time.perf_counter() - t0) * 1e3
    reference = to_reference(list(path))
    points = map_obstacle_points(costmap, robot.scanner)
    obstacles = ObstacleSet(points=points) if len(points) else None
    # a real-time robot (on the bus, not stepped by the loop) gets a solve that fits the tick
    real_time = {"max_iter": REAL_TIME_MAX_ITER} if getattr(robot, "real_time", False) else {}
    mpc = MpcPlanner(planner, settings.solver, **real_time)
    walkers = Pedestrians(costmap, np.array(path), pedestrians, seed)
    replanner = Replanner(occupancy, goal, path, plan_timeout_s=plan_timeout_s, inflation=inflation, costmap=costmap)
    replanner.follow(reference)
    log = []

    def moving(t, cart, base):
        p = walkers.advance_to(t, robot=(cart, base))
        log.append(p)
        return walkers.surface_points(p)

    recorder = NavigationRecorder(record, occupancy, replanner.paths) if record is not None else None
    watchers = [w for w in (recorder, observer) if w is not None]

    def observe(*tick):
        for w in watchers:
            w(*tick)

    run = run_tracking(reference, mpc, obstacles, settle_s=8.0, progress=progress, moving=moving, plant=robot,
                       supervisor=replanner, observer=observe if watchers else None)
    n = len(run.t)
    clear = body_clearance(occupancy, costmap, run, world if robot.scanner else None)
    while len(log) < n:  # the last logged step has no planning tick after it: walkers as they are
        log.append(walkers.pos.copy())
    peds = np.array(log[:n]) if pedestrians else np.zeros((n, 0, 2))
    if pedestrians:
        for k, ped in enumerate(peds):  # the pedestrians as discs of RADIUS
            for body, caps in zip((run.cart[k], run.base[k]), GEOMETRY.capsules):
                for cap in caps:
                    c = cap.centre(body)
                    d = capsule_sdf_batch(c[:2], c[2], ped, cap.half_length, cap.radius) - PED_RADIUS
                    clear[k] = min(clear[k], float(d.min()))
    end = run.cart[-1]
    reached = bool(math.hypot(end[0] - goal[0], end[1] - goal[1]) < GOAL_TOLERANCE_M
                   and abs(math.remainder(end[2] - goal[2], 2 * math.pi)) < GOAL_TOLERANCE_RAD)
    collisions = int((clear[0] < 0) + np.sum((clear[1:] < 0) & (clear[:-1] >= 0)))
    m = run.metrics()
    failure = run.failure
    at_goal = _arrival_time(run, goal)
    metrics = {
        "ok": bool(reached and collisions == 0 and not failure),
        "reached": reached,
        "collisions": collisions,
        "min_clearance_m": float(clear.min()),
        "duration_s": float(at_goal if at_goal is not None else run.t[-1]),
        "path_length_m": float(np.sum(np.hypot(*np.diff(run.cart[:, :2], axis=0).T))),
        "global_path_length_m": float(np.sum(np.hypot(*np.diff(np.array(path)[:, :2], axis=0).T))),
        "global_plan_ms": global_plan_ms,  # wall time of the global search
        "planner": planner,
        "solver": mpc.solver_name,
        "controller": robot.controller,
        "simulation": robot.name,
        "planner_hz_median": float(1e3 / np.median(run.solve_ms)),
        "solve_ms_p95": m["solve_ms_p95"],
        "solver_failures": m["solver_failures"],
        "cold_solves": m["cold_solves"],
        "rti_retries": m["rti_retries"],
        "converged_fallbacks": m["converged_fallbacks"],
        "cusps": m["cusps"],
        "cart_slip_max_mps": m["cart_slip_max_mps"],
        "pedestrians": pedestrians,
        "seed": seed,
        "payload_kg": robot.payload_kg,
        "replans": len(replanner.replans),
        "replanned_at": replanner.replans,  # [{t, x, y, why}]: when, where the cart was, and why
        "failure": failure,  # why the run stopped early: diverged, arm out of reach, stalled, a fault
        "runtime": getattr(robot.robot, "stats", None),  # the on-robot runtime's counters (hil, robot)
    }
    if recorder is not None:
        recorder.finish(metrics, float(run.t[-1]))
    return metrics, run, np.array(path), peds


def _arrival_time(run, goal) -> float | None:
    """When the cart entered the goal region for good, or None."""
    d = np.hypot(run.cart[:, 0] - goal[0], run.cart[:, 1] - goal[1])
    a = np.abs(np.remainder(run.cart[:, 2] - goal[2] + math.pi, 2 * math.pi) - math.pi)
    inside = (d < GOAL_TOLERANCE_M) & (a < GOAL_TOLERANCE_RAD)
    if not inside[-1]:
        return None
    out = np.flatnonzero(~inside)
    return float(run.t[out[-1] + 1]) if out.size else 0.0
