"""``cartpush track --simulation mujoco``: the planner's plan executed by the MuJoCo robot and
cart, the arms under the controller, the cart on its fixed wheels."""

import json

import pytest

# a gentle S-bend, 3 m: the cart steered both ways
S_BEND = "x,y,theta\n0,0,0\n0.75,0.1,0.25\n1.5,0.3,0.0\n2.25,0.1,-0.25\n3.0,0.0,0.0\n"


@pytest.mark.slow
def test_lf_mpc_on_the_mujoco_cart_follows_the_reference_on_its_wheels(tmp_path, cli):
    ref = tmp_path / "s_bend.csv"
    ref.write_text(S_BEND)
    m = {}
    for simulation in ("kinematic", "mujoco"):
        r = cli("track", "--reference", ref, "--planner", "lf-mpc", "--simulation", simulation,
                "--out", tmp_path / simulation)
        assert r.returncode == 0, r.stderr
        m[simulation] = json.loads((tmp_path / simulation / "metrics.json").read_text())
    dyn = m["mujoco"]
    assert (dyn["simulation"], dyn["controller"], dyn["planner"]) == ("mujoco", "gob", "lf-mpc")
    assert m["kinematic"]["controller"] is None
    assert dyn["ok"] and not dyn["diverged"], dyn
    assert dyn["cart_slip_max_mps"] < 0.1, dyn  # the wheels hold
    # the plan executed by the robot's arms tracks as the plan executed exactly does (3 % apart
    # when measured; the arms' dynamics may cost a quarter, not more)
    assert dyn["mean_error"] < 1.25 * m["kinematic"]["mean_error"], (dyn["mean_error"], m["kinematic"]["mean_error"])


def test_a_controller_is_for_the_mujoco_robot(tmp_path, cli):
    ref = tmp_path / "s_bend.csv"
    ref.write_text(S_BEND)
    r = cli("track", "--reference", ref, "--planner", "lf-mpc", "--controller", "pd", "--out", tmp_path / "o")
    assert (r.returncode, r.stderr) == (2, "cartpush track: error: --controller drives the MuJoCo robot's arms: "
                                           "add --simulation mujoco\n")
    assert not (tmp_path / "o").exists()
