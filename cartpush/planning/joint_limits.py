"""The arms' joint limits as constraints on the local coordinates psi = (theta1, theta2, R, L)
of the planners' problem (R and L held at the centred push pose, as the planners hold them).

Each arm reaches the gripper pose psi asks for through its closed-form inverse kinematics
(the C++ ``PlanarArm::inverse``, with the controller's elbow branches). A joint's limit
[lo, hi] is written without any angle and so without any wrap or branch cut:

- the elbow q2 = e acos(c2), c2 = (d^2 - a1^2 - a2^2) / (2 a1 a2) with d the shoulder-wrist
  distance: its limits are bounds on c2, a polynomial in psi's trigonometry;
- the shoulder q1 and the wrist q3 are angles on a circle: q in [lo, hi] is
  cos(q - mid) >= cos(half) (mid and half of the arc), and e^{i q1}, e^{i q3} are products of
  unit complex numbers of psi (q3 = theta_D - yaw0 - q1 - q2).

The margin keeps the plan off the limits; the elbow also stays `margin` from the straight arm
(the edge of the reachable annulus, where the IK's branch is undefined). A row that cannot be
active anywhere in the planners' box of (theta1, theta2) (checked on a fine grid of it, with
room to spare) is left out: the box enforces it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

MARGIN_RAD = 0.05  # the plan's distance from every joint limit
# A row whose slack stays above this everywhere in the box (on a 61 x 61 grid) cannot be active
# within a grid cell of it: it is left out.
INACTIVE_SLACK = 0.05
ELBOWS = {"left": -1, "right": 1}  # the controllers' elbow branches (controllers.hpp)


def _cmul(a, b):
    return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


def _conj(a):
    return (a[0], -a[1])


@dataclass(frozen=True)
class JointRows:
    """Rows g(theta1, theta2) with lo <= g <= hi, one per constrained joint limit."""

    function: ca.Function  # (theta1, theta2) -> rows
    lower: np.ndarray
    upper: np.ndarray
    names: tuple[str, ...]  # the joint of each row

    @property
    def size(self) -> int:
        return len(self.names)


def _arm_rows(th1, th2, radius, width, side: str, geometry: dict, lower, upper, margin: float):
    """(rows, lo, hi, names) of one arm, symbolic in th1, th2 (any CasADi type or floats)."""
    s = 1.0 if side == "left" else -1.0
    elbow = ELBOWS[side]
    a1, a2, a3 = geometry["links"]
    sx, sy = (float(v) for v in geometry["shoulder"])
    yaw0 = float(geometry["yaw0"])
    th_d = th1 + th2
    # the gripper in the base frame (local_coordinates.cpp), then the wrist in the arm's zero frame
    px = radius * ca.cos(th1) - s * 0.5 * width * ca.sin(th_d)
    py = radius * ca.sin(th1) + s * 0.5 * width * ca.cos(th_d)
    bx, by = px - a3 * ca.cos(th_d) - sx, py - a3 * ca.sin(th_d) - sy
    wx = math.cos(yaw0) * bx + math.sin(yaw0) * by
    wy = -math.sin(yaw0) * bx + math.cos(yaw0) * by
    d2 = wx**2 + wy**2
    c2 = (d2 - a1**2 - a2**2) / (2.0 * a1 * a2)
    s2 = elbow * ca.sqrt(ca.fmax(1.0 - c2**2, 0.0))
    k = (a1 + a2 * c2, a2 * s2)  # |k| = d
    e_q1 = tuple(v / d2 for v in _cmul((wx, wy), _conj(k)))
    e_q3 = _cmul(_cmul((ca.cos(th_d - yaw0), ca.sin(th_d - yaw0)), _conj(e_q1)), _conj((c2, s2)))
    rows, lo, hi, names = [], [], [], []
    for j, (e_q, joint) in ((0, (e_q1, "shoulder")), (2, (e_q3, "wrist"))):
        half = 0.5 * (upper[j] - lower[j]) - margin
        if half >= math.pi:
            continue  # the whole circle: no limit
        mid = 0.5 * (upper[j] + lower[j])
        rows.append(e_q[0] * math.cos(mid) + e_q[1] * math.sin(mid))  # cos(q - mid)
        lo.append(math.cos(half))
        hi.append(math.inf)
        names.append(f"{side}_{joint}")
    # the elbow: |q2| = acos(c2) within the limits of its branch, and `margin` from straight
    lo2, hi2 = (lower[1], upper[1]) if elbow > 0 else (-upper[1], -lower[1])
    a_lo, a_hi = max(lo2, 0.0) + margin, min(hi2, math.pi) - margin
    rows.append(c2)
    lo.append(math.cos(a_hi))
    hi.append(math.cos(a_lo))
    names.append(f"{side}_elbow")
    return rows, lo, hi, names


def joint_rows(arms, psi, theta1_max: float, theta2_max: float, heading_max: float,
               margin: float = MARGIN_RAD, theta2_fixed: bool = False) -> JointRows:
    """The rows of the arms `arms` (a _core.DualArm: geometry and limits) at the push pose
    psi's R and L, kept where they can be active within |theta1| <= theta1_max, |theta2| <=
    theta2_max (0 with `theta2_fixed`, the truck-trailer's), |theta1 + theta2| <= heading_max."""
    th1, th2 = ca.SX.sym("theta1"), ca.SX.sym("theta2")
    radius, width = float(psi[2]), float(psi[3])
    rows, lo, hi, names = [], [], [], []
    for i, side in enumerate(("left", "right")):
        r, a, b, n = _arm_rows(th1, th2, radius, width, side, arms.arm_geometry(side), arms.lower[3 * i:3 * i + 3],
                               arms.upper[3 * i:3 * i + 3], margin)
        rows += r
        lo += a
        hi += b
        names += n
    every = ca.Function("joint_rows_all", [th1, th2], [ca.vertcat(*rows)])
    lo, hi = np.array(lo), np.array(hi)
    # where they can be active: the box on a grid
    t1 = np.linspace(-theta1_max, theta1_max, 61)
    t2 = np.zeros(1) if theta2_fixed else np.linspace(-theta2_max, theta2_max, 61)
    g1, g2 = (v.ravel() for v in np.meshgrid(t1, t2))
    inside = np.abs(g1 + g2) <= heading_max
    values = np.array(every.map(int(inside.sum()))(g1[inside], g2[inside]))
    slack = np.minimum(values - lo[:, None], hi[:, None] - values).min(axis=1)
    keep = np.flatnonzero(slack < INACTIVE_SLACK)
    kept = ca.vertcat(*[rows[i] for i in keep]) if keep.size else ca.SX(0, 1)
    return JointRows(ca.Function("joint_rows", [th1, th2], [kept]), lo[keep], hi[keep],
                     tuple(names[i] for i in keep))


def profile_joint_rows(limits, theta2_fixed: bool = False, margin: float = MARGIN_RAD) -> JointRows:
    """joint_rows of the active profile's arms (its URDF and joint-limit overrides) at its
    centred push pose, in the box of `limits` (a profile.Limits)."""
    from cartpush.profile import active

    profile = active()
    return joint_rows(profile.load_arms(), profile.centred_psi, limits.theta1_max, limits.theta2_max,
                      limits.heading_max, margin, theta2_fixed)
