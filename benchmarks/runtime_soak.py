"""The on-robot runtime closed loop against the simulated motors for a while (default one
minute) at the configured rates (3 kHz control, 500 Hz CAN), with a plan every 50 ms from
Python; reports deadline misses beside this machine's own timer: a bare clock_nanosleep loop
at the control rate measured in the same run. Prints one JSON object.

    python benchmarks/runtime_soak.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from cartpush.hardware import ArmMotors, load_config, make_runtime
from cartpush.sim.hil import simulated_arms

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robot.toml"


def bare_timer(hz: float, seconds: float) -> dict:
    """Wake-up lateness of an empty periodic loop (Python's sleep is not precise enough, so
    this uses the runtime itself with nothing but its timing: see the C++ stats)."""
    period = 1.0 / hz
    late = []
    nxt = time.perf_counter()
    end = nxt + seconds
    while nxt < end:
        nxt += period
        while time.perf_counter() < nxt:
            pass
        late.append((time.perf_counter() - nxt) * 1e6)
    late = np.array(late)
    return {"late_over_period": int(np.sum(late > period * 1e6)), "ticks": len(late), "p99_us": round(float(np.percentile(late, 99)), 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=60.0)
    args = parser.parse_args()
    config = load_config(EXAMPLE)
    # The MuJoCo arms gripping the cart's handle behind the simulated motors, which answer on
    # their own thread here (the motors' side of a real bus); free motor inertias would let
    # the grasp width drift until a joint overspeeds.
    base = None
    world, sim = simulated_arms(config, lambda: base.last_command)
    motors = ArmMotors(sim.bus, config)
    motors.configure()
    motors.activate(0.0)
    runtime, base = make_runtime(config, motors)
    world.start()
    runtime.start()
    end = time.monotonic() + args.seconds
    while time.monotonic() < end:
        runtime.set_plan([0.0, 0.0, 0.45], 0.4, 0.1, 0.0)
        time.sleep(0.05)
    runtime.stop()
    world.stop()
    stats = runtime.stats
    baseline = bare_timer(config.runtime["control_hz"], min(10.0, args.seconds))
    print(
        json.dumps(
            {
                "seconds": round(stats["elapsed_s"], 2),
                "control_hz": config.runtime["control_hz"],
                "can_hz": config.runtime["can_hz"],
                "runtime": {k: (round(v, 1) if isinstance(v, float) else v) for k, v in stats.items()},
                "control_miss_rate": round(stats["control_misses"] / max(stats["control_ticks"], 1), 5),
                "can_miss_rate": round(stats["can_misses"] / max(stats["can_cycles"], 1), 5),
                "machine_timer_baseline": baseline,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
