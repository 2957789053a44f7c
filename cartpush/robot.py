"""The robot and cart descriptions shipped with the package, and the robot's constants."""

from __future__ import annotations

from pathlib import Path

from cartpush._core import DualArm

_URDF_DIR = Path(__file__).resolve().parent / "urdf"

#: URDF of the dual-arm mobile robot (base, linear stage, two 3-DoF SCARA arms).
ROBOT_URDF = _URDF_DIR / "cartpush_robot.urdf"
#: URDF of the platform cart with its handle.
CART_URDF = _URDF_DIR / "cart.urdf"

# The paper's numbers (profiles/paper.toml), for scripts written against them; the package
# itself reads the active profile (cartpush.profile.active()).
#: Virtual link 2 / truck half length L1 and trailer length L2 of the paper (m).
L1 = 0.35
L2 = 0.2
#: Grasp width L between the grippers on the paper cart's handle (m).
GRASP_WIDTH = 0.4
#: Centred push pose psi = (theta1, theta2, R, L) of the paper's robot and cart.
CENTRED_PSI = (0.0, 0.0, 0.45, GRASP_WIDTH)


def load_robot(urdf: str | Path | None = None) -> DualArm:
    """Load the dual-arm model: the active profile's robot (its URDF, with the profile's
    joint-limit overrides) unless ``urdf`` names a file."""
    if urdf is None:
        from cartpush.profile import active

        return active().load_arms()
    return DualArm(str(urdf))


def centred_psi() -> tuple[float, float, float, float]:
    """psi0 = (theta1, theta2, R, L) of the active profile's centred push pose."""
    from cartpush.profile import active

    return active().centred_psi
