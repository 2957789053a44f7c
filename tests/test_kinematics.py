"""Local-coordinate kinematics: psi <-> q, Pinocchio vs closed form, Jacobians vs finite differences."""

import math

import numpy as np
import pytest

import cartpush
from cartpush.robot import CENTRED_PSI, L1


def random_psi(rng, n):
    lo = np.array([-0.6, -0.8, 0.32, 0.3])
    hi = np.array([0.6, 0.8, 0.55, 0.45])
    return rng.uniform(lo, hi, size=(n, 4))


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_round_trip_psi_q_psi(arm, rng):
    reached = 0
    for psi in random_psi(rng, 1000):
        try:
            q = arm.psi_to_q(psi)
        except (cartpush.UnreachableError, cartpush.JointLimitError):
            continue
        reached += 1
        assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
        back = arm.q_to_psi(q)
        np.testing.assert_allclose(wrap(back - psi), 0.0, atol=1e-9)
    assert reached > 500


def test_grippers_match_the_papers_virtual_arm(arm):
    # The paper's t_{l,r} with its (sin, cos) axes swapped into REP-103's (cos, sin).
    th1, th2, r, l = 0.3, -0.5, 0.47, 0.38
    td = th1 + th2
    left = cartpush.gripper_pose_from_psi([th1, th2, r, l], "left")
    right = cartpush.gripper_pose_from_psi([th1, th2, r, l], "right")
    np.testing.assert_allclose(left, [r * math.cos(th1) - 0.5 * l * math.sin(td), r * math.sin(th1) + 0.5 * l * math.cos(td), td])
    np.testing.assert_allclose(right, [r * math.cos(th1) + 0.5 * l * math.sin(td), r * math.sin(th1) - 0.5 * l * math.cos(td), td])
    cart = cartpush.cart_pose_from_psi([th1, th2, r, l], L1)
    mid = 0.5 * (left[:2] + right[:2])
    np.testing.assert_allclose(cart[:2], mid + L1 * np.array([math.cos(td), math.sin(td)]))
    np.testing.assert_allclose(cartpush.psi_from_grippers(left, right), [th1, th2, r, l])


def test_pinocchio_forward_kinematics_equals_closed_form(arm, rng):
    for q in rng.uniform(arm.lower, arm.upper, size=(300, 6)):
        for pin_pose, cf_pose in zip(arm.gripper_poses(q), arm.gripper_poses_closed_form(q)):
            np.testing.assert_allclose(pin_pose[:2], cf_pose[:2], atol=1e-12)
            assert abs(wrap(pin_pose[2] - cf_pose[2])) < 1e-12


def test_gripper_jacobians_against_central_differences(arm, rng):
    h = 1e-6
    for q in rng.uniform(arm.lower, arm.upper, size=(50, 6)):
        jl, jr = arm.gripper_jacobians(q)
        for k in range(6):
            dq = np.zeros(6)
            dq[k] = h
            (lp, rp), (lm, rm) = arm.gripper_poses(q + dq), arm.gripper_poses(q - dq)
            d = (lp - lm) if k < 3 else (rp - rm)
            d[2] = wrap(d[2])
            np.testing.assert_allclose((jl if k < 3 else jr)[:, k % 3], d / (2 * h), atol=1e-7)
        cl, cr = arm.gripper_jacobians_closed_form(q)
        np.testing.assert_allclose(jl, cl, atol=1e-12)
        np.testing.assert_allclose(jr, cr, atol=1e-12)


@pytest.mark.parametrize("side", ["left", "right"])
def test_virtual_jacobians_against_central_differences(side, rng):
    h = 1e-6
    for psi in random_psi(rng, 100):
        j = cartpush.virtual_jacobian(psi, side)
        for k in range(3):
            d = np.zeros(4)
            d[k] = h
            diff = cartpush.gripper_pose_from_psi(psi + d, side) - cartpush.gripper_pose_from_psi(psi - d, side)
            diff[2] = wrap(diff[2])
            np.testing.assert_allclose(j[:, k], diff / (2 * h), atol=1e-8)
        assert abs(np.linalg.det(j)) > 1e-6


def test_centred_pose_is_mirror_symmetric_with_elbows_out(arm):
    q = arm.psi_to_q(CENTRED_PSI)
    np.testing.assert_allclose(q[:3], -q[3:], atol=1e-12)
    assert q[1] < 0 < q[4]


def test_other_elbow_branch_reaches_the_same_grippers(arm):
    psi = np.array([0.1, 0.2, 0.45, 0.4])
    q_out = arm.psi_to_q(psi)
    q_in = arm.psi_to_q(psi, elbow_left=1, elbow_right=-1)
    assert q_in[1] > 0 > q_in[4]
    np.testing.assert_allclose(arm.q_to_psi(q_in), arm.q_to_psi(q_out), atol=1e-12)


def test_unreachable_psi_is_reported_not_clamped(arm):
    with pytest.raises(cartpush.UnreachableError) as err:
        arm.psi_to_q([0.0, 0.0, 1.5, 0.4])
    assert str(err.value) == "psi_to_q: left wrist at 1.4209 m from the shoulder, reachable range is [0.0000, 0.6000] m"
    assert isinstance(err.value, ValueError)


def test_joint_limit_is_reported(arm):
    with pytest.raises(cartpush.JointLimitError) as err:
        arm.q_to_psi([0.0, 0.0, 0.0, 0.0, 2.7, 0.0])
    assert str(err.value) == "q_to_psi: right_elbow = 2.7000 rad is outside its limits [-2.6000, 2.6000]"


def test_nonpositive_radius_and_bad_elbow(arm):
    with pytest.raises(ValueError, match=r"^psi_to_q: psi\[2\] \(R\) = -0.4000 must be positive$"):
        arm.psi_to_q([0.0, 0.0, -0.4, 0.4])
    with pytest.raises(ValueError, match=r"^psi_to_q: elbow of the left arm must be \+1 or -1, got 0$"):
        arm.psi_to_q(CENTRED_PSI, elbow_left=0)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([0.0] * 5, "q must have shape (6,), got (5,)"),
        (np.zeros((2, 3)), "q must have shape (6,), got (2, 3)"),
        ([0.0, 0.0, float("nan"), 0.0, 0.0, 0.0], "q must be finite, got nan at index 2"),
        ([0.0, 0.0, 0.0, 0.0, 0.0, float("inf")], "q must be finite, got inf at index 5"),
        ("abcdef", "q must be an array of numbers"),
    ],
)
def test_bad_arrays_raise_exact_value_errors(arm, value, message):
    with pytest.raises(ValueError) as err:
        arm.q_to_psi(value)
    assert str(err.value) == message


def test_bad_side_and_psi_messages():
    with pytest.raises(ValueError) as err:
        cartpush.virtual_jacobian(CENTRED_PSI, "up")
    assert str(err.value) == "side must be 'left' or 'right', got 'up'"
    with pytest.raises(ValueError) as err:
        cartpush.virtual_jacobian([0.0, 0.0, 0.4], "left")
    assert str(err.value) == "psi must have shape (4,), got (3,)"


def test_bad_urdf_is_refused(tmp_path):
    with pytest.raises(ValueError) as err:
        cartpush.DualArm(str(tmp_path / "missing.urdf"))
    assert str(err.value) == f"robot URDF not found: {tmp_path / 'missing.urdf'}"
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='base_link'/></robot>")
    with pytest.raises(ValueError) as err:
        cartpush.DualArm(str(broken))
    assert str(err.value) == "robot URDF has no joint named 'left_shoulder'"


def test_urdf_masses_and_inertias_are_physical():
    import pinocchio

    for path in (cartpush.ROBOT_URDF, cartpush.CART_URDF):
        model = pinocchio.buildModelFromUrdf(str(path))
        for inertia in model.inertias[1:]:
            assert inertia.mass > 0
            eig = np.linalg.eigvalsh(inertia.inertia)
            assert np.all(eig > 0)
            # triangle inequality of principal moments
            assert eig[0] + eig[1] >= eig[2] - 1e-12
