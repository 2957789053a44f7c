"""The paper's adaptive-control and extreme-condition experiments, for ``cartpush bench``:
controllers x payloads on the transport task (LF-MPC pushing the cart through 10 waypoints,
the controller tracking the planned theta1) and on the in-place steering step, single-arm
transport, the impact test and the regulation task."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cartpush import _core  # noqa: E402
from cartpush.sim.control_experiment import IMPACT_AT_S, run_control, run_regulation  # noqa: E402
from cartpush.sim.transport import run_transport  # noqa: E402

PAYLOADS = (0.0, 5.1, 22.2)
IMPACT_N = 200.0
COLOURS = {"gob": "tab:red", "leso": "tab:purple", "pd": "tab:blue", "pd+l": "tab:green", "dpd": "tab:orange",
           "mrac": "tab:brown"}


def _traces(ax, runs, title):
    ax.plot(runs[0].t, runs[0].theta1_ref, "k--", lw=1, label="reference")
    for r in runs:
        ax.plot(r.t, r.theta1, color=COLOURS[r.controller], lw=1.0, label=r.controller)
    ax.set_title(title, fontsize=9)
    ax.set_ylabel("θ1 [rad]")
    ax.grid(alpha=0.3)


def control_experiments(out: Path, progress=None) -> dict:
    names = list(_core.CONTROLLER_NAMES)
    jobs = len(names) * (2 * len(PAYLOADS) + 2 + 1) + 3
    done = 0

    def tick():
        nonlocal done
        done += 1
        if progress:
            progress(done, jobs)

    def payload_table(experiment):
        rows, runs = [], {p: [] for p in PAYLOADS}
        for p in PAYLOADS:
            for c in names:
                run = experiment(c, p)
                runs[p].append(run)
                rows.append(run.metrics())
                tick()
        return rows, runs

    transport_rows, by_payload = payload_table(run_transport)
    step_rows, step_runs = payload_table(run_control)
    single_rows = []
    for p in (0.0, 22.2):
        for c in names:
            m = run_transport(c, p, arm_failure="left").metrics()
            single_rows.append({"controller": c, "payload_kg": p, "arm": "right only", "rmse_rad": m["rmse_rad"],
                                "max_error_rad": m["max_error_rad"], "ok": m["ok"]})
            tick()
    impact_rows, impact_runs = [], []
    for c in names:
        run = run_control(c, 22.2, impact_n=IMPACT_N)
        after = run.t >= IMPACT_AT_S
        err = np.abs(run.theta1 - run.theta1_ref)
        impact_rows.append({"controller": c, "payload_kg": 22.2, "impact_n": IMPACT_N,
                            "recovery_s": run.impact_recovery_s(),
                            "max_error_after_impact_rad": float(err[after & (run.t < IMPACT_AT_S + 1.0)].max()),
                            "ok": run.metrics()["ok"]})
        impact_runs.append(run)
        tick()
    regulation_rows, regulation_runs = [], []
    for c in ("gob", "pd", "dpd"):
        run = run_regulation(c)
        regulation_runs.append(run)
        m = run.metrics()
        regulation_rows.append({"controller": c, "rmse_rad": m["rmse_rad"], "max_error_rad": m["max_error_rad"],
                                "ok": m["ok"]})
        tick()

    for runs, name, what in ((by_payload, "control_payloads.png", "transport (dashed: gob's plan; each is scored on its own)"),
                             (step_runs, "control_step.png", "cart turned in place through a step")):
        fig, axes = plt.subplots(len(PAYLOADS), 1, figsize=(9, 2.6 * len(PAYLOADS)), sharex=True)
        for ax, p in zip(axes, PAYLOADS):
            _traces(ax, runs[p], f"{what}: payload {p:g} kg")
        axes[0].legend(fontsize=7, ncol=4)
        axes[-1].set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5))
    _traces(a1, impact_runs, f"{IMPACT_N:g} N lateral impact at t = {IMPACT_AT_S:g} s, 22.2 kg")
    a1.set_xlim(IMPACT_AT_S - 0.5, IMPACT_AT_S + 2.0)
    a1.legend(fontsize=7, ncol=4)
    _traces(a2, regulation_runs, "regulation ±0.3 rad of cart yaw, 22.2 kg on at 4 s, off at 10 s")
    a2.axvspan(4.0, 10.0, color="0.9")
    a2.legend(fontsize=7, ncol=4)
    a2.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "control_impact_regulation.png", dpi=110)
    plt.close(fig)

    return {
        "payloads": transport_rows,
        "step": step_rows,
        "single_arm": single_rows,
        "impact": impact_rows,
        "regulation": regulation_rows,
        "figures": ["control_payloads.png", "control_step.png", "control_impact_regulation.png"],
        # the experiments did what was asked of ours; a baseline failing a task is a result
        "ok": all(r["ok"] for r in transport_rows + step_rows + single_rows + impact_rows + regulation_rows
                  if r["controller"] == "gob"),
    }
