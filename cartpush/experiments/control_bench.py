"""The paper's adaptive-control and extreme-condition experiments, for ``cartpush bench``:
controllers x payloads on the transport task (LF-MPC pushing the cart through 10 waypoints,
the controller tracking the planned theta1) and on the in-place steering step, single-arm
transport, the impact test and the regulation task; each a ``cartpush control`` run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cartpush.sim.control_experiment import IMPACT_AT_S  # noqa: E402
from cartpush.study.spec import Run  # noqa: E402

COLOURS = {"gob": "tab:red", "leso": "tab:purple", "pd": "tab:blue", "pd+l": "tab:green", "dpd": "tab:orange",
           "mrac": "tab:brown"}


def _control(controller: str, task: str, **more) -> Run:
    return Run("control", dict(sorted({"controller": controller, "task": task, **more}.items())))


def control_runs(plan) -> dict:
    """(experiment, controller, payload) -> the ``cartpush control`` run of the bench."""
    runs = {}
    for task in ("transport", "step"):
        for p in plan.payloads:
            for c in plan.controllers:
                runs[(task, c, p)] = _control(c, task, payload=p)
    for p in plan.single_arm_payloads:
        for c in plan.controllers:
            runs[("single_arm", c, p)] = _control(c, "transport", payload=p, **{"arm-failure": "left"})
    for c in plan.controllers:
        runs[("impact", c, plan.impact_payload)] = _control(c, "step", payload=plan.impact_payload,
                                                            impact=plan.impact_n)
    for c in plan.regulation_controllers:
        runs[("regulation", c, 22.2)] = _control(c, "regulation")
    return runs


def _traces(ax, runs, title):
    ax.plot(runs[0].t, runs[0].theta1_ref, "k--", lw=1, label="reference")
    for r in runs:
        ax.plot(r.t, r.theta1, color=COLOURS[r.controller], lw=1.0, label=r.controller)
    ax.set_title(title, fontsize=9)
    ax.set_ylabel("θ1 [rad]")
    ax.grid(alpha=0.3)


def control_section(out: Path, runs: dict, outcomes: dict) -> dict:
    """The experiments' tables and figures from the bench's runs. A run that ended in an
    error is a row saying so (ok false, its error as `why`)."""
    tables = {name: [] for name in ("transport", "step", "single_arm", "impact", "regulation")}
    traces = {name: {} for name in tables}
    for (experiment, c, p), run in runs.items():
        o = outcomes[(experiment, c, p)]
        m = o.metrics
        if m is None:
            tables[experiment].append({"controller": c, "payload_kg": p, "ok": False, "why": o.error or "no result"})
            continue
        if experiment == "single_arm":
            row = {"controller": c, "payload_kg": p, "arm": "right only", "rmse_rad": m["rmse_rad"],
                   "max_error_rad": m["max_error_rad"], "ok": m["ok"]}
        elif experiment == "impact":
            row = {"controller": c, "payload_kg": p, "impact_n": m["impact_n"], "recovery_s": m["impact_recovery_s"],
                   "max_error_after_impact_rad": m["max_error_after_impact_rad"], "ok": m["ok"]}
        elif experiment == "regulation":
            row = {"controller": c, "rmse_rad": m["rmse_rad"], "max_error_rad": m["max_error_rad"], "ok": m["ok"]}
        else:
            row = m
        tables[experiment].append(row)
        traces[experiment].setdefault(p, []).append(o.trace(controller=c))

    def figure(name, panels):
        if not panels:
            return None
        fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.6 * len(panels)), sharex=True, squeeze=False)
        for ax, (runs_, title) in zip(axes[:, 0], panels):
            _traces(ax, runs_, title)
        axes[0, 0].legend(fontsize=7, ncol=4)
        axes[-1, 0].set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        return name

    transport = "transport (dashed: gob's plan; each is scored on its own)"
    figures = [
        figure("control_payloads.png", [(traces["transport"][p], f"{transport}: payload {p:g} kg")
                                        for p in sorted(traces["transport"])]),
        figure("control_step.png", [(traces["step"][p], f"cart turned in place through a step: payload {p:g} kg")
                                    for p in sorted(traces["step"])]),
    ]
    impact = [r for rs in traces["impact"].values() for r in rs]
    regulation = [r for rs in traces["regulation"].values() for r in rs]
    if impact and regulation:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5))
        (payload, impact_n), = {(k[2], run.options["impact"]) for k, run in runs.items() if k[0] == "impact"}
        _traces(a1, impact, f"{impact_n:g} N lateral impact at t = {IMPACT_AT_S:g} s, {payload:g} kg")
        a1.set_xlim(IMPACT_AT_S - 0.5, IMPACT_AT_S + 2.0)
        a1.legend(fontsize=7, ncol=4)
        _traces(a2, regulation, "regulation ±0.3 rad of cart yaw, 22.2 kg on at 4 s, off at 10 s")
        a2.axvspan(4.0, 10.0, color="0.9")
        a2.legend(fontsize=7, ncol=4)
        a2.set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(out / "control_impact_regulation.png", dpi=110)
        plt.close(fig)
        figures.append("control_impact_regulation.png")
    rows = [r for t in tables.values() for r in t]
    return {
        **{("payloads" if k == "transport" else k): v for k, v in tables.items()},
        "figures": [f for f in figures if f],
        # the experiments did what was asked of ours; a baseline failing a task is a result
        "ok": all(r["ok"] for r in rows if r["controller"] == "gob"),
    }
