"""The receding-horizon planner around one OCP: warm start from the shifted previous
solution, and the failure policy.

Every tick the solver's status is checked. A failed, non-finite or late solution is never
executed: the shifted previous plan is used for at most ``max_fallback`` ticks, then the
robot stops (zero velocities); after a failure the next solve starts cold.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from cartpush.planning.geometry import wrap
from cartpush.planning.models import ReducedModel, make_model
from cartpush.planning.ocp import OcpConfig, build_ocp
from cartpush.planning.solvers import DEFAULT_SOLVER, make_solver

@dataclass(frozen=True)
class PlannerSpec:
    """A planner of the paper: its reduced-order model and what it changes of the paper's cost."""

    model: str  # planning.models.make_model's name
    # OcpConfig.r_reverse where the config leaves it None. LF-MPC's 10 is beyond the paper:
    # under the paper's cost it reaches the static U-turn pose behind it with a cusp, backing up
    # for a tick to swing the arms round; 10 is the least of 2, 10 that keeps that pose free of
    # the cusp. The baselines keep the paper's cost (0): with 10 NMPC and WB-MPC no longer reach
    # the U-turn pose, which they do by reversing.
    r_reverse: float = 0.0


#: Planner names of the command line and the paper.
PLANNERS = {
    "nmpc": PlannerSpec("unicycle"),
    "wb-mpc": PlannerSpec("whole_body"),
    "tt-mpc": PlannerSpec("truck_trailer"),
    "lf-mpc": PlannerSpec("leader_follower", r_reverse=10.0),
}


RECOVERY_PER_STAGE = 0.05  # rad per stage back into the arm bounds from outside them
COLD_START_SPEED = 0.1  # m/s in the initial guess of a cold solve


# A robot does not wait for its planner: a solve that fails runs to the iteration cap, and 100
# iterations took 353 ms in a hardware-in-the-loop run, longer than the runtime's plan timeout
# (0.3 s) - the robot stopped for a stale plan. LF-MPC's successful solves took 4 iterations
# (median) and at most 14 on the shipped scenarios, so 25 leaves nearly twice that and ends
# a failing solve (~90 ms) within the 0.1 s planning period, when the fallback plan takes over.
REAL_TIME_MAX_ITER = 25

# LF-MPC's reversal penalty (OcpConfig.r_reverse) is a preference, not worth a trap: among
# dense posts (the planner-speed benchmark's sharp sine, 10 CBF points per capsule) the plan
# that would back up round a post crept forward instead and the cart wedged itself between
# posts (225 of 540 solves failed, mean error 5.2 against 0.03 under the paper's cost). After
# a failed solve the next ticks are planned with reversing free.
REVERSE_RELEASE_TICKS = 5  # 0.5 s; 20 passes the posts too but puts back the crowded hall's cusps


@dataclass
class PlanResult:
    u: np.ndarray  # the input to execute now (model inputs)
    action: str  # "solved", "fallback" or "stop"
    status: str  # the solver's word on this tick
    solve_ms: float
    x_plan: np.ndarray | None  # (N+1, nx) predicted states of the executed plan
    # how the tick was solved: "cold" (no plan to start from: the first tick, after a failure),
    # "warm" (from the shifted plan); the RTI's own words: "rti", "rti+1" ... (more steps),
    # "converged" (its fall-back)
    mode: str = "warm"


class MpcPlanner:
    def __init__(
        self,
        planner: str,
        solver: str = DEFAULT_SOLVER,
        config: OcpConfig = OcpConfig(),
        max_fallback: int = 5,
        deadline_ms: float | None = None,
        max_iter: int = 100,
        reverse_release_ticks: int = REVERSE_RELEASE_TICKS,
    ):
        if planner not in PLANNERS:
            raise ValueError(f"unknown planner '{planner}' (choose from {', '.join(PLANNERS)})")
        self.name = planner
        self.solver_name = solver
        spec = PLANNERS[planner]
        self.model: ReducedModel = make_model(spec.model)
        if config.r_reverse is None:
            config = replace(config, r_reverse=spec.r_reverse)
        self.config = config
        self.ocp = build_ocp(self.model, config)
        self.cold_solver = make_solver(self.ocp, solver, max_iter=max_iter)
        self.warm_solver = make_solver(self.ocp, solver, max_iter=max_iter, warm=True)
        self.solver = self.cold_solver  # the one used last
        self.max_fallback = max_fallback
        self.deadline_ms = deadline_ms
        self.reverse_release_ticks = reverse_release_ticks
        self.failures = 0
        self.reset()

    def reset(self) -> None:
        self._plan: tuple[np.ndarray, np.ndarray] | None = None  # (xs, us) last good or shifted
        self._fallbacks = 0
        self._warm = False
        self._free_reversal = 0  # ticks left with reversing free (after a failed solve)

    # ------------------------------------------------------------------ one tick
    def plan(self, x: np.ndarray, ref: np.ndarray, cart_points=None, base_points=None) -> PlanResult:
        """x: model state now; ref: (N+1, 3) reference cart poses over the horizon."""
        x = np.asarray(x, dtype=float)
        ref = np.array(ref, dtype=float)
        # Reference headings continuous along the horizon and next to the current heading.
        d = np.unwrap(ref[:, 2] - x[2])
        d += wrap(d[0]) - d[0]
        ref[:, 2] = x[2] + d
        free = self._free_reversal > 0
        self._free_reversal = max(0, self._free_reversal - 1)
        p = self.ocp.parameters(x, ref, cart_points, base_points, free_reversal=free)
        warm = self._warm and self._plan is not None and len(self._plan[1]) == self.config.horizon
        w0 = self._initial_guess(x)
        self.solver = self.warm_solver if warm else self.cold_solver
        t0 = time.perf_counter()
        lbw, ubw, lbg, ubg = self.ocp.bounds_from(x, RECOVERY_PER_STAGE)
        sol = self.solver(x0=w0, p=p, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
        solve_ms = (time.perf_counter() - t0) * 1e3
        stats = self.solver.stats()
        status = str(stats.get("return_status", stats.get("success")))
        w = np.asarray(sol["x"], dtype=float).ravel()
        good = bool(stats.get("success", False)) and np.all(np.isfinite(w))
        if good and self.deadline_ms is not None and solve_ms > self.deadline_ms:
            good, status = False, f"late ({solve_ms:.1f} ms > {self.deadline_ms:.1f} ms)"
        mode = stats.get("mode", "warm") if warm else "cold"
        return self._accept(w, solve_ms, status, mode) if good else self._fail(solve_ms, status, mode)

    def _accept(self, w: np.ndarray, solve_ms: float, status: str, mode: str) -> PlanResult:
        xs, us = self.ocp.unpack(w)
        self._plan = (xs, us)
        self._fallbacks = 0
        self._warm = True
        return PlanResult(us[0].copy(), "solved", status, solve_ms, xs, mode)

    def _fail(self, solve_ms: float, status: str, mode: str = "warm") -> PlanResult:
        self.failures += 1
        self._free_reversal = self.reverse_release_ticks
        self._warm = False  # the next solve starts cold
        if self._plan is not None and self._fallbacks < self.max_fallback:
            self._fallbacks += 1
            xs, us = self._plan
            self._plan = (xs[1:], us[1:]) if len(us) > 1 else None
            if self._plan is not None:
                return PlanResult(self._plan[1][0].copy(), "fallback", status, solve_ms, self._plan[0], mode)
        self._plan = None
        return PlanResult(np.zeros(self.model.nu), "stop", status, solve_ms, None, mode)

    def _initial_guess(self, x: np.ndarray) -> np.ndarray:
        n = self.config.horizon
        if self._warm and self._plan is not None and len(self._plan[1]) == n:
            xs, us = self._plan  # shift by one stage, repeat the last
            xs = np.vstack([xs[1:], xs[-1:]])
            us = np.vstack([us[1:], us[-1:]])
            xs[0] = x
        else:
            xs = np.tile(x, (n + 1, 1))
            us = np.zeros((n, self.model.nu))
            # a little forward speed: with v = 0 a car-like model (TT) cannot feel its steering,
            # and the problem is degenerate at the guess (the first input is a speed in every model)
            us[:, 0] = COLD_START_SPEED
        return self.ocp.pack(xs, us)
