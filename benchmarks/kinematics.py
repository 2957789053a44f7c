"""Median microseconds per call of the local-coordinate kinematics, through the Python
API and inside C++, printed as one JSON object.

    python benchmarks/kinematics.py [--iterations N]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import cartpush


def median_us(fn, args_list, repeat: int) -> float:
    samples = []
    n = len(args_list)
    for i in range(repeat):
        a = args_list[i % n]
        t0 = time.perf_counter_ns()
        fn(a)
        samples.append((time.perf_counter_ns() - t0) / 1e3)
    return float(np.median(samples))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=20000)
    args = parser.parse_args()

    arm = cartpush.load_robot()
    s = (np.arange(16) - 7.5) / 7.5
    psis = [np.array([0.3 * k, -0.4 * k, 0.45 + 0.05 * k, 0.4]) for k in s]
    qs = [arm.psi_to_q(p) for p in psis]

    python_us = {
        "q_to_psi": median_us(arm.q_to_psi, qs, args.iterations),
        "psi_to_q": median_us(arm.psi_to_q, psis, args.iterations),
        "gripper_jacobians": median_us(arm.gripper_jacobians, qs, args.iterations),
        "virtual_jacobians": median_us(
            lambda p: (cartpush.virtual_jacobian(p, "left"), cartpush.virtual_jacobian(p, "right")),
            psis,
            args.iterations,
        ),
    }
    cpp_us = arm.benchmark(max(64, 10 * args.iterations))
    print(json.dumps({"unit": "us_per_call_median", "python": python_us, "cpp": cpp_us}, indent=2))


if __name__ == "__main__":
    main()
