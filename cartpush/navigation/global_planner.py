"""The global planner of the navigation pipeline: Hybrid A* on the truck-trailer model (the
paper's search, ``hybrid_astar.plan_clear``), and where it finds no path, a maneuver planned
with the arms on the leader-follower model (``maneuver.plan_maneuver``) in what is left of
the planning budget. A goal the 2-D distance does not connect is refused at once."""

from __future__ import annotations

import time

import numpy as np

from cartpush.navigation.costmap import Costmap
from cartpush.navigation.hybrid_astar import PLAN_TIMEOUT_S, GoalNotConnected, NoPathError, plan_clear
from cartpush.navigation.maneuver import ManeuverError, plan_maneuver


def plan_path(costmap: Costmap, start, goal, time_budget_s: float = PLAN_TIMEOUT_S) -> np.ndarray:
    """States from start to goal: (n, 4) truck-trailer states (theta2 = 0) from the search, or
    (n, 5) with theta2 from a maneuver; NoPathError naming why both failed."""
    t0 = time.monotonic()
    try:
        return np.array(plan_clear(costmap, start, goal, time_budget_s))
    except GoalNotConnected:
        raise
    except NoPathError as err:
        search_failed = err
    try:
        return plan_maneuver(costmap, start, goal, time_budget_s - (time.monotonic() - t0))
    except ManeuverError as err:
        raise NoPathError(f"{search_failed}; {err}") from None
