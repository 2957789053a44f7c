"""Studies at scale: a SPEC of runs (``spec``), run in processes of their own on this
machine's cores or on a Ray cluster (``execute``), and what they found (``results``)."""

from cartpush.study.spec import Run, SpecError, load_spec
from cartpush.study.sweep import SweepResult, sweep

__all__ = ["Run", "SpecError", "SweepResult", "load_spec", "sweep"]
