"""``cartpush bench``: every experiment of the paper that the package implements, as a
Markdown report with PNG figures and a metrics.json."""

from __future__ import annotations

import math
import os
import platform
import time
from pathlib import Path

from cartpush.experiments.control_bench import control_runs, control_section
from cartpush.experiments.corridor_sweep import corridor_runs, corridor_section, plot_corridor_sweep
from cartpush.experiments.navigation_bench import FRAMEWORK_COLOURS, navigation_runs, navigation_section
from cartpush.experiments.plan import BenchPlan, outcomes
from cartpush.planning.references import GENERATORS
from cartpush.planning.solvers import DEFAULT_SOLVER
from cartpush.report.files import write_metrics
from cartpush.report.plots import plot_tracking_grid
from cartpush.study.execute import finished, run_dir, run_jobs
from cartpush.study.spec import Run


def tracking_runs(plan: BenchPlan) -> dict:
    """(simulation, planner, reference) -> the ``cartpush track`` run: every planner on every
    reference (the paper's motion-planning experiment), in the kinematic simulator (the cart's
    axle free to slide) and on the MuJoCo robot and cart (the wheels holding; the arms under GOB)."""
    return {(sim, p, r): Run("track", {"planner": p, "reference": r, "simulation": sim, "solver": plan.solver})
            for sim in plan.simulations for p in plan.planners for r in plan.references}


def tracking_section(runs: dict, outcomes: dict, simulation: str) -> tuple[list[dict], dict]:
    """The table's rows (a run that ended in an error: ok false and its error as `why`) and
    reference -> the runs' traces, for the figure."""
    rows, by_reference = [], {}
    for (sim, planner, reference) in (k for k in runs if k[0] == simulation):
        o = outcomes[(sim, planner, reference)]
        if o.metrics is None:
            rows.append({"planner": planner, "reference": reference, "simulation": sim, "ok": False,
                         "why": o.error or "no result"})
            continue
        rows.append(o.metrics)
        by_reference.setdefault(reference, []).append(o.trace(planner=planner, reference=GENERATORS[reference]()))
    return rows, by_reference


def _markdown_table(rows: list[dict], columns: list[str]) -> str:
    def fmt(v):
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.4g}"
        return "" if v is None else str(v)

    head = "| " + " | ".join(columns) + " |\n|" + "---|" * len(columns) + "\n"
    return head + "".join("| " + " | ".join(fmt(r.get(c)) for c in columns) + " |\n" for r in rows)


def _ratio_sentence(rows: list[dict]) -> str:
    """Ours (gob) against the best baseline at the heaviest payload (a run that did not
    finish scores as infinitely bad)."""
    def rmse(r):
        return r["rmse_rad"] if r.get("rmse_rad") is not None else math.inf

    if not rows:
        return ""
    heavy = max(r["payload_kg"] for r in rows)
    at = [r for r in rows if r["payload_kg"] == heavy]
    ours = next((r for r in at if r["controller"] == "gob"), None)
    baselines = [r for r in at if r["controller"] in ("pd", "pd+l", "dpd", "mrac")]
    if ours is None or not baselines:
        return ""
    base = min(baselines, key=rmse)
    ratio = rmse(ours) / rmse(base) if math.isfinite(rmse(base)) else math.nan
    return (f"At {heavy:g} kg: gob {rmse(ours):.4f} rad against the best baseline, {base['controller']}, "
            f"{rmse(base):.4f} rad: ratio **{ratio:.2f}**.")


def run_profile_bench(out: Path, profiles, progress=None, **study) -> dict:
    """The profile study (cartpush.experiments.profile_bench) as report.md and metrics.json."""
    from cartpush.experiments.profile_bench import profile_study, report_section

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    result = profile_study(out, list(profiles), progress=progress, **study)
    lines = report_section(result, _markdown_table)
    lines.insert(1, f"\nMachine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
                    f"{time.time() - t0:.0f} s.")
    (out / "report.md").write_text("\n".join(lines))
    figures = [result["figure"]] + [f for r in result["profiles"].values() for f in r["figures"]]
    studied = result["profiles"].values()
    metrics = {"ok": True, "profile": ",".join(r["profile"] for r in studied),
               "profile_sha256": ",".join(r["profile_sha256"] for r in studied),
               "profiles": {n: {k: v for k, v in r.items() if k != "figures"}
                            for n, r in result["profiles"].items()},
               "figures": figures, "report": "report.md"}
    write_metrics(out, metrics)
    return metrics


class RunsLost(RuntimeError):
    """Runs lost with their Ray workers: the bench has no report to write."""


def bench_runs(plan: BenchPlan, inputs: Path) -> dict:
    """experiment -> (key -> Run): every run of the bench, the longest experiments first (so
    that the last runs to start are short ones); the corridors' maps written into `inputs`."""
    return {"navigation": navigation_runs(plan), "corridor": corridor_runs(plan, inputs),
            "control": control_runs(plan), "tracking": tracking_runs(plan)}


def run_bench(out: Path, solver: str = DEFAULT_SOLVER, progress=None, workers: int | None = None,
              ray_address: str | None = None, plan: BenchPlan | None = None) -> dict:
    """Every run of `plan` (the paper's bench by default) into out/runs/ID (each a command's
    output folder), on `workers` processes here (default: every core) or the Ray cluster at
    `ray_address`; then report.md, the figures and metrics.json in `out`. `progress(total)`
    gives what hears of each run as it ends (`callback(record)`). RunsLost if Ray workers
    were lost."""
    out = Path(out)
    plan = plan if plan is not None else BenchPlan(solver=solver)
    t0 = time.time()
    experiments = bench_runs(plan, out / "inputs")
    every = {run.run_id: run for runs in experiments.values() for run in runs.values()}
    todo = [(run, run_dir(out, run)) for run in every.values() if finished(out, run) is None]
    lost = run_jobs(todo, workers, ray_address, None, progress(len(todo)) if progress else (lambda record: None))
    if lost:
        raise RunsLost(f"{lost} of the bench's {len(every)} runs were lost with their Ray workers")
    got = {name: outcomes(out, runs) for name, runs in experiments.items()}
    track = experiments["tracking"]
    rows, runs_by_ref = tracking_section(track, got["tracking"], "kinematic")
    dyn_rows, dyn_runs = tracking_section(track, got["tracking"], "mujoco")
    grid = plot_tracking_grid(runs_by_ref, out / "tracking.png") if runs_by_ref else None
    dyn_grid = plot_tracking_grid(dyn_runs, out / "tracking_mujoco.png") if dyn_runs else None
    mujoco = {(r["planner"], r["reference"]): r for r in dyn_rows}
    both = [{"planner": k["planner"], "reference": k["reference"], "kinematic_mean_error": k.get("mean_error"),
             "kinematic_slip_mps": k.get("cart_slip_max_mps"), "mujoco_mean_error": d.get("mean_error"),
             "mujoco_slip_mps": d.get("cart_slip_max_mps"), "mujoco_ok": d.get("ok"), "mujoco_cusps": d.get("cusps")}
            for k in rows for d in [mujoco.get((k["planner"], k["reference"]), {})]]
    control = control_section(out, experiments["control"], got["control"])
    nav = navigation_section(out, experiments["navigation"], got["navigation"], plan.simulation)
    sweep = corridor_section(experiments["corridor"], got["corridor"])
    sweep_png = plot_corridor_sweep(sweep, out / "corridor_sweep.png", FRAMEWORK_COLOURS,
                                    {"mujoco": "MuJoCo"}.get(plan.simulation, plan.simulation)).name
    seeds = len(plan.seeds)
    where = f"on the Ray cluster at {ray_address}" if ray_address else f"{workers or os.cpu_count() or 1} workers"
    lf_rows = [r for r in rows if r["planner"] == "lf-mpc"]
    lf_ok = all(r["ok"] and r["cusps"] == 0 and not r["diverged"] for r in lf_rows)
    columns = ["planner", "reference", "ok", "mean_error", "max_error", "final_error", "cusps", "diverged",
               "cart_slip_max_mps", "solver_failures", "solve_ms_median", "solve_ms_p95"]
    report = [
        "# cartpush bench",
        "",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
        f"solver `{plan.solver}`; {len(every)} runs ({where}), {time.time() - t0:.0f} s.",
        "",
        "## Motion planning: reference tracking (kinematic simulation)",
        "",
        "e = 2‖p_d − p_c‖² + 0.5 (θ_d − θ_c)²; cusps are reversals of the cart's direction of travel; "
        "cart slip is the sideways speed of the cart's axle, which its fixed wheels forbid but the "
        "kinematic simulator allows: NMPC and WB-MPC plan on models that let the cart skid. "
        f"LF-MPC tracks all five references without cusps or divergence: **{'yes' if lf_ok else 'no'}**.",
        "",
        _markdown_table(rows, columns),
        "",
        f"![tracking]({grid.name})" if grid else "",
        "",
        "### The same on the MuJoCo robot and cart, where the wheels hold",
        "",
        "Each planner's plan executed by the MuJoCo robot, its arms under GOB at 3 kHz, the cart on its fixed "
        "wheels (`cartpush track --simulation mujoco`), beside the kinematic run: a planner whose model lets the "
        "cart skid shows it here as error, not slip.",
        "",
        _markdown_table(both, ["planner", "reference", "kinematic_mean_error", "kinematic_slip_mps",
                               "mujoco_mean_error", "mujoco_slip_mps", "mujoco_ok", "mujoco_cusps"]),
        "",
        f"![tracking on MuJoCo]({dyn_grid.name})" if dyn_grid else "",
        "",
        "## Adaptive control (MuJoCo): controllers × payloads",
        "",
        "Transport (the paper's motion-execution task): LF-MPC pushes the cart through 10 waypoints of a zig-zag "
        "(turns of about 70°) on the MuJoCo robot; the controller under test tracks the planned local coordinates "
        "at 3 kHz, its commands reaching the motors as MIT impedance commands at 120 Hz (joint PD in the motors). "
        "Error: θ1 against the planner's θ1; lag: the delay that best aligns the two. "
        f"{_ratio_sentence(control['payloads'])}",
        "",
        _markdown_table(control["payloads"], ["controller", "payload_kg", "ok", "rmse_rad", "max_error_rad", "lag_s",
                                              "rmse_theta2_rad", "cart_mean_error"]),
        "",
        "![control](control_payloads.png)",
        "",
        "Steering step in place: base still, the arms turn the cart about its axle through a steep 0.3 rad step "
        "of its yaw at 1 s and back at 6 s; lag is the time to 90 % of the step.",
        "",
        _markdown_table(control["step"], ["controller", "payload_kg", "ok", "rmse_rad", "max_error_rad", "lag_s"]),
        "",
        "![step](control_step.png)",
        "",
        "### One arm switched off: transport with the right arm alone",
        "",
        _markdown_table(control["single_arm"], ["controller", "payload_kg", "arm", "ok", "rmse_rad", "max_error_rad"]),
        "",
        "### Impact and regulation",
        "",
        _markdown_table(control["impact"], ["controller", "payload_kg", "impact_n", "ok", "recovery_s",
                                            "max_error_after_impact_rad"]),
        "",
        _markdown_table(control["regulation"], ["controller", "ok", "rmse_rad", "max_error_rad"]),
        "",
        "![impact and regulation](control_impact_regulation.png)",
        "",
        "## Navigation (MuJoCo): the three scenarios, framework × scenario",
        "",
        "Hybrid A* (TT) global path, local planner with CBF from the 5 nearest map/pedestrian points per "
        "capsule, arm controller at 3 kHz with MIT commands at 120 Hz, on the MuJoCo robot and cart. Each run "
        "plans its own global path; the search is deterministic, so the frameworks of a scenario share one, as in "
        f"the paper: **{'yes' if nav['same_global_path'] else 'no'}**. "
        f"The crowded hall runs over {seeds} pedestrian seeds; `stopped` counts runs ended because an arm "
        "was forced out of its workspace or the simulation diverged. The proposed framework reaches every "
        f"goal without collision: **{'yes' if nav['ok'] else 'no'}**.",
        "",
        _markdown_table(nav["table"], ["framework", "scenario", "runs", "reached", "collisions", "stopped",
                                       "min_clearance_m", "time_s_median", "planner_hz_median"]),
        "",
        *[f"![{f}]({f})" for f in nav["figures"]],
        "",
        "### Narrow-corridor sweep: the narrowest dead end each framework turns round in",
        "",
        "A dead end 8 m long, the cart starting a quarter of the width from one wall, its goal a quarter from the "
        "other, facing back; the global path (Hybrid A* on the TT model, else a maneuver with the arms) planned by "
        "each run, the same for every framework; where the search finds none, the row says so. Narrowest width "
        "passed (reached, no collision): "
        + ", ".join(f"**{f}** {w:.1f} m" if w else f"**{f}** none" for f, w in sweep["narrowest"].items()) + ".",
        "",
        _markdown_table(sweep["rows"], ["width_m", "framework", "global_path", "reached", "ok", "collisions",
                                        "min_clearance_m", "cusps", "why"]),
        "",
        f"![corridor sweep]({sweep_png})",
        "",
    ]
    (out / "report.md").write_text("\n".join(report))
    metrics = {
        "ok": lf_ok and control["ok"] and nav["ok"],
        "solver": plan.solver,
        "runs": len(every),
        "where": where,
        "tracking": rows,
        "tracking_mujoco": dyn_rows,
        "control": {k: v for k, v in control.items() if k != "figures"},
        "navigation": {k: v for k, v in nav.items() if k != "figures"},
        "corridor_sweep": {"rows": sweep["rows"], "narrowest_m": sweep["narrowest"]},
        "figures": [g.name for g in (grid, dyn_grid) if g] + control["figures"] + nav["figures"] + [sweep_png],
        "report": "report.md",
    }
    write_metrics(out, metrics)
    return metrics
