"""Every controller tuned with the same budget, against its own defaults (for GOB, the
paper's gains): ``cartpush tune --trials N`` per controller on the transport task over the
tuning payloads (0, 5.1 and 22.2 kg, the paper's), then each controller's defaults and its
tuned parameters on every tuning payload and on a held-out payload no trial saw, as plain
``cartpush control`` runs (one sweep). Prints one JSON object and writes DIR/tuned.md (the
table). The budget is the same for every controller, so the comparison is fair; it is small
(the default 10 trials: about 30 runs a controller), so the tuned numbers are what that buys.

    python benchmarks/tuned_controllers.py --out DIR [--trials 10] [--held-out 12] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

CONTROLLERS = ("gob", "leso", "pd", "pd+l", "dpd", "mrac")
TUNING_PAYLOADS = (0.0, 5.1, 22.2)


def _cartpush(*args) -> None:
    res = subprocess.run([sys.executable, "-m", "cartpush", *map(str, args)], capture_output=True, text=True,
                         cwd=tempfile.gettempdir())
    if res.returncode not in (0, 1):
        raise SystemExit(f"tuned_controllers: cartpush {' '.join(map(str, args[:3]))} failed: {res.stderr.strip()}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--held-out", type=float, default=12.0, help="a payload (kg) no trial ran")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    args = ap.parse_args()
    out = Path(args.out).resolve()
    controllers = args.controllers.split(",")
    payloads = ",".join(f"{p:g}" for p in TUNING_PAYLOADS)
    for c in controllers:  # the same budget for each
        _cartpush("tune", "--controller", c, "--payloads", payloads, "--trials", args.trials,
                  "--out", out / "tune" / c, "--workers", args.workers)
    # defaults and tuned, every payload, one sweep
    cases = []
    for c in controllers:
        cases.append(f"  - {{controller: {c}}}")
        cases.append(f"  - {{controller: {c}, params: tune/{c}/best.json}}")
    every = [*TUNING_PAYLOADS, args.held_out]
    spec = out / "evaluate.yaml"
    spec.write_text("command: control\nfixed: {task: transport}\n"
                    f"grid:\n  payload: [{', '.join(f'{p:g}' for p in every)}]\ncases:\n" + "\n".join(cases) + "\n")
    _cartpush("sweep", spec, "--out", out / "evaluate", "--workers", args.workers)
    rows = {}
    for run_json in (out / "evaluate" / "runs").glob("*/run.json"):
        record = json.loads(run_json.read_text())
        o = record["options"]
        metrics = run_json.with_name("metrics.json")
        m = json.loads(metrics.read_text()) if metrics.is_file() else {}
        key = (o["controller"], "tuned" if "params" in o else "defaults")
        rows.setdefault(key, {})[float(o["payload"])] = (m.get("rmse_rad") if m.get("ok") else None)
    table = []
    for c in controllers:
        for which in ("defaults", "tuned"):
            r = rows.get((c, which), {})
            table.append({"controller": c, "parameters": which,
                          **{f"rmse_{p:g}kg": r.get(p) for p in every},
                          "mean_tuning": _mean([r.get(p) for p in TUNING_PAYLOADS]),
                          "held_out": r.get(args.held_out)})
    result = {"trials_per_controller": args.trials, "tuning_payloads_kg": list(TUNING_PAYLOADS),
              "held_out_kg": args.held_out, "rows": table,
              "note": "theta1 RMSE (rad) of the MuJoCo transport; null: the run did not finish its task"}
    lines = [f"| controller | parameters | {' | '.join(f'{p:g} kg' for p in TUNING_PAYLOADS)} | mean | "
             f"held out: {args.held_out:g} kg |", "|" + " --- |" * (4 + len(TUNING_PAYLOADS))]
    for row in table:
        cells = [row[f"rmse_{p:g}kg"] for p in TUNING_PAYLOADS] + [row["mean_tuning"], row["held_out"]]
        lines.append(f"| {row['controller']} | {row['parameters']} | "
                     + " | ".join("–" if v is None else f"{v:.4f}" for v in cells) + " |")
    (out / "tuned.md").write_text("\n".join(lines) + "\n")
    print(json.dumps(result, indent=2))
    return 0


def _mean(values):
    values = [v for v in values if v is not None]
    return sum(values) / len(values) if len(values) == len(TUNING_PAYLOADS) else None


if __name__ == "__main__":
    raise SystemExit(main())
