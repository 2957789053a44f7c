"""Cost of one full controller step, timed in C++ over >= 1e5 steps in closed loop with the
nominal plant, for ours (TD + GOB + LESO + law + projection + PD) and every baseline,
beside the paper's 3 kHz. Prints one JSON object.

    python benchmarks/controller_rate.py [--steps N]
"""

from __future__ import annotations

import argparse
import json

import cartpush
from cartpush import _core
from cartpush.control import PAPER_RATE_HZ


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=200_000)
    args = parser.parse_args()
    arm = cartpush.load_robot()
    results = []
    for name in cartpush.CONTROLLER_NAMES:
        r = _core.benchmark_controller(name, arm, max(100_000, args.steps))
        results.append({"controller": name, **{k: round(v, 3) for k, v in r.items()}})
    ours = results[0]
    print(
        json.dumps(
            {
                "paper": {"controller": "gob", "rate_khz": PAPER_RATE_HZ / 1e3},
                "ours": ours,
                "capability_over_paper": round(ours["max_rate_khz"] / (PAPER_RATE_HZ / 1e3), 1),
                "controllers": results,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
