"""Maps in the ROS map_server format (a YAML file naming a PGM image) and the inflated
costmap the global planner searches.

map_server semantics: a pixel's occupancy probability is p = (255 - value) / 255, or
value / 255 with ``negate: 1``; p > occupied_thresh is occupied, p < free_thresh free, in
between unknown. The image's first row is the map's top (largest y); ``origin`` is the pose
(x, y, yaw) of the lower-left pixel's corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy import ndimage

FREE, UNKNOWN, OCCUPIED = 0, 1, 2
MAX_CELLS = 100_000_000  # 500 m x 500 m at 5 cm


class MapError(ValueError):
    """A map that cannot be used; one line naming the file and the problem."""


def read_pgm(path: Path) -> np.ndarray:
    """8- or 16-bit PGM, binary (P5) or ASCII (P2), as a (rows, cols) array of 0..maxval."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise MapError(f"{path}: cannot read the map image: {err.strerror}") from None
    tokens, pos = [], 0
    while len(tokens) < 4:  # magic, width, height, maxval (comments start with '#')
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            while pos < len(data) and data[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace():
            pos += 1
        if start == pos:
            raise MapError(f"{path}: truncated PGM header")
        tokens.append(data[start:pos])
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise MapError(f"{path}: not a PGM image (magic {magic.decode(errors='replace')!r}, expected P5 or P2)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError:
        raise MapError(f"{path}: bad PGM header") from None
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise MapError(f"{path}: bad PGM size {width}x{height} or maxval {maxval}")
    if width * height > MAX_CELLS:
        raise MapError(f"{path}: map of {width}x{height} cells is larger than {MAX_CELLS} cells")
    if magic == b"P5":
        body = data[pos + 1 :]
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        need = width * height * np.dtype(dtype).itemsize
        if len(body) < need:
            raise MapError(f"{path}: PGM data truncated: {len(body)} of {need} bytes")
        img = np.frombuffer(body[:need], dtype=dtype).reshape(height, width)
    else:
        values = data[pos:].split()
        if len(values) < width * height:
            raise MapError(f"{path}: PGM data truncated: {len(values)} of {width * height} values")
        try:
            img = np.array([int(v) for v in values[: width * height]]).reshape(height, width)
        except ValueError:
            raise MapError(f"{path}: ASCII PGM holds a value that is not an integer") from None
        if img.min() < 0 or img.max() > maxval:
            raise MapError(f"{path}: ASCII PGM values must be in 0..{maxval}")
    return img.astype(float) / maxval * 255.0


@dataclass
class OccupancyMap:
    cells: np.ndarray  # (rows, cols) of FREE / UNKNOWN / OCCUPIED, row 0 at the bottom (y = origin y)
    resolution: float  # m per cell
    origin: tuple[float, float, float]  # pose of the lower-left corner of cell (0, 0)
    name: str = "map"

    @property
    def shape(self) -> tuple[int, int]:
        return self.cells.shape

    def world_to_cell(self, x, y):
        """(row, col) of world points (float arrays; floor gives the cell)."""
        ox, oy, yaw = self.origin
        dx, dy = np.asarray(x, float) - ox, np.asarray(y, float) - oy
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = c * dx + s * dy, -s * dx + c * dy
        return np.floor(v / self.resolution).astype(int), np.floor(u / self.resolution).astype(int)

    def cell_centres(self, rows, cols) -> np.ndarray:
        ox, oy, yaw = self.origin
        u = (np.asarray(cols) + 0.5) * self.resolution
        v = (np.asarray(rows) + 0.5) * self.resolution
        c, s = math.cos(yaw), math.sin(yaw)
        return np.column_stack([ox + c * u - s * v, oy + s * u + c * v])

    def occupied_points(self) -> np.ndarray:
        """World positions of the occupied cells' centres (the obstacle points of the CBF)."""
        rows, cols = np.nonzero(self.cells == OCCUPIED)
        return self.cell_centres(rows, cols)

    def inside(self, x, y) -> np.ndarray:
        r, c = self.world_to_cell(x, y)
        return (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def load_map(yaml_path: str | Path) -> OccupancyMap:
    """Reads a map_server YAML + image; raises MapError with one line naming the problem."""
    path = Path(yaml_path)
    if not path.is_file():
        raise MapError(f"map file not found: {path}")
    try:
        meta = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as err:
        raise MapError(f"{path}: not valid YAML: {str(err).splitlines()[0]}") from None
    except OSError as err:
        raise MapError(f"{path}: cannot read the map: {err.strerror}") from None
    if not isinstance(meta, dict):
        raise MapError(f"{path}: expected a map_server YAML mapping")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapError(f"{path}: missing key '{key}'")
    if not isinstance(meta["image"], str) or not meta["image"].strip():
        raise MapError(f"{path}: image must be a file name, got {meta['image']!r}")
    res = meta["resolution"]
    if not _is_number(res) or not math.isfinite(res) or not 0 < res <= 100:
        raise MapError(f"{path}: resolution must be a positive number of m per cell, got {res!r}")
    origin = meta["origin"]
    if not (isinstance(origin, list) and len(origin) == 3
            and all(_is_number(v) and math.isfinite(v) and abs(v) <= 1e6 for v in origin)):
        raise MapError(f"{path}: origin must be [x, y, yaw], got {origin!r}")
    occ, free = meta.get("occupied_thresh", 0.65), meta.get("free_thresh", 0.196)
    if not (_is_number(occ) and _is_number(free) and 0.0 <= free < occ <= 1.0):
        raise MapError(f"{path}: thresholds need 0 <= free_thresh < occupied_thresh <= 1, got {free!r} and {occ!r}")
    negate = meta.get("negate", 0)
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{path}: negate must be 0 or 1, got {negate!r}")
    image = Path(meta["image"])
    if not image.is_absolute():
        image = path.parent / image
    if not image.is_file():
        raise MapError(f"{path}: map image not found: {image}")
    pixels = read_pgm(image)
    p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    cells = np.full(p.shape, UNKNOWN, dtype=np.int8)
    cells[p > occ] = OCCUPIED
    cells[p < free] = FREE
    return OccupancyMap(cells[::-1].copy(), float(res), tuple(float(v) for v in origin), path.stem)


@dataclass
class Costmap:
    """The map with its obstacles inflated by a radius: a cell is lethal when the nearest
    occupied (or unknown, if `unknown_is_lethal`) cell is within `radius`."""

    map: OccupancyMap
    distance: np.ndarray  # m from each cell's centre to the nearest obstacle cell's centre
    radius: float

    @classmethod
    def inflate(cls, occupancy: OccupancyMap, radius: float, unknown_is_lethal: bool = True) -> "Costmap":
        if not (math.isfinite(radius) and radius >= 0):
            raise ValueError(f"inflation radius must be a non-negative number, got {radius}")
        blocked = occupancy.cells == OCCUPIED
        if unknown_is_lethal:
            blocked |= occupancy.cells == UNKNOWN
        if blocked.any():
            dist = ndimage.distance_transform_edt(~blocked) * occupancy.resolution
        else:
            dist = np.full(blocked.shape, np.inf)
        return cls(occupancy, dist, float(radius))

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
