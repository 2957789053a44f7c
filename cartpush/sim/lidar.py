"""A simulated 2-D LiDAR on the robot's base: MuJoCo ray casts in a horizontal plane.

It sees only the world's geoms (``cartpush.sim.world.SENSED_GROUP``): the robot's own
bodies, its arms and the cart are not in that group, so they neither return points nor
shadow the scan (a scanner mounted high on the base looks over the cart's handle; the
region the cart hides on a real robot is small and straight ahead, where the cart itself is).
The defaults are those of a common 360-degree 2-D scanner (RPLIDAR A2 class): 0.5 degree
steps, 0.15 to 12 m, 10 Hz, about 1 cm range noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from cartpush.robot_interface import scan_points
from cartpush.sim.world import SENSED_GROUP


@dataclass(frozen=True)
class LidarConfig:
    fov_rad: float = 2 * math.pi
    resolution_rad: float = math.radians(0.5)
    range_min_m: float = 0.15
    range_max_m: float = 12.0
    noise_m: float = 0.01  # standard deviation of the range
    height_m: float = 0.3  # above the base axle
    mount_x_m: float = 0.0  # ahead of the base axle
    seed: int = 0

    def __post_init__(self):
        checks = (
            (0 < self.fov_rad <= 2 * math.pi, f"fov_rad must be in (0, 2 pi], got {self.fov_rad}"),
            (0 < self.resolution_rad <= self.fov_rad, f"resolution_rad must be in (0, fov_rad], got {self.resolution_rad}"),
            (0 <= self.range_min_m < self.range_max_m <= 100, "ranges need 0 <= range_min_m < range_max_m <= 100 m"),
            (0 <= self.noise_m <= 1, f"noise_m must be in [0, 1] m, got {self.noise_m}"),
        )
        for ok, message in checks:
            if not ok:
                raise ValueError(message)

    @property
    def beams(self) -> int:
        full = math.isclose(self.fov_rad, 2 * math.pi)
        return int(round(self.fov_rad / self.resolution_rad)) + (0 if full else 1)


class Lidar:
    """Scans the world from the base body's frame; ``scan()`` gives the hit points in the
    world (= map) frame, ``ranges()`` the raw ranges (inf: no return within range)."""

    def __init__(self, model, data, base_body: int, config: LidarConfig = LidarConfig()):
        self.model, self.data, self.body, self.config = model, data, base_body, config
        n = config.beams
        self.angles = -0.5 * config.fov_rad + config.resolution_rad * np.arange(n)
        if math.isclose(config.fov_rad, 2 * math.pi):
            self.angles = -math.pi + config.resolution_rad * np.arange(n)
        self._group = np.zeros(6, dtype=np.uint8)
        self._group[SENSED_GROUP] = 1
        self._geomid = np.zeros(n, dtype=np.int32)
        self._dist = np.zeros(n)
        self._rng = np.random.default_rng(config.seed)

    def _origin_and_heading(self) -> tuple[np.ndarray, float]:
        d, b = self.data, self.body
        yaw = math.atan2(d.xmat[b][3], d.xmat[b][0])
        c = self.config
        origin = d.xpos[b] + np.array([c.mount_x_m * math.cos(yaw), c.mount_x_m * math.sin(yaw), c.height_m])
        return origin, yaw

    def ranges(self) -> np.ndarray:
        origin, yaw = self._origin_and_heading()
        a = yaw + self.angles
        vec = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)]).ravel()
        c = self.config
        mujoco.mj_multiRay(self.model, self.data, origin, vec, self._group, 1, -1, self._geomid, self._dist, None,
                           len(a), c.range_max_m)
        r = self._dist.copy()
        hit = (self._geomid >= 0) & (r >= c.range_min_m) & (r <= c.range_max_m)
        if c.noise_m > 0:
            r[hit] += self._rng.normal(0.0, c.noise_m, int(hit.sum()))
        r[~hit] = np.inf
        return r

    def scan(self) -> np.ndarray:
        """(n, 2) hit points in the world frame."""
        r = self.ranges()
        origin, yaw = self._origin_and_heading()
        return scan_points(origin, yaw, self.angles, r)
