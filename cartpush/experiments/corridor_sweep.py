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

from cartpush.navigation.hybrid_astar import PLAN_TIMEOUT_S, NoPathError
from cartpush.navigation.maps import FREE, OCCUPIED, OccupancyMap
from cartpush.navigation.navigate import FRAMEWORKS, NavigationSettings, global_path, run_navigation
from cartpush.sim.robots import robot_factory

WIDTHS = (5.6, 5.2, 4.8, 4.4, 4.0, 3.6, 3.2, 2.8, 2.4, 2.0)  # m between the walls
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


def corridor_sweep(widths=WIDTHS, simulation: str = "mujoco", frameworks=None, progress=None,
                   plan_timeout_s: float = PLAN_TIMEOUT_S) -> dict:
    """{"rows": one per (width, framework), "narrowest": framework -> width or None,
    "runs": (width, framework) -> (occupancy, run, path) of the passing runs}; each width's
    global search has `plan_timeout_s`."""
    frameworks = list(frameworks or FRAMEWORKS)
    rows, narrowest, runs = [], {f: None for f in frameworks}, {}
    jobs, done = len(widths) * len(frameworks), 0
    for width in sorted(widths, reverse=True):
        occupancy = dead_end(width)
        start, goal = poses(width)
        try:
            path = global_path(occupancy, start, goal, plan_timeout_s)
        except NoPathError as err:
            rows += [{"width_m": width, "framework": f, "global_path": False, "reached": False, "ok": False,
                      "collisions": None, "min_clearance_m": None, "cusps": None, "why": str(err)} for f in frameworks]
            done += len(frameworks)
            if progress:
                progress(done, jobs)
            continue
        for framework in frameworks:
            planner, controller = FRAMEWORKS[framework]
            m, run, _, _ = run_navigation(occupancy, start, goal, NavigationSettings(planner), path=path,
                                          robot=robot_factory(simulation, occupancy, controller))
            rows.append({"width_m": width, "framework": framework, "global_path": True, "reached": m["reached"],
                         "ok": m["ok"], "collisions": m["collisions"], "min_clearance_m": m["min_clearance_m"],
                         "cusps": m["cusps"], "why": m["failure"]})
            if m["ok"]:
                narrowest[framework] = width if narrowest[framework] is None else min(narrowest[framework], width)
                runs[(width, framework)] = (occupancy, run, path)
            done += 1
            if progress:
                progress(done, jobs)
    return {"rows": rows, "narrowest": narrowest, "runs": runs}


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
