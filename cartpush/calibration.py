"""``cartpush calibrate``: each arm motor's offset, measured with the arms held in the
reference pose, written to a new robot configuration.

The offset is the motor's own reading at the joint's zero (``hardware.py``: motor =
offset + direction * gear_ratio * joint). The motors are read out of motor mode (exit-motor-mode
frames, which the firmware answers with its state: nothing moves), several times, and the
offsets go into the configuration the host applies: the motors' own set-zero is never sent,
so the calibration does not depend on what a motor keeps over a power cycle.

The reference pose is ``[calibration] reference_pose`` of the configuration (rad per joint;
a joint not named is at 0, the URDF's zero: each arm's links in one line along the arm
base's x axis, straight ahead).
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import numpy as np

from cartpush import _core
from cartpush.hardware import JOINTS, ConfigError, RobotConfig, load_config

#: Readings of one motor may spread by this much while its joint is held still (rad): a few
#: codes of the 16-bit position; more means the joint moved or is not held.
MAX_SPREAD_RAD = 0.005


class CalibrationError(RuntimeError):
    """Calibration could not measure or write the offsets: one line naming why."""


def measure_offsets(config: RobotConfig, bus, simulated=None, samples: int = 20) -> dict[str, float]:
    """The offset of each joint's motor (rad, motor side), from `samples` readings of the
    motors held at the configuration's reference pose. `simulated`: simulated motors on `bus`,
    served in the group's cycle (as ``hardware.ArmMotors``)."""
    if samples < 1:
        raise ValueError(f"samples must be at least 1, got {samples}")
    group = _core.MotorGroup(bus, config.group_config())
    if simulated is not None:
        group.serve_in_cycle(simulated)
    group.configure()
    readings = []
    for k in range(samples):
        if not group.probe(0.01 * k):
            raise CalibrationError(f"cannot read the motors: {group.last_error}")
        readings.append([s["motor_p"] for s in group.states])
    readings = np.array(readings)
    spread = readings.max(axis=0) - readings.min(axis=0)
    moving = int(np.argmax(spread))
    if spread[moving] > MAX_SPREAD_RAD:
        raise CalibrationError(f"joint '{JOINTS[moving]}' moved by {spread[moving]:.4f} rad while it was read: "
                               "hold the arms still in the reference pose")
    reference = config.reference_pose
    offsets = {}
    for j, (name, motor) in enumerate(zip(JOINTS, config.motors)):
        offsets[name] = float(readings[:, j].mean() - motor["direction"] * motor["gear_ratio"] * reference[j])
    return offsets


_TABLE = re.compile(r"^\s*\[")
_MOTORS = re.compile(r"^\s*\[\[\s*motors\s*\]\]")
_NAME = re.compile(r"^\s*name\s*=\s*[\"']([^\"']*)[\"']")
_OFFSET = re.compile(r"^\s*offset\s*=")


def with_offsets(text: str, offsets: dict[str, float], note: str) -> str:
    """The configuration's text with each [[motors]] table's ``offset`` set (replaced, or
    added after its ``name``); comments and everything else kept as they are."""
    lines = text.splitlines(keepends=True)
    out, block, placed = [], None, set()

    def close_block():
        if block is None:
            return
        name, body = block
        if name not in offsets:
            raise CalibrationError(f"a [[motors]] table names no arm joint ({name!r}): cannot place its offset")
        value = f"offset = {offsets[name]!r}  # {note}\n"
        kept = [ln for ln in body if not _OFFSET.match(ln)]
        at = next(i for i, ln in enumerate(kept) if _NAME.match(ln)) + 1
        out.extend(kept[:at] + [value] + kept[at:])
        placed.add(name)

    for line in lines:
        if _TABLE.match(line):
            close_block()
            block = None
            if _MOTORS.match(line):
                out.append(line)
                block = (None, [])
                continue
        if block is not None:
            m = _NAME.match(line)
            if m and block[0] is None:
                block = (m.group(1), block[1])
            block[1].append(line)
        else:
            out.append(line)
    close_block()
    if placed != set(JOINTS):
        missing = ", ".join(j for j in JOINTS if j not in placed)
        raise CalibrationError(f"the configuration's [[motors]] tables with a name line do not cover {missing}")
    return "".join(out)


def write_calibrated(config_path: str | Path, out_path: str | Path, offsets: dict[str, float], note: str) -> None:
    """A new configuration at `out_path`: the old one with the measured offsets, checked by
    loading it before it appears (atomically); never over an existing file."""
    config_path, out_path = Path(config_path), Path(out_path)
    if out_path.exists():
        raise CalibrationError(f"{out_path} exists: calibration writes a new configuration, never over a file")
    if not out_path.parent.is_dir():
        raise CalibrationError(f"{out_path.parent} is not a directory")
    text = with_offsets(config_path.read_text(), offsets, note)
    fd, tmp = tempfile.mkstemp(prefix=f".{out_path.name}.", suffix=".toml", dir=out_path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        try:
            written = load_config(tmp)
        except ConfigError as err:  # the offsets put a joint's range outside its motor's
            raise CalibrationError(str(err).replace(tmp, str(out_path))) from None
        for name, motor in zip(JOINTS, written.motors):
            if motor["offset"] != offsets[name]:
                raise CalibrationError(f"motor '{name}': the offset written is not the one measured")
        os.link(tmp, out_path)  # fails if out_path appeared meanwhile: never over a file
    finally:
        os.unlink(tmp)


__all__ = ["CalibrationError", "MAX_SPREAD_RAD", "measure_offsets", "with_offsets", "write_calibrated"]
