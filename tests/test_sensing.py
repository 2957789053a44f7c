"""Sensing like a robot: the simulated LiDAR sees the world's boxes and nothing of the robot
or the cart; the map's walls become world boxes cell for cell; unmapped obstacles from a
YAML file; the obstacle layer; and a navigation that meets a box the map does not show."""

import json
import math

import numpy as np
import pytest

from cartpush.navigation.maps import OCCUPIED, UNKNOWN, OccupancyMap
from cartpush.navigation.replanning import ObstacleLayer
from cartpush.planning.obstacles import ObstacleSet
from cartpush.sim.lidar import LidarConfig
from cartpush.sim.push_plant import MujocoPushPlant
from cartpush.sim.world import Box, WorldError, load_world_obstacles, wall_boxes, with_boxes


def box_surface_distance(box: Box, pts) -> np.ndarray:
    """Distance of points to the boundary of a box's footprint (an independent formula)."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    d = np.asarray(pts) - [box.x, box.y]
    u, v = np.abs(c * d[:, 0] + s * d[:, 1]), np.abs(-s * d[:, 0] + c * d[:, 1])
    hx, hy = box.size_x / 2, box.size_y / 2
    outside = np.hypot(np.maximum(u - hx, 0), np.maximum(v - hy, 0))
    inside = np.minimum(hx - u, hy - v)
    return np.where((u <= hx) & (v <= hy), inside, outside)


def test_the_lidar_sees_a_box_and_nothing_of_the_robot_or_the_cart():
    empty = MujocoPushPlant([0.0, 0.0, 0.4], lidar=LidarConfig())
    assert empty.observe().scan.shape == (0, 2)  # robot, arms and cart return nothing
    box = Box(2.5, 1.0, 0.3, 0.6, 0.4, 0.5)
    p = MujocoPushPlant([0.0, 0.0, 0.4], world=(box,), lidar=LidarConfig(noise_m=0.0))
    scan = p.observe().scan
    assert len(scan) > 10
    np.testing.assert_allclose(box_surface_distance(box, scan), 0.0, atol=1e-6)
    # the beams that hit point at the box: the box's angular extent from the scanner
    corners = box.corners() - p.base[:2]
    ang = np.arctan2(corners[:, 1], corners[:, 0])
    width = ang.max() - ang.min()
    assert len(scan) == pytest.approx(width / math.radians(0.5), abs=2)


def test_the_lidar_noise_and_range_are_as_configured():
    far = Box(20.0, 0.0, 0.0, 0.5, 4.0, 1.0)  # beyond the 12 m range
    near = Box(3.0, 0.0, 0.0, 0.2, 1.0, 1.0)
    p = MujocoPushPlant([0.0, 0.0, 0.0], world=(far,), lidar=LidarConfig())
    assert p.observe().scan.shape == (0, 2)
    p = MujocoPushPlant([0.0, 0.0, 0.0], world=(near,), lidar=LidarConfig(noise_m=0.02, seed=1))
    err = box_surface_distance(near, p.observe().scan)
    assert 0.01 < float(np.sqrt(np.mean(err**2))) < 0.03
    with pytest.raises(ValueError, match=r"^noise_m must be in \[0, 1\] m, got -1$"):
        LidarConfig(noise_m=-1)


def test_wall_boxes_cover_the_occupied_cells_exactly():
    rng = np.random.default_rng(4)
    cells = np.where(rng.random((30, 40)) < 0.3, OCCUPIED, 0).astype(np.int8)
    cells[5:9, :] = UNKNOWN  # unknown space is not a wall
    occ = OccupancyMap(cells, 0.1, (-1.5, 2.0, 0.4))
    boxes = wall_boxes(occ)
    assert len(boxes) < np.count_nonzero(cells == OCCUPIED)  # runs merged
    blank = OccupancyMap(np.zeros_like(cells), occ.resolution, occ.origin)
    shrunk = [Box(b.x, b.y, b.yaw, b.size_x - 0.02, b.size_y - 0.02, b.height) for b in boxes]
    np.testing.assert_array_equal(with_boxes(blank, shrunk).cells == OCCUPIED, cells == OCCUPIED)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("boxes: [{x: 1, y: 2, size_x: 0.5, size_y: 0.5, height: 1}]", None),
        ("[1, 2]", "expected a mapping with one key, boxes: a list of {x, y, yaw, size_x, size_y, height}"),
        ("boxes: [{x: 1, y: 2, size_x: 0.5, size_y: 0.5}]", "boxes[0]: height must be a finite number, got None"),
        ("boxes: [{x: 1, y: 2, size_x: 0.5, size_y: -0.5, height: 1}]", "boxes[0]: size_y must be in (0, 100.0] m, got -0.5"),
        ("boxes: [{x: .nan, y: 2, size_x: 0.5, size_y: 0.5, height: 1}]", "boxes[0]: x must be a finite number, got nan"),
        ("boxes: [{x: 1, y: 2, size_x: 0.5, size_y: 0.5, height: 1, colour: red}]", "boxes[0]: unknown key 'colour'"),
        ("boxes: [{x: true, y: 2, size_x: 0.5, size_y: 0.5, height: 1}]", "boxes[0]: x must be a finite number, got True"),
        ("boxes: [1]", "boxes[0] must be a mapping of x, y, yaw, size_x, size_y, height"),
    ],
)
def test_world_obstacle_files_are_checked(tmp_path, text, message):
    f = tmp_path / "world.yaml"
    f.write_text(text)
    if message is None:
        assert load_world_obstacles(f) == (Box(1.0, 2.0, 0.0, 0.5, 0.5, 1.0),)
        return
    with pytest.raises(WorldError) as err:
        load_world_obstacles(f)
    assert str(err.value) == f"{f}: {message}"


def test_the_obstacle_layer_marks_what_the_map_does_not_explain():
    cells = np.zeros((40, 40), dtype=np.int8)
    cells[:, 0] = OCCUPIED  # a wall along x = 0 .. 0.1
    layer = ObstacleLayer(OccupancyMap(cells, 0.1, (0.0, 0.0, 0.0)))
    assert layer.mark([[0.11, 2.0], [0.14, 1.0]]) == 0  # the mapped wall, seen with noise
    assert layer.mark([[2.05, 2.05], [2.06, 2.04]]) == 1  # a new obstacle: one cell
    assert layer.mark([[2.05, 2.05]]) == 0 and layer.marked == 1
    assert layer.costmap.clearance(np.array([2.05]), np.array([2.55]))[0] == pytest.approx(0.5)


def test_dense_points_do_not_hide_the_corner_ahead():
    """A scan puts a point every few cm along a wall. A corner ahead that is nearer to the
    capsule than the wall, but farther from its centre, must be among the points the CBF
    gets (a pre-selection by centre distance kept only wall points), and the points are
    spread out, not copies of one stretch of wall."""
    wall = np.column_stack([np.linspace(-2, 4, 300), np.full(300, 1.2)])  # 2 cm apart, 1.0 m clear
    corner = np.array([[1.0, -0.75]])  # 1.25 m from the centre, 0.79 m clear of the capsule
    pts = ObstacleSet(points=np.vstack([wall, corner])).nearest_points((0.0, 0.0), 0.0, 0.35, 0.2, 6)
    assert np.min(np.hypot(*(pts - corner[0]).T)) < 0.01
    gaps = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    assert np.min(gaps[~np.eye(len(pts), dtype=bool)]) >= 0.15


def test_world_obstacles_need_a_robot_that_sees(tmp_path, pgm_map, room, cli):
    world = tmp_path / "world.yaml"
    world.write_text("boxes:\n  - {x: 4.0, y: 2.0, size_x: 0.6, size_y: 0.8, height: 0.9}\n")
    out = tmp_path / "out"
    res = cli("navigate", "--map", pgm_map(room(40, 80)), "--start", "2.0,2.0,0", "--goal", "7.0,2.0,0",
                   "--world-obstacles", str(world), "--simulation", "kinematic", "--out", str(out))
    assert res.returncode == 2 and not out.exists()
    assert res.stderr == ("cartpush navigate: error: --world-obstacles needs a robot that sees them: "
                          "use --simulation mujoco\n")


def test_a_stalled_cart_is_replanned_from_where_it_is(pgm_map, room):
    """The cart stands still while its reference runs on: after the stall window the global
    path is planned again from the cart's pose."""
    from types import SimpleNamespace

    from cartpush.navigation.maps import load_map
    from cartpush.navigation.navigate import global_path
    from cartpush.navigation.hybrid_astar import to_reference
    from cartpush.navigation.replanning import STALL_WINDOW_S, Replanner

    from cartpush.navigation.costmap import Costmap

    occupancy = load_map(pgm_map(room(40, 80)))
    start, goal = (2.0, 2.0, 0.0), (7.0, 2.0, 0.0)
    costmap = Costmap.inflate(occupancy)  # the map's, kept by the caller (the ROS node keeps one per map)
    path = global_path(occupancy, start, goal, costmap=costmap)
    replanner = Replanner(occupancy, goal, path, costmap=costmap)
    replanner.follow(to_reference(list(path)))
    state = SimpleNamespace(cart=np.array(start))
    obs = SimpleNamespace(scan=np.zeros((0, 2)))
    robot = SimpleNamespace(stop=lambda: None)
    new = [replanner(t, state, obs, t, robot) for t in np.arange(0.0, STALL_WINDOW_S + 2.0, 0.1)]
    first = next(i for i, r in enumerate(new) if r is not None)
    assert STALL_WINDOW_S <= first * 0.1 <= STALL_WINDOW_S + 1.0  # the reference is 0.6 m ahead after 2 s
    assert replanner.replans[0]["why"] == "no progress" and len(replanner.paths) == 2
    np.testing.assert_allclose(replanner.paths[1][0][:3], start, atol=1e-9)  # from where the cart stands
    # nothing was marked: the re-plan searched the same costmap, with the first search's heuristic
    assert replanner.layer.costmap is costmap and costmap.search_grid.cached_goals == 1


def test_a_costmap_of_another_map_or_inflation_is_refused(pgm_map, room):
    from cartpush.navigation.costmap import Costmap, Inflation
    from cartpush.navigation.maps import load_map
    from cartpush.navigation.navigate import map_costmap

    occupancy, other = load_map(pgm_map(room(40, 80))), load_map(pgm_map(room(40, 80)))
    message = "^costmap must be the occupancy map's, with the settings' inflation$"
    with pytest.raises(ValueError, match=message):
        map_costmap(occupancy, None, Costmap.inflate(other))
    with pytest.raises(ValueError, match=message):
        map_costmap(occupancy, None, Costmap.inflate(occupancy, 0.0, Inflation(weight=0.5)))
    kept = Costmap.inflate(occupancy)
    assert map_costmap(occupancy, None, kept) is kept


@pytest.mark.slow
def test_a_box_across_the_aisle_ahead_is_seen_and_replanned_around_long_before_the_cart_reaches_it(tmp_path, cli):
    """AWS RoboMaker's small warehouse (not drawn here), `cartpush navigate` on the MuJoCo robot
    with its LiDAR: a box the map does not show (--world-obstacles) lies across the 3.5 m
    aisle the route runs up, 5 m ahead. The re-plan comes as soon as the scan shows the path
    blocked, not when the cart stalls at the box (it did: 0.12 m from it, 19 s in), and the
    cart keeps d_safe from everything, measured on the bodies' capsules against the world's
    boxes (the map's walls and this one)."""
    from pathlib import Path

    from cartpush.navigation.clearance import WorldGeometry
    from cartpush.planning.geometry import GEOMETRY

    box = Box(0.8, -3.0, 0.0, 3.6, 0.5, 0.9)  # wall to wall across the aisle at y = -3
    world = tmp_path / "world.yaml"
    world.write_text("boxes:\n  - {x: 0.8, y: -3.0, yaw: 0.0, size_x: 3.6, size_y: 0.5, height: 0.9}\n")
    out = tmp_path / "out"
    res = cli("navigate", "--map", str(Path(__file__).parent / "data" / "aws_small_warehouse" / "map.yaml"),
              "--start", "0.7,-8.5,1.5708", "--goal", "0.6,2.0,1.5708", "--world-obstacles", str(world),
              "--out", str(out))
    m = json.loads((out / "metrics.json").read_text())
    assert res.returncode == 0, (res.stderr, m)
    assert m["ok"] and m["reached"] and m["collisions"] == 0 and m["failure"] is None, m
    first = m["replanned_at"][0]
    assert first["why"] == "path blocked by an obstacle the map does not show"
    trace = np.load(out / m["trace"])
    k = int(np.searchsorted(trace["t"], first["t"]))
    cart_caps, base_caps = GEOMETRY.capsules
    to_box = WorldGeometry([box])
    gap = min(to_box.clearance(trace["cart"][k:k + 1], cart_caps, upto=20.0)[0],
              to_box.clearance(trace["base"][k:k + 1], base_caps, upto=20.0)[0])
    assert gap > 1.0, first  # re-planned before the cart came within 1 m of the box
    assert m["min_clearance_m"] >= GEOMETRY.d_safe - 0.01, m["min_clearance_m"]
