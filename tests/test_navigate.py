"""cartpush navigate: end to end on a small map, and every bad input refused with one line."""

import json
from pathlib import Path

import numpy as np
import pytest


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robot.toml"


def nav_map(pgm_map, room, full_wall=False):
    cells = room(40, 70)
    cells[0 if full_wall else 15 : 40, 35] = 0  # a wall from the bottom, leaving a gap above it
    return pgm_map(cells, "nav")


@pytest.mark.slow
def test_navigates_past_a_wall(tmp_path, pgm_map, room, cli):
    out = tmp_path / "out"
    res = cli("navigate", "--map", str(nav_map(pgm_map, room)), "--start", "1.8,2.5,0", "--goal", "5.2,2.8,0", "--out", str(out))
    assert res.returncode == 0, res.stderr
    m = json.loads((out / "metrics.json").read_text())
    for key in ("ok", "reached", "collisions", "min_clearance_m", "duration_s", "path_length_m", "planner_hz_median"):
        assert key in m
    assert m["ok"] and m["reached"] and m["collisions"] == 0 and m["min_clearance_m"] > 0.05
    assert (m["simulation"], m["controller"]) == ("mujoco", "gob")
    # the default solver, the checked real-time iteration: one SQP step a tick (our Riccati QP)
    assert m["solver"] == "rti" and m["solver_failures"] == 0 and m["converged_fallbacks"] <= 2, m
    assert (out / "navigation.png").exists() and (out / "navigation.gif").exists()


def _past_the_wall(tmp_path, pgm_map, room, cli, *options):
    """navigate past nav_map's wall with `options`: its metrics, the run having exited 0."""
    out = tmp_path / "out"
    res = cli("navigate", "--map", str(nav_map(pgm_map, room)), "--start", "1.8,2.5,0", "--goal", "5.2,2.8,0",
              *options, "--out", str(out))
    assert res.returncode == 0, res.stderr
    return json.loads((out / "metrics.json").read_text())


def test_navigate_kinematic_simulation(tmp_path, pgm_map, room, cli):
    m = _past_the_wall(tmp_path, pgm_map, room, cli, "--simulation", "kinematic")
    assert m["ok"] and m["simulation"] == "kinematic" and m["controller"] is None
    assert m["global_plan_ms"] > 0.0  # the search was timed


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--start", "0.3,2.0,0", "--goal", "5.2,2.8,0"], "start pose is in collision"),
        (["--start", "1.8,2.5,0", "--goal", "3.5,1.0,0"], "goal pose is in collision"),
        (["--start", "1.8,2.5", "--goal", "5.2,2.8,0"], "--start must be X,Y,THETA (three finite numbers), got '1.8,2.5'"),
        (["--start", "1.8,2.5,0", "--goal", "5,nan,0"], "--goal must be X,Y,THETA (three finite numbers), got '5,nan,0'"),
        (["--start", "1.8,2.5,0", "--goal", "5.2,2.8,0", "--pedestrians", "-1"],
         "--pedestrians must be between 0 and 50, got -1"),
        (["--start", "1.8,2.5,0", "--goal", "5.2,2.8,0", "--payload", "nan"],
         "--payload must be between 0 and 100 kg, got nan"),
        (["--start", "1.8,2.5,0", "--goal", "5.2,2.8,0", "--simulate"],
         "--simulate needs --robot CONFIG.toml (the robot whose motors are simulated)"),
        (["--start", "1.8,2.5,0", "--goal", "5.2,2.8,0", "--robot", str(EXAMPLE)],
         "--start is not given on a robot: the run starts where the cart is (its pose from the localiser and the "
         "arm joints)"),
        (["--goal", "5.2,2.8,0", "--robot", str(EXAMPLE), "--pedestrians", "3"],
         "--pedestrians is a simulation's: not with --robot on a robot (add --simulate)"),
        (["--goal", "5.2,2.8,0"], "--start X,Y,THETA is required: the cart's pose in the map frame"),
        (["--start", "1.8,2.5,0", "--goal", "5.2,2.8,0", "--robot", str(EXAMPLE), "--simulate", "--controller", "pd"],
         "--controller cannot be combined with --robot: the robot configuration decides"),
        (["--start", "1.8,2.5,0", "--goal", "5.2,2.8,0", "--robot", "none.toml", "--simulate"],
         "robot configuration not found: none.toml"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, args, message, pgm_map, room, cli):
    out = tmp_path / "out"
    res = cli("navigate", "--map", str(nav_map(pgm_map, room)), *args, "--out", str(out))
    assert res.returncode == 2
    assert res.stderr == f"cartpush navigate: error: {message}\n"
    assert not out.exists()


def test_unknown_space_is_lethal_unless_allowed(tmp_path, pgm_map, room, cli):
    cells = room(40, 70)
    cells[15:40, 35] = 0
    unexplored = cells[1:-1, 45:69]
    unexplored[unexplored == 254] = 128  # x from 4.5 m on: unknown in the map (trinary)
    yaml_path = pgm_map(cells, "unexplored")
    args = ["navigate", "--map", str(yaml_path), "--start", "1.8,2.5,0", "--goal", "5.2,2.8,0",
            "--simulation", "kinematic"]
    res = cli(*args, "--out", str(tmp_path / "a"))
    assert (res.returncode, res.stderr) == (2, "cartpush navigate: error: goal pose is in collision\n")
    res = cli(*args, "--allow-unknown", "--out", str(tmp_path / "b"))
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["reached"]


def test_unreachable_goal_and_bad_map(tmp_path, pgm_map, room, cli):
    out = tmp_path / "out"
    res = cli("navigate", "--map", str(nav_map(pgm_map, room, full_wall=True)), "--start", "1.8,2.5,0", "--goal", "5.2,2.8,0",
              "--out", str(out))
    assert res.returncode == 2 and res.stderr.startswith("cartpush navigate: error: goal unreachable: ")
    assert not out.exists()
    res = cli("navigate", "--map", str(tmp_path / "none.yaml"), "--start", "1,1,0", "--goal", "2,2,0", "--out", str(out))
    assert res.returncode == 2
    assert res.stderr == f"cartpush navigate: error: map file not found: {tmp_path / 'none.yaml'}\n"


def test_pedestrians_are_seeded_and_cross_the_path(tmp_path, pgm_map, room, cli):
    from cartpush.navigation.costmap import Costmap
    from cartpush.navigation.maps import load_map
    from cartpush.navigation.pedestrians import Pedestrians

    cost = Costmap.inflate(load_map(nav_map(pgm_map, room)), 0.0)
    path = np.column_stack([np.linspace(1.0, 6.0, 50), np.full(50, 2.8)])
    a, b = Pedestrians(cost, path, 4, seed=3), Pedestrians(cost, path, 4, seed=3)
    np.testing.assert_array_equal(a.advance_to(5.0), b.advance_to(5.0))
    walkers = Pedestrians(cost, path, 4, seed=3)
    side0 = np.sign(walkers.pos[:, 1] - 2.8)
    crossed = np.zeros(4, dtype=bool)
    for t in np.arange(0.1, 12.0, 0.1):
        crossed |= np.sign(walkers.advance_to(t)[:, 1] - 2.8) != side0
    assert crossed.all()  # every walker crosses the path
    assert np.all(cost.clearance(walkers.pos[:, 0], walkers.pos[:, 1]) > 0.0)  # and stays in free space


def test_pedestrians_make_way_for_the_robot(tmp_path, pgm_map, room, cli):
    from cartpush.navigation.costmap import Costmap
    from cartpush.navigation.maps import load_map
    from cartpush.navigation.pedestrians import RADIUS, YIELD_M, Pedestrians
    from cartpush.planning.cbf import capsule_sdf_batch
    from cartpush.planning.geometry import GEOMETRY as G

    cost = Costmap.inflate(load_map(nav_map(pgm_map, room)), 0.0)
    path = np.column_stack([np.linspace(1.0, 3.0, 20), np.full(20, 2.8)])
    walkers = Pedestrians(cost, path, 1, seed=0)
    walkers.pos[0], walkers.vel[0] = [2.0, 1.2], [0.0, 0.8]  # walking straight at a robot body
    body = (2.0, 2.8, 0.0)
    gaps = []
    for t in np.arange(0.1, 6.0, 0.1):
        p = walkers.advance_to(t, robot=[body])
        gaps.append(capsule_sdf_batch(np.array(body[:2]), body[2], p, G.cap_half_length, G.cart_cap_radius)[0] - RADIUS)
    assert YIELD_M - 0.05 < min(gaps) < YIELD_M + 0.05  # it stopped short of the robot
    closest = int(np.argmin(gaps))
    assert gaps[closest + 5] == pytest.approx(gaps[closest], abs=1e-9)  # and waited there
    assert max(gaps[closest:]) > gaps[closest] + 0.5  # then gave way, walking back
    rim = walkers.surface_points()  # seen as a LiDAR sees it: its surface
    np.testing.assert_allclose(np.hypot(*(rim - walkers.pos[0]).T), RADIUS)


@pytest.mark.slow
def test_navigate_with_pedestrians_reports_them(tmp_path, pgm_map, room, cli):
    out = tmp_path / "out"
    res = cli("navigate", "--map", str(nav_map(pgm_map, room)), "--start", "1.8,2.5,0", "--goal", "5.2,2.8,0",
              "--pedestrians", "3", "--seed", "1", "--out", str(out))
    m = json.loads((out / "metrics.json").read_text())
    assert m["pedestrians"] == 3 and m["seed"] == 1
    assert res.returncode == (0 if m["ok"] else 1)
