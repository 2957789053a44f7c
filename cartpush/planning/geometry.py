"""Planar geometry of the robot-cart chain, shared by the models and the simulator.

World pose of the base axle p_0 (unicycle), Joint1 r_F ahead of it, Joint2 (the grippers'
midpoint) at R along link 1 (heading phi = theta0 + theta1), the cart's reference point C, the
midpoint of its fixed-wheel axle, at L1 along link 2 (heading theta_c = phi + theta2):

    p_c = p_0 + r_F h(theta0) + R h(theta0 + theta1) + L1 h(theta0 + theta1 + theta2)

Each body is covered by capsules whose centres lie `offset` ahead of the body's reference
point (the cart's axle midpoint, the base's axle midpoint) along its heading and `lateral`
to its left: on the paper's cart one capsule at the axle, the footprint's centre; on a
wheelchair ahead of it, on a cart pushed from its caster end behind it; a wide body side by
side in two. The numbers come from the profile (`cartpush.profile`); the defaults here are the
paper's cart and robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np



@dataclass(frozen=True)
class Capsule:
    """A capsule of a body: its centre `offset` ahead of the body's reference point along the
    body's heading and `lateral` to its left, its axis along the heading."""

    offset: float
    half_length: float
    radius: float
    lateral: float = 0.0

    def centre(self, pose):
        """(x, y, heading) of the capsule for a body pose (x, y, heading), or for CasADi
        expressions (centre, heading) with the centre a 2-vector."""
        x, y, th = pose[0], pose[1], pose[2]
        if type(th).__module__.startswith("casadi"):
            import casadi as ca

            c, s = ca.cos(th), ca.sin(th)
            return ca.vertcat(x + self.offset * c - self.lateral * s, y + self.offset * s + self.lateral * c), th
        c, s = np.cos(th), np.sin(th)
        return np.array([x + self.offset * c - self.lateral * s, y + self.offset * s + self.lateral * c, th],
                        dtype=float)

    def centres(self, poses) -> np.ndarray:
        """(n, 3) capsule poses for (n, 3) body poses."""
        p = np.atleast_2d(np.asarray(poses, dtype=float))
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        return np.column_stack([p[:, 0] + self.offset * c - self.lateral * s,
                                p[:, 1] + self.offset * s + self.lateral * c, p[:, 2]])

    @property
    def reach(self) -> float:
        """How far from the body's reference point the capsule reaches."""
        return float(np.hypot(abs(self.offset) + self.half_length, self.lateral)) + self.radius


# The paper's: the cart 0.7 x 0.5 m with its axle at the centre, the base 0.7 x 0.4 m (r_cap 0.2).
PAPER_CART_CAPSULE = Capsule(offset=0.0, half_length=0.35, radius=0.25)
PAPER_BASE_CAPSULE = Capsule(offset=0.0, half_length=0.35, radius=0.2)


@dataclass(frozen=True)
class ChainGeometry:
    l1: float = 0.35  # Joint2 -> the cart's axle midpoint (link 2; the paper's L1)
    radius: float = 0.45  # R, link 1 (held constant by the planners)
    r_f: float = 0.1  # base axle -> Joint1 (the follower's front point)
    cart_capsules: tuple[Capsule, ...] = (PAPER_CART_CAPSULE,)
    base_capsules: tuple[Capsule, ...] = (PAPER_BASE_CAPSULE,)
    d_safe: float = 0.1

    @property
    def capsules(self) -> tuple[tuple[Capsule, ...], tuple[Capsule, ...]]:
        """(the cart's capsules, the base's)."""
        return self.cart_capsules, self.base_capsules

    @property
    def cart_half_width(self) -> float:
        """How far the cart's capsules reach either side of its centre line (the costmap's
        inscribed radius; the paper cart's capsule radius, 0.25 m)."""
        return max(abs(c.lateral) + c.radius for c in self.cart_capsules)

    def _single(self, body: tuple[Capsule, ...], name: str) -> Capsule:
        if len(body) != 1:
            raise ValueError(f"the {name} has {len(body)} capsules: read geom.capsules")
        return body[0]

    # The paper's names, for a body of one capsule (the paper's robot and cart).
    @property
    def cart_capsule(self) -> Capsule:
        return self._single(self.cart_capsules, "cart")

    @property
    def base_capsule(self) -> Capsule:
        return self._single(self.base_capsules, "base")

    @property
    def capsule_radii(self) -> tuple[float, float]:
        """(cart, base): the capsules' radii (the paper's r_cap is the base's)."""
        return self.cart_capsule.radius, self.base_capsule.radius

    @property
    def cart_cap_radius(self) -> float:
        return self.cart_capsule.radius

    @property
    def cap_radius(self) -> float:
        return self.base_capsule.radius

    @property
    def cap_half_length(self) -> float:
        """The capsules' half length where both bodies share it (the paper's L_cap)."""
        if self.cart_capsule.half_length != self.base_capsule.half_length:
            raise ValueError("the cart's and the base's capsules differ in length: read geom.capsules")
        return self.cart_capsule.half_length

    @property
    def rigid_offset(self) -> float:
        """Base axle -> the cart's axle in the centred pose."""
        return self.r_f + self.radius + self.l1


PAPER_GEOMETRY = ChainGeometry()


def active_geometry() -> ChainGeometry:
    """The active profile's geometry (``cartpush.profile.activate``)."""
    from cartpush.profile import geometry

    return geometry()


class _ActiveGeometry:
    """Stands for the active profile's ChainGeometry wherever a geometry is read, so that the
    defaults of the functions below (``geom=GEOMETRY``) follow ``--profile``; ``resolve`` gives
    the ChainGeometry itself (to hash, compare or ``dataclasses.replace``)."""

    def __getattr__(self, name):
        return getattr(active_geometry(), name)

    def __repr__(self) -> str:
        return f"GEOMETRY -> {active_geometry()!r}"


#: The active profile's geometry (the paper's unless another profile is active).
GEOMETRY = _ActiveGeometry()


def resolve(geom) -> ChainGeometry:
    """A concrete ChainGeometry for `geom` (GEOMETRY: the active profile's)."""
    return active_geometry() if isinstance(geom, _ActiveGeometry) else geom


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
