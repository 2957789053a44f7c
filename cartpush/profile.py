"""Profiles: the cart and the robot as data (a TOML file), from which every geometric and
physical number of the stack derives: the virtual arm's L1 (Joint2 -> the cart's axle), the
centred pose psi0, the capsules that cover both footprints, the planners' bounds, the MuJoCo
cart and the controllers' grasp width.

The cart's reference point for the models is the midpoint of its fixed-wheel axle, which
lies ``axle_offset`` ahead of the handle's grasp line; the footprint runs from the grasp line
forward (``length`` by ``width``), so its body extends ahead of and behind the axle as the
axle sits. One profile is active per process (``activate``), set by the entry point from
``--profile NAME|FILE.toml``; the default is ``paper``, the paper's cart and robot.
"""

from __future__ import annotations

import functools
import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cartpush.documents import read_document
from cartpush.planning.geometry import Capsule, ChainGeometry

PROFILE_DIR = Path(__file__).resolve().parent / "profiles"
URDF_DIR = Path(__file__).resolve().parent / "urdf"
DEFAULT_PROFILE = "paper"

_CART_KEYS = {"length", "width", "grasp_width", "axle_offset", "mass", "handle_height", "wheel_radius",
              "payloads", "payload_position"}
_ROBOT_KEYS = {"urdf", "base_length", "base_width", "base_centre_offset", "joint1_offset", "link1_length",
               "max_speed", "max_turn_rate", "joint_limits"}
_REQUIRED_CART = ("length", "width", "grasp_width", "axle_offset", "mass", "handle_height")
_ARM_JOINTS = ("left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist")
# The paper's robot, for the [robot] keys a profile leaves out.
_ROBOT_DEFAULTS = {"urdf": "cartpush_robot.urdf", "base_length": 0.7, "base_width": 0.4, "base_centre_offset": 0.0,
                   "joint1_offset": 0.1, "link1_length": 0.45, "max_speed": 0.6, "max_turn_rate": 1.2}
# The lift stage of the shipped URDF carries the arms between these heights above the floor
# (base wheel 0.08 + stage origin 0.35 + arm base 0.05, plus its 0 .. 0.5 m travel).
_ARM_HEIGHT_RANGE = (0.48, 0.98)


class ProfileError(ValueError):
    """A profile that cannot be used; one line naming the file and the key."""


@dataclass(frozen=True)
class Limits:
    """The planners' bounds for this robot (m/s, rad/s, rad)."""

    v_max: float = 0.6
    w_base_max: float = 1.2
    w_cart_max: float = 1.5
    w_arm_max: float = 1.5
    alpha_max: float = 1.0
    theta1_max: float = 0.6
    theta2_max: float = 0.8
    heading_max: float = 0.9  # |theta1 + theta2|: the cart's heading relative to the base (arm reach)


@dataclass(frozen=True)
class Profile:
    name: str
    source: str  # the file it was read from
    digest: str  # sha256 of the file's bytes, first 16 hex digits
    cart_length: float
    cart_width: float
    grasp_width: float
    axle_offset: float
    cart_mass: float
    handle_height: float
    cart_wheel_radius: float
    payloads: tuple[float, ...]
    payload_position: tuple[float, float, float]  # the payload's CoM from the axle midpoint (m)
    urdf: Path
    base_length: float
    base_width: float
    base_centre_offset: float
    joint1_offset: float
    link1_length: float
    joint_limits: dict = field(default_factory=dict)  # joint -> (lo, hi), overrides of the URDF's
    limits: Limits = Limits()

    @property
    def centred_psi(self) -> tuple[float, float, float, float]:
        """psi0 = (theta1, theta2, R, L) of the centred push pose."""
        return (0.0, 0.0, self.link1_length, self.grasp_width)

    @functools.cached_property
    def geometry(self) -> ChainGeometry:
        return ChainGeometry(
            l1=self.axle_offset, radius=self.link1_length, r_f=self.joint1_offset,
            cart_capsules=covering_capsules(self.cart_length, self.cart_width,
                                            0.5 * self.cart_length - self.axle_offset),
            base_capsules=covering_capsules(self.base_length, self.base_width, self.base_centre_offset),
        )

    @property
    def axle_ahead_of_centre(self) -> float:
        """How far the axle's midpoint lies ahead of the footprint's centre (m; 0 on the paper's cart)."""
        return self.axle_offset - 0.5 * self.cart_length

    def axle_pose(self, centre_pose) -> tuple[float, float, float]:
        """The cart pose (its axle midpoint, the models' reference point) whose footprint is
        centred at `centre_pose` (x, y, heading): how a route drawn for the paper's cart (axle
        at the centre) is driven by another."""
        x, y, th = (float(v) for v in centre_pose)
        d = self.axle_ahead_of_centre
        return (x + d * math.cos(th), y + d * math.sin(th), th)

    def metrics(self) -> dict:
        """What metrics.json records of the profile."""
        return {"profile": self.name, "profile_sha256": self.digest}

    def load_arms(self):
        """The arms' model: the profile's URDF, its joint limits overridden where the profile says."""
        from cartpush._core import DualArm

        arms = DualArm(str(self.urdf))
        return DualArm(str(self.urdf), *self.joint_limits_of(arms)) if self.joint_limits else arms

    def joint_limits_of(self, urdf_arms):
        """(lower, upper) of the six arm joints: the URDF arms' own, with the profile's overrides."""
        import numpy as np

        lo, hi = np.array(urdf_arms.lower, dtype=float), np.array(urdf_arms.upper, dtype=float)
        for j, name in enumerate(_ARM_JOINTS):
            if name in self.joint_limits:
                lo[j], hi[j] = self.joint_limits[name]
        return lo, hi


#: No capsule overhangs its body's ends by more than the paper cart's does (half its 0.5 m width).
MAX_END_OVERHANG = 0.25


def covering_capsules(length: float, width: float, centre_offset: float) -> tuple[Capsule, ...]:
    """Capsules covering a length x width rectangle whose centre lies `centre_offset` ahead of
    the body's reference point. A capsule of radius w/2 along the rectangle's middle line covers
    it exactly on its sides and overhangs both ends by w/2 (splitting it along the length would
    not shrink that: a rectangle is convex, the union the same stadium); a body wider than
    2 MAX_END_OVERHANG is split side by side into k such strips instead, each overhanging the
    ends by w / 2k. The paper's cart and base are one capsule each. A body wider than long is
    refused by the profile's checks before this is asked."""
    k = max(1, math.ceil(width / (2 * MAX_END_OVERHANG) - 1e-9))
    r = 0.5 * width / k
    return tuple(Capsule(offset=centre_offset, half_length=0.5 * length, radius=r,
                         lateral=-0.5 * width + (2 * i + 1) * r) for i in range(k))


def _number(table: dict, key: str, where: str, lo: float, hi: float, unit: str) -> float:
    v = table[key]
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v) or not lo <= v <= hi:
        raise ProfileError(f"{where}: {key} must be a number between {lo} and {hi}{unit}, got {v!r}")
    return float(v)


def _known(table: dict, known: set, where: str) -> None:
    for key in table:
        if key not in known:
            raise ProfileError(f"{where}: unknown key '{key}'")


def _table(data: dict, key: str, where: str) -> dict:
    v = data.get(key, {})
    if not isinstance(v, dict):
        raise ProfileError(f"{where}: [{key}] must be a table")
    return v


def load_profile(name_or_path: str | Path) -> Profile:
    """A shipped profile by name (``cartpush profiles`` lists them) or a TOML file; raises
    ProfileError naming the file and the key."""
    text = str(name_or_path)
    path = Path(text)
    if not text.endswith(".toml"):
        path = PROFILE_DIR / f"{text}.toml"
        if not path.is_file():
            raise ProfileError(f"unknown profile '{text}' (shipped: {', '.join(shipped_profiles())}; "
                               f"or a FILE.toml)")
    data = read_document(path, tomllib.loads, (tomllib.TOMLDecodeError,), "TOML", ProfileError, "profile",
                         "profile")
    return _parse(data, path)


def _parse(data: dict, path: Path) -> Profile:
    where = str(path)
    _known(data, {"name", "cart", "robot"}, where)
    name = data.get("name")
    if not isinstance(name, str) or not name.strip():
        raise ProfileError(f"{where}: name must be a non-empty string, got {name!r}")
    cart = _table(data, "cart", where)
    robot = _table(data, "robot", where)
    _known(cart, _CART_KEYS, f"{where}: [cart]")
    _known(robot, _ROBOT_KEYS, f"{where}: [robot]")
    for key in _REQUIRED_CART:
        if key not in cart:
            raise ProfileError(f"{where}: [cart] {key} is missing")
    c = f"{where}: [cart]"
    length = _number(cart, "length", c, 0.2, 5.0, " m")
    width = _number(cart, "width", c, 0.2, 3.0, " m")
    grasp = _number(cart, "grasp_width", c, 0.05, 3.0, " m")
    axle = _number(cart, "axle_offset", c, 0.05, 5.0, " m")
    mass = _number(cart, "mass", c, 0.5, 500.0, " kg")
    handle_height = _number(cart, "handle_height", c, 0.1, 2.0, " m")
    wheel_radius = _number(cart, "wheel_radius", c, 0.02, 0.5, " m") if "wheel_radius" in cart else 0.06
    payloads = cart.get("payloads", [0.0])
    if (not isinstance(payloads, list) or not payloads
            or not all(isinstance(p, (int, float)) and not isinstance(p, bool) and 0 <= p <= 200 for p in payloads)):
        raise ProfileError(f"{c}: payloads must be a list of masses between 0 and 200 kg, got {payloads!r}")
    payload_at = cart.get("payload_position", [0.5 * length - axle + 0.1, 0.05, 0.35])
    if (not isinstance(payload_at, list) or len(payload_at) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in payload_at)):
        raise ProfileError(f"{c}: payload_position must be [x, y, z] in m from the axle's midpoint, got {payload_at!r}")
    if not (-axle <= payload_at[0] <= length - axle and abs(payload_at[1]) <= 0.5 * width):
        raise ProfileError(f"{c}: payload_position {payload_at} lies outside the footprint")
    r = f"{where}: [robot]"
    rb = {**_ROBOT_DEFAULTS, **robot}
    urdf = rb["urdf"]
    if not isinstance(urdf, str) or not urdf:
        raise ProfileError(f"{r}: urdf must name a URDF file, got {urdf!r}")
    urdf_path = (URDF_DIR / urdf) if (URDF_DIR / urdf).is_file() else (path.parent / urdf)
    if not urdf_path.is_file():
        raise ProfileError(f"{r}: urdf {urdf} not found (neither shipped nor beside the profile)")
    base_length = _number(rb, "base_length", r, 0.2, 3.0, " m")
    base_width = _number(rb, "base_width", r, 0.2, 3.0, " m")
    base_centre = _number(rb, "base_centre_offset", r, -1.0, 1.0, " m")
    joint1 = _number(rb, "joint1_offset", r, -1.0, 1.0, " m")
    link1 = _number(rb, "link1_length", r, 0.05, 2.0, " m")
    v_max = _number(rb, "max_speed", r, 0.05, 3.0, " m/s")
    w_max = _number(rb, "max_turn_rate", r, 0.1, 6.0, " rad/s")
    joint_limits = _joint_limits(rb.get("joint_limits", {}), r)

    # what cannot be built
    if grasp > width:
        raise ProfileError(f"{c}: grasp_width {grasp:g} m is wider than the cart ({width:g} m): the handle "
                           f"would lie outside the footprint")
    if axle > length:
        raise ProfileError(f"{c}: axle_offset {axle:g} m lies beyond the cart's front ({length:g} m from the handle)")
    for what, l_, w_ in (("[cart] length", length, width), ("[robot] base_length", base_length, base_width)):
        if l_ < w_:
            raise ProfileError(f"{where}: {what} {l_:g} m is shorter than the body is wide ({w_:g} m): "
                               f"give the footprint along the direction of travel")
    if not _ARM_HEIGHT_RANGE[0] <= handle_height <= _ARM_HEIGHT_RANGE[1]:
        raise ProfileError(f"{c}: handle_height {handle_height:g} m is outside the lift's reach "
                           f"({_ARM_HEIGHT_RANGE[0]:g} .. {_ARM_HEIGHT_RANGE[1]:g} m above the floor)")
    profile = Profile(
        name=name.strip(), source=str(path), digest=hashlib.sha256(path.read_bytes()).hexdigest()[:16],
        cart_length=length, cart_width=width, grasp_width=grasp, axle_offset=axle, cart_mass=mass,
        handle_height=handle_height, cart_wheel_radius=wheel_radius, payloads=tuple(float(p) for p in payloads),
        payload_position=tuple(float(v) for v in payload_at),
        urdf=urdf_path, base_length=base_length, base_width=base_width, base_centre_offset=base_centre,
        joint1_offset=joint1, link1_length=link1, joint_limits=joint_limits,
        limits=Limits(v_max=v_max, w_base_max=w_max),
    )
    _check_reach(profile, where)
    return profile


def _joint_limits(table, where: str) -> dict:
    if not isinstance(table, dict):
        raise ProfileError(f"{where}: joint_limits must be a table of joint = [lower, upper]")
    out = {}
    for joint, v in table.items():
        if joint not in _ARM_JOINTS:
            raise ProfileError(f"{where}: joint_limits: unknown joint '{joint}' (the arms': {', '.join(_ARM_JOINTS)})")
        ok = (isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                         and math.isfinite(x) for x in v) and v[0] < v[1])
        if not ok:
            raise ProfileError(f"{where}: joint_limits.{joint} must be [lower, upper] in rad, lower < upper, got {v!r}")
        out[joint] = (float(v[0]), float(v[1]))
    return out


def _check_reach(profile: Profile, where: str) -> None:
    """The arms must hold the handle in the centred pose, within their joint limits."""
    from cartpush._core import DualArm, UnreachableError

    try:
        urdf_arms = DualArm(str(profile.urdf))  # the pose against the URDF's limits, then the profile's
    except (RuntimeError, ValueError) as err:
        raise ProfileError(f"{where}: [robot] urdf {profile.urdf.name}: {str(err).splitlines()[0]}") from None
    try:
        q = urdf_arms.psi_to_q(profile.centred_psi)
    except UnreachableError:
        raise ProfileError(f"{where}: [cart] grasp_width {profile.grasp_width:g} m at link1_length "
                           f"{profile.link1_length:g} m is out of the arms' reach: they cannot hold the cart "
                           f"in the centred pose") from None
    lo, hi = profile.joint_limits_of(urdf_arms)
    for j, name in enumerate(_ARM_JOINTS):
        if not lo[j] <= q[j] <= hi[j]:
            raise ProfileError(f"{where}: the centred pose needs {name} at {q[j]:.3f} rad, outside its limits "
                               f"[{lo[j]:g}, {hi[j]:g}]: the arms cannot hold the cart in the centred pose")


def shipped_profiles() -> list[str]:
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


_ACTIVE: Profile | None = None


def active() -> Profile:
    """The process's profile (``paper`` until an entry point activates another)."""
    global _ACTIVE
    if _ACTIVE is None:
        _ACTIVE = load_profile(DEFAULT_PROFILE)
    return _ACTIVE


def activate(profile: Profile) -> Profile:
    """Make `profile` the process's; returns the one it replaces."""
    global _ACTIVE
    previous = active()
    _ACTIVE = profile
    return previous


def geometry() -> ChainGeometry:
    """The active profile's chain geometry."""
    return active().geometry
