"""The navigation scenarios (the paper's three and a tighter U-turn), shipped as ROS map_server maps
(``cartpush/scenarios/NAME.yaml`` + ``.pgm``) with their start and goal poses.

- ``long_route``: a lab with three sharp turns, left through a narrow door (1.1 m).
- ``narrow_u_turn``: a 4.8 m wide dead end with a pillar and a cabinet; the cart must turn round.
- ``tight_u_turn``: the same at 3.2 m, where only a maneuver with the arms turns round.
- ``crowded_hall``: a hall with pillars, crossed by pedestrians (seeded walkers).

The maps are drawn here from rectangles (one source of truth); ``write_scenario_maps``
writes the shipped files and a test checks that they are what this module draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
RESOLUTION = 0.05  # m per cell
WALL = 0.2  # m, wall thickness


@dataclass(frozen=True)
class Scenario:
    name: str
    size: tuple[float, float]  # m, the map's extent from the origin (0, 0)
    boxes: tuple[tuple[float, float, float, float], ...]  # obstacles (x_min, y_min, x_max, y_max)
    start: tuple[float, float, float]  # the cart's footprint centre (see route)
    goal: tuple[float, float, float]
    pedestrians: int = 0
    description: str = ""

    @property
    def map_path(self) -> Path:
        return SCENARIO_DIR / f"{self.name}.yaml"

    def route(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(start, goal) as the active profile's cart poses: `start` and `goal` place the
        cart's footprint (its centre), which on the paper's cart is its axle; another cart's
        pose is its own axle midpoint (cartpush.profile.Profile.axle_pose)."""
        from cartpush.profile import active

        return active().axle_pose(self.start), active().axle_pose(self.goal)


def _room(w: float, h: float) -> list[tuple[float, float, float, float]]:
    """The four outer walls of a w x h room."""
    return [(0, 0, w, WALL), (0, h - WALL, w, h), (0, 0, WALL, h), (w - WALL, 0, w, h)]


def _long_route() -> Scenario:
    # Three corridors joined by turns: east along the bottom, north, west along the middle,
    # north again and out through a door in the top wall.
    w, h = 12.0, 11.0
    boxes = _room(w, 9.0)[:1] + _room(w, 9.0)[2:4]  # bottom, left, right walls of the lab
    door = (1.6, 2.7)  # x range of the door in the top wall (y = 9)
    boxes += [(0, 9.0 - WALL, door[0], 9.0), (door[1], 9.0 - WALL, w, 9.0)]
    boxes += [(0, 2.8, 8.6, 2.8 + WALL)]  # wall between the bottom and the middle corridor
    boxes += [(3.8, 5.8, w, 5.8 + WALL)]  # wall between the middle and the top corridor
    boxes += [(5.0, 7.6, 6.0, 8.8)]  # a cabinet in the top corridor
    return Scenario("long_route", (w, h), tuple(boxes), start=(2.2, 1.4, 0.0), goal=(2.15, 10.0, math.pi / 2),
                    description="three sharp turns, out through a 1.1 m door")


def _u_turn(name: str, width: float, pillar_x: float, start, goal, description: str) -> Scenario:
    """A dead end 8 m long and `width` m between its walls, with a pillar on the way in and a
    cabinet at the end; the cart must turn round and come back."""
    w, h = 8.0, width + 2 * WALL
    boxes = _room(w, h) + [(pillar_x, WALL, pillar_x + 0.4, WALL + 0.4), (6.4, h - 0.8, 7.8, h - WALL)]
    return Scenario(name, (w, h), tuple(boxes), start=start, goal=goal, description=description)


def _narrow_u_turn() -> Scenario:
    # 4.8 m between the walls: the tightest corridor in which the truck-trailer model (the
    # global planner's) still finds a U-turn; a rigid chain turning at its radius does not fit.
    return _u_turn("narrow_u_turn", 4.8, 3.8, (2.2, 1.2, 0.0), (2.5, 4.0, math.pi),
                   "a 4.8 m wide dead end: turn round and come back")


def _tight_u_turn() -> Scenario:
    # 3.2 m: below the truck-trailer search's 4.4 m (the corridor sweep); the global planner
    # turns round on the leader-follower model, with the arms (maneuver.py).
    return _u_turn("tight_u_turn", 3.2, 4.6, (2.2, 1.0, 0.0), (2.5, 2.6, math.pi),
                   "a 3.2 m wide dead end: turn round with the arms and come back")


def _crowded_hall() -> Scenario:
    w, h = 14.0, 8.0
    boxes = _room(w, h)
    boxes += [(4.0, 5.2, 4.6, 5.8), (9.0, 2.0, 9.6, 2.6), (6.5, 0.2, 7.1, 1.6)]  # pillars, a counter
    return Scenario("crowded_hall", (w, h), tuple(boxes), start=(2.2, 4.0, 0.0), goal=(12.5, 3.0, 0.0), pedestrians=6,
                    description="a hall crossed by six walkers")


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (_long_route(), _narrow_u_turn(), _tight_u_turn(), _crowded_hall())}


def draw(scenario: Scenario) -> np.ndarray:
    """The occupancy image (rows from the top, 0 = occupied, 254 = free) of a scenario."""
    cols, rows = (int(round(v / RESOLUTION)) for v in scenario.size)
    x = (np.arange(cols) + 0.5) * RESOLUTION
    y = (np.arange(rows) + 0.5) * RESOLUTION
    occupied = np.zeros((rows, cols), dtype=bool)
    for x0, y0, x1, y1 in scenario.boxes:
        occupied |= ((y[:, None] >= y0) & (y[:, None] <= y1)) & ((x[None, :] >= x0) & (x[None, :] <= x1))
    img = np.where(occupied, 0, 254).astype(np.uint8)
    return img[::-1]  # PGM rows start at the top


def write_scenario_maps(directory: Path = SCENARIO_DIR) -> list[Path]:
    """Writes NAME.pgm and NAME.yaml for every scenario (the shipped maps)."""
    from cartpush.navigation.maps import FREE, OCCUPIED, OccupancyMap, write_map

    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for s in SCENARIOS.values():
        cells = np.where(draw(s)[::-1] == 0, OCCUPIED, FREE).astype(np.int8)
        written.append(write_map(OccupancyMap(cells, RESOLUTION, (0.0, 0.0, 0.0), s.name), directory / f"{s.name}.yaml"))
    return written


if __name__ == "__main__":
    for p in write_scenario_maps():
        print(p)
