"""The simulated actuation path in C++ (``_core.ArmDrive``) against the law written out here
in numpy: the controller's impedance command held between CAN ticks, kp (q_d - q) + kd (dq_d
- dq) + tau_ff saturated at each motor's limit, the dead arm's motors at zero, the observers
told what the motors apply; and the plant's inner steps in C++ against the same steps taken
one by one from Python with mujoco.mj_step."""

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cartpush import _core
from cartpush.planning.models import THETA1_MAX, THETA2_MAX, make_model
from cartpush.robot import centred_psi, load_robot
from cartpush.robot_interface import LocalPlan
from cartpush.sim.mujoco_model import mj_step_address
from cartpush.sim.push_plant import MujocoPushPlant

ARM = load_robot()
DT = 1.0 / 3000.0
# the per-step Python loop the plant had, kept as the benchmark's baseline
_spec = importlib.util.spec_from_file_location(
    "mujoco_plant_bench", Path(__file__).resolve().parents[1] / "benchmarks" / "mujoco_plant.py")
BENCH = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(BENCH)
ReferenceDrive = BENCH.PythonDrive


@pytest.mark.parametrize("controller, dead", [("gob", []), ("mrac", [0, 1, 2]), ("pd", [3, 4, 5])])
def test_the_drive_applies_the_held_impedance_law_as_written_out(controller, dead):
    rng = np.random.default_rng(3)
    mask = np.isin(np.arange(6), dead)
    limits = np.asarray(ARM.effort_limit)
    ours, theirs = _core.Controller(controller, ARM), _core.Controller(controller, ARM)
    q0 = np.asarray(ARM.psi_to_q(centred_psi()))
    for c in (ours, theirs):
        c.reset(q0, np.zeros(6))
    drive = _core.ArmDrive(ours, 25, limits, mask)
    reference = ReferenceDrive(theirs, 25, limits, mask)
    z = np.array(centred_psi()[:3])
    saturated = 0
    for k in range(200):
        # late on, joints far from the command and fast: the law runs into the limits
        far = 0.6 if k >= 150 else 0.05
        q = q0 + far * np.sin(0.01 * k + np.arange(6)) + 1e-3 * rng.standard_normal(6)
        dq = (5.0 if k >= 150 else 0.2) * rng.standard_normal(6)
        z_k = z + [0.002 * k, -0.001 * k, 0.0]
        tau = drive.torque(q, dq, z_k, 0.4, DT)
        np.testing.assert_array_equal(tau, reference.torque(q, dq, z_k, 0.4, DT))
        saturated += int(np.sum(np.abs(tau) == limits))
    assert drive.can_updates == 8 and drive.ticks == 200  # ticks 0, 25, ..., 175
    np.testing.assert_array_equal(drive.tau_ff, reference.mit[4])
    assert saturated > 0, "the case must reach the motors' limits"


def test_the_plants_inner_steps_in_cpp_are_the_steps_taken_one_by_one():
    """Two plants from one start under one plan: ours (the C++ steps between commands) and
    one whose every physics step is taken from Python, with the numpy law and mujoco.mj_step."""
    plan = LocalPlan(make_model("leader_follower"), *BENCH.PLAN)
    ours = MujocoPushPlant(BENCH.START)
    theirs, drive = BENCH.python_plant()
    for _ in range(5):  # 0.5 s: 1500 physics steps, 150 commands
        ours.execute(plan)
        BENCH.python_steps(theirs, drive, plan)
    np.testing.assert_array_equal(ours.sim.data.qpos, theirs.sim.data.qpos)
    np.testing.assert_array_equal(ours.sim.data.qvel, theirs.sim.data.qvel)
    np.testing.assert_array_equal(ours.z_ref, theirs.z_ref)
    assert ours.t == theirs.t and ours.failure is None
    assert np.hypot(*(ours.cart[:2] - BENCH.START[:2])) > 0.05  # it did move


def test_mj_step_is_the_loaded_librarys():
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>")
    a, b = mujoco.MjData(m), mujoco.MjData(m)
    import ctypes

    # the address called as the C++ steps call it, against MuJoCo's own binding
    ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)(mj_step_address())(m._address, a._address)
    mujoco.mj_step(m, b)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert b.time > 0.0 and a.time == b.time


def test_the_steps_refuse_arrays_they_cannot_use_in_place():
    p = MujocoPushPlant([0.0, 0.0, 0.0])
    m, d, sim = p.sim.model, p.sim.data, p.sim
    args = dict(mj_step=mj_step_address(), model=m._address, data=d._address, qpos=d.qpos, qvel=d.qvel, ctrl=d.ctrl,
                arm_qpos=sim.arm_qpos, arm_dof=sim.arm_dof, arm_act=sim.arm_act, z=p.z_ref, rates=(0.0, 0.0),
                bounds=(THETA1_MAX, THETA2_MAX), grasp_width=0.4, dt=DT, n=1, t=0.0)
    for change, message in (
        ({"ctrl": d.ctrl.copy().astype(np.float32)}, "ctrl must be a contiguous 1-D float64 array, writeable (used in place)"),
        ({"qpos": [0.0] * m.nq}, "qpos must be a contiguous 1-D float64 array (used in place)"),
        ({"z": np.zeros(4)}, "z must have shape (3,), got (4,)"),
        ({"arm_act": np.array([0, 1, 2, 3, 4, m.nu])}, f"arm_act must index an array of {m.nu}, got {m.nu}"),
        ({"arm_dof": np.arange(5)}, "arm_dof must be 6 indices"),
        ({"mj_step": 0}, "mj_step, model and data must be addresses"),
        ({"dt": 0.0}, "dt must be positive"),
        ({"n": -1}, "n must be non-negative"),
    ):
        with pytest.raises(ValueError) as err:
            p.drive.motors.steps(**{**args, **change})
        assert str(err.value) == message
    assert p.drive.motors.ticks == 0  # nothing stepped
