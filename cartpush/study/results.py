"""What a study found: one row per run (``results.csv``, and ``results.parquet`` where pyarrow
is installed), a summary grouped by the grid's options (``summary.md``) and its figure
(``sweep.png``)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from cartpush.report.files import write_text_atomic
from cartpush.study.spec import option_text

# The metrics a summary shows per command: (metrics.json key, heading, how it aggregates).
HEADLINES = {
    "navigate": [("ok", "success", "rate"), ("collisions", "collisions", "mean"),
                 ("duration_s", "duration (s)", "mean"), ("min_clearance_m", "clearance (m)", "mean")],
    "control": [("ok", "success", "rate"), ("rmse_rad", "θ1 RMSE (rad)", "mean"),
                ("max_error_rad", "max error (rad)", "mean")],
    "track": [("ok", "success", "rate"), ("mean_error", "mean error", "mean"), ("cusps", "cusps", "mean"),
              ("solve_ms_median", "solve (ms)", "mean")],
}
RUN_COLUMNS = ["run_id", "status", "error", "seconds"]


def _scalars(metrics: dict, prefix: str = "") -> dict:
    """The scalar metrics, nested objects flattened with dots (runtime.fault_code); lists left out."""
    out = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            out.update(_scalars(value, f"{prefix}{key}."))
        elif value is None or isinstance(value, (bool, int, float, str)):
            out[f"{prefix}{key}"] = value
    return out


def _text(value) -> str:
    """A table cell: an option or metric as the command line writes it, blank for none."""
    return "" if value is None else option_text(value)


def rows(records: list[dict], metrics: list[dict | None]) -> list[dict]:
    """One row per run: its id, status, error and seconds, every option, every scalar metric
    (a metric that repeats an option's name and value is the option's column)."""
    out = []
    for record, m in zip(records, metrics):
        row = {k: record.get(k) for k in RUN_COLUMNS}
        options = {k: _text(v) for k, v in record["options"].items()}
        row.update(record.get("labels", {}))  # the grid's bundles, by the names of their members
        row.update(options)
        for key, value in _scalars(m or {}).items():
            if key in row and (key not in options or options[key] != _text(value)):
                key = f"metrics.{key}"
            if key not in row:
                row[key] = value
        out.append(row)
    return out


def write_table(out: Path, table: list[dict]) -> list[Path]:
    """results.csv (and results.parquet with pyarrow): columns in first-seen order."""
    columns: list[str] = []
    for row in table:
        columns += [c for c in row if c not in columns]
    path = out / "results.csv"
    partial = path.with_name(".results.csv.partial")
    with open(partial, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for row in table:
            w.writerow({c: _text(row.get(c)) for c in columns})
    partial.replace(path)
    written = [path]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    data = {c: [row.get(c) for row in table] for c in columns}
    for c, values in data.items():  # a column of mixed types (a metric null in some runs) as text
        kinds = {type(v) for v in values if v is not None}
        if len(kinds) > 1 and not kinds <= {int, float}:
            data[c] = [None if v is None else _text(v) for v in values]
    pq.write_table(pa.table(data), out / "results.parquet")
    return [*written, out / "results.parquet"]


def _mean(values: list) -> float | None:
    """The mean of the finite numbers (a flag counts as 0 or 1: a rate), None if there are none."""
    v = [float(x) for x in values if isinstance(x, (bool, int, float)) and math.isfinite(float(x))]
    if not v:
        return None
    return float(np.mean(v))


def groups(command: str, table: list[dict], by: list[str]) -> list[dict]:
    """Per option of `by` and each of its values: runs, errors, and each headline metric."""
    out = []
    for option in by:
        values = []
        for row in table:
            if row.get(option, "") not in values:
                values.append(row.get(option, ""))
        for value in values:
            members = [r for r in table if r.get(option, "") == value]
            done = [r for r in members if r["status"] == "done"]
            entry = {"option": option, "value": value, "runs": len(members), "errors": len(members) - len(done)}
            for key, _, _ in HEADLINES[command]:
                entry[key] = _mean([r.get(key) for r in done])
            out.append(entry)
    return out


def _fmt(value, how: str) -> str:
    if value is None:
        return "–"
    return f"{100 * value:.0f} %" if how == "rate" else f"{value:.3g}"


def write_summary(out: Path, command: str, table: list[dict], by: list[str], spec: Path) -> Path:
    heads = HEADLINES[command]
    errors = [r for r in table if r["status"] == "error"]
    lines = [f"# Sweep: `cartpush {command}`", "",
             f"SPEC `{spec}`: {len(table)} runs, {len(table) - len(errors)} done, {len(errors)} with an error. "
             "Every run's options and metrics are in `results.csv`; each run's files in `runs/<run_id>/`.", ""]
    for option in by:
        lines += [f"## By {option}", "", "| " + " | ".join([option, "runs", "errors", *(h for _, h, _ in heads)]) + " |",
                  "|" + " --- |" * (3 + len(heads))]
        for g in groups(command, table, [option]):
            lines.append("| " + " | ".join([f"`{g['value']}`", str(g["runs"]), str(g["errors"]),
                                            *(_fmt(g[k], how) for k, _, how in heads)]) + " |")
        lines.append("")
    if errors:
        lines += ["## Errors", "", "| run | error |", "| --- | --- |"]
        lines += [f"| `{r['run_id']}` | {str(r['error']).replace('|', '/')} |" for r in errors]
        lines.append("")
    return write_text_atomic(out / "summary.md", "\n".join(lines))


def write_figure(out: Path, command: str, table: list[dict], by: list[str]) -> Path:
    """sweep.png: a row per grouping option, a panel per headline metric, a bar per value
    with its run count above it."""
    import matplotlib.pyplot as plt

    heads = HEADLINES[command]
    by = by or ["command"]
    fig, axes = plt.subplots(len(by), len(heads), figsize=(3.2 * len(heads), 2.6 * len(by)), squeeze=False)
    for i, option in enumerate(by):
        gs = groups(command, [{**r, "command": command} for r in table], [option])
        labels = [str(g["value"]) or "(default)" for g in gs]
        for j, (key, heading, how) in enumerate(heads):
            ax = axes[i][j]
            values = [np.nan if g[key] is None else (100 * g[key] if how == "rate" else g[key]) for g in gs]
            bars = ax.bar(range(len(gs)), values, color="#4c72b0")
            for bar, g in zip(bars, gs):
                ax.annotate(f"n={g['runs'] - g['errors']}", (bar.get_x() + bar.get_width() / 2, 0),
                            xytext=(0, 2), textcoords="offset points", ha="center", fontsize=7, color="white")
            ax.set_xticks(range(len(gs)), labels, rotation=30, ha="right", fontsize=7)
            ax.set_title(heading + (" (%)" if how == "rate" else ""), fontsize=9)
            if j == 0:
                ax.set_ylabel(option)
    fig.tight_layout()
    path = out / "sweep.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
