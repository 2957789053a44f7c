"""The narrow-corridor sweep of ``cartpush bench``: how narrow a dead end each framework turns
round in. One corridor per width (walled on three sides, 8 m long), the cart starting a
quarter of the width from one wall, its goal a quarter from the other, facing back: the
paper's narrow-space U-turn with the width as the variable. The global path (as navigate
plans it: Hybrid A* on the TT model, else a maneuver with the arms) is shared by the frameworks; where the search finds none, no
framework is run at that width and the row says so. The narrowest width a framework passes
(reached, no collision) is reported per framework."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cartpush.experiments.plan import WIDTHS, navigate_run
from cartpush.navigation.hybrid_astar import PLAN_TIMEOUT_S, NoPathError
from cartpush.navigation.maps import FREE, OCCUPIED, OccupancyMap, load_map, write_map
from cartpush.navigation.navigate import FRAMEWORKS, NavigationSettings, global_path, run_navigation
from cartpush.sim.robots import robot_factory

LENGTH = 8.0
WALL = 0.2
RES = 0.05


def dead_end(width: float) -> OccupancyMap:
    """A corridor `width` m between its walls, closed at both ends (x from 0 to LENGTH)."""
    rows, cols = int(round((width + 2 * WALL) / RES)), int(round(LENGTH / RES))
    cells = np.full((rows, cols), FREE, dtype=np.int8)
    w = int(round(WALL / RES))
    cells[:w] = cells[-w:] = OCCUPIED
    cells[:, :w] = cells[:, -w:] = OCCUPIED
    return OccupancyMap(cells, RES, (0.0, 0.0, 0.0), f"dead_end_{width:.1f}m")


def poses(width: float):
    """(start, goal) cart poses: the footprint's centre a quarter of the width from each wall,
    the goal facing back (the active profile's axle poses, cartpush.profile.Profile.axle_pose)."""
    from cartpush.profile import active

    p = active()
    return p.axle_pose((2.2, WALL + width / 4, 0.0)), p.axle_pose((2.5, WALL + 3 * width / 4, math.pi))


def _row(width: float, framework: str, m: dict | None, why: str | None = None, planned: bool = True) -> dict:
    """One row of the sweep: a run's metrics, or (m None) a run that did not happen or ended
    in an error; `planned`: the global search found a path."""
    if m is None:
        return {"width_m": width, "framework": framework, "global_path": planned, "reached": False, "ok": False,
                "collisions": None, "min_clearance_m": None, "cusps": None, "why": why}
    return {"width_m": width, "framework": framework, "global_path": True, "reached": m["reached"], "ok": m["ok"],
            "collisions": m["collisions"], "min_clearance_m": m["min_clearance_m"], "cusps": m["cusps"],
            "why": m["failure"]}


def _narrowest(rows: list[dict], frameworks) -> dict:
    passed = {f: [r["width_m"] for r in rows if r["framework"] == f and r["ok"]] for f in frameworks}
    return {f: min(w) if w else None for f, w in passed.items()}


def corridor_sweep(widths=WIDTHS, simulation: str = "mujoco", frameworks=None, progress=None,
                   plan_timeout_s: float = PLAN_TIMEOUT_S) -> dict:
    """{"rows": one per (width, framework), "narrowest": framework -> width or None,
    "runs": (width, framework) -> (occupancy, run, path) of the passing runs}, in this
    process; each width's global search has `plan_timeout_s`."""
    frameworks = list(frameworks or FRAMEWORKS)
    rows, runs = [], {}
    jobs, done = len(widths) * len(frameworks), 0
    for width in sorted(widths, reverse=True):
        occupancy = dead_end(width)
        start, goal = poses(width)
        try:
            path = global_path(occupancy, start, goal, plan_timeout_s)
        except NoPathError as err:
            rows += [_row(width, f, None, str(err), planned=False) for f in frameworks]
            done += len(frameworks)
            if progress:
                progress(done, jobs)
            continue
        for framework in frameworks:
            planner, controller = FRAMEWORKS[framework]
            m, run, _, _ = run_navigation(occupancy, start, goal, NavigationSettings(planner), path=path,
                                          robot=robot_factory(simulation, occupancy, controller))
            rows.append(_row(width, framework, m))
            if m["ok"]:
                runs[(width, framework)] = (occupancy, run, path)
            done += 1
            if progress:
                progress(done, jobs)
    return {"rows": rows, "narrowest": _narrowest(rows, frameworks), "runs": runs}


def corridor_runs(plan, inputs: Path) -> dict:
    """(width, framework) -> the ``cartpush navigate`` run of the bench; the corridors' maps
    written into `inputs`."""
    inputs.mkdir(parents=True, exist_ok=True)
    runs = {}
    for width in sorted(plan.widths, reverse=True):
        occupancy = dead_end(width)
        map_file = write_map(occupancy, inputs / f"{occupancy.name}.yaml")
        start, goal = poses(width)
        for framework in plan.frameworks:
            runs[(width, framework)] = navigate_run(map_file.name, map_file, start, goal, framework, plan.simulation)
    return runs


# the navigate command's refusal when the search finds no path (cartpush.cli.cmd_navigate)
NO_PATH = "goal unreachable: "


def corridor_section(runs: dict, outcomes: dict) -> dict:
    """The sweep as corridor_sweep returns it, from the bench's runs (each planned its own
    global path: where the search found none, the run was refused with NO_PATH)."""
    rows, passing = [], {}
    for (width, framework), run in runs.items():
        o = outcomes[(width, framework)]
        if o.metrics is None:
            why = o.error or "no result"
            rows.append(_row(width, framework, None, why.removeprefix(NO_PATH), planned=not why.startswith(NO_PATH)))
            continue
        rows.append(_row(width, framework, o.metrics))
        if o.metrics["ok"]:
            trace = o.trace()
            passing[(width, framework)] = (load_map(run.files["map"]), trace, trace.path)
    frameworks = list(dict.fromkeys(f for _, f in runs))
    return {"rows": rows, "narrowest": _narrowest(rows, frameworks), "runs": passing}


def plot_corridor_sweep(sweep: dict, path: Path, colours: dict, simulation: str = "MuJoCo") -> Path:
    """Left: per framework and width, passed / failed / no global path. Right: the narrowest
    passing run of each framework in its corridor."""
    from cartpush.report.plots import _save, draw_push_pose, plt

    rows = sweep["rows"]
    frameworks = list(dict.fromkeys(r["framework"] for r in rows))
    widths = sorted({r["width_m"] for r in rows})
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [1, 1.6]})
    for r in rows:
        y = frameworks.index(r["framework"])
        style = (("tab:green", "o", "passed") if r["ok"] else ("tab:red", "x", "failed")) if r["global_path"] \
            else ("0.6", "s", "no global path")
        ax.scatter(r["width_m"], y, color=style[0], marker=style[1], s=70, label=style[2])
    handles, labels = ax.get_legend_handles_labels()
    keep = dict(zip(labels, handles))
    ax.legend(keep.values(), keep.keys(), fontsize=7, loc="lower right")
    ax.set_yticks(range(len(frameworks)), frameworks)
    ax.set_xticks(widths)
    ax.set_xlabel("corridor width between the walls (m)")
    ax.set_ylim(-0.7, len(frameworks) - 0.3)
    ax.invert_xaxis()
    ax.set_title(f"U-turn in a dead end ({simulation}): narrowest passed " + ", ".join(
        f"{f} {w:.1f} m" if w else f"{f} none" for f, w in sweep["narrowest"].items()), fontsize=8)
    passed = [w for w in sweep["narrowest"].values() if w is not None]
    if passed:  # the narrowest corridor any framework passed: its map, global path and passes
        from cartpush.navigation.figures import draw_map

        width = min(passed)
        at = {f: v for (w, f), v in sweep["runs"].items() if w == width}
        occupancy, _, gpath = next(iter(at.values()))
        draw_map(ax2, occupancy, gpath, poses(width)[1])
        for framework, (_, run, _) in at.items():
            colour = colours.get(framework, "k")
            ax2.plot(run.cart[:, 0], run.cart[:, 1], color=colour, lw=1.5, label=f"{framework} cart")
            step = max(1, int(round(3.0 / (run.t[1] - run.t[0]))))
            for k in list(range(0, len(run.t), step)) + [len(run.t) - 1]:
                draw_push_pose(ax2, run.base[k], run.arms[k], colour, alpha=0.5)
        ax2.legend(fontsize=7, loc="best")
        ax2.set_title(f"the narrowest corridor passed, {width:.1f} m: push poses every 3 s", fontsize=8)
    else:
        ax2.set_axis_off()
        ax2.text(0.5, 0.5, "no framework passed any width", ha="center", va="center", transform=ax2.transAxes)
    return _save(fig, Path(path), 110)
