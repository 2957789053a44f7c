"""The README's promise at every entry point: bad input gets one line naming the problem,
exit status 2, and nothing written; Ctrl-C one line and exit 130; a run's files replace the
earlier run's at once. Plus property-based tests of the file readers: whatever the bytes,
a reader returns a value or raises its own one-line error, never anything else."""

import json
import math
import os
import signal
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cartpush.hardware import ConfigError, load_config
from cartpush.navigation.maps import MapError, load_map
from cartpush.planning.references import Reference, ReferenceError, read_csv, write_csv
from cartpush.report.files import write_metrics
from cartpush.report.staging import MANIFEST, staged

ROOT = Path(__file__).resolve().parents[1]
U_TURN = ROOT / "cartpush" / "scenarios" / "narrow_u_turn.yaml"
EXAMPLE = ROOT / "examples" / "robot.toml"


def run(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "cartpush", *args], capture_output=True, text=True,
                          cwd=tempfile.gettempdir(), timeout=timeout)


def assert_refused(res, command, message):
    assert res.returncode == 2, res.stderr
    assert res.stderr == f"cartpush {command}: error: {message}\n"
    assert res.stdout == ""


# ---------------------------------------------------------------- every command
@pytest.fixture
def reference(tmp_path):
    path = tmp_path / "ref.csv"
    path.write_text("x,y,theta\n0,0,0\n1,0,0\n")
    return path


@pytest.mark.parametrize(
    ("command", "args", "message"),
    [
        ("demo", [], None),
        ("track", ["--reference", "{ref}", "--planner", "lf-mpc", "--seed", "-1"],
         "--seed must be between 0 and 9223372036854775807, got -1"),
        ("track", ["--reference", "{ref}", "--planner", "lf-mpc", "--noise", "1e400"],
         "--noise must be between 0 and 1 m, got inf"),
        ("navigate", ["--map", str(U_TURN), "--start", "0,0,0", "--goal", "1,1,0", "--pedestrians", "10" * 20],
         "--pedestrians must be between 0 and 50, got " + "10" * 20),
        ("navigate", ["--map", str(U_TURN), "--start", "0,0,0", "--goal", "1,1,0", "--payload", "-1"],
         "--payload must be between 0 and 100 kg, got -1.0"),
        ("control", ["--controller", "gob", "--impact", "inf"], "--impact must be between -5000 and 5000 N, got inf"),
        ("control", ["--controller", "gob", "--payload", "nan"], "--payload must be between 0 and 100 kg, got nan"),
        ("control", ["--controller", "gob", "--can-hz", "0"], "--can-hz must be between 1 and 3000 Hz, got 0.0"),
        ("bench", [], None),
    ],
)
@pytest.mark.slow
def test_out_and_numbers_are_checked_before_any_work(tmp_path, reference, command, args, message):
    args = [a.format(ref=reference) for a in args]
    afile = tmp_path / "afile"
    afile.write_text("mine")
    # --out: a file, below a file, where nothing can be made (root may write /proc's bits), empty
    for out, why in ((str(afile), f"--out {afile} exists and is not a directory"),
                     (str(afile / "sub"), f"--out {afile / 'sub'}: {afile} is not a directory"),
                     ("/proc/cartpush-x", "--out /proc/cartpush-x: cannot create a directory in /proc: "
                                          "No such file or directory"),
                     ("", "--out must name a directory, got an empty path")):
        assert_refused(run(command, *args, f"--out={out}"), command, why)
    assert afile.read_text() == "mine"
    if message is not None:
        out = tmp_path / "out"
        assert_refused(run(command, *args, "--out", str(out)), command, message)
        assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["afile", *(["ref.csv"] if reference.exists() else [])])


def test_argparse_errors_are_one_line(tmp_path):
    res = run("track", "--planner", "lf-mpc")
    assert_refused(res, "track", "the following arguments are required: --reference, --out")
    res = run("navigate", "--map", "m.yaml", "--start", "0,0,0", "--goal", "1,1,0", "--seed", "1e400", "--out", "o")
    assert_refused(res, "navigate", "argument --seed: invalid int value: '1e400'")
    res = run("fly")
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "invalid choice: 'fly'" in res.stderr


def test_negative_coordinates_take_a_space(tmp_path):
    # (argparse alone reads '-5.3,-15,1.5708' as an option)
    out = tmp_path / "o"
    res = run("navigate", "--map", str(U_TURN), "--start", "-5.3,-15,1.5708", "--goal", "-1,-2,-3", "--out", str(out))
    assert_refused(res, "navigate", "start pose is in collision")
    assert not out.exists()


def test_a_map_yaml_with_bad_types_is_refused_by_the_command(tmp_path):
    bad = tmp_path / "m.yaml"
    bad.write_text("image: 3\nresolution: 0.05\norigin: [0, 0, 0]\n")
    out = tmp_path / "o"
    res = run("navigate", "--map", str(bad), "--start", "0,0,0", "--goal", "1,1,0", "--out", str(out))
    assert_refused(res, "navigate", f"{bad}: image must be a file name, got 3")
    assert not out.exists()


def test_ctrl_c_is_one_line_exit_130_and_writes_nothing(tmp_path):
    t = np.linspace(0.0, 60.0, 121)
    ref = tmp_path / "long.csv"
    write_csv(Reference("long", t, np.column_stack([0.3 * t, 0.3 * np.sin(0.2 * t), np.zeros_like(t)])), ref)
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "cartpush", "track", "--reference", str(ref), "--planner", "lf-mpc",
                             "--solver", "ipopt", "--out", str(out)],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=tempfile.gettempdir())
    first = proc.stderr.readline()  # the progress bar's first line: the run has started
    assert first.startswith("track lf-mpc ["), first
    time.sleep(0.5)  # most likely inside a solve, where CasADi catches the interrupt itself
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130
    lines = stderr.splitlines()
    assert lines[-1] == "cartpush track: interrupted, nothing written"
    assert all(line.startswith("track lf-mpc [") for line in lines[:-1]), lines  # nothing else (no solver noise)
    assert stdout == ""
    assert not out.exists()


# ---------------------------------------------------------------- the output directory
def test_a_finished_run_replaces_the_earlier_one_and_a_failed_one_changes_nothing(tmp_path):
    out = tmp_path / "o"
    with staged(out) as stage:
        (stage / "old.png").write_bytes(b"1")
        (stage / "same.png").write_bytes(b"1")
        write_metrics(stage, {"ok": True, "run": 1})
    (out / "notes.txt").write_text("the user's own")
    with staged(out) as stage:
        (stage / "same.png").write_bytes(b"2")
        (stage / "new.png").write_bytes(b"2")
        write_metrics(stage, {"ok": True, "run": 2})
    assert sorted(p.name for p in out.iterdir()) == sorted([MANIFEST, "metrics.json", "new.png", "same.png", "notes.txt"])
    assert json.loads((out / "metrics.json").read_text())["run"] == 2 and (out / "same.png").read_bytes() == b"2"
    assert stat.S_IMODE((out / "metrics.json").stat().st_mode) == 0o666 & ~_umask()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(KeyboardInterrupt):
        with staged(out) as stage:
            (stage / "same.png").write_bytes(b"3")
            raise KeyboardInterrupt
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    fresh = tmp_path / "a" / "b"
    with pytest.raises(ValueError):
        with staged(fresh):
            raise ValueError("bad input found late")
    assert not (tmp_path / "a").exists()


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ---------------------------------------------------------------- readers under hypothesis
lines = st.lists(st.text(alphabet="0123456789.,-+eEnaif xyzt\t", max_size=30), max_size=8)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(header=st.sampled_from(["x,y,theta", "x,y,theta,t", "x,y", "t,x,y,theta", ""]), body=lines)
def test_the_csv_reader_reads_or_refuses_in_one_line(tmp_path, header, body):
    path = tmp_path / "r.csv"
    path.write_text("\n".join([header, *body]) + "\n")
    try:
        ref = read_csv(path)
    except ReferenceError as err:
        assert "\n" not in str(err) and str(err).startswith(str(path))
        return
    assert np.all(np.isfinite(ref.poses)) and np.all(np.diff(ref.t) > 0) and ref.t[0] == 0.0
    assert ref.duration <= 3600.0


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(xy=st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-3.1, 3.1)), min_size=2, max_size=20))
def test_the_csv_reader_round_trips_what_write_csv_writes(tmp_path, xy):
    arr = np.array(xy)
    t = np.arange(len(arr), dtype=float)
    path = tmp_path / "r.csv"
    write_csv(Reference("r", t, arr), path)
    ref = read_csv(path)
    np.testing.assert_allclose(ref.poses[:, :2], arr[:, :2], atol=1e-6)
    np.testing.assert_allclose(np.cos(ref.poses[:, 2] - arr[:, 2]), 1.0, atol=1e-9)


yaml_value = st.one_of(st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=True), st.text(max_size=6),
                       st.lists(st.one_of(st.integers(-3, 3), st.floats(-3, 3), st.booleans()), max_size=4))


@pytest.mark.filterwarnings("ignore:Corrupt EXIF data")  # Pillow, reading the garbage it is given
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.dictionaries(st.sampled_from(["image", "resolution", "origin", "negate", "occupied_thresh",
                                              "free_thresh"]), yaml_value, max_size=3),
       prefix=st.sampled_from([b"P5 4 3 255\n" + bytes(12), b"P2 4 3 255\n", b"P5 4 3 65535\n", b"P6 4 3 255\n",
                               b"\x89PNG\r\n\x1a\n", b"GIF89a", b"BM", b"II*\x00", b""]),
       pgm=st.binary(max_size=40))
def test_the_map_loader_reads_or_refuses_in_one_line(tmp_path, edits, prefix, pgm):
    import yaml

    (tmp_path / "m.pgm").write_bytes(prefix + pgm)  # map_server reads any image format: so do we
    meta = {"image": "m.pgm", "resolution": 0.05, "origin": [0.0, 0.0, 0.0], **edits}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(meta))
    try:
        occupancy = load_map(path)
    except MapError as err:
        assert "\n" not in str(err) and str(path.parent) in str(err)
        return
    assert occupancy.resolution > 0 and all(math.isfinite(v) for v in occupancy.origin)
    assert occupancy.cells.ndim == 2 and set(np.unique(occupancy.cells)) <= {0, 1, 2}


@pytest.mark.parametrize(
    ("yaml_text", "message"),
    [
        ("image: m.pgm\nresolution: true\norigin: [0, 0, 0]\n", "resolution must be a positive number of m per cell, got True"),
        ("image: [m.pgm]\nresolution: 0.05\norigin: [0, 0, 0]\n", "image must be a file name, got ['m.pgm']"),
        ("image: \"m\\n.pgm\"\nresolution: 0.05\norigin: [0, 0, 0]\n", "image must be a file name, got 'm\\n.pgm'"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, true, 0]\n", "origin must be [x, y, yaw], got [0, True, 0]"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0.5\n", "negate must be 0 or 1, got 0.5"),
        ("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nfree_thresh: false\n",
         "thresholds need 0 <= free_thresh < occupied_thresh <= 1, got False and 0.65"),
    ],
)
def test_map_keys_are_type_checked(tmp_path, yaml_text, message):
    (tmp_path / "m.pgm").write_bytes(b"P5 2 2 255\n" + bytes(4))
    (tmp_path / "m.yaml").write_text(yaml_text)
    with pytest.raises(MapError) as err:
        load_map(tmp_path / "m.yaml")
    assert str(err.value) == f"{tmp_path / 'm.yaml'}: {message}"


def test_an_unreadable_ascii_pgm_names_the_file(tmp_path):
    (tmp_path / "m.pgm").write_text("P2\n2 2\n255\n0 255\nx 0\n")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapError) as err:
        load_map(tmp_path / "m.yaml")
    assert str(err.value) == f"{tmp_path / 'm.pgm'}: ASCII PGM holds a value that is not an integer"


toml_scalar = st.one_of(st.booleans(), st.integers(-2, 2**70), st.floats(allow_nan=False), st.text(max_size=5))


def _toml(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return json.dumps(v)
    return str(v)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["bitrate = 1000000", "master_id = 0", "control_hz = 3000.0", "can_hz = 500.0",
                            "reply_timeout_us = 1500", "watchdog_timeout_s = 0.05", "damping_kd = 0.8",
                            "activation_attempts = 3", "id = 3", "torque_limit = 9.0", "t_max = 15.0",
                            "kd_min = 0.0", 'name = "gob"']),
       value=toml_scalar)
def test_the_robot_config_loader_reads_or_refuses_in_one_line(tmp_path, key, value):
    text = EXAMPLE.read_text()
    name = key.split(" = ")[0]
    path = tmp_path / "robot.toml"
    path.write_text(text.replace(key, f"{name} = {_toml(value)}", 1))
    try:
        config = load_config(path)
    except ConfigError as err:
        assert "\n" not in str(err) and str(err).startswith(str(path))
        return
    assert len(config.motors) == 6 and config.bitrate in (125_000, 250_000, 500_000, 1_000_000)


def test_the_command_lines_names_are_the_implementations_own():
    """cartpush.choices keeps the parser light; each of its tuples is its table's keys."""
    from cartpush import choices
    from cartpush.planning import solvers
    from cartpush.planning.mpc import PLANNERS
    from cartpush.planning.references import GENERATORS
    from cartpush.sim import robots

    assert choices.PLANNER_NAMES == tuple(PLANNERS)
    assert choices.REFERENCE_NAMES == tuple(GENERATORS)
    assert robots.SIMULATIONS is choices.SIMULATIONS and solvers.SOLVER_NAMES is choices.SOLVER_NAMES
    with pytest.raises(ValueError) as err:
        robots.robot_factory("gazebo", None)
    assert str(err.value) == "unknown simulation 'gazebo' (choose from mujoco, kinematic)"

