"""Cost of a full six-motor bus cycle (six MIT commands out, six replies in, state updated)
against simulated motors over a socketpair, the codec's throughput, and the theoretical
bus limit for six motors at 1 Mbit/s, beside the paper's 120 Hz. Prints one JSON object.

    python benchmarks/can_bus.py [--cycles N]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cartpush import _core
from cartpush.hardware import ArmMotors, load_config, open_bus
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "robot.toml"
PAPER_CAN_HZ = 120.0


def frame_bits(payload_bytes: int) -> float:
    """Bits on the wire of a standard-id data frame: 47 bits of framing plus the payload,
    plus worst-case stuff bits (one per 4 bits of the 34 + 8n stuffable bits)."""
    return 47 + 8 * payload_bytes + (34 + 8 * payload_bytes - 1) // 4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cycles", type=int, default=20000)
    args = parser.parse_args()
    config = load_config(EXAMPLE)
    config.group["max_missed_replies"] = 1000  # the most allowed: measure the cost; a VM stall must not fault the run
    bus, sim = open_bus(config, simulate=True)
    motors = ArmMotors(bus, config)
    motors.configure()
    motors.activate(0.0)
    # The bus as it was (a system call a frame) and batched (sendmmsg / recvmmsg), interleaved
    # in blocks so that the machine's drift falls on both alike.
    runs = {False: [], True: []}
    block = max(args.cycles // 10, 1)
    for _ in range(10):
        for batched in (False, True):
            runs[batched].append(_core.benchmark_cycle(motors.group, sim, block, True, batched))

    def joined(batched, key):
        return np.concatenate([r[key] for r in runs[batched]])

    sync, per_frame = joined(True, "cycle_us"), joined(False, "cycle_us")
    host, host_per_frame = sync - joined(True, "motors_us"), per_frame - joined(False, "motors_us")
    threaded = np.array(_core.benchmark_cycle(motors.group, sim, args.cycles, False)["cycle_us"])
    missed = sum(s["missed"] for s in motors.states)
    n = 20000
    r = config.motors[0]["range"]
    t0 = time.perf_counter()
    for _ in range(n):
        _core.encode_command(1, 0.1, 0.2, 10.0, 1.0, 0.5, r)
    codec_py = n / (time.perf_counter() - t0)
    cycle_bits = 6 * (frame_bits(8) + frame_bits(8)) * 1.0  # command + 8-byte reply per motor
    print(
        json.dumps(
            {
                "motors": 6,
                "host_cycle_us_median": round(float(np.median(host)), 2),
                "host_cycle_us_p99": round(float(np.percentile(host, 99)), 2),
                "host_cycle_us_median_per_frame_syscalls": round(float(np.median(host_per_frame)), 2),
                "host_cycle_us_p99_per_frame_syscalls": round(float(np.percentile(host_per_frame, 99)), 2),
                "cycle_us_median": round(float(np.median(sync)), 2),
                "cycle_us_p99": round(float(np.percentile(sync, 99)), 2),
                "cycle_us_median_per_frame_syscalls": round(float(np.median(per_frame)), 2),
                "cycles": len(sync),
                "threaded_cycle_us_median": round(float(np.median(threaded)), 2),
                "threaded_cycle_us_p99": round(float(np.percentile(threaded, 99)), 2),
                "missed_replies": missed,
                "codec_frames_per_s": round(codec_py),
                "bus_limit_hz_1mbps": round(1e6 / cycle_bits, 1),
                "paper_can_hz": PAPER_CAN_HZ,
                "note": "host_cycle_us: the host's side of a cycle (codec, the bus's system calls, state "
                "update), the simulated motors' own time taken out; cycle_us: with it (they answer on the "
                "same thread); *_per_frame_syscalls: the bus as it was, a system call a frame (six sends, a "
                "poll and a read per reply), interleaved with the batched one (one sendmmsg, one poll, one "
                "recvmmsg); threaded_cycle_us: the motors answer from their own thread, so two thread "
                "hand-offs on this VM are included; codec_frames_per_s is through the binding",
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
