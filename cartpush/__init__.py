"""cartpush: maneuverable planning and adaptive control for dual-arm robot cart-pushing.

The public API. The C++ core lives in the private extension ``cartpush._core``; what
is re-exported here is what robot scripts use.
"""

from importlib.metadata import PackageNotFoundError, version

from cartpush._core import (
    CONTROLLER_NAMES,
    Controller,
    DualArm,
    JointLimitError,
    LocalPlant,
    UnreachableError,
    cart_pose_from_psi,
    gripper_pose_from_psi,
    psi_from_grippers,
    virtual_jacobian,
    wrap_angle,
)
from cartpush.control import make_controller
from cartpush.robot import CART_URDF, ROBOT_URDF, load_robot

try:
    __version__ = version("cartpush")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0"

__all__ = [
    "CART_URDF",
    "CONTROLLER_NAMES",
    "Controller",
    "DualArm",
    "JointLimitError",
    "LocalPlant",
    "ROBOT_URDF",
    "UnreachableError",
    "__version__",
    "cart_pose_from_psi",
    "gripper_pose_from_psi",
    "load_robot",
    "make_controller",
    "psi_from_grippers",
    "virtual_jacobian",
    "wrap_angle",
]
