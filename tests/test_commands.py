"""The command line: track and demo end to end, bad input refused with one line and no output."""

import json
import subprocess
import sys
import tempfile

import numpy as np
import pytest

from cartpush.planning.references import Reference, write_csv


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "cartpush", *args], capture_output=True, text=True, cwd=tempfile.gettempdir()
    )


@pytest.fixture(scope="module")
def short_reference(tmp_path_factory):
    t = np.linspace(0.0, 8.0, 33)
    ref = Reference("short", t, np.column_stack([0.3 * t, 0.3 * np.sin(0.4 * t), np.arctan(0.12 * np.cos(0.4 * t))]))
    path = tmp_path_factory.mktemp("ref") / "short.csv"
    write_csv(ref, path)
    return path


def test_track_writes_metrics_and_figures(short_reference, tmp_path):
    out = tmp_path / "lf"
    res = run("track", "--reference", str(short_reference), "--planner", "lf-mpc", "--out", str(out))
    assert res.returncode == 0, res.stderr
    m = json.loads((out / "metrics.json").read_text())
    for key in ("ok", "planner", "solver", "mean_error", "max_error", "final_error", "cusps", "diverged",
                "solve_ms_median", "solve_ms_p95", "solver_failures"):
        assert key in m
    assert m["ok"] and m["planner"] == "lf-mpc" and m["solver"] == "rti"  # the default
    # the LF cart does not skid (what remains is the simulator's 10-substep integration error)
    assert m["cusps"] == 0 and m["cart_slip_max_mps"] < 5e-3
    assert (out / "trajectory.png").stat().st_size > 10_000 and (out / "error.png").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--reference", "/nonexistent.csv", "--planner", "lf-mpc"], "reference file not found: /nonexistent.csv"),
        (["--reference", "{bad}", "--planner", "lf-mpc"], "{bad}:3: not a number: 1,x,0"),
        (["--reference", "{good}", "--planner", "lf-mpc", "--noise", "nan"], "--noise must be between 0 and 1 m, got nan"),
    ],
)
def test_track_bad_input_is_one_line_and_writes_nothing(args, message, short_reference, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y,theta\n0,0,0\n1,x,0\n")
    out = tmp_path / "out"
    args = [a.format(bad=bad, good=short_reference) for a in args]
    res = run("track", *args, "--out", str(out))
    assert res.returncode == 2
    assert res.stderr == f"cartpush track: error: {message.format(bad=bad)}\n"
    assert not out.exists()


def test_unknown_planner_is_refused(short_reference, tmp_path):
    res = run("track", "--reference", str(short_reference), "--planner", "rrt", "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "invalid choice: 'rrt'" in res.stderr


@pytest.mark.slow
def test_demo_reaches_the_goal_without_collision(tmp_path):
    out = tmp_path / "demo"
    res = run("demo", "--out", str(out))
    assert res.returncode == 0, res.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["ok"] and m["reached"] and m["collisions"] == 0 and m["failure"] is None
    assert m["min_clearance_m"] > 0.0
    # the whole stack: Hybrid A*, LF-MPC with CBF, GOB on the MuJoCo robot
    assert (m["scenario"], m["planner"], m["controller"], m["simulation"]) == ("narrow_u_turn", "lf-mpc", "gob", "mujoco")
    assert m["cart_slip_max_mps"] < 0.05  # the cart rolled on its wheels, it was not dragged
    assert m["replans"] == 0 and m["planner_hz_median"] > 100.0
    assert (out / "navigation.png").exists()
    from PIL import Image

    with Image.open(out / "navigation.gif") as gif:
        assert gif.format == "GIF" and gif.n_frames > 10
