"""The paper's navigation experiments, for ``cartpush bench``: the three shipped scenarios,
each driven by the three frameworks (LF-MPC + GOB, NMPC + PD, WB-MPC + PD) on the MuJoCo
robot; the crowded hall over SEEDS pedestrian seeds. One global path per scenario (Hybrid A*
on the TT model), shared by the frameworks as in the paper."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cartpush.experiments.plan import SEEDS, navigate_run
from cartpush.navigation.hybrid_astar import NoPathError
from cartpush.navigation.maps import load_map
from cartpush.navigation.navigate import FRAMEWORKS, NavigationSettings, global_path, run_navigation
from cartpush.sim.robots import robot_factory
from cartpush.navigation.scenarios import SCENARIOS

FRAMEWORK_COLOURS = {"lf-mpc+gob": "tab:cyan", "nmpc+pd": "tab:blue", "wb-mpc+pd": "tab:purple"}


def _summary(framework: str, scenario: str, runs: list[dict]) -> dict:
    """One table row; with no runs (no global path) the measures are None."""
    def median(key):
        return float(np.median([r[key] for r in runs])) if runs else None

    return {
        "framework": framework,
        "scenario": scenario,
        "runs": len(runs),
        "reached": sum(r["reached"] for r in runs),
        "ok": sum(r["ok"] for r in runs),
        "collisions": sum(r["collisions"] for r in runs),
        "min_clearance_m": min(r["min_clearance_m"] for r in runs) if runs else None,
        "time_s_median": median("duration_s"),
        "planner_hz_median": median("planner_hz_median"),
        "stopped": sum(r["failure"] is not None for r in runs),
        "why": next((r["failure"] for r in runs if r["failure"]), None),
    }


def navigation_experiments(out: Path, progress=None, seeds=SEEDS, frameworks=None, prefix: str = "",
                           simulation: str = "mujoco", scenarios=None) -> dict:
    """Every scenario by every framework (of `frameworks`), on the active profile's cart and
    robot; a scenario whose global path cannot be planned for this cart is a row saying so.
    `prefix` names the figures (one study per profile writes several sets)."""
    frameworks = {f: FRAMEWORKS[f] for f in (frameworks or FRAMEWORKS)}
    chosen = [SCENARIOS[s] for s in (scenarios or SCENARIOS)]
    jobs = sum(len(frameworks) * (len(seeds) if s.pedestrians else 1) for s in chosen)
    done, rows, runs_out, figures = 0, [], [], []
    for scenario in chosen:
        occupancy = load_map(scenario.map_path)
        start, goal = scenario.route()
        try:
            path = global_path(occupancy, start, goal)
        except (NoPathError, ValueError) as err:  # no path, or the cart does not fit its start or goal
            rows += [{**_summary(f, scenario.name, []), "why": str(err)} for f in frameworks]
            done += len(frameworks) * (len(seeds) if scenario.pedestrians else 1)
            if progress:
                progress(done, jobs)
            continue
        shown = {}
        for framework, (planner, controller) in frameworks.items():
            runs = []
            for seed in seeds if scenario.pedestrians else (0,):
                settings = NavigationSettings(planner, pedestrians=scenario.pedestrians, seed=seed)
                m, run, _, peds = run_navigation(occupancy, start, goal, settings, path=path,
                                                 robot=robot_factory(simulation, occupancy, controller))
                runs.append({"scenario": scenario.name, "framework": framework, **m})
                if seed == seeds[0]:
                    shown[framework] = (run, m, peds)
                done += 1
                if progress:
                    progress(done, jobs)
            rows.append(_summary(framework, scenario.name, runs))
            runs_out += runs
        figures.append(_plot_scenario(out, scenario, occupancy, path, shown, goal, prefix, simulation))
    proposed = [r for r in rows if r["framework"] == "lf-mpc+gob"]
    ok = all(r["ok"] == r["runs"] and r["collisions"] == 0 for r in proposed)
    return {"ok": ok, "table": rows, "runs": runs_out, "figures": figures}


def navigation_runs(plan) -> dict:
    """(scenario, framework, seed) -> the ``cartpush navigate`` run of the bench: every
    scenario by every framework, a crowded one over the plan's seeds."""
    runs = {}
    for name in plan.scenarios:
        scenario = SCENARIOS[name]
        start, goal = scenario.route()
        for framework in plan.frameworks:
            for seed in plan.seeds if scenario.pedestrians else (0,):
                runs[(name, framework, seed)] = navigate_run(
                    scenario.map_path.name, scenario.map_path, start, goal, framework, plan.simulation,
                    pedestrians=scenario.pedestrians, seed=seed)
    return runs


def navigation_section(out: Path, runs: dict, outcomes: dict, simulation: str = "mujoco") -> dict:
    """navigation_experiments' result from the bench's runs: each run planned its own global
    path (the search is deterministic: the same path for every framework, as the paper shares
    one; `same_global_path` says whether it was); the figures of each scenario's first seed."""
    rows, runs_out, figures = [], [], []
    same_path = True
    for name in dict.fromkeys(k[0] for k in runs):
        scenario = SCENARIOS[name]
        keys = [k for k in runs if k[0] == name]
        shown, lengths, first = {}, set(), min(k[2] for k in keys)
        for framework in dict.fromkeys(k[1] for k in keys):
            done, errors = [], []
            for key in (k for k in keys if k[1] == framework):
                o = outcomes[key]
                if o.metrics is None:
                    errors.append(o.error or "no result")
                    continue
                done.append({"scenario": name, "framework": framework, **o.metrics})
                lengths.add(round(o.metrics["global_path_length_m"], 6))
                if key[2] == first:
                    trace = o.trace()
                    shown[framework] = (trace, o.metrics, trace.pedestrians)
            row = _summary(framework, name, done)
            if errors and row["why"] is None:
                row["why"] = errors[0]
            rows.append(row)
            runs_out += done
        same_path &= len(lengths) <= 1
        if shown:
            occupancy = load_map(scenario.map_path)
            path = next(iter(shown.values()))[0].path
            figures.append(_plot_scenario(out, scenario, occupancy, path, shown, scenario.route()[1], "", simulation))
    proposed = [r for r in rows if r["framework"] == "lf-mpc+gob"]
    ok = all(r["ok"] == r["runs"] and r["runs"] and r["collisions"] == 0 for r in proposed)
    return {"ok": ok, "table": rows, "runs": runs_out, "figures": figures, "same_global_path": same_path}


def _plot_scenario(out: Path, scenario, occupancy, path, shown, goal=None, prefix: str = "",
                   simulation: str = "mujoco") -> str:
    from cartpush.navigation.figures import draw_map, route_points, route_view
    from cartpush.report.plots import _save, draw_push_pose, plt

    fig, ax = plt.subplots(figsize=(8, 6))
    runs = [run for run, _, _ in shown.values()]
    goal = scenario.goal if goal is None else goal
    draw_map(ax, occupancy, path, goal, route_view(occupancy, route_points(runs, path, goal)))
    for framework, (run, m, peds) in shown.items():
        colour = FRAMEWORK_COLOURS[framework]
        verdict = "reached" if m["reached"] else ("stopped" if m["failure"] else "not reached")
        ax.plot(run.cart[:, 0], run.cart[:, 1], color=colour, lw=1.6,
                label=f"{framework}: {verdict}, {m['collisions']} collisions")
        step = max(1, int(round(4.0 / (run.t[1] - run.t[0]))))
        for k in list(range(0, len(run.t), step)) + [len(run.t) - 1]:
            draw_push_pose(ax, run.base[k], run.arms[k], colour, alpha=0.5)
    run, _, peds = shown.get("lf-mpc+gob", (None, None, None))
    if peds is not None and peds.size:  # the walkers of the proposed framework's run (first seed)
        for j in range(peds.shape[1]):
            ax.plot(peds[:, j, 0], peds[:, j, 1], color="tab:green", lw=0.7, alpha=0.7,
                    label="pedestrians (lf-mpc+gob run)" if j == 0 else None)
    ax.legend(fontsize=7, loc="best")
    where = {"mujoco": "MuJoCo"}.get(simulation, simulation)
    ax.set_title(f"{prefix.rstrip('_') + ', ' if prefix else ''}{scenario.name}: {scenario.description} "
                 f"({where}; push poses every 4 s)", fontsize=9)
    name = f"{prefix}navigation_{scenario.name}.png"
    _save(fig, Path(out) / name, 110)
    return name
