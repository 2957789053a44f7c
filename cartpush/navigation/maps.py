"""Maps in the ROS map_server format (a YAML file naming an image); the costmap built on
them is ``cartpush.navigation.costmap``.

The image is read as Nav2's map_server reads it (``nav2_map_server/src/map_io.cpp``, the
Kilted-era version): PGM (8/16-bit, binary or ASCII) by our own reader, PNG and the other
formats by Pillow, converted to 8-bit grey (colour by ITU-R 601 luma, as GraphicsMagick's
grayscale). With ``occ = 1 - grey / 255`` (``grey / 255`` with ``negate: 1``), ``mode``
(default ``trinary``) gives the OccupancyGrid value:

- ``trinary``: occ >= occupied_thresh -> 100, occ <= free_thresh -> 0, else -1 (unknown);
- ``scale``: as trinary, and in between ``round(100 (occ - free_thresh) / (occupied_thresh -
  free_thresh))``;
- ``raw``: the grey value itself if it is in 0..100, else -1 (``negate`` does not apply);
- in ``trinary`` and ``scale``, a pixel that is not fully opaque is -1.

(ROS 1's map_server compared strictly and averaged alpha into trinary maps; Nav2's rules are
the ones followed here.) The planners see three kinds of cell, as Nav2's static layer does with
its defaults (``trinary_costmap``, ``lethal_cost_threshold`` 100): -1 unknown, 100 occupied,
any other value free. The image's first row is the map's top (largest y); ``origin`` is the
pose (x, y, yaw) of the lower-left pixel's corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy import ndimage

from cartpush.documents import read_document

FREE, UNKNOWN, OCCUPIED = 0, 1, 2
MAX_CELLS = 100_000_000  # 500 m x 500 m at 5 cm
MODES = ("trinary", "scale", "raw")
LETHAL = 100  # an OccupancyGrid value at or above this is an obstacle (Nav2's default)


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


def read_image(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """(grey, alpha or None): 8-bit (rows, cols) arrays of a PGM or any image Pillow reads."""
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic in (b"P2", b"P5"):
        return np.rint(read_pgm(path)).astype(np.uint8), None
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            img.load()
            if img.width * img.height > MAX_CELLS:
                raise MapError(f"{path}: map of {img.width}x{img.height} cells is larger than {MAX_CELLS} cells")
            if img.mode in ("I;16", "I;16B", "I;16L", "I"):
                return np.rint(np.asarray(img, dtype=float) / 65535.0 * 255.0).astype(np.uint8), None
            has_alpha = "A" in img.getbands() or (img.mode == "P" and "transparency" in img.info)
            alpha = np.asarray(img.convert("RGBA"))[..., 3].copy() if has_alpha else None
            return np.asarray(img.convert("L")).copy(), alpha
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError) as err:
        raise MapError(f"{path}: not an image map_server can read (PGM, PNG, ...): {str(err).splitlines()[0]}") from None


def occupancy_values(grey: np.ndarray, alpha: np.ndarray | None, mode: str, negate: bool, occupied_thresh: float,
                     free_thresh: float) -> np.ndarray:
    """OccupancyGrid values (-1, 0..100) of the pixels, as Nav2's map_server computes them
    (in single precision, as it does)."""
    values = np.full(grey.shape, -1, dtype=np.int8)
    if mode == "raw":
        ok = grey <= 100
        values[ok] = grey[ok]
        return values
    f32 = np.float32
    occ = grey.astype(f32) / f32(255.0)
    if not negate:
        occ = f32(1.0) - occ
    hi, lo = f32(occupied_thresh), f32(free_thresh)
    values[occ >= hi] = 100
    values[occ <= lo] = 0
    if mode == "scale":
        between = (occ > lo) & (occ < hi)
        scaled = (occ[between] - lo) / (hi - lo) * f32(100)
        values[between] = np.floor(scaled + np.float32(0.5)).astype(np.int8)  # round half away from zero
    if alpha is not None:
        values[alpha < 255] = -1
    return values


@dataclass
class OccupancyMap:
    cells: np.ndarray  # (rows, cols) of FREE / UNKNOWN / OCCUPIED, row 0 at the bottom (y = origin y)
    resolution: float  # m per cell
    origin: tuple[float, float, float]  # pose of the lower-left corner of cell (0, 0)
    name: str = "map"
    values: np.ndarray | None = None  # the OccupancyGrid values (-1, 0..100), same layout as cells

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
        """World positions of the occupied cells' centres."""
        rows, cols = np.nonzero(self.cells == OCCUPIED)
        return self.cell_centres(rows, cols)

    def obstacle_points(self, unknown: bool = True) -> np.ndarray:
        """The obstacle points of the local planner's CBF: centres of the occupied (and, with
        `unknown`, unknown) cells that border a free cell. A nearest point is always on that
        border, so the interior of walls and of unexplored space is left out (a real map's
        unknown area holds millions of cells)."""
        blocked = self.cells == OCCUPIED
        if unknown:
            blocked |= self.cells == UNKNOWN
        return self.border_points(blocked)

    def border_points(self, cells: np.ndarray, next_to: np.ndarray | None = None) -> np.ndarray:
        """Centres of the cells of the mask `cells` that border a cell of `next_to` (8-connected;
        by default, any cell outside the mask)."""
        next_to = ~cells if next_to is None else next_to
        border = cells & ndimage.binary_dilation(next_to, structure=np.ones((3, 3), bool))
        rows, cols = np.nonzero(border)
        return self.cell_centres(rows, cols)

    def inside(self, x, y) -> np.ndarray:
        r, c = self.world_to_cell(x, y)
        return (r >= 0) & (r < self.shape[0]) & (c >= 0) & (c < self.shape[1])


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def load_map(yaml_path: str | Path) -> OccupancyMap:
    """Reads a map_server YAML + image; raises MapError with one line naming the problem."""
    path = Path(yaml_path)
    meta = read_document(path, yaml.safe_load, (yaml.YAMLError,), "YAML", MapError, "map file", "map")
    if not isinstance(meta, dict):
        raise MapError(f"{path}: expected a map_server YAML mapping")
    for key in ("image", "resolution", "origin"):
        if key not in meta:
            raise MapError(f"{path}: missing key '{key}'")
    # a file name on one line (a name with a line break or NUL names no file, and would break the message)
    if not isinstance(meta["image"], str) or not meta["image"].strip() or any(c in meta["image"] for c in "\r\n\0"):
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
    mode = meta.get("mode", "trinary")
    if mode not in MODES:
        raise MapError(f"{path}: mode must be one of {', '.join(MODES)}, got {mode!r}")
    image = Path(meta["image"])
    if not image.is_absolute():
        image = path.parent / image
    if not image.is_file():
        raise MapError(f"{path}: map image not found: {image}")
    grey, alpha = read_image(image)
    values = occupancy_values(grey, alpha, mode, bool(negate), float(occ), float(free))[::-1].copy()
    cells = np.full(values.shape, FREE, dtype=np.int8)
    cells[values < 0] = UNKNOWN
    cells[values >= LETHAL] = OCCUPIED
    return OccupancyMap(cells, float(res), tuple(float(v) for v in origin), path.stem, values)


# map_saver's grey values for the three kinds of cell (trinary, thresholds 0.65 / 0.196)
_GREY = {FREE: 254, UNKNOWN: 205, OCCUPIED: 0}


def write_map(occupancy: OccupancyMap, yaml_path: str | Path) -> Path:
    """`occupancy` as map_saver writes a trinary map: NAME.pgm (binary, 254 free, 0 occupied,
    205 unknown) beside NAME.yaml; load_map reads the same cells back."""
    path = Path(yaml_path)
    grey = np.empty(occupancy.shape, dtype=np.uint8)
    for kind, value in _GREY.items():
        grey[occupancy.cells == kind] = value
    grey = grey[::-1]  # the image's first row is the map's top
    image = path.with_suffix(".pgm")
    image.write_bytes(f"P5\n{grey.shape[1]} {grey.shape[0]}\n255\n".encode() + grey.tobytes())
    x, y, yaw = (float(v) for v in occupancy.origin)
    path.write_text(f"image: {image.name}\nresolution: {float(occupancy.resolution)!r}\norigin: [{x!r}, {y!r}, {yaw!r}]\n"
                    "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return path
