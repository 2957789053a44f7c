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


def make_solver(ocp: Ocp, name: str = DEFAULT_SOLVER, max_iter: int = 100, warm: bool = False) -> ca.Function:
    """The solver `name` for `ocp`; `warm` gives FATROP's warm-start settings (used when the
    initial guess is the shifted previous solution; IPOPT, the paper's, is the same either way)."""
    if name == "ipopt":
        opts = {
            "ipopt.print_level": 0,
            "ipopt.max_iter": max_iter,
            "ipopt.sb": "yes",
            "print_time": False,
            "error_on_fail": False,
        }
        return ca.nlpsol("mpc_ipopt", "ipopt", ocp.nlp, opts)
    if name == "fatrop":
        tag = f"cartpush_{ocp.model.name}_N{ocp.config.horizon}_obs{ocp.config.n_obs}"
        return ca.nlpsol("mpc_fatrop", "fatrop", str(compiled_library(ocp, tag)), _fatrop_options(ocp, max_iter, warm))
    raise ValueError(f"unknown solver '{name}' (choose from {', '.join(SOLVER_NAMES)})")
