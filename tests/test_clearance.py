"""Clearance on the geometry (cartpush/navigation/clearance.py) against python-fcl's
capsule-to-box distances, an independent implementation, on random boxes and capsules."""

import math

import fcl
import numpy as np

from cartpush.navigation.clearance import WorldGeometry
from cartpush.planning.geometry import Capsule
from cartpush.sim.world import Box


def fcl_clearance(boxes, pose, capsule: Capsule) -> float:
    """The capsule's distance to the nearest box by FCL (3-D prisms around z = 0)."""
    x, y, th = capsule.centre(np.asarray(pose, float))
    cz, sz = math.cos(th), math.sin(th)
    turn = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])
    cap = fcl.CollisionObject(fcl.Capsule(capsule.radius, 2 * capsule.half_length), fcl.Transform(turn, [x, y, 0.0]))
    best = math.inf
    for b in boxes:
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        obj = fcl.CollisionObject(fcl.Box(b.size_x, b.size_y, 2.0), fcl.Transform(rot, [b.x, b.y, 0.0]))
        best = min(best, fcl.distance(cap, obj, fcl.DistanceRequest(), fcl.DistanceResult()))
    return best


def test_capsule_clearance_equals_fcls_on_random_boxes():
    rng = np.random.default_rng(11)
    boxes = [Box(*rng.uniform(0, 10, 2), rng.uniform(-math.pi, math.pi), *rng.uniform(0.1, 3.0, 2), 1.0)
             for _ in range(25)]
    world = WorldGeometry(boxes)
    capsule = Capsule(offset=0.2, half_length=0.35, radius=0.25, lateral=0.05)
    poses = np.column_stack([rng.uniform(-1, 11, 400), rng.uniform(-1, 11, 400), rng.uniform(-math.pi, math.pi, 400)])
    got = world.capsule_clearance(poses, capsule, upto=2.0)
    want = np.array([fcl_clearance(boxes, p, capsule) for p in poses])
    apart = want > 1e-9  # FCL's distance is 0 (or less) when the two overlap
    assert apart.sum() > 100 and (~apart).sum() > 50  # both kinds
    near = apart & (want < 2.0)
    np.testing.assert_allclose(got[near], want[near], atol=1e-4)  # FCL's GJK stops within ~4e-5 m
    assert np.all(got[~apart] < 1e-7)  # overlapping: no clearance
    assert np.all(got[want >= 2.0] == 2.0)  # beyond `upto`: upto, a floor of the truth


def test_a_long_wall_is_as_near_as_its_nearest_point():
    """A 40 m wall cut into tiles: the clearance of a capsule beside its middle is the gap."""
    wall = Box(20.0, 0.0, 0.0, 40.0, 0.2, 1.0)
    capsule = Capsule(offset=0.0, half_length=0.35, radius=0.25)
    got = WorldGeometry([wall]).capsule_clearance([[20.0, 0.1 + 0.25 + 0.3, 0.0]], capsule)
    np.testing.assert_allclose(got, [0.3], atol=1e-12)
