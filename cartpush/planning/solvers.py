"""Solver configurations, selectable by name.

- ``ipopt``: the paper's configuration: CasADi + IPOPT (MUMPS), functions evaluated by
  CasADi's virtual machine, as in the paper's Python implementation.
- ``fatrop``: the default: FATROP, which exploits the stage structure of the OCP
  (Riccati-based linear algebra, the same filter interior-point method), on the NLP's
  functions generated as C and compiled once. The compiled library is cached under
  ``$CARTPUSH_CACHE`` (default ``~/.cache/cartpush``) by a hash of its source and the
  compiler flags (``$CARTPUSH_CFLAGS``, default ``-O2``), so a second run does not recompile.
  Warm solves (from the shifted previous solution) start the barrier low and keep the iterate
  where it is; cold solves use FATROP's defaults. Its Lagrangian Hessian leaves out the CBF
  rows' curvature (``no_hess``: a Gauss-Newton-like Hessian; the solution is the same KKT point,
  the Hessian four times cheaper).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from cartpush.planning.ocp import Ocp

SOLVER_NAMES = ("fatrop", "ipopt")
DEFAULT_SOLVER = "fatrop"
PAPER_SOLVER = "ipopt"


def cache_dir() -> Path:
    return Path(os.environ.get("CARTPUSH_CACHE", Path.home() / ".cache" / "cartpush"))


def _fatrop_options(ocp: Ocp, max_iter: int, warm: bool = False) -> dict:
    opts = {
        "structure_detection": "auto",
        "equality": ocp.equality,
        "fatrop.print_level": 0,
        "fatrop.max_iter": max_iter,
        "fatrop.tol": 1e-5,  # plenty for a receding horizon; 1e-8 makes FATROP stall at the noise floor
        "print_time": False,
        "error_on_fail": False,
    }
    if warm:
        # From the shifted previous solution the iterate is nearly optimal: start the barrier
        # low and do not push it away from its bounds (interior-point warm start).
        opts.update({"fatrop.mu_init": 1e-6, "fatrop.bound_push": 1e-8, "fatrop.bound_frac": 1e-8})
    return opts


def compiled_library(ocp: Ocp, tag: str) -> Path:
    """The NLP's functions as a shared library, generated and compiled on first use."""
    solver = ca.nlpsol(f"{tag}_gen", "fatrop", ocp.nlp_gn, _fatrop_options(ocp, 1))
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            solver.generate_dependencies(f"{tag}.c")
        finally:
            os.chdir(cwd)
        source = Path(tmp) / f"{tag}.c"
        flags = os.environ.get("CARTPUSH_CFLAGS", "-O2").split()
        digest = hashlib.sha256(source.read_bytes() + " ".join(flags).encode()).hexdigest()[:16]
        target = cache_dir() / f"{tag}_{digest}.so"
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            cc = os.environ.get("CC", "cc")
            partial = Path(tmp) / "out.so"
            subprocess.run([cc, *flags, "-fPIC", "-shared", str(source), "-o", str(partial)], check=True)
            shutil.move(str(partial), target)  # atomic within a filesystem: no half-written cache
    return target


class BufferedSolver:
    """An nlpsol called through CasADi's buffer interface: preallocated numpy arrays in and
    out, bound once, so a call converts nothing (the dict call's numpy -> DM conversions cost
    about 0.3 ms per solve for LF-MPC with N = 50). Called like the nlpsol with keywords;
    returns {"x", "f", "g", "lam_x", "lam_g"} as numpy arrays (copies)."""

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self._buffer, self._evaluate = fn.buffer()
        self._in = [np.zeros(fn.sparsity_in(i).nnz()) for i in range(fn.n_in())]
        self._out = [np.zeros(fn.sparsity_out(i).nnz()) for i in range(fn.n_out())]
        for i, a in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(a))
        for i, a in enumerate(self._out):
            self._buffer.set_res(i, memoryview(a))
        self._names_in = fn.name_in()
        self._names_out = fn.name_out()

    def __call__(self, **inputs) -> dict:
        unknown = set(inputs) - set(self._names_in)
        if unknown:
            raise ValueError(f"unknown solver inputs: {', '.join(sorted(unknown))}")
        for name, a in zip(self._names_in, self._in):
            np.copyto(a, np.ravel(inputs.get(name, 0.0)))  # ValueError on a wrong size
        self._evaluate()
        return {name: a.copy() for name, a in zip(self._names_out, self._out)}

    def stats(self) -> dict:
        """The last call's statistics (kept by the buffer's own memory)."""
        return self._buffer.stats()


def make_solver(ocp: Ocp, name: str = DEFAULT_SOLVER, max_iter: int = 100, warm: bool = False) -> BufferedSolver:
    """The solver `name` for `ocp`; `warm` gives FATROP's warm-start settings (used when the
    initial guess is the shifted previous solution; IPOPT, the paper's, is the same either way).
    Both are called through the same buffer interface, so their times compare like for like."""
    if name == "ipopt":
        opts = {
            "ipopt.print_level": 0,
            "ipopt.max_iter": max_iter,
            "ipopt.sb": "yes",
            "print_time": False,
            "error_on_fail": False,
        }
        return BufferedSolver(ca.nlpsol("mpc_ipopt", "ipopt", ocp.nlp, opts))
    if name == "fatrop":
        tag = f"cartpush_{ocp.model.name}_N{ocp.config.horizon}_obs{ocp.config.n_obs}"
        lib = str(compiled_library(ocp, tag))
        return BufferedSolver(ca.nlpsol("mpc_fatrop", "fatrop", lib, _fatrop_options(ocp, max_iter, warm)))
    raise ValueError(f"unknown solver '{name}' (choose from {', '.join(SOLVER_NAMES)})")
