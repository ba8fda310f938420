"""Batched capsule-primitive distances against independent answers.

References: constructions whose distance is known by design (a segment parallel to a box
face, through a sphere's centre, skew to a capsule's axis), brute-force minima of the
point signed distance (:func:`planner.geometry.sdf.signed_distance`) over dense samples of
the segment (exact up to the Lipschitz slack ``|b - a| h / 2`` of the sample spacing
``h``), FCL's distances and collisions, and the scalar capsule chain builder.
"""

from __future__ import annotations

import math

import fcl
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from kinematics.robot import Robot
from planner.geometry.batch import (
    CapsuleBatch,
    capsule_batch,
    capsule_distances,
    chords_batch,
    group_minima,
    pair_distances,
)
from planner.geometry.capsules import arm_capsules, chords_for_tolerance
from planner.geometry.fcl_objects import fcl_geometry, fcl_transform
from planner.geometry.primitives import Primitives
from planner.geometry.sdf import signed_distance
from planner.geometry.shapes import Box, Capsule, Cylinder, Shape, Sphere, pose_tuple

SAMPLES = 4001  # brute-force samples per segment


def rigid(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-0.3, 0.3, 3)
    return T


def shape_of(kind: str, dims: tuple[float, float, float], T: np.ndarray) -> Shape:
    pose = pose_tuple(T)
    if kind == "box":
        return Box("box", dims, pose)
    if kind == "sphere":
        return Sphere("sphere", dims[0], pose)
    if kind == "cylinder":
        return Cylinder("cylinder", dims[0], 2.0 * dims[1], pose)
    return Capsule("capsule", dims[0], 2.0 * dims[1], pose)


def brute(shape: Shape, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """``(smallest sampled sd, Lipschitz slack)`` along the segment ``a -> b``."""
    t = np.linspace(0.0, 1.0, SAMPLES)
    sd = signed_distance(shape, a[None] + t[:, None] * (b - a)[None])
    return float(sd.min()), float(np.linalg.norm(b - a)) / (SAMPLES - 1) / 2.0


KINDS = st.sampled_from(["box", "sphere", "cylinder", "capsule"])
DIMS = st.tuples(*[st.floats(0.01, 0.15)] * 3)
POINT = st.tuples(*[st.floats(-0.4, 0.4)] * 3).map(np.array)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(KINDS, DIMS, st.integers(0, 2**31), POINT, POINT)
def test_segment_minimum_is_the_brute_force_minimum(kind, dims, seed, a, b) -> None:
    """The batched minimum of the signed distance along a segment lies between the dense
    samples' minimum and that minus their Lipschitz slack (an answer off by more fails),
    is attained at the fraction it names, and its lower bound is below it and close."""
    shape = shape_of(kind, dims, rigid(seed))
    prims = Primitives.of([shape])
    value, lower, t = pair_distances(prims, a[None], b[None], np.zeros(1, np.int64))
    sampled, slack = brute(shape, a, b)
    assert sampled - slack - 1e-12 <= value[0] <= sampled + 1e-12
    at_t = float(signed_distance(shape, (a + t[0] * (b - a))[None])[0])
    assert at_t == pytest.approx(value[0], abs=1e-12)
    assert lower[0] <= value[0]
    assert value[0] - lower[0] < 1e-9


@pytest.mark.parametrize("seed", range(5))
def test_planted_distances_in_random_poses(seed: int) -> None:
    """Segments placed at a known distance from each kind, in a random pose."""
    T = rigid(seed)
    R, p = T[:3, :3], T[:3, 3]

    def world(x):
        return np.asarray(x, float) @ R.T + p

    cases = []  # (shape, a_local, b_local, expected)
    half = np.array([0.05, 0.08, 0.06])
    # parallel to the +z face, 7 mm above it, crossing over it: distance 7 mm
    cases.append((Box("b", tuple(2 * half), pose_tuple(T)), [-0.2, 0.01, 0.067],
                  [0.2, -0.02, 0.067], 0.007))
    # through the box along x at the centre: deepest point 0.05 inside (the nearest face
    # of a point on the x axis is at min(0.05, 0.08, 0.06) = 0.05)
    cases.append((Box("b", tuple(2 * half), pose_tuple(T)), [-0.3, 0, 0], [0.3, 0, 0], -0.05))
    # ending 1 cm short of a box corner, pointing at it along the diagonal
    d = np.ones(3) / math.sqrt(3.0)
    cases.append((Box("b", tuple(2 * half), pose_tuple(T)), half + 0.11 * d, half + 0.01 * d,
                  0.01))
    # a sphere of radius 4 cm, segment passing 6 cm from its centre: 2 cm
    cases.append((Sphere("s", 0.04, pose_tuple(T)), [-0.2, 0.06, 0.0], [0.3, 0.06, 0.0],
                  0.02))
    # through the sphere's centre: -radius
    cases.append((Sphere("s", 0.04, pose_tuple(T)), [-0.2, 0, 0], [0.3, 0, 0], -0.04))
    # skew to a capsule's axis (z, half length 0.1), 5 cm away along y, radius 1 cm: 4 cm
    cases.append((Capsule("k", 0.01, 0.2, pose_tuple(T)), [-0.2, 0.05, 0.03],
                  [0.2, 0.05, -0.02], 0.04))
    # beyond a capsule's cap: from (0, 0, 0.13) up, the cap ends at 0.1 + 0.01: 2 cm
    cases.append((Capsule("k", 0.01, 0.2, pose_tuple(T)), [0, 0, 0.13], [0.0, 0.1, 0.3],
                  0.02))
    # beside a cylinder (radius 3 cm), parallel to its axis 5 cm off: 2 cm
    cases.append((Cylinder("c", 0.03, 0.2, pose_tuple(T)), [0.05, 0, -0.3], [0.05, 0, 0.3],
                  0.02))
    # above a cylinder's flat end (z = 0.1), parallel to it, 1.5 cm up: 1.5 cm
    cases.append((Cylinder("c", 0.03, 0.2, pose_tuple(T)), [-0.01, -0.2, 0.115],
                  [0.01, 0.2, 0.115], 0.015))
    # past the rim of a cylinder: nearest the circle edge (r = 3 cm, z = 0.1) from
    # (0.06, 0, 0.14): sqrt(0.03^2 + 0.04^2) = 5 cm
    cases.append((Cylinder("c", 0.03, 0.2, pose_tuple(T)), [0.06, -0.2, 0.14],
                  [0.06, 0.2, 0.14], 0.05))
    # along a cylinder's axis inside it: the deepest point is radius deep (3 cm)
    cases.append((Cylinder("c", 0.03, 0.2, pose_tuple(T)), [0, 0, -0.05], [0, 0, 0.05],
                  -0.03))
    for shape, a, b, expected in cases:
        prims = Primitives.of([shape])
        value, lower, _ = pair_distances(prims, world(a)[None], world(b)[None],
                                         np.zeros(1, np.int64))
        assert value[0] == pytest.approx(expected, abs=1e-9), shape
        assert lower[0] <= value[0] + 1e-15


def _fcl_pair(shape: Shape, a: np.ndarray, b: np.ndarray, r: float) -> tuple[float, bool]:
    """FCL's distance and collision of a capsule (axis a -> b, radius r) with ``shape``."""
    d = b - a
    length = float(np.linalg.norm(d))
    z = d / length
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    cap = fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform(R, 0.5 * (a + b)))
    obs = fcl.CollisionObject(fcl_geometry(shape), fcl_transform(shape.pose))
    dist = fcl.distance(obs, cap, fcl.DistanceRequest(), fcl.DistanceResult())
    hit = fcl.collide(obs, cap, fcl.CollisionRequest(), fcl.CollisionResult())
    return float(dist), bool(hit)


def test_capsule_distances_agree_with_fcl() -> None:
    """Separated pairs: FCL's distance (exact for spheres and capsules, GJK within 1e-3 for
    boxes and cylinders); every pair: FCL's collision test, but within 1e-6 of contact."""
    rng = np.random.default_rng(11)
    shapes = [Box("b", (0.1, 0.16, 0.12), pose_tuple(rigid(1))),
              Sphere("s", 0.05, pose_tuple(rigid(2))),
              Cylinder("c", 0.04, 0.2, pose_tuple(rigid(3))),
              Capsule("k", 0.03, 0.15, pose_tuple(rigid(4)))]
    prims = Primitives.of(shapes)
    column = {name: j for j, name in enumerate(prims.names)}
    a = rng.uniform(-0.35, 0.35, (300, 3))
    b = a + rng.normal(0.0, 0.06, (300, 3))
    r = rng.uniform(0.005, 0.03, 300)
    value, lower = capsule_distances(prims, a, b, r)
    assert np.all(lower <= value)
    checked = {s.name: 0 for s in shapes}
    for i in range(300):
        for s in shapes:
            v = value[i, column[s.name]]
            dist, hit = _fcl_pair(s, a[i], b[i], r[i])
            if abs(v) > 1e-6:
                assert hit == (v < 0.0), (s, v, dist)
            if v > 1e-6:
                tol = 1e-7 if isinstance(s, Sphere | Capsule) else 1e-3
                assert dist == pytest.approx(v, abs=tol), s
                # GJK never reports less than the exact distance by more than rounding
                assert dist >= v - 1e-7
                checked[s.name] += 1
    assert min(checked.values()) > 50  # each kind met far and near


def test_penetration_depth_matches_the_judges_definition() -> None:
    """Overlaps: ``min_t sd - r`` (minus the depth of
    :func:`planner.geometry.penetration.penetration`), by golden-section search of the
    point distance (an independent route to the same minimum)."""
    from planner.geometry.sdf import golden_min

    rng = np.random.default_rng(5)
    shapes = [Box("b", (0.1, 0.16, 0.12), pose_tuple(rigid(7))),
              Cylinder("c", 0.05, 0.2, pose_tuple(rigid(8)))]
    for shape in shapes:
        T = np.array(shape.pose).reshape(4, 4)
        a = T[:3, 3] + rng.normal(0.0, 0.03, (200, 3))
        b = a + rng.normal(0.0, 0.05, (200, 3))
        prims = Primitives.of([shape])
        value, _, _ = pair_distances(prims, a, b, np.zeros(200, np.int64))
        _, ref = golden_min(lambda t, a=a, b=b, s=shape: signed_distance(
            s, a + t[:, None] * (b - a)), 200, iterations=80)
        assert (value < 0).sum() > 100
        np.testing.assert_allclose(value, ref, atol=1e-10)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31))
def test_group_minima_are_the_dense_minima(seed: int) -> None:
    """The pruned per-group nearest obstacle is the dense minimum over the group's pairs
    (value and lower bound), and names a pair that has it."""
    rng = np.random.default_rng(seed)
    shapes: list[Shape] = []
    for j in range(int(rng.integers(1, 9))):
        kind = ["box", "sphere", "cylinder", "capsule"][int(rng.integers(4))]
        s = shape_of(kind, tuple(rng.uniform(0.01, 0.1, 3)), rigid(int(rng.integers(1 << 30))))
        shapes.append(type(s)(**{**s.__dict__, "name": f"o{j}"}))
    prims = Primitives.of(shapes)
    n = int(rng.integers(1, 60))
    a = rng.uniform(-0.4, 0.4, (n, 3))
    b = a + rng.normal(0.0, rng.uniform(0.001, 0.1), (n, 3))
    r = rng.uniform(0.001, 0.03, n)
    groups = int(rng.integers(1, 6))
    group = rng.integers(0, groups, n)
    active = rng.random(n) < 0.8
    found = group_minima(prims, a, b, r, group, groups, active)
    value, lower = capsule_distances(prims, a, b, r)
    for g in range(groups):
        rows = np.flatnonzero((group == g) & active)
        if not rows.size:
            assert found.value[g] == math.inf and found.obstacle[g] == -1
            continue
        assert found.value[g] == value[rows].min()
        assert found.lower[g] == lower[rows].min()
        assert value[found.capsule[g], found.obstacle[g]] == found.value[g]


# ---- the capsule chains of many configurations ----

def _robot() -> Robot:
    section = {"length": {"min": 0.05, "max": 0.35}, "diameter": 0.02,
               "actuation": {"kind": "cables", "count": 3, "offset": 0.008,
                             "tension": {"min": 0, "max": 40}}}
    return Robot.from_dict({"sections": [section, dict(section, diameter=0.016),
                                         dict(section, diameter=0.018)],
                            "base": {"position": [0.1, -0.2, 0.05]}})


def test_chords_batch_is_the_scalar_rule() -> None:
    rng = np.random.default_rng(2)
    s = rng.uniform(0.0, 0.4, 2000)
    kappa = np.concatenate([np.zeros(100), rng.uniform(0.0, 60.0, 1900)])
    for tol in (2e-4, 1e-3, 1e-2):
        got = chords_batch(s, kappa, tol)
        want = [chords_for_tolerance(float(x), float(k), tol) for x, k in zip(s, kappa,
                                                                                strict=True)]
        np.testing.assert_array_equal(got, want)


def test_capsule_batch_is_arm_capsules_per_configuration() -> None:
    robot = _robot()
    rng = np.random.default_rng(4)
    qs = np.stack([rng.uniform(0.05, 0.35, (40, 3)), rng.uniform(-25, 25, (40, 3)),
                   rng.uniform(-25, 25, (40, 3))], axis=-1)
    qs[0, :, 1:] = 0.0  # straight
    qs[1, 0, 1:] = [1e-9, 0.0]  # barely bent
    batch = capsule_batch(robot, qs, 2e-4)
    assert isinstance(batch, CapsuleBatch) and batch.n_samples == 40
    for s, q in enumerate(qs):
        caps = arm_capsules(robot, q, 2e-4)
        rows = batch.sample == s
        np.testing.assert_allclose(batch.starts[rows], caps.starts, atol=1e-15)
        np.testing.assert_allclose(batch.ends[rows], caps.ends, atol=1e-15)
        np.testing.assert_allclose(batch.radii[rows], caps.radii, atol=1e-16)
        np.testing.assert_array_equal(batch.section[rows], caps.sections)
        np.testing.assert_array_equal(batch.chords[s], caps.chords)
        np.testing.assert_array_equal(batch.group[rows], s * 3 + caps.sections)

