"""The controller experiment in MuJoCo: the actuation path and its failure handling."""

import json
import subprocess
import sys
import tempfile

import numpy as np
import pytest

from cartpush.sim.control_experiment import run_control, z_for_cart_yaw
from cartpush.robot import CENTRED_PSI, L1


def test_reference_turns_the_cart_about_its_axle():
    z = z_for_cart_yaw(0.3)
    # Joint2 + L1 h(theta1 + theta2) is the cart centre, where it was in the centred pose
    centre = z[2] * np.array([np.cos(z[0]), np.sin(z[0])]) + L1 * np.array([np.cos(z[0] + z[1]), np.sin(z[0] + z[1])])
    np.testing.assert_allclose(centre, [CENTRED_PSI[2] + L1, 0.0], atol=1e-12)
    assert abs(z[0] + z[1] - 0.3) < 1e-12
    np.testing.assert_allclose(z_for_cart_yaw(0.0), CENTRED_PSI[:3], atol=1e-12)


def test_motor_commands_change_only_at_can_ticks():
    run = run_control("gob", duration_s=0.5, can_hz=120.0)
    changes = np.flatnonzero(np.any(np.diff(run.tau_ff, axis=0) != 0.0, axis=1)) + 1
    assert changes.size > 10  # it does change ...
    assert np.all(changes % run.hold_every == 0)  # ... but only when a CAN cycle delivers
    assert run.hold_every == 25 and run.can_updates == 60


def test_divergence_is_reported_not_raised():
    run = run_control("pd", duration_s=4.0, impact_n=1e12)
    m = run.metrics()
    assert run.diverged and not m["ok"]
    assert run.warnings and run.warnings[0].startswith("simulation diverged at t = 3.")


@pytest.mark.slow
def test_adaptive_controller_beats_pd_under_the_heavy_payload():
    ours = run_control("gob", payload_kg=22.2).metrics()
    pd = run_control("pd", payload_kg=22.2).metrics()
    assert ours["ok"] and pd["ok"]
    assert ours["rmse_rad"] < pd["rmse_rad"] and ours["lag_s"] < pd["lag_s"]


@pytest.mark.slow
def test_adaptive_controller_tracks_the_plan_where_pd_lags_under_the_heavy_payload():
    """Transport: LF-MPC pushes the cart through 10 waypoints on the MuJoCo robot, 22.2 kg."""
    from cartpush.sim.transport import run_transport

    ours = run_transport("gob", 22.2).metrics()
    pd = run_transport("pd", 22.2).metrics()
    assert ours["ok"] and ours["reached"] and pd["ok"]
    assert ours["rmse_rad"] < 0.5 * pd["rmse_rad"] and ours["lag_s"] < pd["lag_s"]


@pytest.mark.slow
def test_transport_with_one_arm_switched_off():
    from cartpush.sim.transport import run_transport

    run = run_transport("gob", 0.0, arm_failure="left")
    m = run.metrics()
    assert m["ok"] and m["arm_failure"] == "left"
    assert run.can_updates > 0 and not run.diverged


@pytest.mark.slow
def test_control_command_writes_metrics_and_refuses_bad_input(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "cartpush", "control", *args], capture_output=True, text=True,
                              cwd=tempfile.gettempdir())

    out = tmp_path / "c"  # the transport, pushed at 3 s
    res = run("--controller", "leso", "--payload", "5.1", "--impact", "200", "--out", str(out))
    assert res.returncode == 0, res.stderr
    m = json.loads((out / "metrics.json").read_text())
    for key in ("ok", "controller", "payload_kg", "rmse_rad", "max_error_rad", "lag_s"):
        assert key in m
    assert m["controller"] == "leso" and m["payload_kg"] == 5.1 and (out / "theta1.png").exists()
    assert m["task"] == "transport" and m["reached"]
    assert m["impact_n"] == 200.0 and m["max_error_after_impact_rad"] > 0.0
    step = tmp_path / "s"
    res = run("--controller", "gob", "--task", "step", "--impact", "200", "--out", str(step))
    assert res.returncode == 0, res.stderr
    assert json.loads((step / "metrics.json").read_text())["task"] == "step"
    bad = run("--controller", "gob", "--payload", "nan", "--out", str(tmp_path / "bad"))
    assert bad.returncode == 2
    assert bad.stderr == "cartpush control: error: --payload must be between 0 and 100 kg, got nan\n"
    assert not (tmp_path / "bad").exists()


def test_transport_lag_is_the_delay_that_aligns_response_and_reference():
    from cartpush.sim.control_experiment import ControlRun

    t = np.arange(0.0, 20.0, 1.0 / 300.0)
    ref = 0.2 * np.sin(2 * np.pi * t / 5.0) + 0.1 * np.sign(np.sin(2 * np.pi * t / 7.0))
    delay = int(0.25 * 300)
    response = np.concatenate([np.full(delay, ref[0]), ref[:-delay]])
    run = ControlRun("gob", 0.0, t, response, ref, False, task="transport")
    assert abs(run.metrics()["lag_s"] - 0.25) < 2.0 / 300.0
    assert ControlRun("gob", 0.0, t, ref, ref, False, task="transport").metrics()["lag_s"] == 0.0
