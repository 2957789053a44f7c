"""The same sweep on 1 worker, on all of this machine's cores (2 here) and on a local Ray
cluster (started on loopback, in a private network namespace where this runs as root), each
configuration `--repeats` times, interleaved (the machine's speed drifts): wall time and runs
per minute side by side. The sweep: `--runs` kinematic `cartpush track` runs of LF-MPC and
NMPC on a short bend (about 2.5 s each, a process each). Prints one JSON object.

    python benchmarks/sweep_scaling.py [--runs 8] [--repeats 2] [--no-ray]
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SHORT = "x,y,theta\n0,0,0\n0.5,0,0\n1.0,0.1,0.2\n1.5,0.3,0.4\n"


def _spec(folder: Path, runs: int) -> Path:
    (folder / "short.csv").write_text(SHORT)
    seeds = list(range((runs + 1) // 2))
    (folder / "spec.yaml").write_text("command: track\nfixed:\n  reference: short.csv\n"
                                      f"grid:\n  planner: [lf-mpc, nmpc]\n  seed: {seeds}\n")
    return folder / "spec.yaml"


def _timed(cmd: list[str], env=None) -> float:
    t0 = time.monotonic()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tempfile.gettempdir())
    if res.returncode != 0:
        raise SystemExit(f"sweep_scaling: {' '.join(cmd[:4])} failed: {res.stderr.strip()[-500:]}")
    return time.monotonic() - t0


def _ray_sweep(spec: Path, out: Path) -> float:
    """The sweep against a Ray cluster started for it (on loopback), the cluster's start-up
    not counted: the wall time the sweep itself reports by its own clock."""
    ray = shutil.which("ray", path=os.path.dirname(sys.executable))
    if ray is None:
        raise SystemExit("sweep_scaling: Ray is not installed (pip install 'cartpush[ray]'), or pass --no-ray")
    timer = out.parent / f"{out.name}.seconds"
    sweep = (f"{sys.executable} -c \"import subprocess, sys, time; t0 = time.monotonic(); "
             f"r = subprocess.run([sys.executable, '-m', 'cartpush', 'sweep', '{spec}', '--out', '{out}', "
             f"'--ray-address', '127.0.0.1:6379']); open('{timer}', 'w').write(str(time.monotonic() - t0)); "
             f"sys.exit(r.returncode)\"")
    script = (f"ip link set lo up 2>/dev/null; {ray} start --head --node-ip-address 127.0.0.1 --port 6379 "
              f"--disable-usage-stats --include-dashboard false > /dev/null && {sweep}; rc=$?; "
              f"{ray} stop --force > /dev/null 2>&1; exit $rc")
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    private = ["unshare", "-n"] if shutil.which("unshare") and os.geteuid() == 0 else []
    _timed([*private, "sh", "-c", script], env)
    return float(timer.read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--no-ray", action="store_true")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    configs = {"1 worker": ["--workers", "1"], f"{cores} workers": ["--workers", str(cores)]}
    if not args.no_ray:
        configs["ray (local cluster)"] = None
    seconds: dict[str, list[float]] = {name: [] for name in configs}
    with tempfile.TemporaryDirectory(prefix="sweep-scaling-") as tmp:
        spec = _spec(Path(tmp), args.runs)
        for k in range(args.repeats):
            for name, extra in configs.items():
                out = Path(tmp) / f"out-{k}-{len(seconds[name])}-{name.split()[0]}"
                if extra is None:
                    seconds[name].append(_ray_sweep(spec, out))
                else:
                    seconds[name].append(_timed([sys.executable, "-m", "cartpush", "sweep", str(spec), "--out",
                                                 str(out), *extra]))
    runs = 2 * ((args.runs + 1) // 2)
    rows = {name: {"wall_s_median": round(statistics.median(s), 2), "wall_s_runs": [round(v, 2) for v in s],
                   "runs_per_minute": round(60 * runs / statistics.median(s), 1)} for name, s in seconds.items()}
    one = rows["1 worker"]["wall_s_median"]
    for row in rows.values():
        row["time_over_1_worker"] = round(row["wall_s_median"] / one, 3)
    print(json.dumps({"runs": runs, "cores": cores, "repeats": args.repeats, "sweeps": rows,
                      "note": "the same SPEC (kinematic track runs, a process each) run from scratch each time; "
                              "ray: the sweep against a local cluster started for it, its start-up not counted"},
                     indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
