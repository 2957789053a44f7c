"""Figures of a navigation run: the map, the global path, the cart and robot footprints over
time, the pedestrians, obstacles the map does not show and re-planned paths
(navigation.png), and an animated GIF of the run (navigation.gif). The
map is drawn as its image placed by the origin pose (yaw included: free white, unknown light
grey, occupied dark, outside the map tinted), zoomed to the route with a margin around it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cartpush.navigation.pedestrians import RADIUS as PED_RADIUS
from cartpush.planning.geometry import capsule_outline
from cartpush.report.plots import PLANNER_COLOURS, _save, draw_push_pose, draw_run, plt, push_pose_outlines

GIF_FRAMES = 60
GIF_FPS = 10
GIF_DPI = 80
GIF_COLOURS = 64  # per frame's palette (Pillow's fast octree)


ROUTE_MARGIN_M = 2.5  # map shown around the route


def map_corners(occupancy) -> np.ndarray:
    """(4, 2) world corners of the map image, its origin yaw applied."""
    h, w = occupancy.shape
    ox, oy, yaw = occupancy.origin
    u = np.array([0.0, w, w, 0.0]) * occupancy.resolution
    v = np.array([0.0, 0.0, h, h]) * occupancy.resolution
    c, s = np.cos(yaw), np.sin(yaw)
    return np.column_stack([ox + c * u - s * v, oy + s * u + c * v])


def route_view(occupancy, points) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis limits (x, y) that hold the route's points with a margin of the map around them,
    within the (rotated) map's bounding box."""
    corners = map_corners(occupancy)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts):
        lo = np.maximum(lo, pts.min(axis=0) - ROUTE_MARGIN_M)
        hi = np.minimum(hi, pts.max(axis=0) + ROUTE_MARGIN_M)
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def draw_extras(ax, run, unmapped=()) -> None:
    """The obstacles the map does not show (anything with `corners()`), and the global paths
    re-planned during the run."""
    for i, box in enumerate(unmapped):
        c = box.corners()
        ax.fill(c[:, 0], c[:, 1], color="tab:orange", alpha=0.8, label="not on the map" if i == 0 else None)
    for i, (_, ref) in enumerate(run.references[1:]):
        ax.plot(ref.poses[:, 0], ref.poses[:, 1], "-.", color="tab:purple", lw=0.9,
                label="re-planned path" if i == 0 else None)


def draw_map(ax, occupancy, path, goal, view=None):
    """The map, the global path and the goal on `ax`, limited to `view` (route_view's limits;
    by default those of the path and the goal)."""
    from matplotlib.transforms import Affine2D

    from cartpush.navigation.maps import OCCUPIED, UNKNOWN

    h, w = occupancy.shape
    ox, oy, yaw = occupancy.origin
    shade = np.ones(occupancy.shape)
    shade[occupancy.cells == UNKNOWN] = 0.85
    shade[occupancy.cells == OCCUPIED] = 0.25
    ax.set_facecolor("#e6ecf3")  # outside the map
    # the image in the map's own frame, placed by its origin pose (yaw included)
    ax.imshow(shade, cmap="gray", vmin=0.0, vmax=1.0, origin="lower", interpolation="nearest",
              extent=(0.0, w * occupancy.resolution, 0.0, h * occupancy.resolution),
              transform=Affine2D().rotate(yaw).translate(ox, oy) + ax.transData)
    label = "global path (maneuver, LF model)" if path.shape[1] > 4 else "Hybrid A* (TT) path"
    ax.plot(path[:, 0], path[:, 1], "k--", lw=0.9, label=label)
    ax.annotate("", xy=np.asarray(goal[:2]) + 0.5 * np.array([np.cos(goal[2]), np.sin(goal[2])]), xytext=goal[:2],
                arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 2})
    ax.plot(*goal[:2], "o", color="tab:red", ms=5, label="goal")
    if view is None:
        view = route_view(occupancy, np.vstack([np.asarray(path)[:, :2], np.asarray(goal)[None, :2]]))
    ax.set_xlim(*view[0])
    ax.set_ylim(*view[1])
    ax.set_aspect("equal")


def route_points(runs, path, goal) -> np.ndarray:
    """Every point a figure of these runs must show: their cart and base tracks, path, goal."""
    tracks = [body[:, :2] for run in runs for body in (run.cart, run.base)]
    return np.vstack([*tracks, np.asarray(path)[:, :2], np.asarray(goal)[None, :2]])


def _title(metrics: dict) -> str:
    who = metrics["planner"] + (f" + {metrics['controller']}" if metrics.get("controller") else "")
    return (f"{who} ({metrics['simulation']}): {'reached' if metrics['reached'] else 'NOT reached'}, "
            f"{metrics['collisions']} collisions, min clearance {metrics['min_clearance_m']:.2f} m")


def plot_navigation(occupancy, run, path, out_dir: Path, metrics: dict, goal, peds=None, unmapped=()) -> Path:
    fig, ax = plt.subplots(figsize=(8, 6))
    draw_map(ax, occupancy, path, goal, route_view(occupancy, route_points([run], path, goal)))
    draw_extras(ax, run, unmapped)
    colour = PLANNER_COLOURS.get(run.planner, "tab:cyan")
    draw_run(ax, run, colour, poses_every_s=3.0)
    if peds is not None and peds.size:
        for j in range(peds.shape[1]):
            ax.plot(peds[:, j, 0], peds[:, j, 1], color="tab:green", lw=0.6, alpha=0.6,
                    label="pedestrians" if j == 0 else None)
    ax.legend(fontsize=7, loc="best")
    ax.set_title(_title(metrics) + "\ncart (solid), base (dotted), footprints every 3 s", fontsize=9)
    return _save(fig, Path(out_dir) / "navigation.png", 120)


def animate_navigation(occupancy, run, path, out_dir: Path, metrics: dict, goal, peds=None, unmapped=()) -> Path:
    """navigation.gif: GIF_FRAMES frames over the run. The map, paths, obstacles and title are
    drawn once; each frame moves the artists that move and draws only them onto a copy of
    that (redrawing the whole figure took ~0.3 s a frame, the map image resampled each time)."""
    from matplotlib.patches import Polygon
    from PIL import Image

    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=GIF_DPI)
    colour = PLANNER_COLOURS.get(run.planner, "tab:cyan")
    frames = np.unique(np.linspace(0, len(run.t) - 1, GIF_FRAMES).astype(int))
    draw_map(ax, occupancy, path, goal, route_view(occupancy, route_points([run], path, goal)))
    draw_extras(ax, run, unmapped)
    ax.set_title(_title(metrics), fontsize=7)
    clock = ax.text(0.99, 0.99, "", transform=ax.transAxes, ha="right", va="top", fontsize=7, animated=True,
                    bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1.5})
    track, = ax.plot([], [], color=colour, lw=1.4, animated=True)
    pose = draw_push_pose(ax, run.base[0], run.arms[0], colour, alpha=1.0, animated=True)
    walkers = [ax.add_patch(Polygon(np.zeros((2, 2)), color="tab:green", alpha=0.6, animated=True))
               for _ in range(peds.shape[1] if peds is not None and peds.size else 0)]
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in frames:
        canvas.restore_region(background)
        track.set_data(run.cart[: k + 1, 0], run.cart[: k + 1, 1])
        for line, outline in zip(pose, push_pose_outlines(run.base[k], run.arms[k])):
            line.set_data(outline[:, 0], outline[:, 1])
        for walker, p in zip(walkers, peds[min(k, len(peds) - 1)] if walkers else ()):
            walker.set_xy(capsule_outline(p, 0.0, 0.0, PED_RADIUS))
        clock.set_text(f"t = {run.t[k]:.1f} s")
        for artist in (track, *pose, *walkers, clock):
            ax.draw_artist(artist)
        rgb = Image.frombuffer("RGBA", canvas.get_width_height(), bytes(canvas.buffer_rgba())).convert("RGB")
        images.append(rgb.quantize(GIF_COLOURS, method=Image.Quantize.FASTOCTREE))
    plt.close(fig)
    target = Path(out_dir) / "navigation.gif"
    images[0].save(target, save_all=True, append_images=images[1:], duration=int(1000 / GIF_FPS), loop=0)
    return target


def navigation_figures(occupancy, run, path, out_dir: Path, metrics: dict, goal, peds=None,
                       unmapped=()) -> list[Path]:
    return [plot_navigation(occupancy, run, path, out_dir, metrics, goal, peds, unmapped),
            animate_navigation(occupancy, run, path, out_dir, metrics, goal, peds, unmapped)]
