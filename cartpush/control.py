"""The arm controllers (C++), by name, with the paper's parameters as defaults."""

from __future__ import annotations

from cartpush._core import CONTROLLER_NAMES, Controller, DualArm, LocalPlant
from cartpush.robot import load_robot

#: Control rate of the paper's adaptive controller (Hz).
PAPER_RATE_HZ = 3000.0


def make_controller(name: str, arm: DualArm | None = None, **params: float) -> Controller:
    """Make the controller ``name`` (one of :data:`CONTROLLER_NAMES`: ``gob`` is the
    paper's, ``leso`` the same with a linear ESO, ``pd``, ``pd+l``, ``dpd`` and ``mrac``
    the baselines) for ``arm`` (the shipped robot by default). ``params`` override the
    defaults by name (``Controller.parameters`` lists them); an unknown name or an
    invalid value raises ``ValueError``."""
    return Controller(name, arm if arm is not None else load_robot(), **params)


__all__ = ["CONTROLLER_NAMES", "Controller", "LocalPlant", "PAPER_RATE_HZ", "make_controller"]
