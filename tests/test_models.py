"""The reduced-order models against an independent solve_ivp integration of the chain."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cartpush.planning.geometry import ChainGeometry, base_from_cart, cart_from_base, wrap
from cartpush.planning.models import MODEL_NAMES, make_model


def inputs(name, t):
    """Smooth, turning inputs for each model."""
    if name == "unicycle":
        return [0.3 + 0.1 * np.sin(t), 0.4 * np.cos(0.7 * t)]
    if name == "whole_body":
        return [0.3, 0.3 * np.sin(0.5 * t), 0.2 * np.cos(t), -0.3 * np.sin(0.8 * t)]
    if name == "truck_trailer":
        return [0.3 + 0.1 * np.sin(t), 0.5 * np.cos(0.6 * t)]
    return [0.3 + 0.1 * np.sin(t), 0.6 * np.cos(0.7 * t)]


# The cart's axle ahead of the handle: a wheelchair's (0.25 m), the paper cart's (0.35 m, at the
# footprint's centre) and a long cart pushed from its caster end (1.05 m, at the far end).
AXLE_OFFSETS = (0.25, 0.35, 1.05)


@pytest.mark.parametrize("axle_offset", AXLE_OFFSETS)
@pytest.mark.parametrize("name", MODEL_NAMES)
def test_model_matches_the_chain_rebuilt_from_the_integrated_base(name, axle_offset):
    model = make_model(name, ChainGeometry(l1=axle_offset))
    x0 = np.array([0.5, -0.3, 0.4, 0.2, -0.25][: model.nx])
    base0 = model.base_pose(x0)

    def rhs(t, y):
        x, base = y[: model.nx], y[model.nx :]
        u = inputs(name, t)
        xdot = np.asarray(model.f(x, u)).ravel()
        v0, w0 = np.asarray(model.full_inputs(x, u)).ravel()[:2]
        # the base as an independent unicycle driven by the (v0, w0) the model outputs
        return np.concatenate([xdot, [v0 * np.cos(base[2]), v0 * np.sin(base[2]), w0]])

    sol = solve_ivp(rhs, (0.0, 8.0), np.concatenate([x0, base0]), rtol=1e-10, atol=1e-12, dense_output=True)
    assert sol.success
    for t in np.linspace(0.0, 8.0, 9):
        y = sol.sol(t)
        x, base = y[: model.nx], y[model.nx :]
        th1, th2 = model.arms(x)
        rebuilt = cart_from_base(base, th1, th2, model.geom)
        np.testing.assert_allclose(rebuilt[:2], x[:2], atol=1e-7)
        assert abs(wrap(rebuilt[2] - x[2])) < 1e-7
        if name in ("truck_trailer", "leader_follower"):  # the cart rolls on its fixed wheels:
            h = 1e-4  # the rebuilt axle midpoint never moves sideways
            y0, y1 = sol.sol(max(t - h, 0.0)), sol.sol(t + h)
            p0, p1 = (cart_from_base(y_[model.nx:], *model.arms(y_[: model.nx]), model.geom) for y_ in (y0, y1))
            v = (p1[:2] - p0[:2]) / (t + h - max(t - h, 0.0))
            assert abs(-np.sin(rebuilt[2]) * v[0] + np.cos(rebuilt[2]) * v[1]) < 1e-5


@pytest.mark.parametrize("axle_offset", AXLE_OFFSETS)
@pytest.mark.parametrize("name", ["whole_body", "truck_trailer", "leader_follower"])
def test_arm_rates_integrate_to_the_model_arm_states(name, axle_offset):
    model = make_model(name, ChainGeometry(l1=axle_offset))
    x0 = np.array([0.0, 0.0, 0.1, 0.15, 0.2][: model.nx])

    def rhs(t, y):
        x = y[: model.nx]
        u = inputs(name, t)
        w1, w2 = np.asarray(model.full_inputs(x, u)).ravel()[2:]
        return np.concatenate([np.asarray(model.f(x, u)).ravel(), [w1, w2]])

    sol = solve_ivp(rhs, (0.0, 5.0), np.concatenate([x0, model.arms(x0)]), rtol=1e-10, atol=1e-12)
    x_end, arms_end = sol.y[: model.nx, -1], sol.y[model.nx :, -1]
    np.testing.assert_allclose(model.arms(x_end), arms_end, atol=1e-8)


@pytest.mark.parametrize("name", ["truck_trailer", "leader_follower"])
def test_centred_pose_lemma(name):
    # v_c > 0 and w_c = 0 (alpha = 0): theta1, theta2 -> 0 from a deflected pose.
    model = make_model(name)
    x0 = np.array([0.0, 0.0, 0.0, 0.35, -0.5][: model.nx])
    sol = solve_ivp(lambda t, x: np.asarray(model.f(x, [0.3, 0.0])).ravel(), (0.0, 30.0), x0, rtol=1e-9, atol=1e-12)
    arms = np.array([model.arms(sol.y[:, k]) for k in range(sol.y.shape[1])], dtype=float)
    assert np.all(np.abs(arms[-1]) < 1e-3)
    assert np.abs(arms[0]).max() > 0.3


def test_geometry_round_trip():
    base = np.array([1.0, -2.0, 0.7])
    cart = cart_from_base(base, 0.3, -0.4)
    np.testing.assert_allclose(base_from_cart(cart, 0.3, -0.4), base, atol=1e-12)


def test_unknown_model_is_refused():
    with pytest.raises(ValueError, match="^unknown model 'car' "):
        make_model("car")
