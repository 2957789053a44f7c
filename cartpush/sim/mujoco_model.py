"""The MuJoCo model of the robot pushing the cart, built with MjSpec from the active profile
(cartpush.profile): the robot from its URDF (a free base on wheels, the linear stage held at
the handle's height, Joint1 the profile's offset ahead of the base axle, the two SCARA arms
driven by joint torques), the grippers welded to the cart's handle, the cart generated from
the profile (cartpush.sim.cart_model: fixed wheels on its axle, casters elsewhere), and an
optional payload with a CoM offset.
"""

from __future__ import annotations

import ctypes
import functools
import os
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from cartpush.profile import active
from cartpush.robot import load_robot
from cartpush.sim.cart_model import add_cart
from cartpush.sim.world import SENSED_GROUP



def base_wheels(spec: mujoco.MjSpec) -> tuple[float, float]:
    """(radius, separation) of the base's drive wheels, from the robot's URDF."""
    left, right = spec.body("left_wheel"), spec.body("right_wheel")
    return float(left.geoms[0].size[0]), float(abs(left.pos[1] - right.pos[1]))


def arm_base_height(spec: mujoco.MjSpec) -> float:
    """Joint1's height above the floor with the stage at 0: the wheels' radius, the stage's
    origin on the base and the arm base's on the stage (the URDF's)."""
    radius, _ = base_wheels(spec)
    return radius + float(spec.body("lift_link").pos[2]) + float(spec.body("arm_base").pos[2])
ARM_JOINTS = ("left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist")
TIMESTEP = 0.0005  # s: 2 kHz physics
IMPACT_AT_S, IMPACT_DURATION_S = 3.0, 0.05  # the lateral impact on the cart: when, how long


@functools.cache
def mj_step_address() -> int:
    """mj_step of the MuJoCo library the mujoco package loaded (not a second copy of it), for
    the C++ loops that step the physics (``cartpush._core.ArmDrive.steps``)."""
    here = Path(mujoco.__file__).parent
    libs = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
    if not libs:
        raise RuntimeError(f"no libmujoco in {here}: the mujoco package is not the one cartpush expects")
    lib = ctypes.CDLL(str(libs[0]), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
    return ctypes.cast(lib.mj_step, ctypes.c_void_p).value


def impact_point() -> tuple[float, float, float]:
    """Where the impact strikes, in the cart frame: the middle of the deck's front edge (the
    paper cart's (0.35, 0, 0.25))."""
    p = active()
    return (p.cart_length - p.axle_offset, 0.0, max(0.31, p.cart_wheel_radius + 0.2) - p.cart_wheel_radius)


def apply_impact(model, data, cart_body: int, force_n: float) -> None:
    """A force sideways in the cart's frame at IMPACT_POINT (0 clears it). Struck at its front,
    the cart yaws about its axle, which its wheels allow and the arms must resist; a push
    through the axle would only meet the wheels' friction."""
    if force_n == 0.0:
        data.xfrc_applied[cart_body] = 0.0
        return
    rot = data.xmat[cart_body].reshape(3, 3)
    force = rot @ np.array([0.0, force_n, 0.0])
    point = data.xpos[cart_body] + rot @ np.asarray(impact_point())
    data.xfrc_applied[cart_body, :3] = force
    data.xfrc_applied[cart_body, 3:] = np.cross(point - data.xipos[cart_body], force)  # about the CoM


@dataclass(frozen=True)
class Scenario:
    payload_kg: float = 0.0
    # the payload's CoM in the cart frame (m, from the axle's midpoint): the profile's
    payload_offset: tuple[float, float, float] = field(default_factory=lambda: active().payload_position)
    rolling_resistance: float = 0.02
    world: tuple = ()  # boxes around the robot (cartpush.sim.world.Box): walls, unmapped obstacles


def _robot_spec() -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(active().urdf))
    spec.compiler.fusestatic = False  # keep arm_base and the grippers as bodies
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    return spec


def build_spec(scenario: Scenario = Scenario()) -> mujoco.MjSpec:
    spec = _robot_spec()
    world = spec.worldbody
    world.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 0.1], friction=[1.0, 0.005, 0.0001], name="floor")
    # The arms and grippers work above the cart's deck and hold its handle: they touch the
    # cart only through the grasp welds, so their geoms take no part in contacts.
    for name in ("left", "right"):
        for link in ("link1", "link2", "link3"):
            for g in spec.body(f"{name}_{link}").geoms:
                g.contype = g.conaffinity = 0
    for g in spec.body("lift_link").geoms:
        g.contype = g.conaffinity = 0
    for name in ("front_caster", "rear_caster"):  # ball casters roll freely: no friction
        for g in spec.body(name).geoms:
            g.condim, g.priority = 1, 1  # the higher priority's condim wins over the floor's
    # The world's boxes are seen by the scanner, not felt (see cartpush.sim.world): their
    # affinity bit 2 matches no contype in the model (0/0 would make them "visual", and the
    # URDF compiler discards those).
    for i, b in enumerate(scenario.world):
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, name=f"world_box_{i}", pos=[b.x, b.y, 0.5 * b.height],
                       quat=[np.cos(b.yaw / 2), 0.0, 0.0, np.sin(b.yaw / 2)],
                       size=[0.5 * b.size_x, 0.5 * b.size_y, 0.5 * b.height], contype=0, conaffinity=2,
                       group=SENSED_GROUP, rgba=[0.55, 0.55, 0.6, 1])
    base = spec.body("base_link")
    base.pos = [0.0, 0.0, base_wheels(spec)[0]]
    base.add_freejoint(name="base_free")
    profile = active()
    lift = spec.body("lift_link")  # Joint1 the profile's offset ahead of the base axle
    lift.pos = [profile.joint1_offset, lift.pos[1], lift.pos[2]]

    # the cart, placed where the grippers hold its handle in the centred pose
    cart = add_cart(world, profile, scenario.rolling_resistance)
    cart.pos = [profile.joint1_offset + profile.link1_length + profile.axle_offset, 0.0, cart.pos[2]]
    if scenario.payload_kg > 0:
        payload = cart.add_body(name="payload", pos=list(scenario.payload_offset))
        payload.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.15, 0.15, 0.1], mass=scenario.payload_kg,
                         rgba=[0.8, 0.5, 0.2, 1])
    handle_z = profile.handle_height - profile.cart_wheel_radius
    for side, y in (("left", 0.5 * profile.grasp_width), ("right", -0.5 * profile.grasp_width)):
        cart.add_site(name=f"grasp_{side}", pos=[-profile.axle_offset, y, handle_z])
        spec.body(f"{side}_gripper").add_site(name=f"gripper_{side}")
        spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_SITE,
                          name1=f"gripper_{side}", name2=f"grasp_{side}", name=f"grasp_{side}")
    # actuators: wheel velocity servos, the stage held in position, arm joint torques
    for w in ("left_wheel_joint", "right_wheel_joint"):
        spec.add_actuator(name=w.replace("_joint", ""), target=w, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[40.0] + [0] * 9, biasprm=[0, 0, -40.0] + [0] * 7,
                          ctrlrange=[-15, 15], ctrllimited=True, forcerange=[-40, 40], forcelimited=True)
    spec.add_actuator(name="lift", target="lift", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                      gainprm=[2e4] + [0] * 9, biasprm=[0, -2e4, -2e3] + [0] * 7)
    arm = load_robot()
    for j, effort in zip(ARM_JOINTS, arm.effort_limit):
        spec.add_actuator(name=j, target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-effort, effort],
                          ctrllimited=True)
    return spec


def lift_for_handle(spec: mujoco.MjSpec) -> float:
    return active().handle_height - arm_base_height(spec)


_BLOW_UPS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)


class CartPushSim:
    """Model, data and the names that matter; starts in the centred push pose."""

    def __init__(self, scenario: Scenario = Scenario()):
        self.spec = build_spec(scenario)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.arm_qpos = np.array([m.joint(j).qposadr[0] for j in ARM_JOINTS])
        self.arm_dof = np.array([m.joint(j).dofadr[0] for j in ARM_JOINTS])
        self.arm_act = np.array([m.actuator(j).id for j in ARM_JOINTS])
        self.lift_act = m.actuator("lift").id
        self.wheel_act = np.array([m.actuator("left_wheel").id, m.actuator("right_wheel").id])
        self.wheel_radius, self.wheel_separation = base_wheels(self.spec)
        self.reset()

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        q0 = load_robot().psi_to_q(active().centred_psi)
        self.data.qpos[self.arm_qpos] = q0
        self.data.qpos[self.model.joint("lift").qposadr[0]] = lift_for_handle(self.spec)
        self.data.ctrl[self.lift_act] = lift_for_handle(self.spec)
        mujoco.mj_forward(self.model, self.data)

    def diverged(self) -> bool:
        """MuJoCo found its state blown up (positions, velocities or accelerations not finite
        or huge: mjWARN_BADQPOS / BADQVEL / BADQACC, after which it resets the state), or the
        state is not finite."""
        d = self.data
        return any(d.warning[w].number for w in _BLOW_UPS) or not np.all(np.isfinite(d.qpos))

    def gripper_poses_in_arm_base(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y, yaw) of both gripper frames in the arm_base frame (compare with Pinocchio)."""
        d = self.data
        b = self.model.body("arm_base").id
        out = []
        for side in ("left", "right"):
            g = self.model.body(f"{side}_gripper").id
            rb = d.xmat[b].reshape(3, 3)
            p = rb.T @ (d.xpos[g] - d.xpos[b])
            r = rb.T @ d.xmat[g].reshape(3, 3)
            out.append(np.array([p[0], p[1], np.arctan2(r[1, 0], r[0, 0])]))
        return out[0], out[1]
