"""Other carts on the whole stack, through the command line: the wheelchair and the hospital
cart turn round in the shipped narrow U-turn on MuJoCo and cross navigation2's depot (a public
map) in the kinematic simulator; the wheelchair with a person in it on the control experiment;
the profile study's report."""

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from cartpush.experiments.profile_bench import gob_against_baselines
from cartpush.navigation.scenarios import SCENARIOS
from cartpush.profile import activate, active, load_profile

DEPOT = Path(__file__).parent / "data" / "nav2_maps" / "depot.yaml"


def cartpush(*args):
    return subprocess.run([sys.executable, "-m", "cartpush", *args], capture_output=True, text=True,
                          cwd=tempfile.gettempdir())


def _pose(p) -> str:
    return ",".join(f"{v:.6f}" for v in p)


# The global search's and maneuver's budget where they share the machine with other tests: the
# hospital cart's maneuver takes 5 s of the default 10 s on an idle machine, and a search cut
# short by the wall clock would make the test depend on the load.
PLAN_TIMEOUT_S = 60.0


def _navigate(tmp_path, profile: str, simulation: str, map_path, start, goal) -> dict:
    out = tmp_path / f"{profile}-{simulation}"
    r = cartpush("navigate", "--profile", profile, "--simulation", simulation, "--map", str(map_path),
                 "--start", _pose(start), "--goal", _pose(goal), "--plan-timeout", str(PLAN_TIMEOUT_S),
                 "--out", str(out))
    assert r.returncode in (0, 1), r.stderr[-2000:]  # 1: the run ended without reaching the goal
    m = json.loads((out / "metrics.json").read_text())
    assert r.returncode == (0 if m["ok"] else 1)
    return m


def _narrow_u_turn(tmp_path, profile: str) -> dict:
    scenario = SCENARIOS["narrow_u_turn"]
    p = load_profile(profile)
    m = _navigate(tmp_path, profile, "mujoco", scenario.map_path, p.axle_pose(scenario.start),
                  p.axle_pose(scenario.goal))
    assert m["profile"] == profile and m["simulation"] == "mujoco" and m["collisions"] == 0, m
    return m


@pytest.mark.slow
def test_the_wheelchair_turns_round_in_the_narrow_u_turn_on_mujoco(tmp_path):
    m = _narrow_u_turn(tmp_path, "wheelchair")
    assert m["reached"] and m["failure"] is None, m
    assert m["min_clearance_m"] > 0.0 and m["cart_slip_max_mps"] < 0.05


@pytest.mark.slow
def test_the_hospital_cart_turns_round_or_says_why_and_how_narrow_it_can(tmp_path):
    """Pushed from its caster end, 1.2 m long, the hospital cart reaches the narrow U-turn's
    goal without collision, or its run names why it stopped (no collision either way) and it
    does turn round in a dead end as wide without the pillar and the cabinet."""
    m = _narrow_u_turn(tmp_path, "hospital-cart")
    if m["reached"]:
        assert m["failure"] is None and m["min_clearance_m"] > 0.0, m
        return
    assert m["failure"], m
    from cartpush.experiments.corridor_sweep import corridor_sweep

    before = activate(load_profile("hospital-cart"))
    try:
        # 4.8 m: the shipped dead end's width, without its pillar and cabinet
        sweep = corridor_sweep((4.8,), "mujoco", ["lf-mpc+gob"], plan_timeout_s=PLAN_TIMEOUT_S)
    finally:
        activate(before)
    assert sweep["narrowest"]["lf-mpc+gob"] is not None, sweep["rows"]


# Routes across navigation2's depot, in the paper cart's frame: from the west hall to a goal
# facing back between the pillars, and round the middle pillar to the south-east bay. The
# hospital cart is not asked to make the reversal: its search ends mid-turn 0.25 rad off the
# goal's heading and the tracker's lag leaves it 0.353 rad off, past navigation's 0.35
# (docs/profiles.md).
DEPOT_ROUTES = {"reversal": ((3.5, 7.5, 0.0), (10.0, 9.0, math.pi)),
                "round the pillar": ((3.5, 7.5, 0.0), (12.0, 2.5, -math.pi / 2))}


@pytest.mark.parametrize(("profile", "route"), [("wheelchair", "reversal"), ("hospital-cart", "round the pillar")])
@pytest.mark.slow
def test_the_cart_crosses_the_nav2_depot_kinematically(tmp_path, profile, route):
    """navigation2's depot (tests/data/nav2_maps/SOURCE.md), the footprints placed where the
    paper cart's are."""
    p = load_profile(profile)
    start, goal = (p.axle_pose(pose) for pose in DEPOT_ROUTES[route])
    m = _navigate(tmp_path, profile, "kinematic", DEPOT, start, goal)
    assert m["reached"] and m["collisions"] == 0 and m["failure"] is None, m


@pytest.mark.slow
def test_the_wheelchair_with_a_person_in_it_on_the_control_experiment(tmp_path):
    out = tmp_path / "chair"
    r = cartpush("control", "--profile", "wheelchair", "--payload", "70", "--controller", "gob", "--task", "step",
                 "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    m = json.loads((out / "metrics.json").read_text())
    assert (m["profile"], m["payload_kg"], m["controller"]) == ("wheelchair", 70.0, "gob")
    assert m["ok"] and not m["diverged"] and m["rmse_rad"] < 0.1, m


def test_gob_is_set_beside_the_best_baseline_that_finished():
    rows = [{"task": "step", "payload_kg": 70.0, "controller": c, "rmse_rad": e, "why": why}
            for c, e, why in (("gob", 0.04, None), ("pd", 0.07, None), ("mrac", 0.057, None),
                              ("dpd", 0.01, "arms out of reach at t = 2.00 s"))]
    (row,) = gob_against_baselines(rows)
    assert (row["best_baseline"], row["best_baseline_rmse_rad"]) == ("mrac", 0.057)
    assert row["ratio"] == pytest.approx(0.04 / 0.057) and row["gob_finished"]


@pytest.mark.slow
def test_the_profile_study_reports_each_cart_and_restores_the_active_profile(tmp_path):
    from cartpush.experiments.bench import run_profile_bench

    before = active()
    m = run_profile_bench(tmp_path, [load_profile("wheelchair")], widths=(4.8,), simulation="kinematic",
                          seeds=(0,), controllers=["gob"], payloads=(70.0,), scenarios=["narrow_u_turn"])
    assert active() is before
    chair = m["profiles"]["wheelchair"]
    assert chair["narrowest_m"] == 4.8 and chair["corridor_sweep"][0]["ok"]
    assert [(r["task"], r["payload_kg"]) for r in chair["control"]] == [("transport", 70.0), ("step", 70.0)]
    assert chair["navigation"][0]["scenario"] == "narrow_u_turn" and chair["navigation"][0]["reached"] == 1
    assert (tmp_path / "profiles_narrowest.png").stat().st_size > 5000
    report = (tmp_path / "report.md").read_text()
    assert "| wheelchair | " + load_profile("wheelchair").digest + " | 4.8 m |" in report
    assert m["profile"] == "wheelchair"


@pytest.mark.slow
def test_a_profile_of_ones_own_drives(tmp_path):
    """A cart nobody shipped, from a file: a 0.9 x 0.6 m cart with its axle 0.3 m ahead of the handle."""
    path = tmp_path / "trolley.toml"
    path.write_text('name = "trolley"\n[cart]\nlength = 0.9\nwidth = 0.6\ngrasp_width = 0.4\naxle_offset = 0.3\n'
                    'mass = 25.0\nhandle_height = 0.85\n')
    scenario = SCENARIOS["narrow_u_turn"]
    before = activate(load_profile(path))
    try:
        start, goal = scenario.route()
    finally:
        activate(before)
    m = _navigate(tmp_path, str(path), "kinematic", scenario.map_path, start, goal)
    assert m["profile"] == "trolley" and m["reached"] and m["collisions"] == 0, m
