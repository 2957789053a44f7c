"""Figures of a navigation run: the map, the global path, the cart and robot footprints over
time, the pedestrians (navigation.png), and an animated GIF of the run (navigation.gif)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cartpush.navigation.pedestrians import RADIUS as PED_RADIUS
from cartpush.report.plots import PLANNER_COLOURS, _capsule_outline, _save, draw_push_pose, draw_run, plt

GIF_FRAMES = 60
GIF_FPS = 10


def _draw_map(ax, occupancy, path, goal):
    pts = occupancy.occupied_points()
    ax.plot(pts[:, 0], pts[:, 1], "s", color="0.25", ms=1.2)
    ax.plot(path[:, 0], path[:, 1], "k--", lw=0.9, label="Hybrid A* (TT) path")
    ax.annotate("", xy=np.asarray(goal[:2]) + 0.5 * np.array([np.cos(goal[2]), np.sin(goal[2])]), xytext=goal[:2],
                arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 2})
    ax.plot(*goal[:2], "o", color="tab:red", ms=5, label="goal")
    h, w = occupancy.shape
    ax.set_xlim(occupancy.origin[0], occupancy.origin[0] + w * occupancy.resolution)
    ax.set_ylim(occupancy.origin[1], occupancy.origin[1] + h * occupancy.resolution)
    ax.set_aspect("equal")


def _title(metrics: dict) -> str:
    who = metrics["planner"] + (f" + {metrics['controller']}" if metrics.get("controller") else "")
    return (f"{who} ({metrics['simulation']}): {'reached' if metrics['reached'] else 'NOT reached'}, "
            f"{metrics['collisions']} collisions, min clearance {metrics['min_clearance_m']:.2f} m")


def plot_navigation(occupancy, run, path, out_dir: Path, metrics: dict, goal, peds=None) -> Path:
    fig, ax = plt.subplots(figsize=(8, 6))
    _draw_map(ax, occupancy, path, goal)
    colour = PLANNER_COLOURS.get(run.planner, "tab:cyan")
    draw_run(ax, run, colour, poses_every_s=3.0)
    if peds is not None and peds.size:
        for j in range(peds.shape[1]):
            ax.plot(peds[:, j, 0], peds[:, j, 1], color="tab:green", lw=0.6, alpha=0.6,
                    label="pedestrians" if j == 0 else None)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(_title(metrics) + "\ncart (solid), base (dotted), footprints every 3 s", fontsize=9)
    return _save(fig, Path(out_dir) / "navigation.png", 120)


def animate_navigation(occupancy, run, path, out_dir: Path, metrics: dict, goal, peds=None) -> Path:
    """navigation.gif: GIF_FRAMES frames over the run (Pillow writes it, through matplotlib)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    colour = PLANNER_COLOURS.get(run.planner, "tab:cyan")
    frames = np.unique(np.linspace(0, len(run.t) - 1, GIF_FRAMES).astype(int))

    def draw(k):
        ax.clear()
        _draw_map(ax, occupancy, path, goal)
        ax.plot(run.cart[: k + 1, 0], run.cart[: k + 1, 1], color=colour, lw=1.4)
        draw_push_pose(ax, run.base[k], run.arms[k], colour, alpha=1.0)
        if peds is not None and peds.size:
            for p in peds[min(k, len(peds) - 1)]:
                disc = _capsule_outline(p, 0.0, 0.0, PED_RADIUS)
                ax.fill(disc[:, 0], disc[:, 1], color="tab:green", alpha=0.6)
        ax.set_title(f"{_title(metrics)}\nt = {run.t[k]:.1f} s", fontsize=7)

    anim = FuncAnimation(fig, draw, frames=frames)
    target = Path(out_dir) / "navigation.gif"
    anim.save(target, writer=PillowWriter(fps=GIF_FPS), dpi=80)
    plt.close(fig)
    return target


def navigation_figures(occupancy, run, path, out_dir: Path, metrics: dict, goal, peds=None) -> list[Path]:
    return [plot_navigation(occupancy, run, path, out_dir, metrics, goal, peds),
            animate_navigation(occupancy, run, path, out_dir, metrics, goal, peds)]
