"""What ``cartpush bench`` runs, as runs of the study machinery (cartpush.study): each
experiment of the report is a set of ``cartpush track``, ``control`` or ``navigate`` command
lines, run in processes of their own on this machine's cores or as tasks on a Ray cluster,
each writing its metrics.json and trace.npz; the report is drawn from those.

`BenchPlan` holds the experiments' axes (the paper's by default; a test narrows them), and
each experiment module turns it into runs keyed by what they vary (its ``*_runs``) and
reads the outcomes back by the same keys (its ``*_section``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cartpush._core import CONTROLLER_NAMES
from cartpush.navigation.navigate import FRAMEWORKS
from cartpush.navigation.scenarios import SCENARIOS
from cartpush.planning.mpc import PLANNERS
from cartpush.planning.references import GENERATORS
from cartpush.planning.solvers import DEFAULT_SOLVER
from cartpush.report.trace import read_trace
from cartpush.study.execute import finished, run_dir, run_metrics
from cartpush.study.spec import Run

SEEDS = tuple(range(10))  # the pedestrians' seeds of a crowded scenario
WIDTHS = (5.6, 5.2, 4.8, 4.4, 4.0, 3.6, 3.2, 2.8, 2.4, 2.0)  # m between the walls of the corridor sweep


@dataclass(frozen=True)
class BenchPlan:
    """The axes of the bench's experiments."""

    solver: str = DEFAULT_SOLVER  # the tracking table's local planners' solver
    # tracking: every planner on every reference, in each simulation
    planners: tuple = tuple(PLANNERS)
    references: tuple = tuple(GENERATORS)
    simulations: tuple = ("kinematic", "mujoco")
    # control: controllers x payloads on transport and the steering step; single-arm transport;
    # the impact test; regulation
    controllers: tuple = tuple(CONTROLLER_NAMES)
    payloads: tuple = (0.0, 5.1, 22.2)
    single_arm_payloads: tuple = (0.0, 22.2)
    impact_payload: float = 22.2
    impact_n: float = 200.0
    regulation_controllers: tuple = ("gob", "pd", "dpd")
    # navigation: every scenario by every framework, the crowded ones over the seeds
    scenarios: tuple = tuple(SCENARIOS)
    frameworks: tuple = tuple(FRAMEWORKS)
    seeds: tuple = SEEDS
    # the narrow-corridor sweep
    widths: tuple = WIDTHS
    simulation: str = "mujoco"  # of the navigation and corridor runs


@dataclass
class Outcome:
    """A finished run: its folder, run.json and metrics.json (None when it ended in an error)."""

    folder: Path
    record: dict
    metrics: dict | None

    @property
    def error(self) -> str | None:
        """The run's own one-line error, without the command's ``cartpush CMD: error:`` lead."""
        text = self.record.get("error")
        if text and ": error: " in text:
            text = text.split(": error: ", 1)[1]
        return text

    def trace(self, **fields):
        return read_trace(self.folder, **fields)


def outcomes(out: Path, runs: dict) -> dict:
    """key -> Outcome for every run of `runs` (key -> Run) that has finished in out/runs."""
    got = {}
    for key, run in runs.items():
        record = finished(out, run)
        if record is None:
            continue
        got[key] = Outcome(run_dir(out, run), record, run_metrics(out, run, record))
    return got


def navigate_run(map_name: str, map_file: Path, start, goal, framework: str, simulation: str, **more) -> Run:
    """``cartpush navigate`` of one framework from start to goal on a map file."""
    planner, controller = FRAMEWORKS[framework]
    options = {"map": map_name, "start": [float(v) for v in start], "goal": [float(v) for v in goal],
               "planner": planner, "controller": controller, "simulation": simulation, **more}
    return Run("navigate", dict(sorted(options.items())), {"map": str(map_file)}, {"framework": framework})
