"""Figures of the planning experiments: trajectories with push poses, and tracking errors."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cartpush.planning.geometry import GEOMETRY, capsule_outline  # noqa: E402

PLANNER_COLOURS = {"nmpc": "tab:blue", "wb-mpc": "tab:purple", "tt-mpc": "tab:orange", "lf-mpc": "tab:cyan"}


def _save(fig, path: Path, dpi: int) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _box_outline(centre, heading, length, width):
    pts = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1], [1, 1]]) * [length / 2, width / 2]
    c, s = np.cos(heading), np.sin(heading)
    return pts @ np.array([[c, s], [-s, c]]) + np.asarray(centre)[:2]


def push_pose_outlines(base, arms, geom=GEOMETRY) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(base box, the cart's capsules, virtual arm Joint1 -> Joint2 -> the cart's axle) as (n, 2)
    polylines (NaN rows between capsules)."""
    x0, y0, th0 = base
    th1, th2 = arms
    j1 = np.array([x0, y0]) + geom.r_f * np.array([np.cos(th0), np.sin(th0)])
    j2 = j1 + geom.radius * np.array([np.cos(th0 + th1), np.sin(th0 + th1)])
    thc = th0 + th1 + th2
    c = j2 + geom.l1 * np.array([np.cos(thc), np.sin(thc)])
    cart_caps, base_caps = geom.capsules
    # the base's footprint: the box its capsules' strips tile (their axes' span, their widths)
    b0 = base_caps[0]
    width = sum(2 * k.radius for k in base_caps)
    box = _box_outline(b0.centre((base[0], base[1], th0)) - [-b0.lateral * np.sin(th0), b0.lateral * np.cos(th0), 0],
                       th0, 2 * b0.half_length, width)
    outlines = [capsule_outline(k.centre((c[0], c[1], thc))[:2], thc, k.half_length, k.radius) for k in cart_caps]
    nan = np.full((1, 2), np.nan)  # one polyline with gaps between the capsules
    cap = np.vstack([o for pair in zip(outlines, [nan] * len(outlines)) for o in pair][:-1])
    return box, cap, np.array([j1, j2, c])


def draw_push_pose(ax, base, arms, colour, alpha=0.6, geom=GEOMETRY, **line) -> list:
    """Base box, the virtual arm and the cart capsule (push_pose_outlines); the lines drawn."""
    box, cap, chain = push_pose_outlines(base, arms, geom)
    return [*ax.plot(box[:, 0], box[:, 1], color="0.35", lw=0.8, alpha=alpha, **line),
            *ax.plot(cap[:, 0], cap[:, 1], color=colour, lw=0.9, alpha=alpha, **line),
            *ax.plot(chain[:, 0], chain[:, 1], color="k", lw=1.0, alpha=alpha, marker=".", ms=3, **line)]


def draw_run(ax, run, colour, poses_every_s=3.0, label=None):
    ax.plot(run.cart[:, 0], run.cart[:, 1], color=colour, lw=1.6, label=label or f"{run.planner} cart")
    ax.plot(run.base[:, 0], run.base[:, 1], color=colour, lw=0.8, ls=":", alpha=0.8)
    step = max(1, int(round(poses_every_s / max(run.t[1] - run.t[0], 1e-9))))
    for k in range(0, len(run.t), step):
        draw_push_pose(ax, run.base[k], run.arms[k], colour, alpha=0.45)


def draw_reference(ax, ref):
    ax.plot(ref.poses[:, 0], ref.poses[:, 1], "k--", lw=0.8, label="reference")
    ax.plot(ref.poses[:, 0], ref.poses[:, 1], "k.", ms=3)


def plot_tracking(run, out_dir: Path) -> list[Path]:
    """trajectory.png (reference, cart and base paths, push poses) and error.png."""
    out_dir = Path(out_dir)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    draw_reference(ax, run.reference)
    draw_run(ax, run, PLANNER_COLOURS.get(run.planner, "tab:red"))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{run.planner} ({run.solver}) on {run.reference.name}: cart (solid), base (dotted), push poses")
    ax.legend(loc="best", fontsize=8)
    traj = _save(fig, out_dir / "trajectory.png", 130)

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    a1.plot(run.t, run.error, color=PLANNER_COLOURS.get(run.planner, "tab:red"))
    a1.set_ylabel("e = 2|dp|^2 + 0.5 dθ^2")
    a1.set_yscale("symlog", linthresh=1e-2)
    a1.grid(alpha=0.3)
    a2.plot(run.t, run.arms[:, 0], label="θ1")
    a2.plot(run.t, run.arms[:, 1], label="θ2")
    a2.set_ylabel("arm angles [rad]")
    a2.set_xlabel("t [s]")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    return [traj, _save(fig, out_dir / "error.png", 130)]


def plot_tracking_grid(runs_by_ref: dict, out_path: Path) -> Path:
    """The paper's tracking figure: for each reference, every planner's trajectory and error."""
    refs = list(runs_by_ref)
    fig, axes = plt.subplots(len(refs), 2, figsize=(13, 2.8 * len(refs)), gridspec_kw={"width_ratios": [2.2, 1]})
    axes = np.atleast_2d(axes)
    for row, name in enumerate(refs):
        runs = runs_by_ref[name]
        ax, ae = axes[row]
        draw_reference(ax, runs[0].reference)
        for run in runs:
            colour = PLANNER_COLOURS.get(run.planner, "tab:red")
            ax.plot(run.cart[:, 0], run.cart[:, 1], color=colour, lw=1.3, label=run.planner)
            ae.plot(run.t, run.error, color=colour, lw=1.0, label=run.planner)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=9)
        ae.set_yscale("symlog", linthresh=1e-2)
        ae.set_ylabel("e")
        ae.grid(alpha=0.3)
        if row == 0:
            ax.legend(fontsize=7, ncol=5, loc="upper left")
    axes[-1, 1].set_xlabel("t [s]")
    return _save(fig, out_path, 110)


def plot_control(run, out_dir: Path) -> list[Path]:
    """theta1.png: theta1 and its reference, and the error, over time."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    a1.plot(run.t, run.theta1_ref, "k--", lw=1, label="reference")
    a1.plot(run.t, run.theta1, color="tab:red", lw=1.2, label=run.controller)
    a1.set_ylabel("θ1 [rad]")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    what = "θ1 against the planner's θ1 while pushing through 10 waypoints" if run.task == "transport" else "cart turned in place through a step"
    a1.set_title(f"{run.controller}, payload {run.payload_kg:g} kg: {what}", fontsize=9)
    a2.plot(run.t, run.theta1 - run.theta1_ref, color="tab:red", lw=1.0)
    a2.set_ylabel("θ1 error [rad]")
    a2.set_xlabel("t [s]")
    a2.grid(alpha=0.3)
    return [_save(fig, Path(out_dir) / "theta1.png", 130)]
