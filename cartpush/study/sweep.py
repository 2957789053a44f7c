"""``cartpush sweep SPEC.yaml --out DIR``: every run of a SPEC not yet done, on this machine's
cores or a Ray cluster, then the study's table, summary and figure over all of its runs."""

from __future__ import annotations

import json
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from cartpush.study.execute import finished, run_dir, run_jobs, run_metrics
from cartpush.study.results import rows, write_figure, write_summary, write_table
from cartpush.study.spec import Run, load_spec


@dataclass
class SweepResult:
    runs: int  # in the SPEC
    ran: int  # by this call
    errors: int  # runs whose row is an error (this call's and earlier ones')
    lost: int  # runs whose Ray worker was lost: no row, run again by the next call
    files: list[Path]


class Progress:
    """runs done / failed / remaining and the ETA on stderr: redrawn in place on a terminal,
    a line per 10 % in a log."""

    def __init__(self, total: int, stream=sys.stderr, what: str = "sweep"):
        self.total, self.done, self.failed, self.what = total, 0, 0, what
        self.stream, self.t0, self._shown = stream, time.monotonic(), -1
        self.tty = stream.isatty()

    def __call__(self, record: dict) -> None:
        self.done += 1
        self.failed += record["status"] == "error"
        left = self.total - self.done
        rate = self.done / max(time.monotonic() - self.t0, 1e-9)
        eta = f"{left / rate:.0f} s" if left else "0 s"
        line = f"{self.what}: {self.done} done ({self.failed} failed), {left} remaining, ETA {eta}"
        if self.tty:
            self.stream.write("\r" + line + ("\n" if not left else ""))
        elif self.done * 10 // self.total > self._shown or not left:
            self._shown = self.done * 10 // self.total
            self.stream.write(line + "\n")
        self.stream.flush()


def grouping(runs: list[Run]) -> list[str]:
    """What the summary groups by: the grid's bundles, then the other options that take more
    than one value."""
    bundles = sorted({k for r in runs for k in r.labels})
    names = sorted({k for r in runs for k in r.options} - {k for r in runs for k in r.bundled})
    return bundles + [n for n in names if len({json.dumps(r.options.get(n)) for r in runs}) > 1]


def sweep(spec: str | Path, out: str | Path, workers: int | None = None, ray_address: str | None = None,
          force: bool = False, run_timeout_s: float | None = None, progress=None) -> SweepResult:
    """Runs what `spec` asks and `out` does not hold yet (all of it with `force`), then writes
    results.csv, summary.md and sweep.png over every run. SpecError for a bad SPEC (before
    anything runs); KeyboardInterrupt leaves `out` resumable."""
    spec, out = Path(spec), Path(out)
    runs = load_spec(spec)
    out.mkdir(parents=True, exist_ok=True)
    if force:
        for run in runs:
            shutil.rmtree(run_dir(out, run), ignore_errors=True)
    todo = [r for r in runs if finished(out, r) is None]
    progress = progress if progress is not None else Progress(len(todo))
    lost = run_jobs([(run, run_dir(out, run)) for run in todo], workers, ray_address, run_timeout_s, progress)
    records, metrics = [], []
    for run in runs:
        record = finished(out, run)
        if record is None:
            continue
        records.append(record)
        metrics.append(run_metrics(out, run, record))
    table = rows(records, metrics)
    by = grouping(runs)
    command = runs[0].command
    files = [*write_table(out, table), write_summary(out, command, table, by, spec),
             write_figure(out, command, table, by)]
    errors = sum(r["status"] == "error" for r in records)
    return SweepResult(len(runs), len(todo) - lost, errors, lost, files)
