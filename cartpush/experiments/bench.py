"""``cartpush bench``: every experiment of the paper that the package implements, as a
Markdown report with PNG figures and a metrics.json."""

from __future__ import annotations

import platform
import time
from pathlib import Path

from cartpush.planning.mpc import PLANNERS, MpcPlanner
from cartpush.planning.references import GENERATORS
from cartpush.planning.tracking import run_tracking
from cartpush.report.files import write_metrics
from cartpush.report.plots import plot_tracking_grid


def tracking_table(solver: str, progress=None, simulation: str = "kinematic") -> tuple[list[dict], dict]:
    """All four planners on the five references (the paper's motion-planning experiment), in
    the kinematic simulator (the cart's axle free to slide) or on the MuJoCo robot and cart
    (the wheels holding; the arms under GOB), as ``cartpush track --simulation`` runs them."""
    from cartpush.sim.push_plant import PlantFactory

    rows, runs_by_ref = [], {name: [] for name in GENERATORS}
    total, done = len(PLANNERS) * len(GENERATORS), 0
    for planner_name in PLANNERS:
        planner = MpcPlanner(planner_name, solver)
        for ref_name, make in GENERATORS.items():
            run = run_tracking(make(), planner, plant=PlantFactory(controller="gob") if simulation == "mujoco" else None)
            runs_by_ref[ref_name].append(run)
            rows.append({**run.metrics(), "simulation": simulation})
            done += 1
            if progress:
                progress(done, total)
    return rows, runs_by_ref


def _markdown_table(rows: list[dict], columns: list[str]) -> str:
    def fmt(v):
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    head = "| " + " | ".join(columns) + " |\n|" + "---|" * len(columns) + "\n"
    return head + "".join("| " + " | ".join(fmt(r[c]) for c in columns) + " |\n" for r in rows)


def _ratio_sentence(rows: list[dict]) -> str:
    """Ours (gob) against the best baseline at the heaviest payload."""
    heavy = max(r["payload_kg"] for r in rows)
    at = [r for r in rows if r["payload_kg"] == heavy]
    ours = next(r for r in at if r["controller"] == "gob")
    base = min((r for r in at if r["controller"] in ("pd", "pd+l", "dpd", "mrac")), key=lambda r: r["rmse_rad"])
    return (f"At {heavy:g} kg: gob {ours['rmse_rad']:.4f} rad against the best baseline, {base['controller']}, "
            f"{base['rmse_rad']:.4f} rad: ratio **{ours['rmse_rad'] / base['rmse_rad']:.2f}**.")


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


def run_bench(out: Path, solver: str = "fatrop", progress=None) -> dict:
    out = Path(out)
    t0 = time.time()
    rows, runs_by_ref = tracking_table(solver, progress("tracking: 4 planners x 5 references") if progress else None)
    dyn_rows, dyn_runs = tracking_table(solver, progress("tracking on MuJoCo: 4 planners x 5 references")
                                        if progress else None, simulation="mujoco")
    out.mkdir(parents=True, exist_ok=True)
    grid = plot_tracking_grid(runs_by_ref, out / "tracking.png")
    dyn_grid = plot_tracking_grid(dyn_runs, out / "tracking_mujoco.png")
    both = [{"planner": k["planner"], "reference": k["reference"], "kinematic_mean_error": k["mean_error"],
             "kinematic_slip_mps": k["cart_slip_max_mps"], "mujoco_mean_error": d["mean_error"],
             "mujoco_slip_mps": d["cart_slip_max_mps"], "mujoco_ok": d["ok"], "mujoco_cusps": d["cusps"]}
            for k, d in zip(rows, dyn_rows)]
    from cartpush.experiments.control_bench import control_experiments

    control = control_experiments(out, progress("control: MuJoCo experiments") if progress else None)
    from cartpush.experiments.navigation_bench import SEEDS, navigation_experiments

    nav = navigation_experiments(out, progress("navigation: 3 scenarios x 3 frameworks (MuJoCo)") if progress else None)
    from cartpush.experiments.corridor_sweep import WIDTHS, corridor_sweep, plot_corridor_sweep
    from cartpush.experiments.navigation_bench import FRAMEWORK_COLOURS

    sweep = corridor_sweep(progress=progress(f"narrow-corridor sweep: {len(WIDTHS)} widths x 3 frameworks (MuJoCo)")
                           if progress else None)
    sweep_png = plot_corridor_sweep(sweep, out / "corridor_sweep.png", FRAMEWORK_COLOURS).name
    lf_rows = [r for r in rows if r["planner"] == "lf-mpc"]
    lf_ok = all(r["ok"] and r["cusps"] == 0 and not r["diverged"] for r in lf_rows)
    columns = ["planner", "reference", "ok", "mean_error", "max_error", "final_error", "cusps", "diverged",
               "cart_slip_max_mps", "solver_failures", "solve_ms_median", "solve_ms_p95"]
    report = [
        "# cartpush bench",
        "",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
        f"solver `{solver}`; {time.time() - t0:.0f} s.",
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
        f"![tracking]({grid.name})",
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
        f"![tracking on MuJoCo]({dyn_grid.name})",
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
        "capsule, arm controller at 3 kHz with MIT commands at 120 Hz, on the MuJoCo robot and cart. "
        f"The crowded hall runs over {len(SEEDS)} pedestrian seeds; `stopped` counts runs ended because an arm "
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
        "other, facing back; the global path (Hybrid A* on the TT model) shared by the frameworks, none run where "
        "the search finds no path. Narrowest width passed (reached, no collision): "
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
        "solver": solver,
        "tracking": rows,
        "tracking_mujoco": dyn_rows,
        "control": {k: v for k, v in control.items() if k != "figures"},
        "navigation": {k: v for k, v in nav.items() if k != "figures"},
        "corridor_sweep": {"rows": sweep["rows"], "narrowest_m": sweep["narrowest"]},
        "figures": [grid.name, dyn_grid.name] + control["figures"] + nav["figures"] + [sweep_png],
        "report": "report.md",
    }
    write_metrics(out, metrics)
    return metrics
