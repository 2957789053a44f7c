"""The MuJoCo model built from the URDFs: same kinematics as Pinocchio, stable at rest,
the payload where it should be, and a nonholonomic cart."""

import mujoco
import numpy as np
import pytest

import cartpush
from cartpush.sim.mujoco_model import CartPushSim, Scenario


@pytest.fixture(scope="module")
def sim():
    return CartPushSim()


def test_mujoco_grippers_equal_pinocchio(sim, arm, rng):
    for q in rng.uniform(arm.lower, arm.upper, size=(50, 6)):
        sim.data.qpos[sim.arm_qpos] = q
        mujoco.mj_kinematics(sim.model, sim.data)
        for mj, pin in zip(sim.gripper_poses_in_arm_base(), arm.gripper_poses(q)):
            np.testing.assert_allclose(mj[:2], pin[:2], atol=1e-9)
            assert abs(cartpush.wrap_angle(mj[2] - pin[2])) < 1e-9
    sim.reset()


def _cart_axle_lateral_speed(sim) -> float:
    b = sim.model.body("cart_cart_link").id
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(sim.model, sim.data, mujoco.mjtObj.mjOBJ_BODY, b, vel, 1)  # local frame
    return abs(vel[4])  # linear y in the cart frame


@pytest.mark.parametrize("payload", [0.0, 22.2])
def test_stable_at_rest_for_ten_seconds(payload):
    s = CartPushSim(Scenario(payload_kg=payload))
    base0 = s.data.qpos[:3].copy()
    cart0 = s.data.body("cart_cart_link").xpos.copy()
    for _ in range(int(10.0 / s.model.opt.timestep)):
        mujoco.mj_step(s.model, s.data)
    assert np.all(np.isfinite(s.data.qpos)) and np.all(np.isfinite(s.data.qvel))
    assert np.linalg.norm(s.data.qpos[:3] - base0) < 5e-3
    assert np.linalg.norm(s.data.body("cart_cart_link").xpos - cart0) < 5e-3
    weld = s.data.efc_pos[s.data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
    assert np.abs(weld).max() < 2e-3  # the grippers stay on the handle


def test_payload_adds_mass_and_inertia():
    empty, loaded = CartPushSim(), CartPushSim(Scenario(payload_kg=22.2))
    cart = "cart_cart_link"
    dm = loaded.model.body_subtreemass[loaded.model.body(cart).id] - empty.model.body_subtreemass[empty.model.body(cart).id]
    assert dm == pytest.approx(22.2)
    body = loaded.model.body("payload")
    np.testing.assert_allclose(loaded.model.body_pos[body.id], Scenario().payload_offset)
    assert loaded.model.body_mass[body.id] == pytest.approx(22.2)


def test_cart_does_not_slide_sideways_under_a_moderate_push():
    s = CartPushSim()
    cart = s.model.body("cart_cart_link").id
    worst = 0.0
    for k in range(int(1.0 / s.model.opt.timestep)):
        s.data.xfrc_applied[cart, 1] = 40.0  # 40 N sideways at the cart's centre
        mujoco.mj_step(s.model, s.data)
        worst = max(worst, _cart_axle_lateral_speed(s))
    assert worst < 0.01  # its fixed wheels hold: below 1 cm/s sideways at the axle


def _cart_yaw_inertia(sim) -> float:
    """Composite inertia of the cart's subtree about the vertical axis through its axle centre."""
    m, d = sim.model, sim.data
    root = m.body("cart_cart_link").id
    centre = d.xpos[root]
    total = 0.0
    for b in range(m.nbody):
        k = b
        while k not in (0, root):
            k = m.body_parentid[k]
        if k != root:
            continue
        rot = d.ximat[b].reshape(3, 3)
        izz = (rot @ np.diag(m.body_inertia[b]) @ rot.T)[2, 2]
        r = d.xipos[b][:2] - centre[:2]
        total += izz + m.body_mass[b] * float(r @ r)
    return total


def test_payload_changes_the_cart_yaw_inertia_as_expected():
    empty, loaded = CartPushSim(), CartPushSim(Scenario(payload_kg=22.2))
    dx, dy, _ = Scenario().payload_offset
    box_izz = 22.2 * (0.3**2 + 0.3**2) / 12  # the 0.3 x 0.3 m payload box
    expected = box_izz + 22.2 * (dx**2 + dy**2)
    assert _cart_yaw_inertia(loaded) - _cart_yaw_inertia(empty) == pytest.approx(expected, rel=1e-6)
