"""``cartpush bench`` through the study machinery: each experiment a set of command-line runs
in processes of their own, the report drawn from their metrics.json and trace.npz. The rows
are the experiments' own results: the same as the experiment functions give when run in
this process (cartpush.experiments.*, the code the bench ran before it had workers)."""

import json

import numpy as np
import pytest

from cartpush.experiments.plan import BenchPlan
from cartpush.report.files import _clean

# What differs between two runs of the same options: wall-clock times.
WALL_CLOCK = {"solve_ms_median", "solve_ms_p95", "planner_hz_median", "real_time_factor", "global_plan_ms"}

# One run of each kind: a kinematic track, the impact test (the steering step with a push),
# a navigation scenario and two corridors, one too narrow for any path (kinematic: fast).
SMALL = BenchPlan(planners=("lf-mpc",), references=("sharp_sine",), simulations=("kinematic",), controllers=("gob",),
                  payloads=(), single_arm_payloads=(), impact_payload=5.1, regulation_controllers=(),
                  scenarios=("narrow_u_turn",), frameworks=("lf-mpc+gob",), seeds=(0,), widths=(3.6, 1.2),
                  simulation="kinematic")


def _as_json(value):
    return json.loads(json.dumps(_clean(value)))


def _same(got: dict, expected: dict) -> None:
    """Every measure of the in-process result, equal in the bench's (JSON: inf is null)."""
    expected = _as_json(expected)
    assert {k: got.get(k) for k in expected if k not in WALL_CLOCK} == \
        {k: v for k, v in expected.items() if k not in WALL_CLOCK}


@pytest.mark.slow
def test_the_bench_on_workers_gives_what_its_experiments_give_in_this_process(tmp_path):
    from cartpush.experiments.bench import run_bench
    from cartpush.experiments.corridor_sweep import corridor_sweep
    from cartpush.experiments.navigation_bench import navigation_experiments
    from cartpush.planning.mpc import MpcPlanner
    from cartpush.planning.references import sharp_sine
    from cartpush.planning.tracking import run_tracking
    from cartpush.sim.control_experiment import IMPACT_AT_S, ControlRun

    out = tmp_path / "bench"
    out.mkdir()
    seen = []
    m = run_bench(out, plan=SMALL, workers=2, progress=lambda total: seen.append(total) or (lambda record: None))
    assert seen == [5] and m["runs"] == 5 and m["where"] == "2 workers"

    (track,) = m["tracking"]
    _same(track, {**run_tracking(sharp_sine(), MpcPlanner("lf-mpc", SMALL.solver)).metrics(), "simulation": "kinematic"})
    # the impact row: its run's measures, as the experiment computes them from its time series
    (row,) = m["control"]["impact"]
    (folder,) = [f for f in (out / "runs").iterdir()
                 if json.loads((f / "run.json").read_text())["command"] == "control"]
    trace = np.load(folder / "trace.npz")
    impact = ControlRun("gob", 5.1, trace["t"], trace["theta1"], trace["theta1_ref"], False)
    after = (impact.t >= IMPACT_AT_S) & (impact.t < IMPACT_AT_S + 1.0)
    assert row == _as_json({"controller": "gob", "payload_kg": 5.1, "impact_n": 200.0,
                            "recovery_s": impact.impact_recovery_s(),
                            "max_error_after_impact_rad": float(np.abs(impact.theta1 - impact.theta1_ref)[after].max()),
                            "ok": True})
    assert 0.0 < row["recovery_s"] < 2.0
    nav = navigation_experiments(tmp_path, seeds=(0,), frameworks=["lf-mpc+gob"],
                                 simulation="kinematic", scenarios=["narrow_u_turn"])
    (nav_row,) = m["navigation"]["table"]
    _same(nav_row, nav["table"][0])
    assert m["navigation"]["same_global_path"] is True
    wide, narrow = m["corridor_sweep"]["rows"]
    _same(wide, corridor_sweep((3.6,), "kinematic", ["lf-mpc+gob"])["rows"][0])
    assert narrow["width_m"] == 1.2 and narrow["global_path"] is False and narrow["ok"] is False
    assert narrow["why"].startswith("no path: ")  # the search's own words, without the command's lead
    assert m["corridor_sweep"]["narrowest_m"] == {"lf-mpc+gob": 3.6}

    report = (out / "report.md").read_text()
    for heading in ("## Motion planning", "### Impact and regulation", "## Navigation", "### Narrow-corridor sweep"):
        assert heading in report
    assert "5 runs (2 workers)" in report
    for figure in m["figures"]:
        assert (out / figure).stat().st_size > 10_000, figure
    assert sorted(m["figures"]) == sorted(["tracking.png", "navigation_narrow_u_turn.png", "corridor_sweep.png"])
    for run in (out / "runs").iterdir():  # each run is a command's own output folder
        status = json.loads((run / "run.json").read_text())["status"]
        assert (run / "metrics.json").is_file() == (status == "done")
        assert (run / "trace.npz").is_file() == (status == "done")


def test_bench_refuses_bad_workers_and_workers_with_profiles(tmp_path, cli):
    res = cli("bench", "--out", tmp_path / "b", "--workers", "0")
    assert res.returncode == 2 and res.stderr == "cartpush bench: error: --workers must be between 1 and 1024, got 0\n"
    res = cli("bench", "--out", tmp_path / "b", "--workers", "2", "--profile", "wheelchair")
    assert res.returncode == 2 and res.stderr == ("cartpush bench: error: --workers and --ray-address run the "
                                                  "paper's bench; a --profile study runs in this process\n")
    assert not (tmp_path / "b").exists()
