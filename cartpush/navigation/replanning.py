"""Re-planning the global path during a run: an obstacle layer that marks what the scanner
sees into the map (as Nav2's obstacle layer does), and a supervisor of the navigation loop
that re-plans from where the cart is when the path ahead is blocked by something the map
did not show, or when progress stops (a stall behind an obstacle, a planner that keeps
failing). A run that still cannot go on ends with a Stop naming why and where."""

from __future__ import annotations

import collections
import math

import numpy as np

from cartpush.navigation.global_planner import plan_path
from cartpush.navigation.hybrid_astar import PLAN_TIMEOUT_S, NoPathError, footprints_clear, to_reference
from cartpush.navigation.costmap import Costmap, Inflation
from cartpush.navigation.maps import OCCUPIED, OccupancyMap
from cartpush.planning.tracking import Stop

STALL_WINDOW_S = 4.0  # progress is judged over this long
STALL_PROGRESS_M = 0.15  # the cart moved less than this in the window ...
STALL_LAG_M = 0.6  # ... while its reference point is this far ahead: a stall
CHECK_AHEAD_M = 10.0  # the part of the remaining path checked against what the scanner saw (its range: 12 m)
MAX_REPLANS = 4


class ObstacleLayer:
    """The map with the scanner's hits marked occupied, where the map does not already
    explain them (a hit within MAP_TOLERANCE cells of a mapped obstacle is that obstacle,
    seen with the scanner's noise). Marks stay (no clearing by ray tracing): a run is short
    and the things it meets do not walk away, pedestrians aside, and those reach the planner
    as moving points, not through the map."""

    MAP_TOLERANCE = 2  # cells

    def __init__(self, occupancy: OccupancyMap, inflation: Inflation | None = None, mapped: Costmap | None = None):
        """`mapped`: the map's costmap with this inflation, when the caller has it already."""
        self.map = OccupancyMap(occupancy.cells.copy(), occupancy.resolution, occupancy.origin, occupancy.name)
        self.inflation = inflation
        self._mapped = mapped if mapped is not None else Costmap.inflate(occupancy, 0.0, inflation)
        self.marked = 0  # cells marked that the map had free
        self._costmap: Costmap | None = None

    def mark(self, points) -> int:
        """Marks the points' cells; returns how many free cells became occupied."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if not len(pts):
            return 0
        inside = self.map.inside(pts[:, 0], pts[:, 1])
        inside &= self._mapped.clearance(pts[:, 0], pts[:, 1]) > self.MAP_TOLERANCE * self.map.resolution
        r, c = self.map.world_to_cell(pts[inside, 0], pts[inside, 1])
        r, c = np.unique(np.column_stack([r, c]), axis=0).T.reshape(2, -1)
        new = self.map.cells[r, c] != OCCUPIED
        if new.any():
            self.map.cells[r[new], c[new]] = OCCUPIED
            self._costmap = None
        n = int(np.count_nonzero(new))
        self.marked += n
        return n

    @property
    def costmap(self) -> Costmap:
        """The map's costmap while nothing is marked (its search grid keeps the heuristic of the
        first global search: a re-plan to the same goal reuses it), then the marked map's."""
        if not self.marked:
            return self._mapped
        if self._costmap is None:
            self._costmap = Costmap.inflate(self.map, 0.0, self.inflation)
        return self._costmap


class Replanner:
    """The navigation loop's supervisor (see ``run_tracking``): re-plans on a blocked path or
    a stall, at most MAX_REPLANS times. `paths` holds every global path followed."""

    def __init__(self, occupancy: OccupancyMap, goal, path, max_replans: int = MAX_REPLANS,
                 plan_timeout_s: float = PLAN_TIMEOUT_S, inflation: Inflation | None = None,
                 costmap: Costmap | None = None):
        """`costmap`: the map's, with this inflation, when the caller has it (and its search's cache)."""
        self.layer = ObstacleLayer(occupancy, inflation, costmap)
        self.goal = np.asarray(goal, dtype=float)
        self.paths = [np.asarray(path)]
        self.max_replans = max_replans
        self.plan_timeout_s = plan_timeout_s
        self.replans: list[dict] = []  # (t, x, y, why) of each re-plan
        # (t, x, y) of the cart over the last STALL_WINDOW_S and the sample just before it
        self._history: collections.deque[tuple[float, float, float]] = collections.deque()
        self._reference = None  # what the loop follows now (see follow)

    def __call__(self, t, state, obs, t_in_ref, robot):
        self.layer.mark(obs.scan)
        x, y = float(state.cart[0]), float(state.cart[1])
        self._history.append((t, x, y))
        while len(self._history) > 1 and self._history[1][0] <= t - STALL_WINDOW_S:
            self._history.popleft()  # the oldest sample kept is the last one before the window
        why = None
        # every tick once something unmapped was seen: the path ahead comes into the checked
        # stretch as the cart goes, not only when the scanner marks something new
        if self.layer.marked and self._blocked_ahead(state.cart):
            why = "path blocked by an obstacle the map does not show"
        elif self._stalled(t, state.cart, t_in_ref):
            why = "no progress"
        if why is None:
            return None
        return self._replan(t, state, robot, why)

    def _remaining(self, cart) -> np.ndarray:
        path = self.paths[-1]
        i = int(np.argmin(np.hypot(path[:, 0] - cart[0], path[:, 1] - cart[1])))
        ahead = path[i:]
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ahead[:, :2], axis=0).T))])
        return ahead[s <= CHECK_AHEAD_M]

    def _blocked_ahead(self, cart) -> bool:
        ahead = self._remaining(cart)
        return len(ahead) > 0 and not footprints_clear(self.layer.costmap, ahead)

    def _stalled(self, t, cart, t_in_ref) -> bool:
        if self._reference is None:
            return False
        ref = self._reference.at(t_in_ref)
        if math.hypot(ref[0] - cart[0], ref[1] - cart[1]) < STALL_LAG_M:
            return False
        t0, x0, y0 = self._history[0]
        if t0 > t - STALL_WINDOW_S:  # not watched for a whole window yet
            return False
        return math.hypot(cart[0] - x0, cart[1] - y0) < STALL_PROGRESS_M

    def follow(self, reference) -> None:
        """The reference the loop follows now (the loop starts on the first path's)."""
        self._reference = reference

    def _replan(self, t, state, robot, why: str):
        x, y = float(state.cart[0]), float(state.cart[1])
        if len(self.replans) >= self.max_replans:
            raise Stop(f"{why} at ({x:.2f}, {y:.2f}) after {len(self.replans)} re-plans")
        robot.stop()  # the base waits while the global search runs
        try:
            path = plan_path(self.layer.costmap, state.cart, self.goal, self.plan_timeout_s)
        except (NoPathError, ValueError) as err:
            raise Stop(f"{why} at ({x:.2f}, {y:.2f}); re-planning failed: {err}") from None
        self.replans.append({"t": float(t), "x": x, "y": y, "why": why})
        self.paths.append(path)
        self._history.clear()
        reference = to_reference(list(path))
        self.follow(reference)
        return reference
