"""The real-time iteration (Diehl's RTI) for the planners' OCP: per planning tick one
Gauss-Newton SQP step from the shifted previous solution, its QP solved by cartpush's own
Riccati interior-point solver (``_core.RiccatiQp``, C++), instead of FATROP's converged solve.

The QP of a step at the guess w (states and inputs of every stage), in the step dz:

    min  sum_k 1/2 dz_k' H_k dz_k + grad_k' dz_k       (H_k: the cost's Hessian, no constraint curvature)
    s.t. dx_{k+1} = A_k dx_k + B_k du_k + F(x_k, u_k) - x_{k+1},   dx_0 = x_init - x_0,
         lbg - g(w) <= dg/dz dz <= ubg - g(w)            (the path and CBF rows)
         lbw - w <= dz <= ubw - w                         (where a bound is finite)

Its data come from one generated, compiled function (``rti_linearization``, built from the
same stage functions as the NLP's derivatives, see ``solvers.nlp_functions``), laid out as
the QP solver reads it, so a tick converts nothing. The step is taken whole; the next tick
linearises again at the shifted result.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from cartpush import _core
from cartpush.planning.ocp import Ocp, cbf_rows

QP_MAX_ITER = 50
QP_TOL = 1e-7
# The multipliers start at QP_MU0 / slack. A tick's QP starts at the shifted plan, near its
# solution, where starting the barrier low saves iterations: on 40 QPs captured from the
# benchmark's run 4.6 a QP at 1e-2 against 5.9 at 1 (4.3 at 1e-3, max 6), all solved.
QP_MU0 = 1e-2
# A side of the QP's inequalities whose margin at the shifted plan is QP_SCREEN or more is left
# out of the QP, checked at its solution and put in (the QP solved again) if violated: the
# solution is the whole QP's either way. Far from obstacles most CBF rows are far from active;
# on the benchmark's 543 QPs (40 posts, 10 points a capsule) 4 % of the sides stay in, none
# left out was ever violated, and a QP takes 0.21 ms instead of 0.80 (margins in the rows'
# own units: metres for the CBF rows, radians for the arms, the inputs' for their bounds).
QP_SCREEN = 0.1
# An RTI step is accepted when no constraint of the NLP is violated by more than this at the
# new iterate (m for the gaps and the CBF rows, rad for the arms); else RETRIES more steps,
# then a converged solve.
VIOLATION_TOL = 1e-3
RETRIES = 2


def _stage_rows(ocp: Ocp) -> tuple[list[np.ndarray], np.ndarray]:
    """The rows of g that are stage k's path (and CBF) rows, and the terminal rows."""
    nx, n = ocp.model.nx, ocp.config.horizon
    n_path = ocp.stage_derivatives[True]["hess"].size1_in(5)
    rows, row = [], 0
    for k in range(n):
        row += nx + (nx if k == 0 else 0)  # the gap rows, and the initial condition at k = 0
        n_rows = n_path + (cbf_rows(ocp.model, ocp.config) if k < ocp.cbf_stages else 0)
        rows.append(np.arange(row, row + n_rows))
        row += n_rows
    return rows, np.arange(row, ocp.lbg.size)


def _bounded(ocp: Ocp) -> tuple[list[np.ndarray], np.ndarray]:
    """Per stage, the entries of z_k = (x_k, u_k) with a finite bound (x_0 is the measurement:
    not among them), and those of x_N."""
    nx, nu, n = ocp.model.nx, ocp.model.nu, ocp.config.horizon
    finite = np.isfinite(ocp.lbw) | np.isfinite(ocp.ubw)
    stages = [np.flatnonzero(finite[k * (nx + nu) : (k + 1) * (nx + nu)]) for k in range(n)]
    stages[0] = stages[0][stages[0] >= nx]
    return stages, np.flatnonzero(finite[n * (nx + nu) :])


def linearization(ocp: Ocp) -> ca.Function:
    """(w, p, lbw, ubw, lbg, ubg) -> the QP of one step, dense and laid out as RiccatiQp
    reads it: per-stage blocks transposed side by side, so that CasADi's column-major order is
    the row-major (N, rows, cols) array of the blocks."""
    model, cfg, derivs = ocp.model, ocp.config, ocp.stage_derivatives
    nx, nu, n = model.nx, model.nu, cfg.horizon
    nz = nx + nu
    w, p = ca.MX.sym("w", ocp.n_w), ca.MX.sym("p", ocp.nlp["p"].shape[0])
    lbw, ubw = ca.MX.sym("lbw", ocp.n_w), ca.MX.sym("ubw", ocp.n_w)
    lbg, ubg = ca.MX.sym("lbg", ocp.lbg.size), ca.MX.sym("ubg", ocp.lbg.size)
    xs, us, refs, pc, pb = ocp.stage_pieces(w, p)
    path_rows, head_rows = _stage_rows(ocp)
    bounded, bounded_n = _bounded(ocp)
    n_path = derivs[True]["hess"].size1_in(5)
    n_gap = derivs[True]["hess"].size1_in(4)
    A, B, b, H, h, G, lg, ug = [], [], [], [], [], [], [], []
    for k in range(n):
        d = derivs[k < ocp.cbf_stages]
        fk, path_k, jf, jpath = d["jac"](xs[k], us[k], pc, pb)
        A.append(jf[:, :nx].T)
        B.append(jf[:, nx:].T)
        b.append(fk - xs[k + 1])
        H.append(derivs[True]["hess"](xs[k], us[k], refs[k], 1.0, ca.MX(n_gap, 1), ca.MX(n_path, 1)))
        h.append(derivs[False]["grad"](xs[k], us[k], refs[k], pc, pb, 1.0, ca.MX(n_gap, 1), ca.MX(n_path, 1)))
        z = w[k * nz : (k + 1) * nz]
        sel = bounded[k]
        select = ca.DM(np.eye(nz)[sel]) if sel.size else ca.DM(0, nz)
        G.append(ca.vertcat(jpath, select).T)
        lo, hi = lbw[k * nz : (k + 1) * nz], ubw[k * nz : (k + 1) * nz]
        rows = path_rows[k]
        # the bounded entries picked by index: a product with the selection matrix would put
        # 0 x inf = NaN into every row beside an unbounded entry (x, y, theta), and a NaN bound
        # binds nothing
        lg.append(ca.vertcat(lbg[rows] - path_k, (lo - z)[sel.tolist()]))
        ug.append(ca.vertcat(ubg[rows] - path_k, (hi - z)[sel.tolist()]))
    x_n = xs[n]
    t = derivs[True]
    n_head = t["terminal_hess"].size1_in(3)
    head = model.arm_inequality(x_n) if n_head else ca.MX(0, 1)
    select_n = ca.DM(np.eye(nx)[bounded_n]) if bounded_n.size else ca.DM(0, nx)
    GN = ca.vertcat(t["terminal_jac"](x_n) if n_head else ca.MX(0, nx), select_n)
    lo_n, hi_n = lbw[n * nz :], ubw[n * nz :]
    outputs = {
        "x0": p[:nx] - xs[0],
        "A": ca.horzcat(*A), "B": ca.horzcat(*B), "b": ca.horzcat(*b),
        "H": ca.horzcat(*H), "h": ca.horzcat(*h),
        "HN": t["terminal_hess"](x_n, refs[n], 1.0, ca.MX(n_head, 1)),
        "hN": t["terminal_grad"](x_n, refs[n], 1.0, ca.MX(n_head, 1)),
        "G": ca.horzcat(*G), "lg": ca.vertcat(*lg), "ug": ca.vertcat(*ug),
        "GN": GN.T,
        "lgN": ca.vertcat(lbg[head_rows] - head, (lo_n - x_n)[bounded_n.tolist()]),
        "ugN": ca.vertcat(ubg[head_rows] - head, (hi_n - x_n)[bounded_n.tolist()]),
    }
    dense = {k: ca.densify(v) for k, v in outputs.items()}
    return ca.Function("rti_linearization", [w, p, lbw, ubw, lbg, ubg], list(dense.values()),
                       ["w", "p", "lbw", "ubw", "lbg", "ubg"], list(dense.keys()))


def violation(ocp: Ocp) -> ca.Function:
    """(w, p, lbw, ubw, lbg, ubg) -> the largest violation of any constraint of the NLP at w:
    the dynamics' gaps, the initial condition, the path and CBF rows, the bounds (0 when w is
    feasible). An RTI step is accepted when this is within VIOLATION_TOL."""
    w, p = ca.MX.sym("w", ocp.n_w), ca.MX.sym("p", ocp.nlp["p"].shape[0])
    lbw, ubw = ca.MX.sym("lbw", ocp.n_w), ca.MX.sym("ubw", ocp.n_w)
    lbg, ubg = ca.MX.sym("lbg", ocp.lbg.size), ca.MX.sym("ubg", ocp.lbg.size)
    g = ca.Function("g", [ocp.nlp["x"], ocp.nlp["p"]], [ocp.nlp["g"]])(w, p)
    # each side's excess, then the largest, without stacking all four first (7 % of the check)
    worst = ca.fmax(ca.fmax(ca.mmax(ca.fmax(lbg - g, g - ubg)), ca.mmax(ca.fmax(lbw - w, w - ubw))), 0.0)
    return ca.Function("rti_violation", [w, p, lbw, ubw, lbg, ubg], [worst],
                       ["w", "p", "lbw", "ubw", "lbg", "ubg"], ["violation"])


def qp_rows(ocp: Ocp) -> list[int]:
    """The QP's inequality rows per stage (N + 1 entries)."""
    path_rows, head_rows = _stage_rows(ocp)
    bounded, bounded_n = _bounded(ocp)
    return [r.size + s.size for r, s in zip(path_rows, bounded)] + [head_rows.size + bounded_n.size]


class RealTimeIteration:
    """Called like a solver of ``solvers.make_solver``: (x0, p, lbx, ubx, lbg, ubg) -> {"x"},
    one SQP step from x0, checked: a step whose QP is not solved, or after which a constraint
    of the NLP is violated by more than VIOLATION_TOL (the linearisation did not hold: an
    obstacle jumped, a new reference), is followed by up to RETRIES more steps, and then by a
    converged solve (`converged`: FATROP, warm) from x0. ``stats()`` says which it was
    (``mode``: "rti", "rti+1", ..., "converged") and whether it succeeded."""

    def __init__(self, ocp: Ocp, linearize, check, converged):
        self.ocp = ocp
        self.linearize = linearize  # a BufferedSolver of `linearization(ocp)`, compiled
        self.check = check  # a BufferedSolver of `violation(ocp)`, compiled
        check.share_inputs(linearize)  # a tick's data copied in once; both read the iterate w
        self._data = linearize.inputs  # w, p, lbw, ubw, lbg, ubg
        self.converged = converged  # FATROP's warm solver of the same problem
        self.nx, self.nu, self.n = ocp.model.nx, ocp.model.nu, ocp.config.horizon
        self.qp = _core.RiccatiQp(self.nx, self.nu, qp_rows(ocp))
        nz = self.nx + self.nu
        self._z0, self._zn0 = np.zeros((self.n, nz)), np.zeros(self.nx)
        self._stats: dict = {}
        self._args: tuple | None = None  # the QP's arguments: views of the linearisation's buffers

    def step(self, w: np.ndarray) -> tuple[np.ndarray | None, dict]:
        """One Gauss-Newton step from w on the tick's data (set by the call): the new iterate
        (None if its QP failed; the linearisation's input array, overwritten by the next step)
        and the QP's word."""
        n, nx, nu = self.n, self.nx, self.nu
        nz = nx + nu
        iterate = self._data["w"]
        if w is not iterate:
            np.copyto(iterate, w)
        q = self.linearize.evaluate()
        if self._args is None or self._args[0] is not q["x0"]:  # views of its buffers, made once
            self._args = (q["x0"], q["A"].reshape(n, nx, nx), q["B"].reshape(n, nx, nu), q["b"].reshape(n, nx),
                          q["H"].reshape(n, nz, nz), q["h"].reshape(n, nz), q["HN"].reshape(nx, nx), q["hN"],
                          q["G"].reshape(-1, nz), q["lg"], q["ug"], q["GN"].reshape(-1, nx), q["lgN"], q["ugN"],
                          self._z0, self._zn0)
        res = self.qp.solve(*self._args, max_iter=QP_MAX_ITER, tol=QP_TOL, mu0=QP_MU0, screen=QP_SCREEN)
        info = {"return_status": res["status"], "iter_count": res["iterations"]}
        if not res["success"]:
            return None, info
        iterate[: n * nz] += res["z"].ravel()
        iterate[n * nz :] += res["zN"]
        return iterate, info

    def __call__(self, x0, p, lbx, ubx, lbg, ubg) -> dict:
        data = self._data
        for name, value in (("w", x0), ("p", p), ("lbw", lbx), ("ubw", ubx), ("lbg", lbg), ("ubg", ubg)):
            np.copyto(data[name], np.ravel(value))  # ValueError on a wrong size
        w, qp_iters, worst = data["w"], 0, None
        for attempt in range(1 + RETRIES):
            w, info = self.step(w)
            qp_iters += info["iter_count"]
            if w is None:
                break
            worst = float(self.check.evaluate()["violation"][0])  # at w, on the same data
            if worst <= VIOLATION_TOL:
                self._stats = {"success": True, "return_status": info["return_status"], "iter_count": qp_iters,
                               "mode": "rti" if attempt == 0 else f"rti+{attempt}", "violation": worst}
                return {"x": w.copy()}
        sol = self.converged(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        stats = self.converged.stats()
        self._stats = {"success": bool(stats.get("success", False)),
                       "return_status": f"converged: {stats.get('return_status')}",
                       "iter_count": qp_iters + int(stats.get("iter_count", 0)), "mode": "converged",
                       "violation": worst}
        return {"x": sol["x"]}

    def stats(self) -> dict:
        return self._stats
