"""``cartpush bench --profile P [--profile Q ...]``: what each cart and robot can do, measured
with the default stack (LF-MPC + GOB): the narrowest dead end it turns round in (the corridor
sweep), the controllers at the profile's payloads (GOB against the baselines, on the transport
and the in-place steering step), and the shipped navigation scenarios. A cart that cannot turn
round, or whose route cannot be planned, is a row saying so, not a row left out."""

from __future__ import annotations

from pathlib import Path

from cartpush import _core
from cartpush.experiments.corridor_sweep import WIDTHS, corridor_sweep
from cartpush.experiments.navigation_bench import SEEDS, navigation_experiments
from cartpush.profile import Profile, activate, active

STACK = "lf-mpc+gob"
BASELINES = ("pd", "pd+l", "dpd", "mrac")


def _control_rows(payloads, controllers, tick) -> list[dict]:
    from cartpush.sim.control_experiment import run_control
    from cartpush.sim.transport import run_transport

    rows = []
    for task, experiment in (("transport", run_transport), ("step", run_control)):
        for payload in payloads:
            for c in controllers:
                run = experiment(c, payload)
                rows.append({"task": task, **run.metrics(), "why": run.warnings[0] if run.warnings else None})
                tick()
    return rows


def gob_against_baselines(rows: list[dict]) -> list[dict]:
    """Per task and payload: GOB's RMSE beside the best baseline's (the lowest RMSE among the
    baselines' runs that finished; a run stopped early is not the best of anything)."""
    out = []
    for task in dict.fromkeys(r["task"] for r in rows):
        for payload in dict.fromkeys(r["payload_kg"] for r in rows if r["task"] == task):
            at = [r for r in rows if r["task"] == task and r["payload_kg"] == payload]
            gob = next((r for r in at if r["controller"] == "gob"), None)
            finished = [r for r in at if r["controller"] in BASELINES and r["why"] is None]
            best = min(finished, key=lambda r: r["rmse_rad"]) if finished else None
            out.append({"task": task, "payload_kg": payload,
                        "gob_rmse_rad": gob["rmse_rad"] if gob else None,
                        "gob_finished": bool(gob and gob["why"] is None),
                        "best_baseline": best["controller"] if best else None,
                        "best_baseline_rmse_rad": best["rmse_rad"] if best else None,
                        "ratio": gob["rmse_rad"] / best["rmse_rad"] if gob and best else None})
    return out


def profile_study(out: Path, profiles: list[Profile], progress=None, widths=WIDTHS, simulation: str = "mujoco",
                  seeds=SEEDS[:3], controllers=None, payloads=None, scenarios=None) -> dict:
    """{"profiles": name -> {corridor_sweep, narrowest_m, control, gob_vs_baselines,
    navigation}, "figure": the narrowest-width comparison}; the active profile is restored.
    `payloads` (default: each profile's) and `scenarios` (default: all) narrow the study."""
    controllers = list(controllers or _core.CONTROLLER_NAMES)
    before = active()
    results = {}
    try:
        for profile in profiles:
            activate(profile)
            label = f"{profile.name}: "
            sweep = corridor_sweep(widths, simulation, [STACK],
                                   progress(label + f"corridor sweep, {len(widths)} widths") if progress else None)
            done = [0]
            ctl_progress = progress(label + "controllers x payloads") if progress else None
            loads = profile.payloads if payloads is None else tuple(payloads)
            jobs = 2 * len(loads) * len(controllers)

            def tick():
                done[0] += 1
                if ctl_progress:
                    ctl_progress(done[0], jobs)

            control = _control_rows(loads, controllers, tick)
            nav = navigation_experiments(out, progress(label + "navigation scenarios") if progress else None,
                                         seeds=seeds, frameworks=[STACK], prefix=f"{profile.name}_",
                                         simulation=simulation, scenarios=scenarios)
            results[profile.name] = {
                **profile.metrics(),
                "corridor_sweep": sweep["rows"],
                "narrowest_m": sweep["narrowest"][STACK],
                "control": control,
                "gob_vs_baselines": gob_against_baselines(control),
                "navigation": nav["table"],
                "figures": nav["figures"],
            }
    finally:
        activate(before)
    figure = plot_narrowest(results, Path(out) / "profiles_narrowest.png", widths)
    return {"profiles": results, "figure": figure}


def plot_narrowest(results: dict, path: Path, widths) -> str:
    """One bar per cart: the narrowest dead end the stack turned round in; a cart that passed
    none is drawn as a red cross at the widest width tried."""
    from cartpush.report.plots import _save, plt

    names = list(results)
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(names), 3.6))
    for i, name in enumerate(names):
        w = results[name]["narrowest_m"]
        if w is None:
            ax.scatter([i], [max(widths)], marker="x", color="tab:red", s=80)
            ax.annotate("none passed", (i, max(widths)), textcoords="offset points", xytext=(0, 8), ha="center",
                        fontsize=8, color="tab:red")
        else:
            ax.bar([i], [w], color="tab:cyan", width=0.6)
            ax.annotate(f"{w:.1f} m", (i, w), textcoords="offset points", xytext=(0, 3), ha="center", fontsize=8)
    ax.set_xticks(range(len(names)), names, fontsize=8)
    ax.set_ylabel("narrowest dead end turned round in (m)")
    ax.set_ylim(0, max(widths) * 1.15)
    ax.set_title(f"{STACK}: the narrowest dead end each cart turns round in\n(widths tried: {min(widths):.1f} "
                 f"to {max(widths):.1f} m)", fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path, 110).name


def report_section(study: dict, fmt_table) -> list[str]:
    """The report's Markdown for a profile study (`fmt_table(rows, columns)` draws a table)."""
    lines = ["# cartpush bench: profiles", "",
             f"The default stack ({STACK}) on each profile's cart and robot: the narrowest dead end it turns "
             "round in, the controllers at the profile's payloads, and the shipped scenarios (their start and "
             "goal place each cart's footprint where they place the paper's).", "",
             "| profile | sha256 | narrowest dead end passed |", "|---|---|---|"]
    for name, r in study["profiles"].items():
        w = r["narrowest_m"]
        lines.append(f"| {name} | {r['profile_sha256']} | {f'{w:.1f} m' if w else 'none of the widths tried'} |")
    lines += ["", f"![narrowest]({study['figure']})", ""]
    for name, r in study["profiles"].items():
        lines += [f"## {name}", "", "### Corridor sweep", "",
                  fmt_table(r["corridor_sweep"], ["width_m", "global_path", "reached", "ok", "collisions",
                                                  "min_clearance_m", "cusps", "why"]),
                  "", "### GOB against the best baseline (θ1 RMSE)", "",
                  fmt_table(r["gob_vs_baselines"], ["task", "payload_kg", "gob_rmse_rad", "gob_finished",
                                                    "best_baseline", "best_baseline_rmse_rad", "ratio"]),
                  "", fmt_table(r["control"], ["task", "controller", "payload_kg", "ok", "rmse_rad",
                                               "max_error_rad", "lag_s", "why"]),
                  "", "### Navigation scenarios", "",
                  fmt_table(r["navigation"], ["scenario", "runs", "reached", "collisions", "stopped",
                                              "min_clearance_m", "time_s_median", "why"]),
                  "", *[f"![{f}]({f})" for f in r["figures"]], ""]
    return lines
