"""Clearance measured on the geometry: the distance from a body's capsules to the world's
obstacles as rectangles (the map's occupied cells as the boxes the MuJoCo world is built from,
and the boxes the map does not show), not to the centres of a costmap's cells, which puts
every obstacle half a cell farther than its surface.

A capsule's clearance is the distance from its axis (a segment) to the nearest rectangle,
minus its radius: negative when it overlaps one (-radius, the least overlap that is sure,
when its axis enters the rectangle). The segment-to-rectangle distance is exact: zero if the
segment meets the rectangle, else the least of its end points' distances to the rectangle
and the rectangle's corners' distances to the segment.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from cartpush.planning.geometry import Capsule

TILE_M = 0.5  # long walls are cut into tiles this long: the search's bounding circles stay small
CHUNK = 4096  # (capsule, rectangle) pairs measured at once


class WorldGeometry:
    """The world's obstacles, rectangles (cx, cy, yaw, size_x, size_y), for clearance queries."""

    def __init__(self, boxes):
        rects = []
        for b in boxes:
            nx, ny = max(1, math.ceil(b.size_x / TILE_M)), max(1, math.ceil(b.size_y / TILE_M))
            c, s = math.cos(b.yaw), math.sin(b.yaw)
            sx, sy = b.size_x / nx, b.size_y / ny
            for i in range(nx):
                for j in range(ny):
                    u, v = -0.5 * b.size_x + (i + 0.5) * sx, -0.5 * b.size_y + (j + 0.5) * sy
                    rects.append((b.x + c * u - s * v, b.y + s * u + c * v, c, s, 0.5 * sx, 0.5 * sy))
        self.rects = np.array(rects, dtype=float).reshape(-1, 6)  # cx, cy, cos, sin, half x, half y
        self._reach = np.hypot(self.rects[:, 4], self.rects[:, 5]) if len(self.rects) else np.zeros(0)
        self._tree = cKDTree(self.rects[:, :2]) if len(self.rects) else None

    def __len__(self) -> int:
        return len(self.rects)

    def capsule_clearance(self, poses, capsule: Capsule, upto: float = 1.0) -> np.ndarray:
        """(n,) clearance of a body's capsule at (n, 3) body poses: exact up to `upto` m; where
        nothing is that near, `upto` (a floor of the true clearance)."""
        centres = capsule.centres(poses)
        n = len(centres)
        out = np.full(n, float(upto))
        if self._tree is None or not n:
            return out
        half = capsule.half_length
        # every rectangle whose bounding circle comes within upto + radius of the capsule's axis
        reach = upto + capsule.radius + half + float(self._reach.max())
        pairs = self._tree.query_ball_point(centres[:, :2], reach)
        rows = np.repeat(np.arange(n), [len(p) for p in pairs])
        cols = np.fromiter((j for p in pairs for j in p), dtype=np.int64, count=len(rows))
        c, s = np.cos(centres[:, 2]), np.sin(centres[:, 2])
        for k in range(0, len(rows), CHUNK):
            r, j = rows[k:k + CHUNK], cols[k:k + CHUNK]
            a = centres[r, :2] - half * np.column_stack([c[r], s[r]])
            b = centres[r, :2] + half * np.column_stack([c[r], s[r]])
            d = segment_rectangle_distance(a, b, self.rects[j]) - capsule.radius
            np.minimum.at(out, r, d)
        return out

    def clearance(self, poses, capsules, upto: float = 1.0) -> np.ndarray:
        """(n,) clearance of a body (the union of its capsules) at (n, 3) poses."""
        return np.min([self.capsule_clearance(poses, cap, upto) for cap in capsules], axis=0)


def segment_rectangle_distance(a, b, rects) -> np.ndarray:
    """(m,) distance from segments a[i] -> b[i] (m, 2) to rectangles rects[i] (m, 6: centre,
    cos and sin of the yaw, half sizes): 0 where they meet."""
    cx, cy, c, s, hx, hy = rects.T

    def local(p):  # into the rectangle's frame
        dx, dy = p[:, 0] - cx, p[:, 1] - cy
        return np.column_stack([c * dx + s * dy, -s * dx + c * dy])

    pa, pb = local(a), local(b)

    def point_box(p):
        return np.hypot(np.maximum(np.abs(p[:, 0]) - hx, 0.0), np.maximum(np.abs(p[:, 1]) - hy, 0.0))

    def point_segment(q):  # corners q (m, 2) to the segments, in the rectangle's frame
        ab = pb - pa
        t = np.clip(np.einsum("ij,ij->i", q - pa, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        return np.hypot(*(pa + t[:, None] * ab - q).T)

    d = np.minimum(point_box(pa), point_box(pb))
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            d = np.minimum(d, point_segment(np.column_stack([sx * hx, sy * hy])))
    return np.where(_meets(pa, pb, hx, hy), 0.0, d)


def _meets(pa, pb, hx, hy) -> np.ndarray:
    """Whether each segment meets its axis-aligned rectangle [-hx, hx] x [-hy, hy] (the slab
    test: the parameter ranges inside both slabs overlap within [0, 1])."""
    d = pb - pa
    lo, hi = np.zeros(len(pa)), np.ones(len(pa))
    for axis, h in ((0, hx), (1, hy)):
        p, v = pa[:, axis], d[:, axis]
        still = np.abs(v) < 1e-15
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (-h - p) / v, (h - p) / v
        t_near, t_far = np.minimum(t0, t1), np.maximum(t0, t1)
        inside = np.abs(p) <= h
        lo = np.where(still, np.where(inside, lo, np.inf), np.maximum(lo, t_near))
        hi = np.where(still, np.where(inside, hi, -np.inf), np.minimum(hi, t_far))
    return lo <= hi
