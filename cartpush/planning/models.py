"""Reduced-order models of the robot-cart system, in CasADi (paper: "Whole-Body Motion
Planning"). Each maps a state x and input u to x', and to the commands of the full
kinematic chain (v0, w0, theta1', theta2') that the simulator and the robot execute.

- ``unicycle`` (NMPC): arms fixed in the centred pose, the base drives; x = (x_c, y_c, theta_c).
- ``whole_body`` (WB-MPC): full-order kinematics; x = (x_c, y_c, theta_c, theta1, theta2),
  u = (v0, w0, w1, w2).
- ``truck_trailer`` (TT-MPC): theta2 = 0; the cart is a car-like truck steered by a virtual
  angle alpha (w_c = v_c tan(alpha) / L1), the base a trailer hitched at Joint1;
  x = (x_c, y_c, theta_c, theta1), u = (v_c, alpha).
- ``leader_follower`` (LF-MPC): the cart (leader, a unicycle at C) drives; the follower's
  front point (Joint1) is towed along link 1; x = (x_c, y_c, theta_c, theta1, theta2),
  u = (v_c, w_c).

The printed f_LF and f_TT are not self-consistent; these are derived from the chain's
kinematics (see ../shared/DESIGN.md) with the robot's real Joint1 offset r_F and the cart's
real axle at C, and are proved by tests: integrating a model, integrating the base as a
unicycle with the (v0, w0) the model outputs, and rebuilding the cart pose from the base and
the arm angles gives the model's cart pose. The bar inputs of TT and LF are the paper's
intermediate variables: equal to the base velocities (path equalities), so that the base's
velocity bounds are plain input bounds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cartpush.planning.geometry import GEOMETRY, ChainGeometry, base_from_cart, cart_from_base, resolve
from cartpush.profile import Limits, active

# The paper robot's bounds (m/s, rad/s, rad); a model takes its robot's from the profile
# (cartpush.profile.Limits: the base's speed and turn rate are the profile's).
_PAPER = Limits()
V_MAX = _PAPER.v_max
W_BASE_MAX = _PAPER.w_base_max
W_CART_MAX = _PAPER.w_cart_max
W_ARM_MAX = _PAPER.w_arm_max
ALPHA_MAX = _PAPER.alpha_max
THETA1_MAX = _PAPER.theta1_max
THETA2_MAX = _PAPER.theta2_max
HEADING_MAX = _PAPER.heading_max  # |theta1 + theta2|: cart heading relative to the base (arm reach)


def _h(a):
    return ca.vertcat(ca.cos(a), ca.sin(a))


def _hp(a):
    return ca.vertcat(-ca.sin(a), ca.cos(a))


@dataclass(frozen=True)
class ReducedModel:
    name: str
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    u_lower: np.ndarray
    u_upper: np.ndarray
    geom: ChainGeometry
    limits: Limits
    # CasADi functions, built in make_model
    f: ca.Function = field(repr=False)  # (x, u) -> x'
    full_inputs: ca.Function = field(repr=False)  # (x, u) -> (v0, w0, theta1', theta2')
    # (x) -> the arm rows: theta1 + theta2 (where theta2 moves), then the joint-limit rows of
    # planning.joint_limits that can be active in the box; arm_lower <= rows <= arm_upper
    arm_inequality: ca.Function = field(repr=False)
    derived_base_velocity: bool = False  # (v0, w0) are outputs of (x, u), not inputs
    arm_lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    arm_upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    arm_row_names: tuple[str, ...] = ()  # "heading", then the joints' names
    _full_inputs_call: object = field(default=None, init=False, repr=False, compare=False)

    def full_inputs_at(self, x, u) -> np.ndarray:
        """full_inputs at numeric (x, u), through a bound buffer (solvers.BufferedSolver): a
        low level asks this at its own rate, and a plain call costs 100 us, this one 10."""
        if self._full_inputs_call is None:
            from cartpush.planning.solvers import BufferedSolver  # solvers imports this module

            object.__setattr__(self, "_full_inputs_call", BufferedSolver(self.full_inputs))
        return self._full_inputs_call(i0=x, i1=u)["o0"]

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.input_names)

    @property
    def has_arms(self) -> bool:
        return self.nx > 3

    def arms(self, x) -> tuple:
        """(theta1, theta2) of a state (symbolic or numeric)."""
        if self.nx == 3:
            return 0.0, 0.0
        if self.nx == 4:
            return x[3], 0.0
        return x[3], x[4]

    def x_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        inf = np.inf
        lim = self.limits
        lo = [-inf, -inf, -inf, -lim.theta1_max, -lim.theta2_max][: self.nx]
        hi = [inf, inf, inf, lim.theta1_max, lim.theta2_max][: self.nx]
        return np.array(lo), np.array(hi)

    def state_from_chain(self, base, theta1: float, theta2: float) -> np.ndarray:
        """The model state for a chain configuration (base pose and arm angles)."""
        cart = cart_from_base(base, theta1, theta2, self.geom)
        return np.concatenate([cart, [theta1, theta2][: self.nx - 3]])

    def base_pose(self, x) -> np.ndarray:
        th1, th2 = self.arms(x)
        return base_from_cart(np.asarray(x[:3], dtype=float), float(th1), float(th2), self.geom)


def _cart_velocity_from_unicycle_cart(v_c, w_c, thc):
    return ca.vertcat(v_c * ca.cos(thc), v_c * ca.sin(thc), w_c)


def _arm_inequality(name: str, x, lim: Limits, joints) -> tuple:
    """(rows, lower, upper, names): |theta1 + theta2| <= heading_max where theta2 moves, and
    the joint-limit rows (`joints`, a planning.joint_limits.JointRows, or None)."""
    rows, lo, hi, names = [], [], [], []
    if name in ("whole_body", "leader_follower"):
        rows.append(x[3] + x[4])
        lo.append(-lim.heading_max)
        hi.append(lim.heading_max)
        names.append("heading")
    if joints is not None and joints.size and name != "unicycle":
        rows.append(joints.function(x[3], x[4] if name != "truck_trailer" else 0.0))
        lo += list(joints.lower)
        hi += list(joints.upper)
        names += list(joints.names)
    return (ca.vertcat(*rows) if rows else ca.SX(0, 1)), np.array(lo), np.array(hi), tuple(names)


def make_model(name: str, geom: ChainGeometry = GEOMETRY, limits: Limits | None = None,
               joints="profile") -> ReducedModel:
    """Builds one of ``unicycle``, ``whole_body``, ``truck_trailer``, ``leader_follower`` for a
    chain geometry and the robot's limits (both the active profile's unless given). `joints`:
    the joint-limit rows (planning.joint_limits.JointRows; "profile": the active profile's
    arms at its centred push pose; None: none)."""
    geom = resolve(geom)
    lim = limits if limits is not None else active().limits
    if isinstance(joints, str):  # "profile"; the unicycle holds its arms in the centred pose
        from cartpush.planning.joint_limits import profile_joint_rows

        joints = profile_joint_rows(lim, theta2_fixed=name == "truck_trailer") if name != "unicycle" else None
    V_MAX, W_BASE_MAX, W_ARM_MAX = lim.v_max, lim.w_base_max, lim.w_arm_max
    W_CART_MAX, ALPHA_MAX = lim.w_cart_max, lim.alpha_max
    L1, R, rF = geom.l1, geom.radius, geom.r_f
    if name == "unicycle":
        x = ca.SX.sym("x", 3)
        u = ca.SX.sym("u", 2)
        v0, w0 = u[0], u[1]
        thc = x[2]
        d = geom.rigid_offset  # the cart centre rides rigidly ahead of the axle
        xdot = ca.vertcat(v0 * ca.cos(thc) - d * w0 * ca.sin(thc), v0 * ca.sin(thc) + d * w0 * ca.cos(thc), w0)
        full = ca.vertcat(v0, w0, 0.0, 0.0)
        names, inputs = ("x_c", "y_c", "theta_c"), ("v0", "w0")
        lo, hi = [-V_MAX, -W_BASE_MAX], [V_MAX, W_BASE_MAX]
    elif name == "whole_body":
        x = ca.SX.sym("x", 5)
        u = ca.SX.sym("u", 4)
        v0, w0, w1, w2 = u[0], u[1], u[2], u[3]
        thc, th1, th2 = x[2], x[3], x[4]
        phi = thc - th2
        th0 = phi - th1
        pdot = v0 * _h(th0) + rF * w0 * _hp(th0) + R * (w0 + w1) * _hp(phi) + L1 * (w0 + w1 + w2) * _hp(thc)
        xdot = ca.vertcat(pdot, w0 + w1 + w2, w1, w2)
        full = ca.vertcat(v0, w0, w1, w2)
        names, inputs = ("x_c", "y_c", "theta_c", "theta1", "theta2"), ("v0", "w0", "w1", "w2")
        lo, hi = [-V_MAX, -W_BASE_MAX, -W_ARM_MAX, -W_ARM_MAX], [V_MAX, W_BASE_MAX, W_ARM_MAX, W_ARM_MAX]
    elif name == "truck_trailer":
        x = ca.SX.sym("x", 4)
        u = ca.SX.sym("u", 2)
        v_c, alpha = u[0], u[1]
        thc, th1 = x[2], x[3]
        w_c = v_c * ca.tan(alpha) / L1
        hitch = L1 + R  # cart centre -> Joint1 along the cart axis (theta2 = 0)
        w0 = (v_c * ca.sin(th1) - hitch * w_c * ca.cos(th1)) / rF
        v0 = v_c * ca.cos(th1) + hitch * w_c * ca.sin(th1)
        xdot = ca.vertcat(_cart_velocity_from_unicycle_cart(v_c, w_c, thc), w_c - w0)
        full = ca.vertcat(v0, w0, w_c - w0, 0.0)
        names, inputs = ("x_c", "y_c", "theta_c", "theta1"), ("v_c", "alpha")
        lo, hi = [-V_MAX, -ALPHA_MAX], [V_MAX, ALPHA_MAX]
    elif name == "leader_follower":
        x = ca.SX.sym("x", 5)
        u = ca.SX.sym("u", 2)
        v_c, w_c = u[0], u[1]
        thc, th1, th2 = x[2], x[3], x[4]
        s = v_c * ca.cos(th2) + L1 * w_c * ca.sin(th2)  # speed of Joint1 along link 1
        phidot = (v_c * ca.sin(th2) - L1 * w_c * ca.cos(th2)) / R
        v0 = s * ca.cos(th1)
        w0 = s * ca.sin(th1) / rF
        xdot = ca.vertcat(_cart_velocity_from_unicycle_cart(v_c, w_c, thc), phidot - w0, w_c - phidot)
        full = ca.vertcat(v0, w0, phidot - w0, w_c - phidot)
        names = ("x_c", "y_c", "theta_c", "theta1", "theta2")
        inputs = ("v_c", "w_c")
        lo, hi = [-V_MAX, -W_CART_MAX], [V_MAX, W_CART_MAX]
    else:
        raise ValueError(f"unknown model '{name}' (choose from {', '.join(MODEL_NAMES)})")
    ineq, arm_lo, arm_hi, arm_names = _arm_inequality(name, x, lim, joints)
    return ReducedModel(
        name=name,
        state_names=names,
        input_names=inputs,
        u_lower=np.array(lo, dtype=float),
        u_upper=np.array(hi, dtype=float),
        geom=geom,
        limits=lim,
        f=ca.Function(f"f_{name}", [x, u], [xdot]),
        full_inputs=ca.Function(f"full_{name}", [x, u], [full]),
        arm_inequality=ca.Function(f"ineq_{name}", [x], [ineq]),
        derived_base_velocity=name in ("truck_trailer", "leader_follower"),
        arm_lower=arm_lo,
        arm_upper=arm_hi,
        arm_row_names=arm_names,
    )


MODEL_NAMES = ("unicycle", "whole_body", "truck_trailer", "leader_follower")
