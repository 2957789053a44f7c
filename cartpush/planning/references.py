"""Reference tasks of the paper's motion-planning experiment and the reference CSV reader.

A reference is a time series of desired cart poses (t, x, y, theta). The generators give the
paper's Trapezoidal Wave and Sharp Sine Wave and three more of the same steepness (square
wave, noisy zig-zag, a static pose behind the start reached through a U-turn), sampled
sparsely (waypoints) and optionally noisy, timed at a constant reference speed.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cartpush.planning.geometry import wrap

REFERENCE_SPEED = 0.3  # m/s along the path
WAYPOINT_SPACING = 0.25  # m between sparse waypoints
MAX_DURATION_S = 3600.0  # a reference longer than an hour is a mistake (t in ms, say)
MAX_COORDINATE_M = 1e5
MAX_POSES = 1_000_000


class ReferenceError(ValueError):
    """A reference that cannot be used; the message names the problem in one line."""


@dataclass(frozen=True)
class Reference:
    name: str
    t: np.ndarray  # (n,) strictly increasing
    poses: np.ndarray  # (n, 3)
    start: np.ndarray | None = None  # where the cart starts, if not at the first pose (static tasks)

    @property
    def start_pose(self) -> np.ndarray:
        return self.poses[0].copy() if self.start is None else np.asarray(self.start, dtype=float).copy()

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def at(self, times) -> np.ndarray:
        """Poses at the given times (linear interpolation, heading by the shortest way; held
        before the start and after the end)."""
        times = np.clip(np.asarray(times, dtype=float), self.t[0], self.t[-1])
        th = np.unwrap(self.poses[:, 2])
        out = np.stack(
            [np.interp(times, self.t, self.poses[:, 0]), np.interp(times, self.t, self.poses[:, 1]), np.interp(times, self.t, th)],
            axis=-1,
        )
        out[..., 2] = wrap(out[..., 2])
        return out

    def window(self, t0: float, n: int, dt: float) -> np.ndarray:
        return self.at(t0 + dt * np.arange(n + 1))


def _from_path(name: str, xy: np.ndarray, noise: float, seed: int, speed: float = REFERENCE_SPEED) -> Reference:
    """Sparse waypoints along a dense path, headings from the path tangent, timed by arc length."""
    seg = np.hypot(*np.diff(xy, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    keep = np.searchsorted(s, np.arange(0.0, s[-1], WAYPOINT_SPACING))
    keep = np.unique(np.append(keep, len(s) - 1))
    pts = xy[keep].copy()
    if noise > 0:
        pts[1:] += np.random.default_rng(seed).normal(0.0, noise, pts[1:].shape)
    d = np.diff(pts, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    heading = np.append(heading, heading[-1])
    t = np.concatenate([[0.0], np.cumsum(np.hypot(*d.T))]) / speed
    return Reference(name, t, np.column_stack([pts, wrap(heading)]))


def trapezoidal_wave(noise: float = 0.0, seed: int = 0) -> Reference:
    # ramps of slope 2 (63 deg) between plateaus 1 m apart
    x = np.linspace(0.0, 10.0, 2001)
    period, amp = 5.0, 1.0
    ph = np.mod(x, period) / period
    y = amp * np.clip(np.minimum(4 * ph / 0.4, 4 * (1 - ph) / 0.4) - 1.5, 0.0, 1.0)
    return _from_path("trapezoidal_wave", np.column_stack([x, y]), noise, seed)


def sharp_sine(noise: float = 0.0, seed: int = 0) -> Reference:
    x = np.linspace(0.0, 10.0, 2001)
    y = 0.8 * np.sin(2 * np.pi * x / 3.5)  # peak slope 1.44 (55 deg)
    return _from_path("sharp_sine", np.column_stack([x, y]), noise, seed)


def square_wave(noise: float = 0.0, seed: int = 0) -> Reference:
    # 1 m steps every 2.5 m: right-angle turns
    corners = [(0, 0), (2.5, 0), (2.5, 1), (5, 1), (5, 0), (7.5, 0), (7.5, 1), (10, 1)]
    xy = np.vstack([np.linspace(a, b, 200, endpoint=False) for a, b in zip(corners[:-1], corners[1:])] + [corners[-1]])
    return _from_path("square_wave", xy.astype(float), noise, seed)


def noisy_zigzag(noise: float = 0.04, seed: int = 0) -> Reference:
    x = np.linspace(0.0, 10.0, 2001)
    y = 0.75 - np.abs(np.mod(x, 3.0) - 1.5)  # slope +/-1 (45 deg)
    return _from_path("noisy_zigzag", np.column_stack([x, y]), noise, seed)


def u_turn_pose(noise: float = 0.0, seed: int = 0, duration: float = 30.0) -> Reference:
    """A static goal pose 1.6 m to the left, facing back: reachable only through a U-turn."""
    goal = np.array([0.0, 1.6, math.pi])
    if noise > 0:
        goal[:2] += np.random.default_rng(seed).normal(0.0, noise, 2)
    return Reference("u_turn_pose", np.array([0.0, duration]), np.vstack([goal, goal]), start=np.zeros(3))


def _corner(turn: float = math.radians(90.0), leg: float = 3.0) -> np.ndarray:
    """Straight `leg` m, a sharp turn of `turn` rad on the spot, straight again."""
    a = np.linspace(0.0, leg, 600, endpoint=False)
    first = np.column_stack([a, np.zeros_like(a)])
    b = np.linspace(0.0, leg, 601)
    second = np.column_stack([leg + b * math.cos(turn), b * math.sin(turn)])
    return np.vstack([first, second])


def _u_turn(radius: float = 0.9, leg: float = 2.5) -> np.ndarray:
    """Straight, a half circle of `radius` to the left, straight back."""
    a = np.linspace(0.0, leg, 500, endpoint=False)
    phi = np.linspace(-math.pi / 2, math.pi / 2, 400, endpoint=False)
    return np.vstack([np.column_stack([a, np.zeros_like(a)]),
                      np.column_stack([leg + radius * np.cos(phi), radius + radius * np.sin(phi)]),
                      np.column_stack([leg - np.linspace(0.0, leg, 501), np.full(501, 2 * radius)])])


def _s_bend(width: float = 1.2, length: float = 3.0, leg: float = 1.5) -> np.ndarray:
    """Straight, a lane change of `width` m over `length` m (a cosine), straight."""
    x = np.linspace(0.0, 2 * leg + length, 1500)
    y = width * 0.5 * (1 - np.cos(math.pi * np.clip((x - leg) / length, 0.0, 1.0)))
    return np.column_stack([x, y])


NOISY_KINDS = {"corner": _corner, "u_turn": _u_turn, "s_bend": _s_bend}
MAX_LATERAL_SIGMA_M = 0.05
MAX_HEADING_SIGMA_RAD = 0.2


def noisy(kind: str, sigma: float = 0.04, seed: int = 0, heading_sigma: float = 0.2) -> Reference:
    """A path as a global planner reads it off a SLAM map: a sharp corner, a U-turn or an
    S-bend, its waypoints (every WAYPOINT_SPACING m) moved sideways by N(0, sigma) and their
    headings off the path's by N(0, heading_sigma), as headings read off a noisy path are.
    ValueError for an unknown kind or noise beyond 5 cm / 0.2 rad."""
    if kind not in NOISY_KINDS:
        raise ValueError(f"unknown noisy reference '{kind}' (choose from {', '.join(NOISY_KINDS)})")
    if not (0.0 <= sigma <= MAX_LATERAL_SIGMA_M and 0.0 <= heading_sigma <= MAX_HEADING_SIGMA_RAD):
        raise ValueError(f"noise must be within {MAX_LATERAL_SIGMA_M} m and {MAX_HEADING_SIGMA_RAD} rad, "
                         f"got {sigma} m and {heading_sigma} rad")
    clean = _from_path(kind, NOISY_KINDS[kind](), 0.0, 0)
    rng = np.random.default_rng(seed)
    poses = clean.poses.copy()
    lateral = rng.normal(0.0, sigma, len(poses))
    lateral[0] = 0.0  # the run starts on the path
    poses[:, 0] -= lateral * np.sin(poses[:, 2])
    poses[:, 1] += lateral * np.cos(poses[:, 2])
    poses[1:, 2] = wrap(poses[1:, 2] + rng.normal(0.0, heading_sigma, len(poses) - 1))
    return Reference(f"noisy_{kind}", clean.t.copy(), poses)


GENERATORS = {
    "trapezoidal_wave": trapezoidal_wave,
    "sharp_sine": sharp_sine,
    "square_wave": square_wave,
    "noisy_zigzag": noisy_zigzag,
    "u_turn_pose": u_turn_pose,
}


def write_csv(ref: Reference, path: str | Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["x", "y", "theta", "t"])
        for (x, y, th), t in zip(ref.poses, ref.t):
            w.writerow([f"{x:.6f}", f"{y:.6f}", f"{th:.6f}", f"{t:.6f}"])


def read_csv(path: str | Path, speed: float = REFERENCE_SPEED) -> Reference:
    """Reads a reference CSV with the header ``x,y,theta`` and an optional ``t`` column.
    Without ``t`` the poses are timed by arc length at ``speed``. Raises ReferenceError with
    one line naming the problem."""
    path = Path(path)
    if not path.is_file():
        raise ReferenceError(f"reference file not found: {path}")
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as err:
        raise ReferenceError(f"{path}: cannot read: {err}") from None
    if not rows:
        raise ReferenceError(f"{path}: empty file, expected a header x,y,theta[,t]")
    header = [h.strip() for h in rows[0]]
    if header not in (["x", "y", "theta"], ["x", "y", "theta", "t"]):
        raise ReferenceError(f"{path}: header must be x,y,theta or x,y,theta,t, got {','.join(header)}")
    data = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ReferenceError(f"{path}:{lineno}: expected {len(header)} values, got {len(row)}")
        try:
            values = [float(c) for c in row]
        except ValueError:
            raise ReferenceError(f"{path}:{lineno}: not a number: {','.join(row)}") from None
        if not all(math.isfinite(v) for v in values):
            raise ReferenceError(f"{path}:{lineno}: values must be finite")
        if abs(values[0]) > MAX_COORDINATE_M or abs(values[1]) > MAX_COORDINATE_M:
            raise ReferenceError(f"{path}:{lineno}: x and y must be within {MAX_COORDINATE_M:g} m")
        data.append(values)
        if len(data) > MAX_POSES:
            raise ReferenceError(f"{path}: more than {MAX_POSES} poses")
    if len(data) < 2:
        raise ReferenceError(f"{path}: needs at least 2 poses, got {len(data)}")
    arr = np.array(data)
    if len(header) == 4:
        t = arr[:, 3]
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            raise ReferenceError(f"{path}:{bad[0] + 3}: t must increase strictly")
    else:
        t = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(arr[:, :2], axis=0).T))]) / speed
        if np.any(np.diff(t) <= 0):
            raise ReferenceError(f"{path}: consecutive poses must differ in position when t is not given")
    if not t[-1] - t[0] <= MAX_DURATION_S:
        raise ReferenceError(f"{path}: the reference lasts {t[-1] - t[0]:g} s, more than {MAX_DURATION_S:g} s")
    return Reference(path.stem, t - t[0], np.column_stack([arr[:, :2], wrap(arr[:, 2])]))
