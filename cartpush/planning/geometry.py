"""Planar geometry of the robot-cart chain, shared by the models and the simulator.

World pose of the base axle p_0 (unicycle), Joint1 r_F ahead of it, Joint2 (the grippers'
midpoint) at R along link 1 (heading phi = theta0 + theta1), the cart centre C at L1 along
link 2 (heading theta_c = phi + theta2):

    p_c = p_0 + r_F h(theta0) + R h(theta0 + theta1) + L1 h(theta0 + theta1 + theta2)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cartpush.robot import CENTRED_PSI, L1, L2


@dataclass(frozen=True)
class ChainGeometry:
    l1: float = L1  # Joint2 -> cart centre (link 2), also the capsules' half length
    radius: float = CENTRED_PSI[2]  # R, link 1 (held constant by the planners)
    r_f: float = L2 / 2  # base axle -> Joint1 (the follower's front point)
    cap_half_length: float = L1
    cap_radius: float = L2  # the base's capsule: the paper's r_cap (the base is 0.7 x 0.4 m)
    cart_cap_radius: float = 0.25  # the cart's capsule: urdf/cart.urdf's cart is 0.7 x 0.5 m
    d_safe: float = 0.1

    @property
    def capsule_radii(self) -> tuple[float, float]:
        """(cart, base): the capsules' radii, each covering its body (half length L_cap)."""
        return self.cart_cap_radius, self.cap_radius

    @property
    def rigid_offset(self) -> float:
        """Base axle -> cart centre in the centred pose."""
        return self.r_f + self.radius + self.l1


GEOMETRY = ChainGeometry()


def wrap(a):
    """Angles wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)


def cart_from_base(base, theta1, theta2, geom: ChainGeometry = GEOMETRY) -> np.ndarray:
    """Cart pose (x_c, y_c, theta_c) from the base pose and the arm angles."""
    x0, y0, th0 = base
    phi = th0 + theta1
    thc = phi + theta2
    x = x0 + geom.r_f * np.cos(th0) + geom.radius * np.cos(phi) + geom.l1 * np.cos(thc)
    y = y0 + geom.r_f * np.sin(th0) + geom.radius * np.sin(phi) + geom.l1 * np.sin(thc)
    return np.array([x, y, wrap(thc)])


def base_from_cart(cart, theta1, theta2, geom: ChainGeometry = GEOMETRY) -> np.ndarray:
    """Base pose (x_0, y_0, theta_0) from the cart pose and the arm angles."""
    xc, yc, thc = cart
    phi = thc - theta2
    th0 = phi - theta1
    x = xc - geom.l1 * np.cos(thc) - geom.radius * np.cos(phi) - geom.r_f * np.cos(th0)
    y = yc - geom.l1 * np.sin(thc) - geom.radius * np.sin(phi) - geom.r_f * np.sin(th0)
    return np.array([x, y, wrap(th0)])


def capsule_outline(centre, heading, half_length, radius, n=24) -> np.ndarray:
    """(2 n + 1, 2) points round a capsule's outline, closed."""
    a = np.linspace(-np.pi / 2, np.pi / 2, n)
    right = np.column_stack([half_length + radius * np.cos(a), radius * np.sin(a)])
    left = np.column_stack([-half_length - radius * np.cos(a), -radius * np.sin(a)])
    pts = np.vstack([right, left, right[:1]])
    c, s = np.cos(heading), np.sin(heading)
    return pts @ np.array([[c, s], [-s, c]]) + np.asarray(centre)[:2]
