"""The paper's reference-tracking experiment in the kinematic simulator: one planner on one
reference, closed loop, with the tracking error e = 2 |p_d - p_c|^2 + 0.5 (theta_d - theta_c)^2."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cartpush.planning.geometry import wrap
from cartpush.planning.kinematic_sim import KinematicSimulator
from cartpush.planning.mpc import MpcPlanner
from cartpush.planning.obstacles import ObstacleSet
from cartpush.planning.references import Reference
from cartpush.robot import load_robot
from cartpush.robot_interface import LocalPlan, chain_state

SETTLE_S = 8.0  # simulated after the reference ends
CUSP_SPEED = 0.03  # m/s: a reversal counts once the cart moves this fast the other way


def tracking_error(ref_pose, cart_pose) -> np.ndarray:
    ref_pose, cart_pose = np.asarray(ref_pose), np.asarray(cart_pose)
    dp = ref_pose[..., :2] - cart_pose[..., :2]
    dth = wrap(ref_pose[..., 2] - cart_pose[..., 2])
    return 2.0 * np.sum(dp * dp, axis=-1) + 0.5 * dth * dth


def count_cusps(t, cart) -> int:
    """Reversals of the cart's direction of travel (with hysteresis at CUSP_SPEED)."""
    v = np.sum(np.diff(cart[:, :2], axis=0) * np.column_stack([np.cos(cart[:-1, 2]), np.sin(cart[:-1, 2])]), axis=1)
    v /= np.diff(t)
    sign, cusps = 0, 0
    for vi in v:
        s = 1 if vi > CUSP_SPEED else (-1 if vi < -CUSP_SPEED else 0)
        if s and sign and s != sign:
            cusps += 1
        sign = s or sign
    return cusps


def lateral_slip(t, cart) -> np.ndarray:
    """Sideways speed of the cart centre (m/s). The cart's fixed wheels forbid it; the
    kinematic simulator does not, so a planner whose model lets the cart skid shows it here."""
    d = np.diff(cart[:, :2], axis=0)
    mid = cart[:-1, 2] + 0.5 * wrap(np.diff(cart[:, 2]))
    return np.abs(-np.sin(mid) * d[:, 0] + np.cos(mid) * d[:, 1]) / np.diff(t)


def _nearest(sets, body_pose, capsules, n) -> np.ndarray:
    """The n nearest obstacle points to a body (the union of its capsules, placed from its
    pose) over several obstacle sets (FCL for each capsule and set)."""
    from cartpush.planning.cbf import capsule_sdf_batch

    placed = [(cap, cap.centre(body_pose)) for cap in capsules]
    pts = np.vstack([s.nearest_points(c[:2], c[2], cap.half_length, cap.radius, n) for s in sets for cap, c in placed])
    if len(pts) > n:
        d = np.min([capsule_sdf_batch(c[:2], c[2], pts, cap.half_length, cap.radius) for cap, c in placed], axis=0)
        pts = pts[np.argsort(d)[:n]]
    return pts


class Stop(Exception):
    """Raised by a supervisor to end a run: the message says why and where."""


@dataclass
class TrackingRun:
    planner: str
    solver: str
    reference: Reference
    t: np.ndarray
    cart: np.ndarray
    base: np.ndarray
    arms: np.ndarray  # (n, 2) theta1, theta2
    ref_poses: np.ndarray
    error: np.ndarray
    solve_ms: np.ndarray
    actions: list[str] = field(default_factory=list)
    failure: str | None = None  # why the run ended early: the robot's failure or a supervisor's Stop
    references: list[tuple[float, Reference]] = field(default_factory=list)  # (from t, reference) followed
    modes: list[str] = field(default_factory=list)  # how each tick was solved (mpc.PlanResult.mode)

    def metrics(self) -> dict:
        finite = bool(np.all(np.isfinite(self.cart)) and np.all(np.isfinite(self.error)))
        e0 = float(self.error[0]) if finite else float("inf")
        late = self.t > min(5.0, self.t[-1] / 2)
        diverged = (not finite) or bool(np.max(self.error[late], initial=0.0) > 2.0 * max(e0, 0.5))
        failures = sum(a != "solved" for a in self.actions)
        final = float(self.error[-1]) if finite else float("inf")
        return {
            "ok": bool(not diverged and final < 0.25 and "stop" not in self.actions and self.failure is None),
            "planner": self.planner,
            "solver": self.solver,
            "reference": self.reference.name,
            "mean_error": float(np.mean(self.error)),
            "max_error": float(np.max(self.error)),
            "final_error": final,
            "cusps": count_cusps(self.t, self.cart),
            # a run stopped at its first tick has moved nowhere: no slip
            "cart_slip_max_mps": float(np.max(lateral_slip(self.t, self.cart), initial=0.0)) if finite else float("inf"),
            "diverged": diverged,
            "solve_ms_median": float(np.median(self.solve_ms)),
            "solve_ms_p95": float(np.percentile(self.solve_ms, 95)),
            "solver_failures": int(failures),
            # the ticks solved from no previous plan, and the real-time iteration's extra steps
            # and converged fall-backs (planning.rti)
            "cold_solves": sum(m == "cold" for m in self.modes),
            "rti_retries": sum(m.startswith("rti+") for m in self.modes),
            "converged_fallbacks": sum(m == "converged" for m in self.modes),
            "max_arm_deflection_rad": [float(np.max(np.abs(self.arms[:, 0]))), float(np.max(np.abs(self.arms[:, 1])))],
            "duration_s": float(self.t[-1]),
        }


def run_tracking(
    reference: Reference,
    planner: MpcPlanner,
    obstacles: ObstacleSet | None = None,
    pose_noise: float = 0.0,
    seed: int = 0,
    settle_s: float = SETTLE_S,
    progress=None,
    moving=None,
    plant=None,
    supervisor=None,
    observer=None,
) -> TrackingRun:
    """Closed loop on the robot interface: observe, plan at the planner's dt, carry out the
    first input, repeat. The planner sees `obstacles` (the map's), the robot's scan points
    and `moving(t, cart, base)` (pedestrians at time t; they are told the robot's poses:
    people make way). `plant(start_cart_pose)` makes the robot (the kinematic simulator by
    default; ``sim.push_plant.MujocoPushPlant`` for the dynamic one).
    `supervisor(t, state, obs, t_in_reference, robot)` may return a new Reference to follow
    from t on (a re-plan: the planner keeps its plan as the next tick's start) or raise Stop; `observer(t, state, obs, result, robot)` sees every
    tick once planned (a recording, a ROS node's topics)."""
    dt, n = planner.config.dt, planner.config.horizon
    model, geom = planner.model, planner.model.geom
    rng = np.random.default_rng(seed)
    robot = (plant or KinematicSimulator.from_cart_pose)(reference.start_pose)
    arm = load_robot()
    planner.reset()
    t_ref = 0.0  # when the reference being followed began
    followed = [(0.0, reference)]
    t_log, cart, base, arms, refs, solve_ms, actions, modes = [], [], [], [], [], [], [], []
    failure = None
    k = 0
    try:
        while True:
            t = k * dt
            obs = robot.observe()
            try:
                state = chain_state(obs, arm, geom)
            except ValueError as err:  # on a robot: a safe stop
                failure = f"arms out of reach at t = {t:.2f} s: {err}"
                break
            true_cart, true_base = robot.truth() or (state.cart, state.base)
            t_log.append(t)
            cart.append(np.asarray(true_cart, dtype=float))
            base.append(np.asarray(true_base, dtype=float))
            arms.append(state.psi[:2].copy())
            refs.append(reference.at(t - t_ref))
            if robot.failure:
                failure = robot.failure
                break
            if t >= t_ref + reference.duration + settle_s - 1e-9 or not np.all(np.isfinite(state.base)):
                break
            if supervisor is not None:
                try:
                    new = supervisor(t, state, obs, t - t_ref, robot)
                except Stop as stop:
                    failure = str(stop)
                    break
                if new is not None:
                    # the planner keeps its plan: the next tick starts from it (the RTI's step is
                    # checked and falls back to a converged solve), not from a cold solve
                    reference, t_ref = new, t
                    followed.append((t, new))
            x = state.model_state(model)
            if pose_noise > 0:
                x[:2] += rng.normal(0.0, pose_noise, 2)
                x[2] += rng.normal(0.0, pose_noise / 2)
            cart_pts = base_pts = None
            sets = [o for o in (obstacles, ObstacleSet.from_scan(obs.scan, state.cart[:2]) if len(obs.scan) else None,
                                ObstacleSet(points=moving(t, state.cart, state.base)) if moving is not None else None)
                    if o is not None and len(o)]
            if sets:
                cart_caps, base_caps = geom.capsules
                cart_pts = _nearest(sets, x[:3], cart_caps, planner.config.n_obs)
                base_pts = _nearest(sets, model.base_pose(x), base_caps, planner.config.n_obs)
            result = planner.plan(x, reference.window(t - t_ref, n, dt), cart_pts, base_pts)
            solve_ms.append(result.solve_ms)
            actions.append(result.action)
            modes.append(result.mode)
            if observer is not None:
                observer(t, state, obs, result, robot)
            robot.execute(LocalPlan(model, np.asarray(result.u, dtype=float), dt))
            k += 1
            if progress is not None:
                progress(k, int(round((t_ref + reference.duration + settle_s) / dt)))
    finally:  # a robot is left safe whatever ended the run (Ctrl-C included)
        robot.stop()
        robot.close()
    cart, refs = np.array(cart), np.array(refs)
    return TrackingRun(
        planner.name,
        planner.solver_name,
        reference,
        np.array(t_log),
        cart,
        np.array(base),
        np.array(arms),
        refs,
        tracking_error(refs, cart),
        np.array(solve_ms) if solve_ms else np.full(1, np.nan),
        actions,
        failure,
        followed,
        modes,
    )
