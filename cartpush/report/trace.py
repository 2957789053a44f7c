"""A run's time series beside its metrics.json: ``trace.npz``, the arrays its figures are
drawn from. A study that runs the commands in other processes, or on other machines
(``cartpush bench``), draws its own figures from them."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np

TRACE = "trace.npz"


def write_trace(folder: str | Path, **arrays) -> str:
    """The arrays (None ones left out) as ``folder/trace.npz``; its name, for the metrics."""
    np.savez(Path(folder) / TRACE, **{k: np.asarray(v, dtype=float) for k, v in arrays.items() if v is not None})
    return TRACE


def read_trace(folder: str | Path, **fields) -> SimpleNamespace:
    """The run's arrays as attributes (``run.t``, ``run.cart``, ...), with `fields` beside them."""
    with np.load(Path(folder) / TRACE) as data:
        return SimpleNamespace(**{k: data[k] for k in data.files}, **fields)
