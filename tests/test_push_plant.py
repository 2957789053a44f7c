"""The MuJoCo plant under the planner: placed where asked, executes the leader-follower
model's motions on the cart's wheels, refuses to drag the cart sideways, and stops with a
reason when an arm is forced out of its workspace."""

import numpy as np
import pytest

from cartpush.planning.geometry import base_from_cart, wrap
from cartpush.planning.models import make_model
from cartpush.robot_interface import LocalPlan
from cartpush.sim.push_plant import MujocoPushPlant

LF = make_model("leader_follower")


def test_placed_at_the_start_pose_in_the_centred_push_pose():
    p = MujocoPushPlant([1.5, -0.7, 0.8])
    np.testing.assert_allclose(p.cart, [1.5, -0.7, 0.8], atol=1e-9)
    np.testing.assert_allclose(p.base, base_from_cart([1.5, -0.7, 0.8], 0.0, 0.0), atol=1e-6)
    assert abs(p.theta1) < 1e-6 and abs(p.theta2) < 1e-6
    # the state as the robot measures it (base pose and arm joints) is where the cart is
    np.testing.assert_allclose(p.model_state(LF), [1.5, -0.7, 0.8, p.theta1, p.theta2], atol=1e-6)


@pytest.mark.parametrize("payload", [0.0, 22.2])
def test_pushes_the_cart_straight_at_the_planned_speed(payload):
    p = MujocoPushPlant([0.0, 0.0, 0.3], payload_kg=payload)
    for _ in range(20):  # speed up, and let the heavy cart catch up with the base
        p.execute(LocalPlan(LF, np.array([0.3, 0.0]), 0.1))
    c0 = p.cart
    for _ in range(10):
        p.execute(LocalPlan(LF, np.array([0.3, 0.0]), 0.1))
    c1 = p.cart
    travelled = np.hypot(*(c1[:2] - c0[:2]))
    assert travelled == pytest.approx(0.3, rel=0.05)
    assert abs(wrap(c1[2] - 0.3)) < 0.02 and p.cart_slip < 0.01
    assert p.failure is None


def test_turns_the_cart_with_the_arms():
    p = MujocoPushPlant([0.0, 0.0, 0.0])
    for _ in range(5):
        p.execute(LocalPlan(LF, np.array([0.3, 0.0]), 0.1))
    th0 = p.cart[2]
    for _ in range(10):
        p.execute(LocalPlan(LF, np.array([0.3, 0.4]), 0.1))  # the LF model turns the cart about its axle: w_c = 0.4
    assert wrap(p.cart[2] - th0) == pytest.approx(0.4, rel=0.3)
    assert p.theta2 > 0.2  # the arms turned the cart relative to the base
    assert p.cart_slip < 0.02


def test_a_rigid_spin_is_not_executed_and_the_cart_is_not_dragged():
    """NMPC's model spins the base with the arms held centred, which would drag the cart
    sideways at d * w0 = 0.9 m/s. Its wheels do not skid: the base stalls (its wheels slip)
    and the arms are bent away from the centred pose."""
    uni = make_model("unicycle")
    p = MujocoPushPlant([0.0, 0.0, 0.0], controller="pd")
    slip = []
    for _ in range(30):
        p.execute(LocalPlan(uni, np.array([0.0, 1.0]), 0.1))  # 3 rad of base rotation asked
        slip.append(p.cart_slip)
    assert max(slip) < 0.05
    assert abs(p.base[2]) < 1.0
    assert abs(p.theta1) > 0.5


def test_an_arm_out_of_its_workspace_stops_the_run_with_the_reason():
    p = MujocoPushPlant([0.0, 0.0, 0.0])
    p.execute(LocalPlan(LF, np.array([0.1, 0.0]), 0.05))
    p.sim.data.qpos[p.sim.arm_qpos[0]] = 2.7  # the left shoulder past its 2.6 rad limit
    p.execute(LocalPlan(LF, np.array([0.1, 0.0]), 0.05))
    assert p.failure.startswith("arm forced out of its workspace at t = 0.05 s: q_to_psi: left_shoulder = 2.7")
    t = p.t
    p.execute(LocalPlan(LF, np.array([0.1, 0.0]), 0.1))
    assert p.t == t  # a stopped plant does not run on


def test_a_blow_up_of_the_physics_ends_the_plan_within_a_command_period():
    """MuJoCo's blow-up warnings (here: a huge velocity, after which MuJoCo resets the state)
    are checked at the command rate, not every step: the plan stops within COMMAND_EVERY
    physics steps, with the time in the failure."""
    from cartpush.sim.push_plant import COMMAND_EVERY

    p = MujocoPushPlant([0.0, 0.0, 0.0])
    p.execute(LocalPlan(LF, np.array([0.2, 0.0]), 0.1))
    assert p.failure is None
    t0 = p.t
    p.sim.data.qvel[:] = 1e200  # the next step's accelerations are not finite
    p.execute(LocalPlan(LF, np.array([0.2, 0.0]), 0.1))
    assert p.failure is not None and p.failure.startswith("simulation diverged at t = "), p.failure
    assert t0 < p.t <= t0 + COMMAND_EVERY * p.drive.dt + 1e-12
