"""Profiles: the cart and the robot as data. The paper's is today's numbers; a bad file is
refused in one line naming the key; the capsules cover every footprint; the MuJoCo cart of
each profile rolls about its own axle, and the paper's equals urdf/cart.urdf."""

import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import pytest

from cartpush import robot
from cartpush.planning.cbf import capsule_sdf_batch
from cartpush.planning.geometry import PAPER_GEOMETRY
from cartpush.planning.models import Limits
from cartpush.profile import PROFILE_DIR, ProfileError, active, load_profile, shipped_profiles
from cartpush.sim.cart_model import add_cart

SHIPPED = ("hospital-cart", "mp500-long-arms", "paper", "wheelchair")


def test_the_shipped_profiles_are_listed():
    assert tuple(shipped_profiles()) == SHIPPED
    out = subprocess.run([sys.executable, "-m", "cartpush", "profiles"], capture_output=True, text=True,
                         cwd=tempfile.gettempdir())
    assert out.returncode == 0
    assert [line.split()[0] for line in out.stdout.splitlines()] == list(SHIPPED)


def test_the_paper_profile_is_the_papers_cart_and_robot():
    p = load_profile("paper")
    assert p.geometry == PAPER_GEOMETRY  # L1 = L_cap = 0.35, r_cap = 0.2, R = 0.45, r_F = 0.1
    assert p.centred_psi == robot.CENTRED_PSI and p.axle_offset == robot.L1
    assert p.limits == Limits() and p.urdf.resolve() == robot.ROBOT_URDF.resolve()
    assert active().name == "paper"  # the default


def _write(tmp_path, text: str) -> Path:
    path = tmp_path / "cart.toml"
    path.write_text(text)
    return path


GOOD = """name = "mine"
[cart]
length = 0.9
width = 0.6
grasp_width = 0.4
axle_offset = 0.3
mass = 25.0
handle_height = 0.85
"""


def test_a_profile_of_ones_own_loads_with_the_paper_robot(tmp_path):
    p = load_profile(_write(tmp_path, GOOD))
    assert (p.name, p.axle_offset, p.link1_length, p.joint1_offset) == ("mine", 0.3, 0.45, 0.1)
    # 0.6 m wide: two strips side by side, neither overhanging the ends by more than 0.15 m
    left, right = sorted(p.geometry.cart_capsules, key=lambda c: -c.lateral)
    for cap, lateral in ((left, 0.15), (right, -0.15)):
        assert cap.offset == pytest.approx(0.15) and cap.lateral == pytest.approx(lateral)
        assert (cap.half_length, cap.radius) == (0.45, pytest.approx(0.15))
    assert p.geometry.cart_half_width == pytest.approx(0.3)


@pytest.mark.parametrize("change, message", [
    (("length = 0.9", "length = 0.9\ncolour = 1"), "{f}: [cart]: unknown key 'colour'"),
    (("name = \"mine\"", "name = \"mine\"\nwheels = 4"), "{f}: unknown key 'wheels'"),
    (("mass = 25.0\n", ""), "{f}: [cart] mass is missing"),
    (("grasp_width = 0.4", "grasp_width = 0.7"),
     "{f}: [cart]: grasp_width 0.7 m is wider than the cart (0.6 m): the handle would lie outside the footprint"),
    (("axle_offset = 0.3", "axle_offset = 1.2"),
     "{f}: [cart]: axle_offset 1.2 m lies beyond the cart's front (0.9 m from the handle)"),
    (("handle_height = 0.85", "handle_height = 1.3"),
     "{f}: [cart]: handle_height 1.3 m is outside the lift's reach (0.48 .. 0.98 m above the floor)"),
    (("length = 0.9\nwidth = 0.6\ngrasp_width = 0.4", "length = 2.2\nwidth = 2.0\ngrasp_width = 1.5"),
     "{f}: [cart] grasp_width 1.5 m at link1_length 0.45 m is out of the arms' reach: they cannot hold the cart "
     "in the centred pose"),
    (("length = 0.9", "length = 0.5"),
     "{f}: [cart] length 0.5 m is shorter than the body is wide (0.6 m): give the footprint along the direction "
     "of travel"),
    (("mass = 25.0", "mass = true"), "{f}: [cart]: mass must be a number between 0.5 and 500.0 kg, got True"),
    (("handle_height = 0.85", "handle_height = 0.85\n[robot]\nlink1_length = -1"),
     "{f}: [robot]: link1_length must be a number between 0.05 and 2.0 m, got -1"),
    (("handle_height = 0.85", "handle_height = 0.85\n[robot]\nurdf = \"nothere.urdf\""),
     "{f}: [robot]: urdf nothere.urdf not found (neither shipped nor beside the profile)"),
    (("handle_height = 0.85", "handle_height = 0.85\n[robot]\njoint_limits = { left_knee = [0, 1] }"),
     "{f}: [robot]: joint_limits: unknown joint 'left_knee' (the arms': left_shoulder, left_elbow, left_wrist, "
     "right_shoulder, right_elbow, right_wrist)"),
    (("handle_height = 0.85", "handle_height = 0.85\n[robot]\njoint_limits = { left_elbow = [0.5, 2.6] }"),
     "{f}: the centred pose needs left_elbow at -1.798 rad, outside its limits [0.5, 2.6]: the arms cannot hold "
     "the cart in the centred pose"),
    (("[cart]", "[cart\n"), "{f}: not valid TOML: "),
])
def test_a_bad_profile_is_refused_in_one_line_naming_the_key(tmp_path, change, message):
    path = _write(tmp_path, GOOD.replace(*change))
    with pytest.raises(ProfileError) as err:
        load_profile(path)
    text = str(err.value)
    expected = message.format(f=path)
    assert "\n" not in text
    assert text.startswith(expected) if expected.endswith(": ") else text == expected


def test_the_profiles_joint_limits_are_the_arms_limits(tmp_path, profile_active):
    """An override reaches the one arm model every part loads (IK, local state, controllers)."""
    from cartpush._core import JointLimitError

    q0 = robot.load_robot().psi_to_q(robot.CENTRED_PSI)
    lo, hi = float(q0[2] - 0.05), float(q0[2] + 0.05)
    profile_active(_write(tmp_path, GOOD + f"[robot]\njoint_limits = {{ left_wrist = [{lo!r}, {hi!r}] }}\n"))
    arms = robot.load_robot()
    assert (arms.lower[2], arms.upper[2]) == (lo, hi)
    assert np.array_equal(np.delete(arms.upper, 2), np.full(5, 2.6))  # the others the URDF's
    turned = np.add(active().centred_psi, (0.0, 0.3, 0.0, 0.0))  # the cart turned 0.3 rad on its handle
    robot.DualArm(str(active().urdf)).psi_to_q(turned)  # within the URDF's limits
    with pytest.raises(JointLimitError):
        arms.psi_to_q(turned)


@pytest.mark.parametrize("args, message", [
    ((np.full(6, 1.0), np.full(6, -1.0)), "joint 'left_shoulder' limits need lower < upper, got [1.000000, -1.000000]"),
    ((np.full(6, -1.0), None), "lower and upper must be given together"),
    ((np.full(5, -1.0), np.full(6, 1.0)), "lower must have shape (6,), got (5,)"),
])
def test_bad_joint_limits_are_refused_where_they_enter_cpp(args, message):
    with pytest.raises(ValueError) as err:
        robot.DualArm(str(robot.ROBOT_URDF), *args)
    assert str(err.value) == message


def test_an_unknown_profile_name_lists_the_shipped_ones():
    with pytest.raises(ProfileError, match=r"^unknown profile 'pram' \(shipped: hospital-cart, mp500-long-arms, paper, "
                                           r"wheelchair; or a FILE.toml\)$"):
        load_profile("pram")


@pytest.mark.parametrize("name", SHIPPED)
def test_the_capsules_cover_both_footprints(name):
    """Sampled points of each body's rectangle (in its frame: the axle midpoint at the origin)
    lie inside one of its capsules, and none of them overhangs the ends by more than the paper
    cart's does (0.25 m)."""
    p = load_profile(name)
    cart, base = p.geometry.capsules
    bodies = (
        (cart, -p.axle_offset, p.cart_length - p.axle_offset, p.cart_width),
        (base, p.base_centre_offset - p.base_length / 2, p.base_centre_offset + p.base_length / 2, p.base_width),
    )
    for capsules, x0, x1, width in bodies:
        gx, gy = np.meshgrid(np.linspace(x0, x1, 41), np.linspace(-width / 2, width / 2, 21))
        pts = np.column_stack([gx.ravel(), gy.ravel()])
        for heading in (0.0, 0.7):  # the same in any pose of the body
            c, s = math.cos(heading), math.sin(heading)
            world = pts @ np.array([[c, s], [-s, c]]) + [1.0, -2.0]
            d = np.min([capsule_sdf_batch(k.centre((1.0, -2.0, heading))[:2], heading, world, k.half_length, k.radius)
                        for k in capsules], axis=0)
            assert d.max() <= 1e-6, (name, d.max())  # the sides lie on the surfaces
        assert all(k.radius <= 0.25 + 1e-12 for k in capsules)


def _inertia_tensors(model) -> dict:
    """Per body (names without the attach prefix): mass, position in the parent, CoM and the
    inertia tensor about the CoM in the body frame."""
    out = {}
    for b in range(1, model.nbody):
        q = model.body_iquat[b]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, q)
        rot = rot.reshape(3, 3)
        name = model.body(b).name.replace("cart_cart_", "cart_").replace("cart_cart", "cart")
        out[name] = (model.body_mass[b], model.body_pos[b].copy(), model.body_ipos[b].copy(),
                     rot @ np.diag(model.body_inertia[b]) @ rot.T)
    return out


def test_the_generated_paper_cart_is_urdf_cart():
    urdf = mujoco.MjSpec.from_file(str(robot.CART_URDF))
    urdf.compiler.fusestatic = False
    expected = _inertia_tensors(urdf.compile())
    spec = mujoco.MjSpec()
    add_cart(spec.worldbody, load_profile("paper"), 0.02).pos = [0.0, 0.0, 0.0]
    made = _inertia_tensors(spec.compile())
    assert sorted(made) == sorted(expected)
    for name, (mass, pos, ipos, inertia) in expected.items():
        m2, p2, i2, t2 = made[name]
        assert m2 == pytest.approx(mass), name
        np.testing.assert_allclose(p2, pos, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(i2, ipos, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(t2, inertia, rtol=5e-4, atol=1e-9, err_msg=name)  # the URDF prints 4 digits


def _free_cart(name: str):
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.001
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[20, 20, 0.1])
    p = load_profile(name)
    add_cart(spec.worldbody, p, 0.02)
    model = spec.compile()
    return p, model, mujoco.MjData(model)


@pytest.mark.parametrize("name", ["paper", "wheelchair", "hospital-cart"])
def test_each_cart_rolls_without_slip_about_its_own_axle(name):
    """Pushed forward and sideways at its handle, the cart turns about its fixed wheels: the
    point of its centre line that does not move sideways (v_lat(x) = v_lat(0) + w x = 0) is
    its frame, the axle's midpoint, within 3 cm, for as long as it turns."""
    p, model, data = _free_cart(name)
    cart = model.body("cart_cart_link").id
    wheels = [model.body(f"cart_cart_{s}_wheel").id for s in ("left", "right")]
    handle = model.body("cart_cart_handle").id
    mujoco.mj_forward(model, data)
    # the fixed wheels' midpoint is the cart frame, and the handle axle_offset behind it
    np.testing.assert_allclose(data.xpos[wheels].mean(axis=0), data.xpos[cart], atol=1e-12)
    assert data.xpos[cart][0] - data.xpos[handle][0] == pytest.approx(p.axle_offset)
    for _ in range(int(0.5 / model.opt.timestep)):  # settle on the wheels
        mujoco.mj_step(model, data)
    yaw0 = math.atan2(data.xmat[cart][3], data.xmat[cart][0])
    centres = []
    for k in range(int(2.0 / model.opt.timestep)):
        rot = data.xmat[cart].reshape(3, 3)
        force = rot @ np.array([0.1, 0.05, 0.0]) * 9.81 * p.cart_mass  # forward and sideways
        data.xfrc_applied[cart, :3] = force
        data.xfrc_applied[cart, 3:] = np.cross(data.xpos[handle] - data.xipos[cart], force)
        mujoco.mj_step(model, data)
        v = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, cart, v, 1)  # at the frame, local
        if abs(v[2]) > 0.03:  # turning
            centres.append(-v[4] / v[2])
    yaw = math.atan2(data.xmat[cart][3], data.xmat[cart][0])
    assert abs(yaw - yaw0) > 0.09 and len(centres) > 1000  # it turned
    assert np.abs(centres).max() < 0.03, np.abs(centres).max()


def test_metrics_record_the_profile_and_its_hash(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "cartpush", "navigate", "--profile", "wheelchair", "--simulation",
                        "kinematic", "--map", str(PROFILE_DIR.parent / "scenarios" / "narrow_u_turn.yaml"),
                        "--start", "2.2,1.2,0", "--goal", "2.0,1.2,0.0", "--out", str(out)],
                       capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert r.returncode in (0, 1), r.stderr
    m = json.loads((out / "metrics.json").read_text())
    p = load_profile("wheelchair")
    assert (m["profile"], m["profile_sha256"]) == ("wheelchair", p.digest)
    import hashlib

    assert p.digest == hashlib.sha256((PROFILE_DIR / "wheelchair.toml").read_bytes()).hexdigest()[:16]


@pytest.mark.slow
def test_a_bad_profile_on_the_command_line_exits_2_in_one_line_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(GOOD.replace("axle_offset = 0.3", "axle_offset = 0.3\nspeed = 2"))
    out = tmp_path / "out"
    robot_toml = str(Path(__file__).parent.parent / "examples" / "robot.toml")
    for command in (["control", "--controller", "gob", "--out", str(out)],
                    ["track", "--reference", "x.csv", "--planner", "lf-mpc", "--out", str(out)],
                    ["demo", "--out", str(out)], ["bench", "--out", str(out)],
                    ["navigate", "--map", "m.yaml", "--start", "0,0,0", "--goal", "1,0,0", "--out", str(out)],
                    ["ros", "--robot", robot_toml], ["ros-sim", "--map", "m.yaml", "--start", "0,0,0"]):
        r = subprocess.run([sys.executable, "-m", "cartpush", *command, "--profile", str(bad)],
                           capture_output=True, text=True, cwd=tempfile.gettempdir())
        assert r.returncode == 2, (command, r.stderr)
        assert r.stderr == f"cartpush {command[0]}: error: {bad}: [cart]: unknown key 'speed'\n"
        assert not out.exists()


def test_the_robot_configuration_names_its_profile(tmp_path, profile_active):
    from cartpush.hardware import load_config

    text = (Path(__file__).parent.parent / "examples" / "robot.toml").read_text()
    (tmp_path / "chair.toml").write_text((PROFILE_DIR / "wheelchair.toml").read_text())
    config = tmp_path / "robot.toml"
    config.write_text('profile = "chair.toml"\n' + text)
    assert load_config(config).profile == str((tmp_path / "chair.toml").resolve())
    config.write_text("profile = 3\n" + text)
    with pytest.raises(ValueError, match=r"profile must name a shipped profile or a FILE.toml, got 3$"):
        load_config(config)
    config.write_text('profile = "wheelchair"\n' + text)
    r = subprocess.run([sys.executable, "-m", "cartpush", "navigate", "--robot", str(config), "--simulate",
                        "--profile", "paper", "--map", "m.yaml", "--start", "0,0,0", "--goal", "1,0,0",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, cwd=tempfile.gettempdir())
    assert r.returncode == 2
    assert r.stderr == ("cartpush navigate: error: --profile paper contradicts the robot configuration's profile "
                        "'wheelchair'\n")


@pytest.mark.parametrize("name", SHIPPED)
def test_every_carts_search_spans_the_same_share_of_the_turns_its_chain_holds(name):
    """The search's primitives turn each cart on the paper's curvatures scaled by how sharply
    its chain can turn without jackknifing: at steady_curvature the TT model's hitch holds
    still at its bound (the model's own hitch rate is zero there)."""
    from cartpush.navigation.hybrid_astar import (ALPHAS, MIN_TURN_RADIUS, THETA1_MAX, curvature_scale,
                                                  hitch_rate, min_turn_radius, search_params, steady_curvature,
                                                  steering_angles)
    from cartpush.planning.geometry import PAPER_GEOMETRY

    geom = load_profile(name).geometry
    kappa = steady_curvature(geom)
    assert hitch_rate(THETA1_MAX, 1.0, math.atan(kappa * geom.l1), geom) == pytest.approx(0.0, abs=1e-12)
    assert hitch_rate(THETA1_MAX, 1.0, math.atan(1.1 * kappa * geom.l1), geom) > 0  # sharper: it jackknifes
    curvatures = [math.tan(a) / geom.l1 for a in steering_angles(geom)]
    scale = kappa / steady_curvature(PAPER_GEOMETRY)
    assert curvature_scale(geom) == pytest.approx(scale)
    np.testing.assert_allclose(curvatures, [scale * math.tan(a) / 0.35 for a in ALPHAS], rtol=1e-12)
    assert min_turn_radius(geom) == pytest.approx(MIN_TURN_RADIUS / scale)
    if name == "paper":
        assert steering_angles(geom) == pytest.approx(ALPHAS) and search_params().alphas == pytest.approx(ALPHAS)
