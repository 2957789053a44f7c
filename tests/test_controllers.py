"""The arm controllers through the Python API, on the nominal plant."""

import math

import numpy as np
import pytest

import cartpush

DT = 1.0 / 3000.0
INERTIA = [10.0, 5.0, 20.0]
DAMPING = [2.0, 1.0, 5.0]


def closed_loop(ctrl, arm, z0, z_ref, seconds, disturbance=(0.0, 0.0, 0.0)):
    plant = cartpush.LocalPlant(arm, INERTIA, DAMPING, 0.4)
    plant.reset(z0)
    ctrl.reset(plant.q, plant.dq)
    log = []
    for _ in range(int(seconds / DT)):
        tau = ctrl.step(plant.q, plant.dq, z_ref, 0.4, DT)
        assert plant.step(tau, disturbance, DT)
        log.append(plant.z.copy())
    return plant, np.array(log)


@pytest.mark.parametrize("name", cartpush.CONTROLLER_NAMES)
def test_every_controller_regulates_the_nominal_plant(arm, name):
    ctrl = cartpush.make_controller(name, arm)
    plant, _ = closed_loop(ctrl, arm, [0.2, -0.15, 0.5], [0.0, 0.0, 0.45], 10.0)  # DPD lags by design
    assert np.linalg.norm(plant.z - [0.0, 0.0, 0.45]) < 5e-3
    assert ctrl.nonfinite_count == 0


def test_gob_estimates_a_constant_disturbance(arm):
    # With b matched to the nominal plant (b = 1 / INERTIA), xi_hat converges to the injected
    # acceleration (the defaults are tuned for the MuJoCo robot, not this plant).
    d = np.array([1.2, -0.8, 0.5])
    ctrl = cartpush.make_controller("gob", arm, b_theta1=1 / INERTIA[0], b_theta2=1 / INERTIA[1], b_radius=1 / INERTIA[2])
    plant, log = closed_loop(ctrl, arm, [0.0, 0.0, 0.45], [0.0, 0.0, 0.45], 10.0, d)
    np.testing.assert_allclose(ctrl.disturbance_estimate, d, rtol=0.05)
    assert np.abs(log[-3000:] - [0.0, 0.0, 0.45]).max() < 1e-3


def test_xi_hat_is_clipped_to_the_paper_bounds(arm):
    # A 1 rad/s^2 push on theta1 against xi in [-0.5, 0.5]: the estimate saturates at 0.5.
    ctrl = cartpush.make_controller("gob", arm, xi_min=-0.5, xi_max=0.5)
    plant = cartpush.LocalPlant(arm, INERTIA, DAMPING, 0.4)
    plant.reset([0.0, 0.0, 0.45])
    ctrl.reset(plant.q, plant.dq)
    peak = 0.0
    for _ in range(int(4.0 / DT)):
        assert plant.step(ctrl.step(plant.q, plant.dq, [0.0, 0.0, 0.45], 0.4, DT), (1.0, 0.0, 0.0), DT)
        peak = max(peak, ctrl.disturbance_estimate[0])
    assert peak == 0.5


def test_pd_keeps_an_offset_under_disturbance_that_gob_removes(arm):
    d = (0.8, 0.0, 0.0)
    pd, _ = closed_loop(cartpush.make_controller("pd", arm), arm, [0.0, 0.0, 0.45], [0.0, 0.0, 0.45], 8.0, d)
    gob, _ = closed_loop(cartpush.make_controller("gob", arm), arm, [0.0, 0.0, 0.45], [0.0, 0.0, 0.45], 8.0, d)
    assert abs(pd.z[0]) > 20 * abs(gob.z[0])


def test_eta_one_drives_only_the_left_arm(arm):
    ctrl = cartpush.make_controller("gob", arm, eta=1.0, kp_joint=0.0, kd_joint=0.0)
    plant = cartpush.LocalPlant(arm, INERTIA, DAMPING, 0.4)
    plant.reset([0.1, 0.0, 0.45])
    ctrl.reset(plant.q, plant.dq)
    tau = ctrl.step(plant.q, plant.dq, [0.0, 0.0, 0.45], 0.4, DT)
    assert np.all(tau[3:] == 0.0) and np.any(tau[:3] != 0.0)


def test_parameters_are_exposed_and_validated(arm):
    ctrl = cartpush.make_controller("gob", arm)
    p = ctrl.parameters
    assert (p["l1"], p["l2"], p["l3"]) == (12.0, 48.0, 60.0)
    assert (p["sigma1"], p["delta1"], p["sigma3"], p["delta3"]) == (0.2, 0.5, 0.5, 0.7)
    assert (p["xi_min"], p["xi_max"]) == (-3.0, 3.0)
    pd = cartpush.make_controller("pd", arm).parameters
    assert pd["kp"] == 15.0 and pd["kd"] == pytest.approx(math.sqrt(30.0))
    with pytest.raises(ValueError) as err:
        cartpush.make_controller("gob", arm, l3=-1.0)
    assert str(err.value) == "gob parameter l3 must be positive"
    with pytest.raises(ValueError) as err:
        cartpush.make_controller("mrac", arm, speed=1.0)
    assert str(err.value) == "unknown parameter 'speed' for controller 'mrac'"
    with pytest.raises(ValueError) as err:
        cartpush.make_controller("lqr", arm)
    assert str(err.value) == "unknown controller 'lqr' (choose from gob, leso, pd, pd+l, dpd, mrac)"


def test_step_rejects_bad_input_with_exact_messages(arm):
    ctrl = cartpush.make_controller("gob", arm)
    q = arm.psi_to_q([0.0, 0.0, 0.45, 0.4])
    dq = np.zeros(6)
    ctrl.reset(q, dq)
    bad_q = q.copy()
    bad_q[3] = np.nan
    cases = [
        (lambda: ctrl.step(bad_q, dq, [0, 0, 0.45], 0.4, DT), "q must be finite, got nan at index 3"),
        (lambda: ctrl.step(q, dq[:5], [0, 0, 0.45], 0.4, DT), "dq must have shape (6,), got (5,)"),
        (lambda: ctrl.step(q, dq, [0, 0], 0.4, DT), "z_ref must have shape (3,), got (2,)"),
        (lambda: ctrl.step(q, dq, [0, 0, 0.45], float("inf"), DT), "grasp_width must be finite, got inf"),
        (lambda: ctrl.step(q, dq, [0, 0, 0.45], 0.4, 0.0), "dt must be positive"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError) as err:
            call()
        assert str(err.value) == message
    assert ctrl.nonfinite_count == 0  # rejected at the boundary, never reached the loop


def test_q_outside_limits_holds_the_last_command(arm):
    ctrl = cartpush.make_controller("pd", arm)
    q = arm.psi_to_q([0.1, 0.0, 0.45, 0.4])
    ctrl.reset(q, np.zeros(6))
    tau = ctrl.step(q, np.zeros(6), [0.0, 0.0, 0.45], 0.4, DT)
    outside = q.copy()
    outside[0] = 3.0
    np.testing.assert_array_equal(ctrl.step(outside, np.zeros(6), [0.0, 0.0, 0.45], 0.4, DT), tau)
    assert ctrl.invalid_state_count == 1


def _held_loop(arm, observe_held, seconds=6.0, hold=25, d=(0.0, -0.8, 0.0)):
    """GOB on the nominal plant with its commands held for `hold` periods (a CAN bus slower
    than the controller), told either the held torque or its own new command."""
    ctrl = cartpush.make_controller("gob", arm, b_theta1=1 / INERTIA[0], b_theta2=1 / INERTIA[1],
                                    b_radius=1 / INERTIA[2])
    plant = cartpush.LocalPlant(arm, INERTIA, DAMPING, 0.4)
    plant.reset([0.0, 0.0, 0.45])
    ctrl.reset(plant.q, plant.dq)
    sent = np.zeros(6)
    z_ref = lambda k: [0.0, 0.15 * math.sin(2 * math.pi * k * DT), 0.45]  # noqa: E731
    err = []
    for k in range(int(seconds / DT)):
        tau = ctrl.step(plant.q, plant.dq, z_ref(k), 0.4, DT, observe_command=not observe_held)
        if k % hold == 0:
            sent = tau.copy()
        if observe_held:
            ctrl.observe(sent, DT)
        assert plant.step(sent, d, DT)
        err.append(plant.z[1] - z_ref(k + 1)[1])
    return ctrl, np.array(err)


def test_observer_told_the_held_torque_estimates_the_disturbance(arm):
    held, e_held = _held_loop(arm, True)
    own, e_own = _held_loop(arm, False)
    assert abs(held.disturbance_estimate[1] - (-0.8)) < 0.1
    assert held.nonfinite_count == 0 and own.nonfinite_count == 0
    rms = lambda e: float(np.sqrt(np.mean(e[len(e) // 2 :] ** 2)))  # noqa: E731
    assert rms(e_held) <= rms(e_own) * 1.05  # no worse for knowing what was applied


def test_observe_checks_its_input(arm):
    ctrl = cartpush.make_controller("gob", arm)
    plant = cartpush.LocalPlant(arm, INERTIA, DAMPING, 0.4)
    plant.reset([0.0, 0.0, 0.45])
    ctrl.reset(plant.q, plant.dq)
    ctrl.step(plant.q, plant.dq, [0.0, 0.0, 0.45], 0.4, DT, observe_command=False)
    with pytest.raises(ValueError) as bad_size:
        ctrl.observe(np.zeros(5), DT)
    assert str(bad_size.value) == "applied_torque must have shape (6,), got (5,)"
    with pytest.raises(ValueError) as bad_value:
        ctrl.observe(np.full(6, np.nan), DT)
    assert str(bad_value.value) == "applied_torque must be finite, got nan at index 0"
    with pytest.raises(ValueError, match="^dt must be positive$"):
        ctrl.observe(np.zeros(6), 0.0)
    assert np.all(np.isfinite(ctrl.disturbance_estimate))


@pytest.mark.parametrize(
    ("name", "param", "message"),
    [
        ("gob", "kd_joint", "gob parameter kd_joint must not be negative"),
        ("pd", "kd", "pd parameter kd must not be negative"),
        ("mrac", "gamma_z", "mrac parameter gamma_z must not be negative"),
        ("mrac", "leakage", "mrac parameter leakage must not be negative"),
        ("pd+l", "kd_local", "pd+l parameter kd_local must not be negative"),
        ("dpd", "ki_local", "dpd parameter ki_local must be positive"),
    ],
)
def test_negative_gains_are_refused(arm, name, param, message):
    with pytest.raises(ValueError) as err:
        cartpush.make_controller(name, arm, **{param: -0.1})
    assert str(err.value) == message
    cartpush.make_controller("gob", arm, xi_min=-5.0)  # a bound may be negative


def test_dpd_rate_target_stops_with_the_saturated_offset(arm):
    # The arms held still 0.5 rad off the reference: the outer loop's offset winds up to
    # max_offset (0.3 rad at ki 1/s after 0.3 s) and stops there, and so must its rate
    # (k_i err sent as the joints' rate target would be a steady D-term torque).
    ctrl = cartpush.make_controller("dpd", arm)
    plant = cartpush.LocalPlant(arm, INERTIA, DAMPING, 0.4)
    plant.reset([0.0, 0.0, 0.45])
    ctrl.reset(plant.q, plant.dq)
    rates = []
    for _ in range(int(1.0 / DT)):
        ctrl.step(plant.q, plant.dq, [0.5, 0.0, 0.45], 0.4, DT)
        rates.append(np.abs(ctrl.impedance["dq_d"]).max())
    assert rates[10] > 0.1  # winding up: the rate target moves the joints
    assert ctrl.shaped_reference[0] == pytest.approx(0.8)  # z_d + max_offset
    assert rates[-1] < 1e-9


def test_scalar_arguments_are_checked_at_the_boundary(arm):
    # A wrong type is a ValueError naming the argument, not pybind's multi-line TypeError.
    ctrl = cartpush.make_controller("gob", arm)
    plant = cartpush.LocalPlant(arm, INERTIA, DAMPING, 0.4)
    plant.reset([0.0, 0.0, 0.45])
    ctrl.reset(plant.q, plant.dq)
    cases = [
        (lambda: ctrl.step(plant.q, plant.dq, [0, 0, 0.45], "0.4", DT), "grasp_width must be a number, got '0.4'"),
        (lambda: ctrl.step(plant.q, plant.dq, [0, 0, 0.45], 0.4, None), "dt must be a number, got None"),
        (lambda: ctrl.step(plant.q, plant.dq, [0, 0, 0.45], 0.4, True), "dt must be a number, got True"),
        (lambda: ctrl.observe(np.zeros(6), float("inf")), "dt must be finite, got inf"),
        (lambda: plant.step(np.zeros(6), np.zeros(3), 10**400), f"dt is out of range, got {10**400}"),
        (lambda: cartpush.LocalPlant(arm, INERTIA, DAMPING, [0.4]), "grasp_width must be a number, got [0.4]"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError) as err:
            call()
        assert str(err.value) == message
