"""``cartpush sweep``: a study as data. Its runs are the command line's runs (the same
metrics), a second call runs nothing new, a run that fails is a row with its error, Ctrl-C
leaves the study resumable, a bad SPEC is refused in one line, and a local Ray cluster gives
what the local workers give."""

import csv
import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# A short reference (1.5 m, a gentle bend): a run takes about 2 s.
SHORT = "x,y,theta\n0,0,0\n0.5,0,0\n1.0,0.1,0.2\n1.5,0.3,0.4\n"
# What differs between two runs of the same options: the solver's wall-clock times.
WALL_CLOCK = {"solve_ms_median", "solve_ms_p95"}


def _study(folder: Path, spec: str, references=("short.csv",)) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for name in references:
        (folder / name).write_text(SHORT)
    (folder / "spec.yaml").write_text(spec)
    return folder / "spec.yaml"


def _sweep(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "cartpush", "sweep", *map(str, args)], capture_output=True, text=True,
                          cwd=tempfile.gettempdir(), timeout=timeout)


def _rows(out: Path) -> list[dict]:
    with open(out / "results.csv") as f:
        return list(csv.DictReader(f))


GRID = "command: track\nfixed:\n  reference: short.csv\ngrid:\n  planner: [lf-mpc, nmpc]\n  seed: [0, 1]\n"


@pytest.mark.slow
def test_a_sweep_gives_the_command_lines_metrics_and_a_second_call_runs_nothing(tmp_path, cli):
    spec = _study(tmp_path / "study", GRID)
    out = tmp_path / "out"
    res = _sweep(spec, "--out", out, "--workers", "2")
    assert res.returncode == 0, res.stderr
    assert res.stdout == f"sweep: 4 runs (4 run now), 0 with an error -> {out / 'summary.md'}\n"
    rows = _rows(out)
    assert sorted((r["planner"], r["seed"]) for r in rows) == [("lf-mpc", "0"), ("lf-mpc", "1"), ("nmpc", "0"),
                                                               ("nmpc", "1")]
    assert {r["status"] for r in rows} == {"done"}
    for planner, seed in (("lf-mpc", "1"), ("nmpc", "0")):  # the same runs by hand
        by_hand = tmp_path / f"{planner}-{seed}"
        r = cli("track", "--reference", tmp_path / "study" / "short.csv", "--planner", planner, "--seed", seed,
                "--out", by_hand)
        assert r.returncode == 0, r.stderr
        expected = json.loads((by_hand / "metrics.json").read_text())
        row = next(r for r in rows if (r["planner"], r["seed"]) == (planner, seed))
        swept = json.loads((out / "runs" / row["run_id"] / "metrics.json").read_text())
        assert {k: v for k, v in swept.items() if k not in WALL_CLOCK} == \
            {k: v for k, v in expected.items() if k not in WALL_CLOCK}
        assert float(row["mean_error"]) == expected["mean_error"]
    summary = (out / "summary.md").read_text()
    assert "## By planner" in summary and "## By seed" in summary
    assert (out / "sweep.png").stat().st_size > 0
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/run.json")}
    again = _sweep(spec, "--out", out)
    assert again.returncode == 0, again.stderr
    assert again.stdout == f"sweep: 4 runs (0 run now), 0 with an error -> {out / 'summary.md'}\n"
    assert {p: p.stat().st_mtime_ns for p in out.glob("runs/*/run.json")} == stamps


@pytest.mark.slow
def test_a_run_that_fails_or_overruns_is_a_row_with_its_error(tmp_path):
    spec = _study(tmp_path / "study", "command: track\nfixed:\n  planner: lf-mpc\n  reference: short.csv\n"
                                      "grid:\n  noise: [0.0, 5.0]\n")
    out = tmp_path / "out"
    res = _sweep(spec, "--out", out)
    assert res.returncode == 0, res.stderr
    rows = {r["noise"]: r for r in _rows(out)}
    assert rows["0.0"]["status"] == "done" and rows["0.0"]["error"] == ""
    assert rows["5.0"]["status"] == "error"
    assert rows["5.0"]["error"] == "cartpush track: error: --noise must be between 0 and 1 m, got 5.0"
    assert "with an error" in (out / "summary.md").read_text() and rows["5.0"]["run_id"] in (out / "summary.md").read_text()
    # a run still going at --run-timeout is stopped: a row too, and the sweep goes on
    long_spec = _study(tmp_path / "long", f"command: track\nfixed:\n  reference: {ROOT / 'examples' / 'sharp_sine.csv'}\n"
                                          "grid:\n  planner: [lf-mpc]\n", references=())  # 7 s a run
    res = _sweep(long_spec, "--out", tmp_path / "long-out", "--run-timeout", "1")
    assert res.returncode == 0, res.stderr
    (row,) = _rows(tmp_path / "long-out")
    assert (row["status"], row["error"]) == ("error", "timed out after 1 s")
    # a failed run is done too, until --force runs it again
    res = _sweep(long_spec, "--out", tmp_path / "long-out", "--run-timeout", "1")
    assert res.stdout.startswith("sweep: 1 runs (0 run now), 1 with an error"), res.stdout
    res = _sweep(long_spec, "--out", tmp_path / "long-out", "--run-timeout", "1", "--force")
    assert res.stdout.startswith("sweep: 1 runs (1 run now), 1 with an error"), res.stdout


@pytest.mark.slow
def test_ctrl_c_leaves_the_study_resumable(tmp_path):
    spec = _study(tmp_path / "study", GRID)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cartpush", "sweep", str(spec), "--out", str(out), "--workers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tempfile.gettempdir())
    deadline = time.monotonic() + 120
    while not list(out.glob("runs/*/run.json")) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    done = len(list(out.glob("runs/*/run.json")))
    assert 1 <= done < 4, err
    assert err.strip().endswith(f"interrupted; the {done} runs done are kept in {out}: the same command goes on "
                                "from there"), err
    assert not (out / "results.csv").exists()  # the study's table is written once its runs are in
    again = _sweep(spec, "--out", out, "--workers", "2")
    assert again.returncode == 0, again.stderr
    assert again.stdout.startswith(f"sweep: 4 runs ({4 - done} run now), 0 with an error"), again.stdout
    assert {r["status"] for r in _rows(out)} == {"done"}


@pytest.mark.parametrize(("spec", "message"), [
    ("command: track\nfixed: {reference: short.csv, planner: lf-mpc}\nseeds: [1]\n",
     "unknown key 'seeds' (a SPEC has command, fixed, grid, cases)"),
    ("command: fly\n", "command must be one of navigate, control, track, got 'fly'"),
    ("command: track\nfixed: {reference: short.csv}\ngrid: {planner: [lf-mpc, warp]}\n",
     "argument --planner: invalid choice: 'warp' (choose from 'nmpc', 'wb-mpc', 'tt-mpc', 'lf-mpc')"),
    ("command: track\nfixed: {reference: short.csv, planner: lf-mpc, seed: one}\n",
     "argument --seed: invalid int value: 'one'"),
    ("command: track\nfixed: {reference: short.csv, planner: lf-mpc, speed: 2}\n", "fixed.speed: track has no option --speed"),
    ("command: track\nfixed: {reference: short.csv, planner: lf-mpc, out: x}\n",
     "fixed.out: not in a sweep: the sweep gives every run its own --out (DIR/runs/ID)"),
    ("command: track\nfixed: {reference: none.csv, planner: lf-mpc}\n", "reference: no such file: {folder}/none.csv"),
    ("command: track\nfixed: {reference: short.csv}\ngrid: {planner: lf-mpc}\n",
     "grid.planner must be a non-empty list of values"),
    ("command: navigate\nfixed: {map: short.csv, goal: [1, 2, 0], allow-unknown: 3}\n",
     "allow-unknown is a flag: true or false, got 3"),
    ("command: track\n  bad: [\n", None),
])
def test_a_bad_spec_is_refused_in_one_line_and_nothing_is_written(tmp_path, cli, spec, message):
    folder = tmp_path / "study"
    path = _study(folder, spec)
    out = tmp_path / "out"
    res = cli("sweep", path, "--out", out)
    assert res.returncode == 2 and res.stdout == "" and res.stderr.count("\n") == 1, res.stderr
    prefix = f"cartpush sweep: error: {path}: "
    assert res.stderr.startswith(prefix), res.stderr
    if message is None:
        assert res.stderr.startswith(prefix + "not valid YAML: "), res.stderr
    else:
        assert res.stderr == prefix + message.format(folder=folder) + "\n"
    assert not out.exists()


def test_bad_sweep_options_are_one_line(tmp_path, cli):
    spec = _study(tmp_path / "study", GRID)
    res = cli("sweep", spec, "--out", tmp_path / "out", "--workers", "0")
    assert (res.returncode, res.stderr) == (2, "cartpush sweep: error: --workers must be between 1 and 1024, got 0\n")
    res = cli("sweep", tmp_path / "none.yaml", "--out", tmp_path / "out")
    assert (res.returncode, res.stderr) == (2, f"cartpush sweep: error: study SPEC not found: {tmp_path / 'none.yaml'}\n")
    res = cli("sweep", spec, "--out", tmp_path / "out", "--workers", "2", "--ray-address", "127.0.0.1:1")
    assert res.returncode == 2 and "not allowed with argument" in res.stderr
    assert not (tmp_path / "out").exists()


def test_run_ids_are_the_options_as_the_spec_writes_them(tmp_path):
    """The same SPEC in another folder names the same runs: ids hash the SPEC's spelling,
    not the resolved paths; a case repeated is one run."""
    from cartpush.study import load_spec

    text = GRID + "cases:\n  - {}\n  - {}\n"
    a = load_spec(_study(tmp_path / "a", text))
    b = load_spec(_study(tmp_path / "elsewhere" / "b", text))
    assert [r.run_id for r in a] == [r.run_id for r in b] and len(a) == 4
    assert a[0].files["reference"] == str(tmp_path / "a" / "short.csv")
    assert a[0].argv()[:2] == ["track", "--planner=lf-mpc"]


# A bench of one run: a corridor whose map the bench generates, shipped to the Ray worker with
# the run (the cluster at argv[2]).
BENCH = """
import sys
from pathlib import Path
from cartpush.experiments.bench import run_bench
from cartpush.experiments.plan import BenchPlan
plan = BenchPlan(planners=(), references=(), simulations=(), controllers=(), payloads=(), single_arm_payloads=(),
                 regulation_controllers=(), scenarios=(), frameworks=("lf-mpc+gob",), widths=(3.6,),
                 simulation="kinematic")
out = Path(sys.argv[1])
out.mkdir()
run_bench(out, plan=plan, ray_address=sys.argv[2])
"""
# Two runs (a planner each) for the cluster: what the local workers give for the same runs.
RAY_GRID = "command: track\nfixed:\n  reference: short.csv\ngrid:\n  planner: [lf-mpc, nmpc]\n"


@pytest.mark.slow  # no real-time loop: the cluster shares the cores with the other tests
def test_a_sweep_and_the_bench_on_a_local_ray_cluster_equal_the_local_ones(tmp_path):
    import ray  # noqa: F401  (the test install has the Ray extra)
    if shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.fail("the Ray test needs unshare -n (root) to keep its cluster off the network")
    spec = _study(tmp_path / "study", RAY_GRID)
    local = _sweep(spec, "--out", tmp_path / "local", "--workers", "2")
    assert local.returncode == 0, local.stderr
    (tmp_path / "bench.py").write_text(BENCH)
    ray_cli = shutil.which("ray", path=os.path.dirname(sys.executable))
    script = (f"ip link set lo up && {ray_cli} start --head --node-ip-address 127.0.0.1 --port 6379 --num-cpus 2 "
              "--disable-usage-stats --include-dashboard false > /dev/null && "
              f"{sys.executable} -m cartpush sweep {spec} --out {tmp_path / 'ray'} --ray-address 127.0.0.1:6379 && "
              f"{sys.executable} {tmp_path / 'bench.py'} {tmp_path / 'bench-ray'} 127.0.0.1:6379; "
              f"rc=$?; {ray_cli} stop --force > /dev/null 2>&1; exit $rc")
    # Ray 2.61 authenticates every client with a token: the cluster's and the sweep's the same
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    res = subprocess.run(["unshare", "-n", "sh", "-c", script], capture_output=True, text=True, timeout=600,
                         cwd=tempfile.gettempdir(), env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.strip().splitlines()[-1] == f"sweep: 2 runs (2 run now), 0 with an error -> " \
                                                  f"{tmp_path / 'ray' / 'summary.md'}"
    by_id = {r["run_id"]: r for r in _rows(tmp_path / "local")}
    for row in _rows(tmp_path / "ray"):
        mine = by_id[row["run_id"]]
        assert {k: v for k, v in row.items() if k not in WALL_CLOCK | {"seconds"}} == \
            {k: v for k, v in mine.items() if k not in WALL_CLOCK | {"seconds"}}
        assert sorted(p.name for p in (tmp_path / "ray" / "runs" / row["run_id"]).iterdir()) == \
            sorted(p.name for p in (tmp_path / "local" / "runs" / row["run_id"]).iterdir())
    # the bench's corridor on the cluster: what the experiment gives in this process
    from cartpush.experiments.corridor_sweep import corridor_sweep

    on_ray = json.loads((tmp_path / "bench-ray" / "metrics.json").read_text())
    assert on_ray["runs"] == 1 and on_ray["where"] == "on the Ray cluster at 127.0.0.1:6379"
    (row,) = on_ray["corridor_sweep"]["rows"]
    assert row == json.loads(json.dumps(corridor_sweep((3.6,), "kinematic", ["lf-mpc+gob"])["rows"][0]))
    assert row["ok"] is True and (tmp_path / "bench-ray" / "corridor_sweep.png").stat().st_size > 10_000


def test_a_grid_bundle_varies_its_options_together(tmp_path):
    from cartpush.study import SpecError, load_spec

    spec = _study(tmp_path, "command: track\nfixed: {reference: short.csv}\ngrid:\n  seed: [0, 1]\n  framework:\n"
                            "    fast: {planner: nmpc, solver: rti}\n    paper: {planner: lf-mpc, solver: ipopt}\n")
    runs = load_spec(spec)
    assert sorted((r.labels["framework"], r.options["planner"], r.options["solver"], r.options["seed"]) for r in runs) == [
        ("fast", "nmpc", "rti", 0), ("fast", "nmpc", "rti", 1), ("paper", "lf-mpc", "ipopt", 0),
        ("paper", "lf-mpc", "ipopt", 1)]
    from cartpush.study.sweep import grouping

    assert grouping(runs) == ["framework", "seed"]  # planner and solver go with the bundle
    spec.write_text("command: track\nfixed: {reference: short.csv, planner: nmpc}\ngrid:\n  framework:\n"
                    "    a: {planner: lf-mpc}\n")
    with pytest.raises(SpecError) as err:
        load_spec(spec)
    assert str(err.value) == f"{spec}: planner is in fixed and grid.framework: give each option once"
    spec.write_text("command: track\nfixed: {reference: short.csv}\ngrid:\n  framework: {a: lf-mpc}\n")
    with pytest.raises(SpecError) as err:
        load_spec(spec)
    assert str(err.value) == f"{spec}: grid.framework (a bundle) must map names to option mappings"


def test_the_shipped_study_compares_the_three_frameworks_on_public_maps():
    from cartpush.study import load_spec

    runs = load_spec(ROOT / "examples" / "study_frameworks.yaml")
    assert len(runs) == 24 and len({r.run_id for r in runs}) == 24
    assert {r.labels["framework"] for r in runs} == {"lf-mpc+gob", "nmpc+pd", "wb-mpc+pd"}
    assert {Path(r.files["map"]).name for r in runs} == {"depot.yaml", "map.yaml"}


def test_the_shipped_solver_study_drives_every_route_with_both_solvers_in_both_simulations():
    """examples/study_solvers.yaml, the evidence for the default solver (docs/design.md): its
    routes start and end where the shipped scenarios put the cart."""
    from cartpush.navigation.scenarios import SCENARIOS
    from cartpush.study import load_spec

    runs = load_spec(ROOT / "examples" / "study_solvers.yaml")
    assert len(runs) == 48
    assert {(r.options["solver"], r.options["simulation"]) for r in runs} == {
        (s, m) for s in ("fatrop", "rti") for m in ("kinematic", "mujoco")}
    for r in runs:
        name = Path(r.files["map"]).stem
        if name in SCENARIOS:
            start, goal = SCENARIOS[name].route()
            assert r.options["start"] == pytest.approx(list(start), abs=1e-5)
            assert r.options["goal"] == pytest.approx(list(goal), abs=1e-5)
    seeds = sorted(r.options.get("seed", 0) for r in runs if "crowded_hall" in r.files["map"])
    assert seeds == sorted(list(range(5)) * 4)


@pytest.mark.slow
def test_a_run_shipped_to_a_worker_brings_its_map_and_its_image(tmp_path):
    """What a Ray task does on its worker, here on this machine: the map's YAML and the PNG it
    names arrive as bytes, the run finds them, and every file it wrote comes back."""
    from cartpush.study.execute import _shipped, run_shipped
    from cartpush.study.spec import load_spec

    maps = ROOT / "tests" / "data" / "aws_small_warehouse"
    spec = _study(tmp_path, f"command: navigate\nfixed: {{simulation: kinematic, map: {maps / 'map.yaml'}}}\n"
                            "cases:\n  - {start: [1.0, -8.0, 1.5708], goal: [1.0, 2.0, 1.5708]}\n")
    (run,) = load_spec(spec)
    inputs = _shipped(run)
    assert sorted(inputs["map"]) == ["map.yaml", "map_rotated.png"]
    result = run_shipped(run, inputs, None)
    assert (result["status"], result["error"]) == ("done", None)
    assert {"metrics.json", "navigation.png", "navigation.gif"} <= set(result["outputs"])
    m = json.loads(result["outputs"]["metrics.json"])
    assert m["ok"] and m["reached"] and m["collisions"] == 0
