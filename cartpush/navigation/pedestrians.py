"""Pedestrians for the crowded scenario: seeded random walkers that cross the global path,
seen by the planner as obstacle points (as a LiDAR would see them), and treated as discs of
RADIUS for collisions. Like people, they do not walk into the robot: a walker whose next step
would come within YIELD_M of the robot's bodies waits, and after GIVE_WAY_S of waiting turns
back; the robot must keep clear of them."""

from __future__ import annotations

import math

import numpy as np

from cartpush.navigation.costmap import Costmap
from cartpush.planning.cbf import capsule_sdf_batch
from cartpush.planning.geometry import GEOMETRY as G

RADIUS = 0.25  # m, a person's footprint
SPEED = (0.4, 0.9)  # m/s, walking
YIELD_M = 0.3  # m, the gap a walker keeps to the robot's bodies
GIVE_WAY_S = 2.0  # s a walker waits for the robot before it turns back
SURFACE_POINTS = 12  # per walker: what a LiDAR returns is the body's surface, not its centre


class Pedestrians:
    def __init__(self, costmap: Costmap, path: np.ndarray, count: int, seed: int = 0):
        if count < 0:
            raise ValueError("the number of pedestrians must not be negative")
        rng = np.random.default_rng(seed)
        self.costmap = costmap
        pts = np.asarray(path, dtype=float)[:, :2]
        self.pos = np.zeros((count, 2))
        self.vel = np.zeros((count, 2))
        for i in range(count):
            # start beside a point of the path (its middle 80 %), walk across it
            k = int(rng.uniform(0.1, 0.9) * (len(pts) - 1))
            d = pts[min(k + 1, len(pts) - 1)] - pts[max(k - 1, 0)]
            normal = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-9)
            side = rng.choice([-1.0, 1.0])
            for _ in range(20):  # a free start, 1.5-3 m to the side
                p = pts[k] + side * rng.uniform(1.5, 3.0) * normal
                if costmap.clearance(p[0], p[1]) > RADIUS:
                    break
            self.pos[i] = p
            self.vel[i] = -side * normal * rng.uniform(*SPEED)
        self.waited = np.zeros(count)
        self.t = 0.0

    def advance_to(self, t: float, dt: float = 0.05, robot=()) -> np.ndarray:
        """Moves the walkers to time t (they turn back at obstacles and the map's edge, and
        wait while the robot is in their way). `robot`: its capsules as (x, y, heading)."""
        while self.t < t - 1e-9:
            step = min(dt, t - self.t)
            nxt = self.pos + step * self.vel
            blocked = self.costmap.clearance(nxt[:, 0], nxt[:, 1]) <= RADIUS
            self.vel[blocked] *= -1.0
            move = ~blocked
            for body, caps in zip(robot, G.capsules):
                for cap in caps:
                    c = cap.centre(np.asarray(body, dtype=float))
                    gap = capsule_sdf_batch(c[:2], c[2], nxt, cap.half_length, cap.radius) - RADIUS
                    now = capsule_sdf_batch(c[:2], c[2], self.pos, cap.half_length, cap.radius) - RADIUS
                    move &= ~((gap < YIELD_M) & (gap < now))  # closing in on the robot: wait
            self.pos[move] = nxt[move]
            waiting = ~move & ~blocked
            self.waited = np.where(waiting, self.waited + step, 0.0)
            give_way = self.waited >= GIVE_WAY_S
            self.vel[give_way] *= -1.0
            self.waited[give_way] = 0.0
            self.t += step
        return self.pos.copy()

    def surface_points(self, positions: np.ndarray | None = None) -> np.ndarray:
        """The walkers as a LiDAR sees them: SURFACE_POINTS points on each disc's rim."""
        pos = self.pos if positions is None else np.asarray(positions, dtype=float)
        a = np.linspace(0.0, 2 * math.pi, SURFACE_POINTS, endpoint=False)
        rim = RADIUS * np.column_stack([np.cos(a), np.sin(a)])
        return (pos[:, None, :] + rim[None, :, :]).reshape(-1, 2)
