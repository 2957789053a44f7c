"""The MuJoCo cart generated from a profile: a deck over the footprint, the handle bar across
the grasp line on two posts, two fixed wheels on the axle and swivel casters elsewhere.

The cart's frame (body ``cart_cart_link``) is the midpoint of its fixed-wheel axle at the
wheels' height, so the cart is a unicycle about it, as the planners' models take it. The
handle lies ``axle_offset`` behind it and the footprint runs ``length`` forward from the
handle. The casters go where the fixed wheels are not: front and rear on the centre line when
the axle is near the middle (the paper's diamond layout), else a pair at the far end (a
wheelchair's casters under the footrests; a hospital cart's under its handle end). On the
paper's profile every body, mass, inertia and joint equals ``urdf/cart.urdf``'s (a test
compares the two compiled models).
"""

from __future__ import annotations

import mujoco
import numpy as np

from cartpush.profile import Profile

HANDLE_RADIUS = 0.015
HANDLE_MASS, POST_MASS, WHEEL_MASS = 1.0, 0.5, 1.0
SWIVEL_MASS, CASTER_MASS = 0.2, 0.3
CASTER_RADIUS, CASTER_TRAIL, CASTER_DROP = 0.04, 0.03, 0.04  # the wheel trails its swivel axis
DECK_THICKNESS = 0.04
DECK_HEIGHT = 0.31  # m above the floor (the paper cart's), or higher over big wheels
WHEEL_WIDTH = 0.03


def _box_inertia(m: float, a: float, b: float, c: float) -> list[float]:
    return [m / 12 * (b * b + c * c), m / 12 * (a * a + c * c), m / 12 * (a * a + b * b)]


def _cylinder_y_inertia(m: float, r: float, length: float) -> list[float]:
    """A cylinder whose axis is y."""
    across = m * (3 * r * r + length * length) / 12
    return [across, 0.5 * m * r * r, across]


def _part(parent, name: str, pos, mass: float, inertia) -> mujoco.MjsBody:
    """A child body with its mass and diagonal inertia at its frame's origin."""
    return parent.add_body(name=name, pos=list(pos), mass=mass, inertia=list(inertia), explicitinertial=True,
                           ipos=[0.0, 0.0, 0.0])


def caster_positions(profile: Profile) -> list[tuple[float, float]]:
    """(x, y) of the casters' swivel axes in the cart frame (the axle's midpoint)."""
    rear, front = -profile.axle_offset, profile.cart_length - profile.axle_offset
    quarter = 0.25 * profile.cart_length
    y = 0.5 * profile.cart_width - 0.05
    if front < quarter:  # the axle at the front: casters under the handle end
        return [(rear + 0.08, y), (rear + 0.08, -y)]
    if -rear < quarter:  # the axle at the rear: casters at the front
        return [(front - 0.08, y), (front - 0.08, -y)]
    return [(front - 0.05, 0.0), (rear + 0.05, 0.0)]


def add_cart(world: mujoco.MjsBody, profile: Profile, rolling_resistance: float) -> mujoco.MjsBody:
    """The cart as a free body of `world`, its frame at the axle's midpoint at (0, 0, wheel
    radius); joint damping `rolling_resistance` on its wheels and casters."""
    r_w = profile.cart_wheel_radius
    length, width = profile.cart_length, profile.cart_width
    deck_z = max(DECK_HEIGHT, r_w + 0.2) - r_w  # above the axle
    handle_z = profile.handle_height - r_w
    deck_x = 0.5 * length - profile.axle_offset
    parts = HANDLE_MASS + 2 * POST_MASS + 2 * WHEEL_MASS + 2 * (SWIVEL_MASS + CASTER_MASS)
    deck_mass = profile.cart_mass - parts
    if deck_mass <= 0:
        raise ValueError(f"profile {profile.name}: a cart of {profile.cart_mass:g} kg is lighter than its "
                         f"handle, wheels and casters ({parts:g} kg)")
    cart = world.add_body(name="cart_cart_link", pos=[0.0, 0.0, r_w])
    cart.add_freejoint(name="cart_free")
    cart.explicitinertial = True
    cart.mass, cart.ipos = deck_mass, [deck_x, 0.0, deck_z]
    cart.inertia = _box_inertia(deck_mass, length, width, DECK_THICKNESS)
    cart.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=[deck_x, 0.0, deck_z],
                  size=[0.5 * length, 0.5 * width, 0.5 * DECK_THICKNESS], rgba=[0.6, 0.6, 0.65, 1])

    handle = _part(cart, "cart_cart_handle", [-profile.axle_offset, 0.0, handle_z], HANDLE_MASS,
                   _cylinder_y_inertia(HANDLE_MASS, HANDLE_RADIUS, width))
    handle.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[HANDLE_RADIUS, 0.5 * width, 0],
                    quat=[np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0], contype=0, conaffinity=0)
    post_h = handle_z - deck_z + 0.01
    for side, sign in (("left", 1.0), ("right", -1.0)):
        post = _part(cart, f"cart_cart_handle_post_{side}",
                     [-profile.axle_offset, sign * (0.5 * width - 0.01), 0.5 * (deck_z + handle_z + 0.01)],
                     POST_MASS, _box_inertia(POST_MASS, 0.03, 0.03, post_h))
        post.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.015, 0.015, 0.5 * post_h])
        wheel = _part(cart, f"cart_cart_{side}_wheel", [0.0, sign * (0.5 * width - 0.03), 0.0], WHEEL_MASS,
                      _cylinder_y_inertia(WHEEL_MASS, r_w, WHEEL_WIDTH))
        wheel.add_joint(name=f"cart_cart_{side}_wheel_joint", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0],
                        damping=rolling_resistance)
        wheel.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r_w, 0.5 * WHEEL_WIDTH, 0],
                       quat=[np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
    for i, (x, y) in enumerate(caster_positions(profile)):
        name = ("front", "rear")[i] if y == 0.0 else f"caster{i}"
        swivel = _part(cart, f"cart_cart_{name}_swivel", [x, y, CASTER_RADIUS + CASTER_DROP - r_w], SWIVEL_MASS,
                       [1e-4, 1e-4, 1e-4])
        swivel.add_joint(name=f"cart_cart_{name}_swivel_joint", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                         damping=rolling_resistance)
        caster = _part(swivel, f"cart_cart_{name}_caster", [-CASTER_TRAIL, 0.0, -CASTER_DROP], CASTER_MASS,
                       [1.2e-4, 2e-4, 1.2e-4])
        caster.add_joint(name=f"cart_cart_{name}_caster_joint", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0],
                         damping=rolling_resistance)
        caster.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[CASTER_RADIUS, 0.0125, 0],
                        quat=[np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
    return cart
