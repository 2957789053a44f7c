"""``cartpush tune``: Optuna searches an arm controller's tunable parameters (the ranges the
controller declares, ``Controller.tunable``) to minimise the θ1 RMSE of the MuJoCo control
experiment across payloads (and tasks): each trial is ``cartpush control --params FILE`` for
every payload and task, the runs those of a sweep (``cartpush.study.execute``), on this
machine's cores or a Ray cluster.

The study lives in a real database (``--storage``, default ``sqlite:///DIR/study.db``); a
second call with more trials continues it. Only this process talks to the database: trials
are asked for and told here, the workers run the experiments, so no two writers race for the
SQLite file (Optuna's "database is locked" with workers starting together), and a MuJoCo model
is only ever built inside the run's own process. For workers on several machines give a
database every one of them can reach (PostgreSQL); Optuna's FAQ warns against SQLite on a
network file system.

Trial 0 of a new study is the controller's defaults (for GOB, the paper's gains), so the
tuned result is always measured against them. Trials asked together (one batch per round, as
many as keep the workers busy) are not reproducible run to run even with the seeded sampler
(Optuna says so of parallel optimisation): each trial records its parameters, the sampler's
seed and every run it made.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from pathlib import Path

from cartpush.report.files import write_json_atomic
from cartpush.study.execute import finished, run_dir, run_jobs, run_metrics
from cartpush.study.spec import Run

#: The score of a run that did not finish its task (diverged, the arms out of reach): worse
#: than any finished run, whose θ1 RMSE is 0.01-0.2 rad.
FAILED_RUN_RAD = 1.0
TASKS = ("transport", "step")


class TuneError(ValueError):
    """A tune that cannot go on as asked: the message says why, in one line."""


@dataclass
class TuneResult:
    trials: int  # in the study, all calls
    ran: int  # trials this call completed
    best_value: float
    best_params: dict
    default_value: float | None  # trial 0's: the controller's defaults
    files: list[Path]


def tunable(controller: str) -> dict[str, tuple[float, float]]:
    """The parameters `controller` declares tunable, with their ranges."""
    from cartpush import _core
    from cartpush.robot import load_robot

    return dict(_core.Controller(controller, load_robot()).tunable)


def defaults(controller: str) -> dict[str, float]:
    from cartpush import _core
    from cartpush.robot import load_robot

    return dict(_core.Controller(controller, load_robot()).parameters)


def _storage(url: str):
    import optuna

    if url.startswith("sqlite:"):
        # a writer waits for the file's lock instead of failing at once
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 60}})
    return optuna.storages.RDBStorage(url)


def _runs(controller: str, params_file: Path, payloads, tasks) -> list[Run]:
    return [Run("control", {"controller": controller, "payload": p, "task": t, "params": params_file.name},
                {"params": str(params_file)}) for t in tasks for p in payloads]


def _score(out: Path, run: Run) -> float:
    record = finished(out, run)
    m = run_metrics(out, run, record) if record is not None else None
    if m is None:
        return FAILED_RUN_RAD
    rmse = m.get("rmse_rad")
    return float(rmse) if m.get("ok") and isinstance(rmse, (int, float)) and math.isfinite(rmse) else FAILED_RUN_RAD


def tune(controller: str, payloads: list[float], trials: int, out: str | Path, tasks=("transport",),
         workers: int = 1, ray_address: str | None = None, storage: str | None = None, seed: int = 0,
         run_timeout_s: float | None = None, progress=None) -> TuneResult:
    """`trials` more trials of the study in `out` (created, or continued); best.json and
    the figures. TuneError when the study in the storage was for another question."""
    import optuna

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    progress = progress if progress is not None else (lambda record: None)
    ranges = tunable(controller)
    if not ranges:
        raise TuneError(f"{controller} declares no tunable parameters")
    url = storage or f"sqlite:///{(out / 'study.db').resolve()}"
    question = {"controller": controller, "payloads": [float(p) for p in payloads], "tasks": list(tasks),
                "ranges": {k: list(v) for k, v in ranges.items()}}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name=f"cartpush-tune-{controller}", storage=_storage(url),
                                direction="minimize", load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=seed + len(_trials(url, controller))))
    asked = study.user_attrs.get("question")
    if asked is None:
        study.set_user_attr("question", question)
        study.enqueue_trial({k: min(max(v, ranges[k][0]), ranges[k][1]) for k, v in defaults(controller).items()
                             if k in ranges}, user_attrs={"defaults": True})
    elif asked != question:
        raise TuneError(f"the study in {url} tunes {asked['controller']} on payloads {asked['payloads']} "
                        f"(tasks {asked['tasks']}): give another --out or --storage for another question")
    # as many trials at a time as keep the workers busy (Ray: `workers` tasks in flight)
    batch = max(1, workers // (len(payloads) * len(tasks)))
    done = 0
    while done < trials:
        asked_now = [study.ask() for _ in range(min(batch, trials - done))]
        jobs, runs_of = [], {}
        for trial in asked_now:
            params = {k: trial.suggest_float(k, lo, hi, log=lo > 0) for k, (lo, hi) in ranges.items()}
            folder = out / "trials" / f"{trial.number:04d}"
            params_file = folder / "params.json"
            write_json_atomic(params_file, {"controller": controller, "params": params})
            runs_of[trial.number] = (folder, _runs(controller, params_file, payloads, tasks))
            jobs += [(folder, r) for r in runs_of[trial.number][1]]
        jobs = [(r, run_dir(folder, r)) for folder, r in jobs]
        run_jobs(jobs, workers, ray_address, run_timeout_s, progress)
        for trial in asked_now:
            folder, runs = runs_of[trial.number]
            scores = {f"{r.options['task']}@{r.options['payload']:g}kg": _score(folder, r) for r in runs}
            trial.set_user_attr("rmse_by_run", scores)
            trial.set_user_attr("runs", [str(run_dir(folder, r)) for r in runs])
            trial.set_user_attr("sampler_seed", seed)
            study.tell(trial, statistics.mean(scores.values()))
        done += len(asked_now)
    return _report(study, controller, out, done)


def _trials(url: str, controller: str) -> list:
    """The trials already in the study (none if it does not exist yet): the sampler's seed
    moves on with them, so a continued study does not ask for the same points again."""
    import optuna

    try:
        return optuna.load_study(study_name=f"cartpush-tune-{controller}", storage=_storage(url)).trials
    except KeyError:
        return []


def _report(study, controller: str, out: Path, ran: int) -> TuneResult:
    import optuna

    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    best = study.best_trial
    first = next((t for t in complete if t.user_attrs.get("defaults")), None)
    question = study.user_attrs["question"]
    write_json_atomic(out / "best.json", {
        "controller": controller, "params": best.params, "value_rad": best.value, "trial": best.number,
        "rmse_by_run": best.user_attrs.get("rmse_by_run"), "payloads_kg": question["payloads"],
        "tasks": question["tasks"], "defaults_value_rad": first.value if first else None, "trials": len(complete),
        "note": "value: the mean theta1 RMSE over the runs (a run that did not finish its task scores "
                f"{FAILED_RUN_RAD} rad); trials asked together are not reproducible run to run"})
    files = [out / "best.json", _history(complete, out, controller), _importances(study, out, controller)]
    return TuneResult(len(complete), ran, best.value, best.params, first.value if first else None,
                      [f for f in files if f is not None])


def _history(trials, out: Path, controller: str) -> Path:
    import matplotlib.pyplot as plt
    import numpy as np

    n = [t.number for t in trials]
    v = [t.value for t in trials]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.plot(n, v, "o", ms=4, color="#4c72b0", label="trial")
    ax.step(n, np.minimum.accumulate(v), where="post", color="#c44e52", label="best so far")
    d = [t for t in trials if t.user_attrs.get("defaults")]
    if d:
        ax.axhline(d[0].value, color="grey", ls="--", lw=1, label="defaults (trial 0)")
    ax.set_xlabel("trial")
    ax.set_ylabel("mean θ1 RMSE (rad)")
    ax.set_yscale("log")
    ax.set_title(f"cartpush tune {controller}: {len(trials)} trials")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "history.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _importances(study, out: Path, controller: str) -> Path | None:
    """importances.png: the parameters' importances by Optuna's PED-ANOVA (from 3 trials on;
    its fANOVA would need scikit-learn)."""
    import matplotlib.pyplot as plt
    import optuna

    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if len(complete) < 3:
        return None
    imp = optuna.importance.get_param_importances(study, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
    names = list(imp)[::-1]
    fig, ax = plt.subplots(figsize=(6.4, 0.35 * len(names) + 1.2))
    ax.barh(names, [imp[k] for k in names], color="#4c72b0")
    ax.set_xlabel("importance (PED-ANOVA)")
    ax.set_title(f"cartpush tune {controller}: what the RMSE depends on ({len(complete)} trials)")
    fig.tight_layout()
    path = out / "importances.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
