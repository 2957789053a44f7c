"""The simulated world around the robot: the map's walls as boxes, and obstacles the map does
not show (``--world-obstacles FILE.yaml``: ``boxes: [{x, y, yaw, size_x, size_y, height}]``).

Both are MuJoCo geoms in their own geom group (SENSED_GROUP), which the simulated scanner
sees and the robot's own bodies are not in. They take no part in contacts: a collision is
what the clearance metric counts, not something the physics resolves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from cartpush.documents import read_document
from cartpush.navigation.maps import OCCUPIED, OccupancyMap

SENSED_GROUP = 3  # the geom group the scanner sees
WALL_HEIGHT = 1.2  # m: the map's occupied cells stand this tall
MAX_BOXES = 1000
MAX_SIZE_M = 100.0
BOX_KEYS = ("x", "y", "yaw", "size_x", "size_y", "height")


class WorldError(ValueError):
    """A world-obstacles file that cannot be used; one line naming the problem."""


@dataclass(frozen=True)
class Box:
    x: float  # centre, map frame (m)
    y: float
    yaw: float  # rad
    size_x: float  # full extents (m)
    size_y: float
    height: float

    def corners(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = 0.5 * self.size_x, 0.5 * self.size_y
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        return local @ np.array([[c, s], [-s, c]]) + [self.x, self.y]


def load_world_obstacles(path: str | Path) -> tuple[Box, ...]:
    """Reads a world-obstacles YAML; WorldError with one line naming the problem."""
    path = Path(path)
    data = read_document(path, yaml.safe_load, (yaml.YAMLError,), "YAML", WorldError, "world obstacles file",
                         "world obstacles")
    if not isinstance(data, dict) or set(data) != {"boxes"} or not isinstance(data["boxes"], list):
        raise WorldError(f"{path}: expected a mapping with one key, boxes: a list of {{{', '.join(BOX_KEYS)}}}")
    if len(data["boxes"]) > MAX_BOXES:
        raise WorldError(f"{path}: at most {MAX_BOXES} boxes, got {len(data['boxes'])}")
    boxes = []
    for i, b in enumerate(data["boxes"]):
        where = f"{path}: boxes[{i}]"
        if not isinstance(b, dict):
            raise WorldError(f"{where} must be a mapping of {', '.join(BOX_KEYS)}")
        unknown = sorted(set(b) - set(BOX_KEYS))
        if unknown:
            raise WorldError(f"{where}: unknown key '{unknown[0]}'")
        values = {}
        for key in BOX_KEYS:
            v = b.get(key, 0.0 if key == "yaw" else None)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise WorldError(f"{where}: {key} must be a finite number, got {v!r}")
            if key.startswith("size") or key == "height":
                if not 0 < v <= MAX_SIZE_M:
                    raise WorldError(f"{where}: {key} must be in (0, {MAX_SIZE_M}] m, got {v!r}")
            elif abs(v) > 1e6:
                raise WorldError(f"{where}: {key} is out of range, got {v!r}")
            values[key] = float(v)
        boxes.append(Box(**values))
    return tuple(boxes)


def wall_boxes(occupancy: OccupancyMap, height: float = WALL_HEIGHT) -> tuple[Box, ...]:
    """The map's occupied cells as few boxes: runs along each row, merged with identical runs
    of the rows above (a wall of a drawn map becomes one box)."""
    occ = occupancy.cells == OCCUPIED
    res, (ox, oy, yaw) = occupancy.resolution, occupancy.origin
    open_runs: dict[tuple[int, int], int] = {}  # (col0, col1) -> first row
    rects = []
    for r in range(occ.shape[0] + 1):
        runs = set()
        if r < occ.shape[0]:
            row = np.concatenate([[False], occ[r], [False]])
            edges = np.flatnonzero(np.diff(row.astype(np.int8)))
            runs = set(zip(edges[::2], edges[1::2]))
        for run in list(open_runs):
            if run not in runs:
                rects.append((open_runs.pop(run), r, *run))
        for run in runs:
            open_runs.setdefault(run, r)
    c, s = math.cos(yaw), math.sin(yaw)
    boxes = []
    for r0, r1, c0, c1 in rects:
        u, v = 0.5 * (c0 + c1) * res, 0.5 * (r0 + r1) * res
        boxes.append(Box(ox + c * u - s * v, oy + s * u + c * v, yaw, (c1 - c0) * res, (r1 - r0) * res, height))
    return tuple(boxes)


def with_boxes(occupancy: OccupancyMap, boxes) -> OccupancyMap:
    """The map with the boxes' cells occupied: the world as it is, for the metrics."""
    cells = occupancy.cells.copy()
    rows, cols = np.indices(cells.shape)
    centres = occupancy.cell_centres(rows.ravel(), cols.ravel())
    for b in boxes:
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        d = centres - [b.x, b.y]
        u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        half = 0.5 * occupancy.resolution  # a cell the box reaches into counts
        inside = (np.abs(u) <= 0.5 * b.size_x + half) & (np.abs(v) <= 0.5 * b.size_y + half)
        cells.reshape(-1)[inside] = OCCUPIED  # a view: cells is contiguous
    return OccupancyMap(cells, occupancy.resolution, occupancy.origin, occupancy.name)
