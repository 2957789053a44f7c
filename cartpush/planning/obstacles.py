"""The obstacle set and the N_obs nearest obstacle points of a capsule, as the CBF constraints
of the planners need: python-fcl distance queries for boxes and discs, the closed form for
points (exact, and checked against FCL's in the tests)."""

from __future__ import annotations

import math

import fcl
import numpy as np

from cartpush.planning.cbf import capsule_sdf_batch

_HEIGHT = 1.0  # obstacles and capsules are prisms around the plane z = 0
SPACING = 0.15  # m between the nearest points handed to the CBF
PRESELECT = 8  # candidates per point asked for, for the exact distances


def _transform(x: float, y: float, yaw: float, axis_along_x: bool = False) -> fcl.Transform:
    cz, sz = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    if axis_along_x:  # FCL capsules lie along z: turn z onto x first
        ry = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
        rz = rz @ ry
    return fcl.Transform(rz, np.array([x, y, 0.0]))


class ObstacleSet:
    """Static obstacles in the world frame: points (n, 2), boxes (cx, cy, yaw, size_x,
    size_y) and discs (cx, cy, r). Moving ones (pedestrians) are re-set every tick. A point's
    distance to a capsule and its nearest point (the point itself) are closed-form and exact;
    boxes and discs are FCL objects, their nearest points FCL's distance queries. (A point as
    an FCL object, a 1 mm sphere, cost 14 us to make and 8 us a query: a scan's set of 170
    points was 2.4 ms a tick before any query.)"""

    def __init__(self, points=(), boxes=(), discs=()):
        self._shapes: list[fcl.CollisionObject] = []  # the boxes', then the discs'
        centres = []  # (x, y, bounding radius) of the boxes and discs
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(pts)):
            raise ValueError("obstacle points must be finite")
        for cx, cy, yaw, sx, sy in boxes:
            if not (sx > 0 and sy > 0):
                raise ValueError("box sizes must be positive")
            self._shapes.append(fcl.CollisionObject(fcl.Box(sx, sy, _HEIGHT), _transform(cx, cy, yaw)))
            centres.append((cx, cy, 0.5 * math.hypot(sx, sy)))
        for cx, cy, r in discs:
            if not r > 0:
                raise ValueError("disc radii must be positive")
            self._shapes.append(fcl.CollisionObject(fcl.Cylinder(r, _HEIGHT), _transform(cx, cy, 0.0)))
            centres.append((cx, cy, r))
        self._points = pts
        self._xyr = np.vstack([np.column_stack([pts, np.zeros(len(pts))]), np.array(centres).reshape(-1, 3)])

    @property
    def centres(self) -> np.ndarray:
        """(n, 3): every obstacle's centre and bounding radius (0 for a point): the points,
        then the boxes, then the discs."""
        return self._xyr.copy()

    @classmethod
    def from_scan(cls, points, around, reach: float = 5.0, cell: float = 0.05) -> "ObstacleSet":
        """A scan's points within `reach` of `around` (x, y), one per `cell`-sized square:
        a scanner returns hundreds of points per wall, the CBF needs the nearest few."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        pts = pts[np.hypot(pts[:, 0] - around[0], pts[:, 1] - around[1]) <= reach]
        _, keep = np.unique(np.floor(pts / cell).astype(np.int64), axis=0, return_index=True)
        return cls(points=pts[np.sort(keep)])

    def __len__(self) -> int:
        return len(self._xyr)

    def nearest_points(self, centre, heading, half_length, radius, n, reach=4.0, spacing=SPACING) -> np.ndarray:
        """The nearest point of each of the n closest obstacles to the capsule (centre,
        heading, half length, radius), sorted by distance, no two closer than `spacing`:
        (k <= n, 2). Dense obstacle points (a scan, a fine map) would otherwise give n copies
        of the one wall nearest, and the CBF would not see the corner it is about to meet."""
        if not len(self._xyr):
            return np.zeros((0, 2))
        # Pre-selection by the distance of the bounding circles to the capsule's axis (exact
        # for points), then the shapes' exact FCL distances.
        d_axis = capsule_sdf_batch(centre, heading, self._xyr[:, :2], half_length, 0.0) - self._xyr[:, 2]
        candidates = np.flatnonzero(d_axis < reach + radius)
        if candidates.size > PRESELECT * n:
            candidates = candidates[np.argsort(d_axis[candidates])[: PRESELECT * n]]
        n_points = len(self._points)
        near_points = candidates[candidates < n_points]
        dist = list(d_axis[near_points] - radius)
        nearest = list(self._points[near_points])
        shapes = candidates[candidates >= n_points] - n_points
        if shapes.size:
            capsule = fcl.CollisionObject(
                fcl.Capsule(radius, 2.0 * half_length), _transform(centre[0], centre[1], heading, axis_along_x=True)
            )
            for i in shapes:
                request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
                result = fcl.DistanceResult()
                dist.append(fcl.distance(capsule, self._shapes[i], request, result))
                nearest.append(result.nearest_points[1][:2])
        chosen: list[np.ndarray] = []
        for k in np.argsort(dist, kind="stable"):
            p = nearest[k]
            if all(math.hypot(p[0] - q[0], p[1] - q[1]) >= spacing for q in chosen):
                chosen.append(p)
                if len(chosen) == n:
                    break
        return np.array(chosen).reshape(-1, 2)


def posts_along(ref, count: int = 10, offset: float = 1.1, seed: int = 3) -> ObstacleSet:
    """`count` posts beside a reference's path, alternately left and right of it, `offset`
    (+/- 0.1 m, seeded) from it: the planner-speed benchmark's scene."""
    rng = np.random.default_rng(seed)
    idx = np.linspace(2, len(ref.poses) - 3, count).astype(int)
    pts = []
    for j, i in enumerate(idx):
        x, y, th = ref.poses[i]
        side = 1 if j % 2 == 0 else -1
        d = offset + rng.uniform(-0.1, 0.1)
        pts.append([x - side * d * np.sin(th), y + side * d * np.cos(th)])
    return ObstacleSet(points=pts)
