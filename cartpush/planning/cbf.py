"""Discrete-time CBF collision avoidance on capsules (paper eq. "sdf_capsule").

h(p) = sqrt((x - clip(x, -L_cap, L_cap))^2 + y^2) - r_cap - d_safe for an obstacle point p
expressed in the capsule's frame; one capsule on the cart (centred at C, along theta_c) and
one on the base (centred at the axle, along theta_0). The constraint
h(x_{k+1}) - h(x_k) >= -gamma h(x_k) is written with x_{k+1} = F(x_k, u_k) substituted, so it
depends on one stage only (FATROP's structure detection needs that).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

GAMMA = 0.9
_EPS = 1e-9  # keeps sqrt differentiable on the capsule's axis


def capsule_sdf(center, heading, point, half_length, radius, d_safe):
    """The CBF h of one obstacle point for one capsule (CasADi or numpy)."""
    lib = ca if isinstance(center, (ca.SX, ca.MX)) or isinstance(point, (ca.SX, ca.MX)) else np
    dx = point[0] - center[0]
    dy = point[1] - center[1]
    c, s = lib.cos(heading), lib.sin(heading)
    xl = c * dx + s * dy
    yl = -s * dx + c * dy
    if lib is ca:
        along = xl - ca.fmin(ca.fmax(xl, -half_length), half_length)
    else:
        along = xl - np.clip(xl, -half_length, half_length)
    return lib.sqrt(along * along + yl * yl + _EPS) - radius - d_safe


def capsule_sdf_batch(center, heading, points, half_length, radius, d_safe=0.0) -> np.ndarray:
    """Numeric h for many points (n, 2) at once."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    return capsule_sdf(center, heading, p.T, half_length, radius, d_safe)
