"""The arm controllers (C++), by name, with the paper's parameters as defaults."""

from __future__ import annotations

import json
import math
from pathlib import Path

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


def load_params(path: str | Path, controller: str) -> dict[str, float]:
    """A controller's parameters from a JSON file: ``{"name": value, ...}``, or what ``cartpush
    tune`` writes (best.json: ``{"controller": NAME, "params": {...}, ...}``, whose controller
    must be `controller`). Every name must be one of the controller's parameters and every
    value a number the controller accepts. ValueError naming the file and the problem."""
    from cartpush.documents import read_document

    path = Path(path)
    data = read_document(path, json.loads, (json.JSONDecodeError,), "JSON", ValueError, "controller parameters",
                         "controller parameters")
    if isinstance(data, dict) and "params" in data:
        if data.get("controller", controller) != controller:
            raise ValueError(f"{path}: parameters of {data.get('controller')!r}, not of {controller!r}")
        data = data["params"]
    if not isinstance(data, dict):
        raise ValueError(f"{path}: controller parameters are an object of name: number")
    known = make_controller(controller).parameters
    for name, value in data.items():
        if name not in known:
            raise ValueError(f"{path}: {controller} has no parameter '{name}' (it has {', '.join(known)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{path}: {name} must be a finite number, got {value!r}")
    try:
        make_controller(controller, **data)  # the controller's own checks (signs, bounds)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    return {k: float(v) for k, v in data.items()}


__all__ = ["CONTROLLER_NAMES", "Controller", "LocalPlant", "PAPER_RATE_HZ", "load_params", "make_controller"]
