"""The costmap: one grid that the global planner, the local planner's obstacle selection and
the metrics all read.

As Nav2's costmap_2d: the map's obstacle cells are lethal (and its unknown cells, unless told
otherwise: Nav2's ``track_unknown_space: true`` with a planner that does not ``allow_unknown``);
an inflation layer adds a cost that is 1 within the inscribed radius of the footprint and
decays as ``exp(-cost_scaling_factor (d - inscribed_radius))`` out to ``inflation_radius``,
0 beyond (Nav2's 252 ... 0, divided by 252). Collisions themselves are checked on the
footprint's capsules against the distance grid (as Smac's footprint check), so the cost only
says where the planner would rather not be: the global search pays ``weight`` x cost per
metre of cart travel (Smac's ``cost_penalty``), which keeps a path in the middle of an aisle
where there is room and lets it squeeze through a door where there is not.

The defaults (`INFLATION`) reach the middle of a 5 m aisle (2.5 m from the shelves) with a
gentle enough decay that the middle is still cheaper there.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from cartpush import _core
from cartpush.navigation.maps import FREE, OCCUPIED, UNKNOWN, OccupancyMap
from cartpush.planning.geometry import GEOMETRY


@dataclass(frozen=True)
class Inflation:
    """The inflation layer's parameters, in one place."""

    # m: where the cart's capsule touches (its centre's cost); the active profile's cart
    inscribed_radius: float = field(default_factory=lambda: GEOMETRY.cart_half_width)
    inflation_radius: float = 2.5  # m: cost reaches 0 here (the middle of a 5 m aisle)
    cost_scaling_factor: float = 1.5  # 1/m
    weight: float = 2.0  # the global search's extra cost per metre at cost 1
    unknown_is_lethal: bool = True

    def __post_init__(self):
        for name in ("inscribed_radius", "inflation_radius", "cost_scaling_factor", "weight"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a non-negative number, got {v!r}")
        if self.inflation_radius < self.inscribed_radius:
            raise ValueError(f"inflation_radius ({self.inflation_radius}) must not be below inscribed_radius "
                             f"({self.inscribed_radius})")

    def cost(self, distance: np.ndarray) -> np.ndarray:
        """Cost in [0, 1] at a distance (m) to the nearest obstacle (computed in place: one
        array of the grid's size, whatever its size)."""
        d = np.asarray(distance, dtype=float)
        out = np.array(d)  # the one array: every step below writes into it
        out -= self.inscribed_radius
        np.maximum(out, 0.0, out=out)
        out *= -self.cost_scaling_factor
        np.exp(out, out=out)
        np.copyto(out, 1.0, where=d <= self.inscribed_radius)
        np.copyto(out, 0.0, where=d > self.inflation_radius)
        return out


#: The paper cart's inflation layer (Inflation() follows the active profile).
INFLATION = Inflation()


@dataclass(eq=False)
class Costmap:
    """The map with its lethal cells (obstacles, and unknown space if `unknown_is_lethal`):
    `distance` from every cell's centre to the nearest lethal cell's centre, a cell lethal
    when that is within `radius`, and the inflation layer's cost. Its grids are read-only:
    the global search holds them (`search_grid`), with what it learnt of the map."""

    map: OccupancyMap
    distance: np.ndarray  # m from each cell's centre to the nearest obstacle cell's centre
    radius: float
    inflation: Inflation = INFLATION

    @classmethod
    def inflate(cls, occupancy: OccupancyMap, radius: float = 0.0, inflation: Inflation | None = None) -> "Costmap":
        """The costmap of a map; `inflation` defaults to Inflation() (the active profile's cart)."""
        inflation = inflation if inflation is not None else Inflation()
        if not (math.isfinite(radius) and radius >= 0):
            raise ValueError(f"inflation radius must be a non-negative number, got {radius}")
        blocked = occupancy.cells == OCCUPIED
        if inflation.unknown_is_lethal:
            blocked |= occupancy.cells == UNKNOWN
        # the exact Euclidean distance transform in C++ (scipy's takes some 30 bytes a cell)
        dist = _core.distance_transform(blocked, occupancy.resolution)
        dist.flags.writeable = False
        return cls(occupancy, dist, float(radius), inflation)

    @functools.cached_property
    def cost(self) -> np.ndarray:
        """The inflation layer's cost per cell, in [0, 1]."""
        cost = self.inflation.cost(self.distance)
        cost.flags.writeable = False
        return cost

    @functools.cached_property
    def search_grid(self) -> "_core.SearchGrid":
        """The grids bound for the global search (not copied), with the traversal cost where
        the inflation layer weighs it; it keeps the obstacle heuristic of its last few goals,
        so a re-plan to the same goal on this costmap starts from what the last search learnt."""
        cost = self.cost if self.inflation.weight > 0 else None
        return _core.SearchGrid(self.distance, self.map.resolution, self.map.origin, cost)

    @property
    def lethal(self) -> np.ndarray:
        return self.distance <= self.radius

    def clearance(self, x, y) -> np.ndarray:
        """Distance (m) to the nearest obstacle at world points; 0 outside the map."""
        r, c = self.map.world_to_cell(x, y)
        inside = self.map.inside(x, y)
        out = np.zeros(np.shape(r))
        out[inside] = self.distance[r[inside], c[inside]]
        return out

    def is_free(self, x, y) -> np.ndarray:
        return self.clearance(x, y) > self.radius

    def obstacle_points(self) -> np.ndarray:
        """The local planner's map obstacle points: the border of the lethal space."""
        return self.map.obstacle_points(unknown=self.inflation.unknown_is_lethal)

    def unknown_points(self) -> np.ndarray:
        """The border of the map's unknown space where it is lethal (none otherwise): what a
        robot that sees with a scanner adds to its scan, since a scanner sees no unknown space."""
        if not self.inflation.unknown_is_lethal:
            return np.zeros((0, 2))
        return self.map.border_points(self.map.cells == UNKNOWN, next_to=self.map.cells == FREE)


class CostmapPerMap:
    """The costmap of the map last asked for, built once per map: a robot that receives maps
    (the ROS node's /map) plans every goal, and every re-plan, on the same costmap, and so with
    the heuristics its search keeps per goal. A new map (another object) gets a new costmap."""

    def __init__(self, inflation: Inflation | None = None):
        self.inflation = inflation
        self._costmap: Costmap | None = None

    def __call__(self, occupancy: OccupancyMap) -> Costmap:
        if self._costmap is None or self._costmap.map is not occupancy:
            self._costmap = Costmap.inflate(occupancy, 0.0, self.inflation)
        return self._costmap
