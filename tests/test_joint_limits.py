"""The arms' joint limits in the local planners' problem: the rows on psi against the C++
inverse kinematics (an independent implementation: Eigen, angles wrapped), a box that already
implies them left without rows, a profile with tighter wrists whose plans stay inside its limits
(and do not without the rows), and the RTI's QP holding the arms' box: no planned stage of any
solver asks a joint past its limit in the crowded hall, on five walker seeds."""

import math
from pathlib import Path

import numpy as np
import pytest

from cartpush._core import DualArm
from cartpush.planning.joint_limits import MARGIN_RAD, _arm_rows, joint_rows
from cartpush.profile import active, load_profile


def _wide(profile) -> DualArm:
    """The profile's arms with the whole circle for every joint: the IK's angles, unchecked."""
    return DualArm(str(profile.urdf), [-math.pi] * 6, [math.pi] * 6)


@pytest.mark.parametrize("name", ["paper", "hospital-cart"])
def test_the_rows_are_the_inverse_kinematics_of_each_arm(name):
    profile = load_profile(name)
    arms, wide, psi = profile.load_arms(), _wide(profile), profile.centred_psi
    rng = np.random.default_rng(3)
    checked = 0
    for th1, th2 in rng.uniform(-0.9, 0.9, (200, 2)):
        try:
            q = np.asarray(wide.psi_to_q((th1, th2, psi[2], psi[3])))
        except ValueError:  # out of reach
            continue
        for i, side in enumerate(("left", "right")):
            lo, hi = [-2.0, -1.0, -2.5], [1.0, 2.0, 0.5]  # arcs whose middle is not 0
            rows, *_ = _arm_rows(th1, th2, psi[2], psi[3], side, arms.arm_geometry(side), lo, hi, 0.0)
            shoulder, wrist, elbow = (float(r) for r in rows)
            assert shoulder == pytest.approx(math.cos(q[3 * i] - (lo[0] + hi[0]) / 2), abs=1e-9)
            assert wrist == pytest.approx(math.cos(q[3 * i + 2] - (lo[2] + hi[2]) / 2), abs=1e-9)
            assert elbow == pytest.approx(math.cos(q[3 * i + 1]), abs=1e-9)
        checked += 1
    assert checked > 100


def test_a_box_that_implies_every_limit_needs_no_row():
    """The paper robot's box (|theta1| <= 0.6, |theta2| <= 0.8, |theta1 + theta2| <= 0.9)
    keeps every joint inside its limits, with the margin: no row; checked here on a grid four
    times finer than the one that decides it, through the C++ IK."""
    profile = load_profile("paper")
    lim = profile.limits
    rows = joint_rows(profile.load_arms(), profile.centred_psi, lim.theta1_max, lim.theta2_max, lim.heading_max)
    assert rows.size == 0
    arms, wide, psi = profile.load_arms(), _wide(profile), profile.centred_psi
    for th1 in np.linspace(-lim.theta1_max, lim.theta1_max, 241):
        for th2 in np.linspace(-lim.theta2_max, lim.theta2_max, 241):
            if abs(th1 + th2) <= lim.heading_max:
                q = np.asarray(wide.psi_to_q((th1, th2, psi[2], psi[3])))
                assert np.all(q >= arms.lower + MARGIN_RAD) and np.all(q <= arms.upper - MARGIN_RAD)


TIGHT = 1.4  # rad: wrists that the paper robot's box would take past their limits


@pytest.fixture
def tight_wrists(tmp_path, profile_active):
    paper = Path(load_profile("paper").source).read_text()
    path = tmp_path / "tight.toml"
    path.write_text(paper.replace('name = "paper"', 'name = "tight-wrists"')
                    + f"joint_limits = {{ left_wrist = [-{TIGHT}, {TIGHT}], right_wrist = [-{TIGHT}, {TIGHT}] }}\n")
    return profile_active(path)


def _joint_watcher():
    """(worst, observer): a planning-tick observer that keeps in `worst` the largest |joint
    angle| of every planned stage (the IK of each, the active profile's arms)."""
    wide, psi, worst = _wide(active()), active().centred_psi, np.zeros(6)

    def observe(t, state, obs, result, robot):
        for x in result.x_plan if result.x_plan is not None else ():
            q = np.abs(np.asarray(wide.psi_to_q((x[3], x[4], psi[2], psi[3]))))
            np.maximum(worst, q, out=worst)

    return worst, observe


def _planned_joints(planner, reference):
    """The largest |joint angle| of every planned stage, and the run."""
    from cartpush.planning.tracking import run_tracking

    worst, observe = _joint_watcher()
    run = run_tracking(reference, planner, observer=observe)
    return worst, run


@pytest.mark.slow
def test_tighter_wrists_are_rows_of_the_plan_and_its_stages_stay_inside_them(tight_wrists, monkeypatch):
    from cartpush.planning import models, mpc
    from cartpush.planning.references import sharp_sine

    planner = mpc.MpcPlanner("lf-mpc")
    assert planner.model.arm_row_names == ("heading", "left_wrist", "right_wrist")
    worst, run = _planned_joints(planner, sharp_sine())
    assert run.failure is None
    # inside the limit, and its margin held to the default solver's tolerance: the RTI accepts a
    # step with any row within VIOLATION_TOL, here a cosine: cos(q - mid) >= cos(half) - tol
    from cartpush.planning.rti import VIOLATION_TOL

    half = TIGHT - MARGIN_RAD
    assert worst[[2, 5]].max() <= math.acos(math.cos(half) - VIOLATION_TOL) < TIGHT
    # without the rows the same planner asks the wrists for more, and the run is stopped
    make = models.make_model
    monkeypatch.setattr(mpc, "make_model", lambda name: make(name, joints=None))
    bare = mpc.MpcPlanner("lf-mpc")
    assert bare.model.arm_row_names == ("heading",)
    worst, run = _planned_joints(bare, sharp_sine())
    assert worst[[2, 5]].max() > TIGHT
    assert "wrist" in run.failure and "outside its limits" in run.failure


def test_the_rti_qp_bounds_are_numbers_where_an_entry_is_bounded():
    """Regression: the bounded entries were picked with a 0/1 matrix, and 0 x inf (the pose's
    unbounded entries) made every bound of the stage NaN, which binds nothing: the RTI's plans
    left the arms' box (theta2 = 1.38 against 0.8 in the crowded hall)."""
    from cartpush.planning.mpc import MpcPlanner

    planner = MpcPlanner("lf-mpc", "rti")
    rti = planner.warm_solver
    x = np.array([1.0, 2.0, 0.3, 0.1, 0.2])
    ref = np.tile([1.5, 2.0, 0.3], (planner.config.horizon + 1, 1))
    p = planner.ocp.parameters(x, ref, None, None)
    lbw, ubw, lbg, ubg = planner.ocp.bounds_from(x, 0.05)
    q = rti.linearize(w=planner._initial_guess(x), p=p, lbw=lbw, ubw=ubw, lbg=lbg, ubg=ubg)
    for key in ("lg", "ug", "lgN", "ugN"):
        assert not np.isnan(np.asarray(q[key])).any(), key


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["fatrop", "rti"])
def test_no_planned_stage_asks_a_joint_past_its_limit_in_the_crowded_hall(solver):
    """Kinematic, five walker seeds: every planned stage's joints (the IK of its psi) inside
    the limits, and the goal reached."""
    from cartpush.navigation.maps import load_map
    from cartpush.navigation.navigate import NavigationSettings, run_navigation
    from cartpush.navigation.scenarios import SCENARIOS

    hall = SCENARIOS["crowded_hall"]
    occupancy, (start, goal) = load_map(hall.map_path), hall.route()
    arms = active().load_arms()
    for seed in range(5):
        worst, observe = _joint_watcher()
        m, *_ = run_navigation(occupancy, start, goal, NavigationSettings("lf-mpc", solver, hall.pedestrians, seed),
                               observer=observe)
        assert np.all(worst <= arms.upper), (seed, worst)
        assert m["reached"] and m["collisions"] == 0 and m["failure"] is None, (seed, m)
