"""Collision world, arm capsules and signed distances against analytic geometry.

Reference distances come from constructions whose answer is known by design: a capsule
axis segment lies in a plane parallel to a supporting plane of a convex obstacle, at height
``g + r`` above it and through the point ``b + (g + r) n`` over the contact point ``b``.
Then the signed distance is exactly ``g`` (for ``-r < g``; a shallow overlap needs exactly
``-g`` of translation along ``n``), and the witness points are ``b`` on the obstacle and
``b + g n`` on the arm. Every construction is rigidly moved to a random pose.
"""

from __future__ import annotations

import math

import fcl
import numpy as np
import pytest
import trimesh
from plan_scenes import cable_section
from scipy.spatial.transform import Rotation

from kinematics.robot import Robot
from planner.geometry.capsules import (
    ArmCapsules,
    arm_capsules,
    chords_for_tolerance,
    sagitta,
)
from planner.geometry.sdf import (
    closest_surface_points,
    segment_distance,
    segment_segment_closest,
    segment_triangle_distance,
    signed_distance,
)
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Sphere, pose_tuple
from planner.geometry.world import (
    AXIS_SAMPLE_SPACING,
    ArmObjects,
    CollisionWorld,
    OverlapKind,
    fcl_geometry,
    fcl_transform,
    refine_window,
)

R_ARM = 0.02  # arm capsule radius [m] in the pair tests
HALF = np.array([0.05, 0.08, 0.06])  # box half extents [m]


# ---- helpers (independent of the code under test) ----

def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def rigid(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return T


def apply(T: np.ndarray, p) -> np.ndarray:
    return np.asarray(p, float) @ T[:3, :3].T + T[:3, 3]


def perpendicular(n: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return unit(np.cross(n, rng.normal(size=3)))


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(N,)`` distances from points ``(N, 3)`` to every segment, minimum over ``(K, 3)``
    segments ``a``, ``b``."""
    d = b - a
    t = np.clip(np.einsum("nki,ki->nk", p[:, None] - a[None], d) / np.einsum("ki,ki->k", d, d),
                0.0, 1.0)
    return np.linalg.norm(p[:, None] - (a[None] + t[..., None] * d[None]), axis=-1)


def section(d: float) -> dict:
    return {"length": {"min": 0.05, "max": 0.6}, "diameter": d,
            "actuation": {"kind": "cables", "count": 3, "offset": d / 4,
                          "tension": {"min": 0.0, "max": 50.0}}}


def robot_of(diameters, position=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> Robot:
    return Robot.from_dict({"base": {"position": list(position), "rpy": list(rpy)},
                            "sections": [section(d) for d in diameters]})


def orthonormal_pair(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``(N, 3)`` completing unit tangents ``t`` ``(N, 3)``."""
    helper = np.where(np.abs(t[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(t, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return e1, np.cross(t, e1)


# ---- contact constructions, obstacle frame ----
# Each returns (shape-maker, b, n, u, endpoint): the contact point b with outward normal n
# of a supporting plane touching the obstacle at b only (or along a line orthogonal to u),
# the segment direction u (orthogonal to n unless endpoint), and whether b is under the
# segment's start (u tilted away from the plane) or its middle.

def _box(pose):
    return Box("obstacle", tuple(2 * HALF), pose)


def _box_mesh(pose):
    m = trimesh.creation.box(extents=2 * HALF)
    return Mesh.from_arrays("obstacle", m.vertices, m.faces, pose)


def _sphere(pose):
    return Sphere("obstacle", 0.07, pose)


def _cylinder(pose):
    return Cylinder("obstacle", 0.05, 0.16, pose)


def _capsule(pose):
    return Capsule("obstacle", 0.03, 0.12, pose)


def _cases():
    a = math.radians(35.0)
    box_face = (np.array([0.01, -0.02, HALF[2]]), np.array([0.0, 0.0, 1.0]),
                unit([1.0, 0.5, 0.8]), True)
    box_edge_n = unit([1.0, 0.0, 1.3])
    box_edge = (np.array([HALF[0], 0.01, HALF[2]]), box_edge_n,
                np.cross([0.0, 1.0, 0.0], box_edge_n), False)
    box_vertex = (HALF.copy(), unit([1.0, 2.0, 1.5]), None, False)
    m = unit([0.3, -0.5, 0.8])
    sph = (0.07 * m, m, None, False)
    radial = np.array([math.cos(a), math.sin(a), 0.0])
    cyl_side = (np.array([0.05 * math.cos(a), 0.05 * math.sin(a), 0.02]), radial,
                np.array([-math.sin(a), math.cos(a), 0.0]), False)
    rim_n = unit(radial + np.array([0.0, 0.0, 0.7]))
    cyl_rim = (np.array([0.05 * math.cos(a), 0.05 * math.sin(a), 0.08]), rim_n, None, False)
    cyl_cap = (np.array([0.01, 0.02, 0.08]), np.array([0.0, 0.0, 1.0]),
               unit([0.3, 1.0, 0.9]), True)
    cap_side = (np.array([0.03 * math.cos(a), 0.03 * math.sin(a), 0.01]), radial,
                np.array([-math.sin(a), math.cos(a), 0.0]), False)
    end_n = unit([0.4, -0.2, 1.0])
    cap_end = (np.array([0.0, 0.0, 0.06]) + 0.03 * end_n, end_n, None, False)
    return {
        "box-face": (_box, *box_face), "box-edge": (_box, *box_edge),
        "box-vertex": (_box, *box_vertex), "sphere": (_sphere, *sph),
        "cylinder-side": (_cylinder, *cyl_side), "cylinder-rim": (_cylinder, *cyl_rim),
        "cylinder-cap": (_cylinder, *cyl_cap), "capsule-side": (_capsule, *cap_side),
        "capsule-end": (_capsule, *cap_end), "mesh-box-face": (_box_mesh, *box_face),
        "mesh-box-edge": (_box_mesh, *box_edge), "mesh-box-vertex": (_box_mesh, *box_vertex),
    }


CASES = _cases()


def build_case(name: str, gap: float, seed: int):
    """World, arm capsule (one), expected witness points (world) for a case at ``gap``."""
    rng = np.random.default_rng(seed)
    make, b, n, u, endpoint = CASES[name]
    if u is None:
        u = perpendicular(n, rng)
    length = 0.05
    p0 = b + (gap + R_ARM) * n
    start, end = (p0, p0 + length * u) if endpoint else (p0 - 0.5 * length * u,
                                                          p0 + 0.5 * length * u)
    T = rigid(rng)
    world = CollisionWorld.from_shapes([make(pose_tuple(T))])
    caps = ArmCapsules.from_segments(apply(T, start[None]), apply(T, end[None]), R_ARM)
    return world, caps, apply(T, b + gap * n), apply(T, b)


# ---- pair distances and witness points ----

@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("gap", [0.03, 0.004])
@pytest.mark.parametrize("name", list(CASES))
def test_separated_pair_distance_and_witnesses_exact(name, gap, seed):
    world, caps, w_arm, w_obs = build_case(name, gap, seed)
    assert not world.capsule_collisions(caps)
    c = world.capsule_clearance(caps)
    assert c.distance == pytest.approx(gap, abs=1e-9)
    assert (c.obstacle, c.section, c.capsule) == ("obstacle", 0, 0)
    np.testing.assert_allclose(c.point_arm, w_arm, atol=1e-6)
    np.testing.assert_allclose(c.point_obstacle, w_obs, atol=1e-6)


#: Measured bound on raw FCL (GJK) distance errors for capsule-box and capsule-cylinder
#: (largest seen: 3.3e-4 m over 3000 random supporting-plane constructions, r = 0.02 m).
FCL_GJK_DISTANCE_ERROR = 5e-4


@pytest.mark.parametrize("gap", [0.03, 0.004])
@pytest.mark.parametrize("name", list(CASES))
def test_separated_pair_raw_fcl_within_measured_error(name, gap):
    world, caps, w_arm, w_obs = build_case(name, gap, 3)
    c = world.capsule_clearance(caps, refine=False)
    exact_in_fcl = name.startswith(("sphere", "capsule"))
    tol = 1e-9 if exact_in_fcl else FCL_GJK_DISTANCE_ERROR
    assert c.distance == pytest.approx(gap, abs=tol)
    assert c.distance >= gap - 1e-9  # GJK errors overestimate: the reason to refine
    # Witnesses: on the right surfaces, world frame, in the right order.
    assert np.linalg.norm(c.point_arm - c.point_obstacle) == pytest.approx(c.distance, abs=1e-6)
    wtol = 1e-6 if exact_in_fcl else 1e-3
    np.testing.assert_allclose(c.point_obstacle, w_obs, atol=wtol)
    np.testing.assert_allclose(c.point_arm, w_arm, atol=wtol)
    assert point_segment_distance(c.point_arm[None], caps.starts, caps.ends)[0, 0] == \
        pytest.approx(R_ARM, abs=1e-6 if exact_in_fcl else 5e-5)


def test_refinement_finds_the_pair_gjk_ranks_second():
    """A capsule hanging over a box face where FCL's GJK overestimates the distance by
    ~2.8e-4 m, and a sphere 1.4e-4 m farther: raw FCL picks the sphere, the refined query
    the box, at the exact distance. (GJK's error depends on the pose: this one is found
    by search in the box's own frame.)"""
    b = np.array([0.036, 0.055, HALF[2]])
    u = unit([0.635, 0.723, 0.272])
    gap = 0.0114
    p0 = b + (gap + R_ARM) * np.array([0.0, 0.0, 1.0])
    T = np.eye(4)
    caps = ArmCapsules.from_segments(apply(T, p0[None]), apply(T, (p0 + 0.075 * u)[None]),
                                     R_ARM)
    # Sphere of radius 0.01 beyond the segment's far end, along u.
    far = p0 + 0.075 * u + (R_ARM + gap + 1.4e-4 + 0.01) * u
    world = CollisionWorld.from_shapes([_box(pose_tuple(T)),
                                        Sphere("ball", 0.01, pose_tuple(T @ _shift(far)))])
    box_only = CollisionWorld.from_shapes([_box(pose_tuple(T))])
    assert box_only.capsule_clearance(caps, refine=False).distance > gap + 2e-4  # the quirk
    raw = world.capsule_clearance(caps, refine=False)
    assert raw.obstacle == "ball"
    assert raw.distance == pytest.approx(gap + 1.4e-4, abs=1e-9)
    exact = world.capsule_clearance(caps)
    assert exact.obstacle == "obstacle"
    assert exact.distance == pytest.approx(gap, abs=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("gap", [-0.004, -0.012])
@pytest.mark.parametrize("name", list(CASES))
def test_penetration_depth_and_witnesses(name, gap, seed):
    world, caps, w_arm, w_obs = build_case(name, gap, seed)
    check = world.capsule_collisions(caps)
    assert check and check.obstacles == ("obstacle",) and check.sections == (0,)
    assert check.overlaps[0].kind is OverlapKind.SURFACE
    c = world.capsule_clearance(caps)
    assert c.in_collision
    assert c.penetration_depth == pytest.approx(-gap, abs=2e-6)
    np.testing.assert_allclose(c.point_arm, w_arm, atol=5e-4)
    np.testing.assert_allclose(c.point_obstacle, w_obs, atol=5e-4)
    # Translating the arm by (obstacle witness - arm witness) just separates the pair.
    shift = c.point_obstacle - c.point_arm
    moved = ArmCapsules.from_segments(caps.starts + 1.001 * shift, caps.ends + 1.001 * shift,
                                      R_ARM)
    assert not world.capsule_collisions(moved)


def test_sphere_and_capsule_penetration_closed_form():
    """Deep overlaps, beyond the supporting-plane construction: sphere-capsule and crossing
    capsules, whose depth is r1 + r2 - (axis distance)."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        T = rigid(rng)
        c = np.zeros(3)  # the ball's centre, local frame
        world = CollisionWorld.from_shapes([Sphere("ball", 0.05, pose_tuple(T)),
                                            Capsule("bar", 0.01, 0.1, pose_tuple(T @ _shift(
                                                [0.0, 0.0, 0.3])))])
        a, b = np.array([-0.05, 0.03, 0.0]), np.array([0.05, 0.03, 0.0])  # 0.03 from c's line
        caps = ArmCapsules.from_segments(apply(T, a[None]), apply(T, b[None]), R_ARM)
        got = world.capsule_clearance(caps)
        delta = np.linalg.norm(np.cross(c - a, unit(b - a)))
        assert got.distance == pytest.approx(delta - 0.05 - R_ARM, abs=1e-5)
        assert got.obstacle == "ball"
        # Crossing capsule: axis along local x at z = 0.3 + 0.02, bar along z ends at 0.35.
        a2, b2 = np.array([-0.05, 0.0, 0.36]), np.array([0.05, 0.0, 0.36])
        caps2 = ArmCapsules.from_segments(apply(T, a2[None]), apply(T, b2[None]), R_ARM)
        got2 = world.capsule_clearance(caps2)
        assert got2.obstacle == "bar"
        assert got2.distance == pytest.approx(0.01 - 0.01 - R_ARM, abs=1e-5)


def _shift(t) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = t
    return T


def test_icosphere_mesh_within_facet_tolerance():
    """A mesh is compared with the sphere it approximates: the mesh lies between its
    inscribed sphere and the circumscribed one, so the distance lies between theirs."""
    rng = np.random.default_rng(11)
    m = trimesh.creation.icosphere(subdivisions=2, radius=0.07)
    tri = m.vertices[m.faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    r_in = np.min(np.abs(np.einsum("fi,fi->f", unit_rows(normals), tri[:, 0])))
    for _ in range(6):
        T = rigid(rng)
        world = CollisionWorld.from_shapes([Mesh.from_arrays("ico", m.vertices, m.faces,
                                                             pose_tuple(T))])
        n = unit(rng.normal(size=3))
        u = perpendicular(n, rng)
        p0 = (0.07 + 0.01 + R_ARM) * n
        caps = ArmCapsules.from_segments(apply(T, (p0 - 0.02 * u)[None]),
                                         apply(T, (p0 + 0.02 * u)[None]), R_ARM)
        for refine in (True, False):
            c = world.capsule_clearance(caps, refine=refine)
            assert 0.01 - 1e-9 <= c.distance <= 0.01 + (0.07 - r_in) + 3e-5
            # obstacle witness on the mesh, between the two spheres
            r_w = np.linalg.norm(apply(np.linalg.inv(T), c.point_obstacle[None])[0])
            assert r_in - 1e-9 <= r_w <= 0.07 + 1e-9


def unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---- meshes: the containment trap ----

def test_fcl_mesh_has_no_inside():
    """The trap itself (python-fcl 0.7): a sphere wholly inside a closed BVH mesh collides
    with nothing, and its distance is positive."""
    m = trimesh.creation.box(extents=2 * HALF)
    mesh = fcl.CollisionObject(fcl_geometry(Mesh.from_arrays("m", m.vertices, m.faces)))
    ball = fcl.CollisionObject(fcl.Sphere(0.01))
    assert fcl.collide(ball, mesh, fcl.CollisionRequest(), fcl.CollisionResult()) == 0
    assert fcl.distance(ball, mesh, fcl.DistanceRequest(), fcl.DistanceResult()) > 0.0


def test_fcl_distance_quirks_worked_around():
    """python-fcl 0.7 as measured (the module notes rely on these; a change in FCL shows
    here): the -1 placeholder, signed distance only for primitives, and the (mesh, shape)
    order of nearest points."""
    def dist(o1, o2, signed=False):
        res = fcl.DistanceResult()
        d = fcl.distance(o1, o2, fcl.DistanceRequest(enable_nearest_points=True,
                                                     enable_signed_distance=signed), res)
        return d, res.nearest_points

    T = _shift([0.3, 0.0, 0.0])
    box = fcl.CollisionObject(fcl_geometry(_box(pose_tuple(T))), fcl_transform(pose_tuple(T)))
    m = trimesh.creation.box(extents=2 * HALF)
    mesh = fcl.CollisionObject(fcl_geometry(Mesh.from_arrays("m", m.vertices, m.faces)),
                               fcl_transform(pose_tuple(T)))
    overlapping = fcl.CollisionObject(fcl.Capsule(0.02, 0.05), fcl.Transform(
        np.eye(3), np.array([0.3 + HALF[0] + 0.01, 0.0, 0.0])))  # 0.01 deep
    assert dist(overlapping, box)[0] == -1.0
    assert dist(overlapping, box, signed=True)[0] == pytest.approx(-0.01, abs=1e-5)
    assert dist(overlapping, mesh, signed=True)[0] == -1.0
    apart = fcl.CollisionObject(fcl.Capsule(0.02, 0.05), fcl.Transform(
        np.eye(3), np.array([0.3 + HALF[0] + 0.05, 0.0, 0.0])))  # 0.03 away
    for o1, o2 in [(apart, mesh), (mesh, apart)]:
        d, (p1, p2) = dist(o1, o2)
        assert d == pytest.approx(0.03, abs=1e-5)
        assert p1[0] == pytest.approx(0.3 + HALF[0], abs=1e-5)  # first: on the mesh
        assert p2[0] == pytest.approx(0.3 + HALF[0] + 0.03, abs=1e-5)
    ball = fcl.CollisionObject(fcl.Sphere(0.02), fcl.Transform(
        np.eye(3), np.array([0.3 + HALF[0] + 0.05, 0.0, 0.0])))
    d, (p1, p2) = dist(ball, mesh)
    assert d == pytest.approx(0.03, abs=1e-12)
    np.testing.assert_allclose(p1, [HALF[0], 0.0, 0.0], atol=1e-12)  # mesh's local frame
    np.testing.assert_allclose(p2, [-0.02, 0.0, 0.0], atol=1e-12)  # sphere's local frame


def test_capsule_inside_box_mesh_is_a_collision():
    rng = np.random.default_rng(5)
    T = rigid(rng)
    m = trimesh.creation.box(extents=2 * HALF)
    world = CollisionWorld.from_shapes([Mesh.from_arrays("crate", m.vertices, m.faces,
                                                         pose_tuple(T))])
    # Axis parallel to the nearest face (z = +hz, 0.02 away): every axis point at depth 0.02.
    a, b = np.array([-0.01, 0.0, 0.04]), np.array([0.01, 0.0, 0.04])
    r = 0.01
    caps = ArmCapsules.from_segments(apply(T, a[None]), apply(T, b[None]), r)
    check = world.capsule_collisions(caps)
    assert check.colliding and check.overlaps[0].kind is OverlapKind.CONTAINED
    c = world.capsule_clearance(caps)
    assert c.distance == pytest.approx(-(0.02 + r), abs=1e-12)
    loc_arm = apply(np.linalg.inv(T), c.point_arm[None])[0]
    loc_obs = apply(np.linalg.inv(T), c.point_obstacle[None])[0]
    assert loc_arm[2] == pytest.approx(0.04 - r, abs=1e-12)
    assert loc_obs[2] == pytest.approx(HALF[2], abs=1e-12)
    np.testing.assert_allclose(loc_obs[:2], loc_arm[:2], atol=1e-12)


def test_ball_inside_icosphere_and_torus():
    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.07)
    tri = ico.vertices[ico.faces]
    normals = unit_rows(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    r_in = np.min(np.abs(np.einsum("fi,fi->f", normals, tri[:, 0])))
    torus = trimesh.creation.torus(major_radius=0.1, minor_radius=0.03)
    world = CollisionWorld.from_shapes([
        Mesh.from_arrays("ico", ico.vertices, ico.faces),
        Mesh.from_arrays("torus", torus.vertices, torus.faces, pose_tuple(_shift([1, 0, 0]))),
    ])
    centre = np.zeros((1, 3))
    ball = ArmCapsules.from_segments(centre, centre, 0.01)
    assert world.capsule_collisions(ball).overlaps[0].kind is OverlapKind.CONTAINED
    assert world.capsule_clearance(ball).distance == pytest.approx(-(r_in + 0.01), abs=1e-12)
    # Non-convex: inside the torus tube collides; in its hole (0.07 from the tube) it does not.
    tube = ArmCapsules.from_segments([[1.1, -0.003, 0.0]], [[1.1, 0.003, 0.0]], 0.005)
    check = world.capsule_collisions(tube)
    assert check.obstacles == ("torus",) and check.overlaps[0].kind is OverlapKind.CONTAINED
    hole = ArmCapsules.from_segments([[1.0, 0.0, -0.01]], [[1.0, 0.0, 0.01]], 0.005)
    assert not world.capsule_collisions(hole)
    assert world.capsule_clearance(hole).distance == pytest.approx(0.07 - 0.005, abs=2e-3)


def test_mesh_inside_capsule_is_a_collision():
    small = trimesh.creation.icosphere(subdivisions=1, radius=0.005)
    world = CollisionWorld.from_shapes([Mesh.from_arrays("pebble", small.vertices, small.faces,
                                                         pose_tuple(_shift([0, 0, 0.1])))])
    caps = ArmCapsules.from_segments([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.2]], 0.02)
    assert world.capsule_collisions(caps).obstacles == ("pebble",)
    assert world.capsule_clearance(caps).in_collision


# ---- signed distance helper ----

def test_signed_distance_primitives_hand_values():
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [30, -20, 70], degrees=True).as_matrix()
    T[:3, 3] = [0.3, -0.1, 0.2]
    box = Box("b", (0.2, 0.4, 0.6), pose_tuple(T))
    local = np.array([[0.3, 0.0, 0.0], [0.2, 0.3, 0.0], [0.13, 0.23, 0.34], [0.0, 0.0, 0.0],
                      [0.09, 0.0, 0.1], [0.1, 0.0, 0.0]])
    expect = [0.2, math.hypot(0.1, 0.1), math.sqrt(0.03**2 + 0.03**2 + 0.04**2), -0.1, -0.01,
              0.0]
    np.testing.assert_allclose(signed_distance(box, apply(T, local)), expect, atol=1e-12)

    sph = Sphere("s", 0.5, pose_tuple(T))
    np.testing.assert_allclose(signed_distance(sph, apply(T, [[0.0, 0.6, 0.8], [0.1, 0, 0]])),
                               [0.5, -0.4], atol=1e-12)

    cyl = Cylinder("c", 0.1, 0.4, pose_tuple(T))
    local = np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 0.5], [0.0, 0.13, 0.24], [0.05, 0.0, 0.0],
                      [0.0, 0.0, 0.19], [0.06, 0.08, 0.0]])
    expect = [0.2, 0.3, 0.05, -0.05, -0.01, 0.0]
    np.testing.assert_allclose(signed_distance(cyl, apply(T, local)), expect, atol=1e-12)

    cap = Capsule("k", 0.1, 0.4, pose_tuple(T))
    local = np.array([[0.3, 0.0, 0.1], [0.0, 0.0, 0.5], [0.0, 0.3, 0.6], [0.05, 0.0, -0.2]])
    expect = [0.2, 0.2, math.hypot(0.3, 0.4) - 0.1, -0.05]
    np.testing.assert_allclose(signed_distance(cap, apply(T, local)), expect, atol=1e-12)


def test_signed_distance_mesh_matches_primitive():
    rng = np.random.default_rng(2)
    T = rigid(rng)
    m = trimesh.creation.box(extents=2 * HALF)
    pts = apply(T, rng.uniform(-0.12, 0.12, (400, 3)))
    np.testing.assert_allclose(
        signed_distance(Mesh.from_arrays("m", m.vertices, m.faces, pose_tuple(T)), pts),
        signed_distance(Box("b", tuple(2 * HALF), pose_tuple(T)), pts), atol=1e-12)
    flipped = Mesh.from_arrays("m", m.vertices, m.faces[:, ::-1], pose_tuple(T))
    np.testing.assert_allclose(signed_distance(flipped, pts),
                               signed_distance(Box("b", tuple(2 * HALF), pose_tuple(T)), pts),
                               atol=1e-12)


@pytest.mark.parametrize("make", [_box, _sphere, _cylinder, _capsule])
def test_closest_surface_points_outside(make):
    rng = np.random.default_rng(4)
    T = rigid(rng)
    shape = make(pose_tuple(T))
    pts = apply(T, rng.uniform(-0.3, 0.3, (300, 3)))
    sd = signed_distance(shape, pts)
    pts = pts[sd > 1e-3]
    c = closest_surface_points(shape, pts)
    np.testing.assert_allclose(signed_distance(shape, c), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(c - pts, axis=1), signed_distance(shape, pts),
                               atol=1e-12)


def test_segment_distance_against_sphere_closed_form():
    rng = np.random.default_rng(8)
    T = rigid(rng)
    sph = Sphere("s", 0.05, pose_tuple(T))
    a, b = rng.uniform(-0.3, 0.3, (50, 3)), rng.uniform(-0.3, 0.3, (50, 3))
    d, _ = segment_distance(sph, apply(T, a), apply(T, b))
    centre = np.zeros((1, 3))
    expect = np.array([point_segment_distance(centre, a[i:i + 1], b[i:i + 1])[0, 0]
                       for i in range(50)]) - 0.05
    np.testing.assert_allclose(d, expect, atol=1e-12)


def test_segment_distance_to_a_box_against_dense_samples_of_the_segment():
    # Outside: the closed form; entering the box: the search on the signed distance.
    # Reference: the point-box distance (clip to the box in its frame) at 20001 points of
    # each segment, whose minimum is within |b - a| / 20000 / 2 above the true one.
    rng = np.random.default_rng(21)
    T = rigid(rng)
    size = np.array([0.2, 0.1, 0.4])
    box = Box("b", tuple(size), pose_tuple(T))
    a = rng.uniform(-0.4, 0.4, (60, 3))
    b = a + rng.normal(0.0, 0.15, (60, 3))
    b[:3] = a[:3]  # points
    b[3:6, 1:] = a[3:6, 1:]  # parallel to an edge
    d, t = segment_distance(box, apply(T, a), apply(T, b))
    ts = np.linspace(0.0, 1.0, 20001)
    for i in range(60):
        p = a[i] + ts[:, None] * (b[i] - a[i])
        outside = np.linalg.norm(p - np.clip(p, -size / 2, size / 2), axis=1)
        inside = np.minimum((np.abs(p) - size / 2).max(axis=1), 0.0)
        ref = (outside + inside).min()
        slack = np.linalg.norm(b[i] - a[i]) / 20000 / 2 + 1e-12
        assert ref - slack <= d[i] <= ref + 1e-12, i
        q = a[i] + t[i] * (b[i] - a[i])  # the reported nearest point has that distance
        got = np.linalg.norm(q - np.clip(q, -size / 2, size / 2)) + min(
            (np.abs(q) - size / 2).max(), 0.0)
        assert got == pytest.approx(d[i], abs=1e-9)
    assert (d > 0).any() and (d < 0).any()


def test_segment_segment_closest_against_a_grid_of_both_fractions():
    # Reference: the smallest distance over a 401 x 401 grid of (s, t), refined by a
    # second grid around it; degenerate (point) and parallel pairs included.
    rng = np.random.default_rng(31)
    p1, q1 = rng.uniform(-0.1, 0.1, (40, 3)), rng.uniform(-0.1, 0.1, (40, 3))
    p2, q2 = rng.uniform(-0.1, 0.1, (40, 3)), rng.uniform(-0.1, 0.1, (40, 3))
    q1[0], q2[1], (q1[2], q2[2]) = p1[0], p2[1], (p1[2], p2[2])  # points
    q2[3] = p2[3] + 2.0 * (q1[3] - p1[3])  # parallel
    d, s, t = segment_segment_closest(p1, q1, p2, q2)
    for i in range(40):
        lo_s = lo_t = 0.0
        width = 1.0
        for _ in range(3):
            g = np.linspace(0.0, 1.0, 401)
            gs, gt = np.clip(lo_s + width * (g - 0.5) if width < 1 else g, 0, 1), \
                np.clip(lo_t + width * (g - 0.5) if width < 1 else g, 0, 1)
            x = p1[i] + gs[:, None, None] * (q1[i] - p1[i])
            y = p2[i] + gt[None, :, None] * (q2[i] - p2[i])
            dist = np.linalg.norm(x - y, axis=-1)
            j, k = np.unravel_index(dist.argmin(), dist.shape)
            lo_s, lo_t, width = gs[j], gt[k], 4.0 / 400 * width
        assert d[i] == pytest.approx(dist.min(), abs=1e-9), i
        gap = (p1[i] + s[i] * (q1[i] - p1[i])) - (p2[i] + t[i] * (q2[i] - p2[i]))
        assert np.linalg.norm(gap) == pytest.approx(d[i], abs=1e-12)
        assert 0.0 <= s[i] <= 1.0 and 0.0 <= t[i] <= 1.0


def test_segment_triangle_distance_against_dense_samples_of_the_segment():
    # Reference: trimesh's point-triangle distance at 20001 points of each segment (within
    # |b - a| / 40000 of the true minimum), and 0 where a segment is built to cross.
    rng = np.random.default_rng(32)
    n = 80
    tri = rng.uniform(-0.1, 0.1, (n, 3, 3))
    a, b = rng.uniform(-0.15, 0.15, (n, 3)), rng.uniform(-0.15, 0.15, (n, 3))
    w = rng.dirichlet(np.ones(3), 10)  # segments 0..9 pass through an interior point
    inner = np.einsum("ij,ijk->ik", w, tri[:10])
    normal = np.cross(tri[:10, 1] - tri[:10, 0], tri[:10, 2] - tri[:10, 0])
    a[:10], b[:10] = inner + 0.3 * normal, inner - 0.7 * normal
    b[10:13] = a[10:13]  # points
    # segments 13..15 in the triangle's plane, through it, and 16..17 in the plane beside it
    e1, e2 = tri[13:18, 1] - tri[13:18, 0], tri[13:18, 2] - tri[13:18, 0]
    centre = tri[13:18].mean(axis=1)
    a[13:18], b[13:18] = centre - e1 + 0.2 * e2, centre + e1 - 0.1 * e2
    a[16:18], b[16:18] = tri[16:18, 0] - e1[3:] - e2[3:], tri[16:18, 0] - e1[3:] + 0.5 * e2[3:]
    d, t = segment_triangle_distance(a, b, tri)
    np.testing.assert_allclose(d[13:16], 0.0, atol=1e-15)
    assert (d[16:18] > 0.0).all()
    ts = np.linspace(0.0, 1.0, 20001)
    for i in range(n):
        p = a[i] + ts[:, None] * (b[i] - a[i])
        ref = np.linalg.norm(trimesh.triangles.closest_point(np.repeat(tri[i:i + 1], ts.size, 0),
                                                             p) - p, axis=1).min()
        slack = np.linalg.norm(b[i] - a[i]) / 40000 + 1e-12
        assert ref - slack <= d[i] <= ref + 1e-12, i
    np.testing.assert_allclose(d[:10], 0.0, atol=1e-15)
    np.testing.assert_allclose(t[:10], 0.3, atol=1e-9)  # the crossing's fraction
    assert (d[10:] > 0.0).sum() > 40  # most random pairs are apart


def _point_mesh_distance(mesh: trimesh.Trimesh, p: np.ndarray) -> np.ndarray:
    tri = mesh.vertices[mesh.faces]
    near = trimesh.triangles.closest_point(np.tile(tri, (len(p), 1, 1)),
                                           np.repeat(p, len(tri), 0))
    return np.linalg.norm(near - np.repeat(p, len(tri), 0), axis=1).reshape(len(p), -1).min(1)


def test_segment_distance_to_a_mesh_against_dense_samples_of_the_segment(monkeypatch):
    # Reference: the exact point-mesh distance (trimesh's point-triangle distance to every
    # face) at 501 points of each segment, and at the reported nearest point (so the
    # distance is attained, and no sample is nearer); by, through and near the hole.
    rng = np.random.default_rng(33)
    T = rigid(rng)
    torus = trimesh.creation.torus(major_radius=0.06, minor_radius=0.015,
                                   major_sections=16, minor_sections=12)
    mesh = Mesh.from_arrays("torus", torus.vertices, torus.faces, pose_tuple(T))
    a = rng.uniform(-0.1, 0.1, (40, 3))
    b = a + rng.normal(0.0, 0.05, (40, 3))
    a[:5] = rng.uniform(-0.01, 0.01, (5, 3)) + np.array([0.0, 0.0, 0.05])  # the hole
    b[:5] = [0.0, 0.0, -0.05]
    d, t = segment_distance(mesh, apply(T, a), apply(T, b))
    ts = np.linspace(0.0, 1.0, 501)
    for i in range(40):
        p = a[i] + ts[:, None] * (b[i] - a[i])
        ref = _point_mesh_distance(torus, p).min()
        slack = np.linalg.norm(b[i] - a[i]) / 1000 + 1e-9
        assert ref - slack <= d[i] <= ref + 1e-9, i
        q = a[i] + t[i] * (b[i] - a[i])
        assert _point_mesh_distance(torus, q[None])[0] == pytest.approx(d[i], abs=1e-9)
    assert (d[:5] > 0.03).all()  # through the hole, clear of the tube
    # in chunks of one segment (what bounds the memory of a large mesh): the same answers
    import planner.geometry.sdf

    monkeypatch.setattr(planner.geometry.sdf, "_CHUNK_PAIRS", 1)
    d1, t1 = segment_distance(mesh, apply(T, a), apply(T, b))
    np.testing.assert_array_equal(d1, d)
    np.testing.assert_array_equal(t1, t)


# ---- arm capsules: sagitta and covering bound ----

def test_sagitta_is_the_chord_to_arc_gap():
    for kappa, h in [(5.0, 0.1), (20.0, 0.05), (1.0, 1.0), (100.0, 0.02)]:
        theta = np.linspace(0.0, kappa * h, 2001)
        pts = np.stack([np.sin(theta), np.cos(theta)], axis=1) / kappa  # arc on its circle
        a, b = pts[0], pts[-1]
        chord = unit(b - a)
        rel = pts - a
        gap = np.abs(chord[0] * rel[:, 1] - chord[1] * rel[:, 0])
        assert float(sagitta(kappa, h)) == pytest.approx(gap.max(), rel=1e-6)
        assert float(sagitta(kappa, h)) <= kappa * h**2 / 8
    assert float(sagitta(0.0, 0.3)) == 0.0


@pytest.mark.parametrize("s,kappa,tol", [(0.2, 5.0, 1e-3), (0.3, 40.0, 1e-4), (0.1, 70.0, 1e-3),
                                         (0.2, 1e-9, 1e-3), (0.25, 0.0, 1e-4),
                                         (0.2, 60.0, 0.05)])  # the bend cap binds
def test_chords_for_tolerance_is_minimal(s, kappa, tol):
    n = chords_for_tolerance(s, kappa, tol)
    assert float(sagitta(kappa, s / n)) <= tol and kappa * s / n <= math.pi / 2
    if n > 1:
        assert float(sagitta(kappa, s / (n - 1))) > tol or kappa * s / (n - 1) > math.pi / 2


COVER_CONFIGS = [
    np.array([[0.2, 6.0, 2.0], [0.15, -10.0, 4.0], [0.2, 0.0, 0.0]]),
    np.array([[0.25, 0.0, 0.0], [0.2, 15.0, -20.0], [0.1, 45.0, 45.0]]),  # bend > pi
]


@pytest.mark.parametrize("tol", [2e-2, 1e-3, 2e-4])  # 2e-2: the bend cap binds
@pytest.mark.parametrize("q", COVER_CONFIGS)
def test_capsules_cover_the_tube(q, tol):
    """Dense points of the true tube surface (lateral surface and both end discs of every
    section, from the backbone's points and tangents) lie inside the capsule union; with
    un-inflated radii d/2 some lie outside by about the sagitta (so the test can fail);
    every capsule point lies within d/2 + 2 sagitta of the backbone (the converse)."""
    diam = np.array([0.04, 0.03, 0.02])
    robot = robot_of(diam, position=(0.1, -0.2, 0.3), rpy=(20.0, -30.0, 45.0))
    caps = arm_capsules(robot, q, tolerance=tol)
    assert caps.max_inflation <= tol
    pts, tans = robot.backbone(q, points_per_section=601)
    alpha = np.linspace(0.0, 2 * np.pi, 36, endpoint=False)
    surface = []
    for k in range(3):
        p, t = pts[k], tans[k]
        e1, e2 = orthonormal_pair(t)
        rho = diam[k] / 2
        ring = (np.cos(alpha)[None, :, None] * e1[:, None] + np.sin(alpha)[None, :, None]
                * e2[:, None])
        surface.append((p[:, None] + rho * ring).reshape(-1, 3))
        for j in (0, -1):  # end discs
            disc = np.linspace(0.0, rho, 5)[:, None, None] * ring[j][None]
            surface.append((p[j] + disc).reshape(-1, 3))
    surface = np.concatenate(surface)
    dist = np.full(len(surface), np.inf)
    excess_plain = np.full(len(surface), np.inf)
    for i in range(caps.n_capsules):
        dseg = point_segment_distance(surface, caps.starts[i:i + 1], caps.ends[i:i + 1])[:, 0]
        dist = np.minimum(dist, dseg - caps.radii[i])
        excess_plain = np.minimum(excess_plain, dseg - diam[caps.sections[i]] / 2)
    assert dist.max() <= 1e-12
    np.testing.assert_allclose(caps.distance_to_points(surface[::17]), dist[::17], atol=1e-12)
    assert excess_plain.max() > 0.5 * caps.max_inflation  # the inflation is needed

    # Converse: capsule surface points are within d/2 + 2 sagitta of their own sub-arc
    # (sampled 200 times per chord; a subset of the backbone, so a stronger check).
    first = np.concatenate([[0], np.cumsum(caps.chords)])
    for k in range(3):
        n = caps.chords[k]
        dense, _ = robot.backbone(q, points_per_section=200 * n + 1)
        for j in range(n):
            i = first[k] + j
            sub = dense[k, 200 * j:200 * (j + 1) + 1]
            a, b = caps.starts[i], caps.ends[i]
            np.testing.assert_allclose([a, b], sub[[0, -1]], atol=1e-12)
            e1, e2 = orthonormal_pair(unit(b - a)[None])
            ring = np.cos(alpha)[:, None] * e1 + np.sin(alpha)[:, None] * e2
            axis = a + np.linspace(0.0, 1.0, 9)[:, None] * (b - a)
            cap_pts = (axis[:, None] + caps.radii[i] * ring[None]).reshape(-1, 3)
            near = np.min(np.linalg.norm(cap_pts[:, None] - sub[None], axis=-1), axis=1)
            assert near.max() <= diam[k] / 2 + 2 * caps.sagittas[k] + 1e-9


# ---- robot-level ----

def arc_distance(p_plane: np.ndarray, kappa: float, s: float) -> float:
    """Distance from a point ``(x, z)`` of the bending plane to the arc starting at the
    origin along +z and bending toward +x with curvature ``kappa`` and length ``s``."""
    centre = np.array([1.0 / kappa, 0.0])
    v = p_plane - centre
    psi = math.atan2(v[1], -v[0])  # arc points: centre + (-cos th, sin th) / kappa
    if 0.0 <= psi <= kappa * s:
        return abs(np.linalg.norm(v) - 1.0 / kappa)
    ends = [np.zeros(2), centre + np.array([-math.cos(kappa * s), math.sin(kappa * s)]) / kappa]
    return min(np.linalg.norm(p_plane - e) for e in ends)


def test_straight_arm_distance_to_sphere():
    d = 0.04
    robot = robot_of([d], position=(0.2, 0.1, -0.3), rpy=(10.0, 50.0, -30.0))
    T_base = robot.T_world_base
    q = np.array([[0.3, 0.0, 0.0]])
    for centre_local, radius in [([0.15, 0.0, 0.1], 0.05), ([0.0, -0.1, 0.45], 0.04)]:
        c = np.array(centre_local, float)
        world = CollisionWorld.from_shapes([Sphere("ball", radius,
                                                   pose_tuple(T_base @ _shift(c)))])
        axis = point_segment_distance(c[None], np.zeros((1, 3)), np.array([[0.0, 0.0, 0.3]]))
        true = float(axis[0, 0]) - radius - d / 2
        got = world.min_distance(robot, q)
        assert got.max_inflation == 0.0
        assert got.distance == pytest.approx(true, abs=1e-9)
        assert (got.obstacle, got.section) == ("ball", 0)
        assert np.linalg.norm(got.point_obstacle - apply(T_base, c[None])[0]) == \
            pytest.approx(radius, abs=1e-9)


@pytest.mark.parametrize("tol", [1e-3, 1e-4])
@pytest.mark.parametrize("where", ["concave", "convex", "beyond-tip"])
def test_bent_arm_distance_within_inflation_bound(where, tol):
    """One section bent in the plane at phi = 60 deg; a sphere centred in the bending
    plane. The exact tube distance is (point-to-arc distance) - R - d/2; the capsule
    distance lies in [exact - 2 max_inflation, exact]."""
    d, s, kappa, phi = 0.04, 0.3, 6.0, math.radians(60.0)
    robot = robot_of([d], position=(0.0, 0.2, 0.1), rpy=(0.0, 0.0, 15.0))
    q = np.array([[s, kappa * math.cos(phi), kappa * math.sin(phi)]])
    # Bending-plane coordinates (x', z) -> base frame: x' along (cos phi, sin phi, 0).
    theta = kappa * s / 2
    mid = np.array([(1 - math.cos(theta)) / kappa, math.sin(theta) / kappa])
    centre2 = np.array([1.0 / kappa, 0.0])
    inward = unit(centre2 - mid)
    tip = np.array([(1 - math.cos(kappa * s)) / kappa, math.sin(kappa * s) / kappa])
    tip_tangent = np.array([math.sin(kappa * s), math.cos(kappa * s)])
    p2 = {"concave": mid + 0.09 * inward, "convex": mid - 0.08 * inward,
          "beyond-tip": tip + 0.1 * tip_tangent}[where]
    radius = 0.025
    c_base = np.array([p2[0] * math.cos(phi), p2[0] * math.sin(phi), p2[1]])
    T_base = robot.T_world_base
    world = CollisionWorld.from_shapes([Sphere("ball", radius, pose_tuple(T_base @ _shift(
        c_base)))])
    true = arc_distance(p2, kappa, s) - radius - d / 2
    got = world.min_distance(robot, q, tolerance=tol)
    assert 0.0 < got.max_inflation <= tol
    assert true - got.distance_slack - 1e-9 <= got.distance <= true + 1e-9
    assert got.section == 0
    centre_w = apply(T_base, c_base[None])[0]
    assert np.linalg.norm(got.point_obstacle - centre_w) == pytest.approx(radius, abs=1e-9)
    assert np.linalg.norm(got.point_arm - got.point_obstacle) == \
        pytest.approx(got.distance, abs=1e-9)


def test_two_sections_report_the_right_section_and_obstacles():
    robot = robot_of([0.04, 0.03])
    q = np.array([[0.2, 0.0, 0.0], [0.2, 0.0, 5.0]])  # second section bends toward +y
    tip = robot.tip_transform(q)[:3, 3]
    mid2 = robot.backbone(q, points_per_section=3)[0][1, 1]
    far = Box("far", (0.05, 0.05, 0.05), pose_tuple(_shift([0.0, -0.5, 0.1])))
    near_tip = Sphere("near-tip", 0.02, pose_tuple(_shift(tip + np.array([0.0, 0.0, 0.06]))))
    world = CollisionWorld.from_shapes([far, near_tip])
    got = world.min_distance(robot, q)
    assert (got.obstacle, got.section) == ("near-tip", 1)
    assert not world.in_collision(robot, q)
    hit = Sphere("hit", 0.01, pose_tuple(_shift(mid2)))
    world2 = CollisionWorld.from_shapes([far, near_tip, hit])
    check = world2.in_collision(robot, q)
    assert check and check.obstacles == ("hit",) and check.sections == (1,)
    pen = world2.min_distance(robot, q)
    assert pen.obstacle == "hit" and pen.section == 1
    # An odd number of chords puts the arc's midpoint over a chord's middle, sagitta from
    # its axis: depth = R + (d/2 + sagitta) - sagitta.
    assert arm_capsules(robot, q).chords[1] % 2 == 1
    assert pen.penetration_depth == pytest.approx(0.01 + 0.015, abs=1e-5)


# ---- construction ----

def test_world_construction_rules():
    with pytest.raises(ValueError, match="unique"):
        CollisionWorld.from_shapes([Sphere("a", 0.1), Sphere("a", 0.2)])
    sheared = np.eye(4)
    sheared[0, 1] = 0.5
    with pytest.raises(ValueError, match="rigid"):
        fcl_transform(pose_tuple(sheared))
    empty = CollisionWorld.from_shapes([])
    robot = robot_of([0.04])
    c = empty.min_distance(robot, np.array([[0.2, 0.0, 0.0]]))
    assert c.distance == math.inf and c.obstacle is None
    assert not empty.in_collision(robot, np.array([[0.2, 0.0, 0.0]]))


def test_open_mesh_is_reported(caplog):
    m = trimesh.creation.box(extents=2 * HALF)
    with caplog.at_level("WARNING", logger="planner.geometry.world"):
        CollisionWorld.from_shapes([Mesh.from_arrays("lid-off", m.vertices, m.faces[:-2])])
    assert "lid-off" in caplog.text and "not closed" in caplog.text


# ---- reused arm objects and deferred refinement (the verifier's fast path) ----

def _posed(position, rpy=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
    T[:3, 3] = position
    return pose_tuple(T)


def _mixed_world() -> CollisionWorld:
    return CollisionWorld.from_shapes([
        Box("box", (0.06, 0.3, 0.04), _posed((0.12, 0.0, 0.15))),
        Cylinder("cyl", 0.02, 0.3, _posed((-0.1, 0.05, 0.2), (90.0, 0.0, 0.0))),
        Sphere("ball", 0.03, _posed((0.0, -0.12, 0.25))),
        Capsule("rod", 0.01, 0.2, _posed((0.0, 0.1, 0.32), (0.0, 90.0, 0.0))),
    ])


def _random_configs(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    qs = []
    for _ in range(n):
        q = np.column_stack([rng.uniform(0.1, 0.2, 2), rng.uniform(-12.0, 12.0, (2, 2))])
        qs.append(q)
    return qs


def test_reused_arm_objects_give_the_same_distances_as_fresh_ones():
    robot = robot_of([0.02, 0.016])
    world = _mixed_world()
    arm = ArmObjects()
    rng = np.random.default_rng(7)
    for q in _random_configs(rng, 60):
        caps = arm_capsules(robot, q, 2e-4)
        fresh = world.capsule_clearance(caps)
        reused = world.capsule_clearance(caps, arm=arm)
        assert reused.distance == fresh.distance
        assert (reused.obstacle, reused.capsule) == (fresh.obstacle, fresh.capsule)
        np.testing.assert_array_equal(reused.point_arm, fresh.point_arm)
        raw_fresh = world.capsule_clearance(caps, refine=False)
        raw_reused = world.capsule_clearance(caps, refine=False, arm=arm)
        assert raw_reused.distance == raw_fresh.distance
        assert world.capsule_collisions(caps) == world._collisions(caps, arm.load(caps),
                                                                   world._bounds(caps))


def _world_with_a_mesh() -> CollisionWorld:
    torus = trimesh.creation.torus(major_radius=0.06, minor_radius=0.015)
    return CollisionWorld.from_shapes([*_mixed_world().shapes, Mesh.from_arrays(
        "torus", torus.vertices, torus.faces, _posed((0.05, 0.05, 0.1), (30.0, 60.0, 0.0)))])


def test_the_broad_phase_bounds_every_pair_from_below():
    """Each (capsule, obstacle) bound is at most the pair's exact distance (NumPy, see
    sdf.segment_distance; 0 for an overlapping pair), and most pairs are ruled out."""
    robot = robot_of([0.02, 0.016])
    world = _world_with_a_mesh()
    rng = np.random.default_rng(5)
    pruned = total = 0
    for q in _random_configs(rng, 40):
        caps = arm_capsules(robot, q, 2e-4)
        bounds = world._bounds(caps)
        assert bounds.shape == (caps.n_capsules, len(world))
        exact = np.column_stack([segment_distance(shape, caps.starts, caps.ends)[0]
                                 for shape in world.shapes]) - caps.radii[:, None]
        assert (bounds <= np.maximum(exact, 0.0)).all()
        best = exact.min()
        pruned += int((bounds > best + refine_window(best)).sum())
        total += bounds.size
    assert pruned > 0.5 * total


def test_the_pruned_search_finds_what_every_pair_gives():
    """Against FCL on every (capsule, obstacle) pair with fresh objects: the same nearest
    distance (raw) and the same overlapping pairs."""
    robot = robot_of([0.02, 0.016])
    world = _world_with_a_mesh()
    objects = [fcl.CollisionObject(fcl_geometry(s), fcl_transform(s.pose))
               for s in world.shapes]
    rng = np.random.default_rng(9)
    hits = 0
    for q in _random_configs(rng, 60):
        caps = arm_capsules(robot, q, 2e-4)
        arm = [fcl.CollisionObject(fcl.Capsule(float(r), float(lz)), fcl.Transform(R, c))
               for r, lz, R, c in zip(caps.radii, caps.lengths, caps.rotations, caps.centers,
                                      strict=True)]
        surface = set()
        for i, a in enumerate(arm):
            for j, o in enumerate(objects):
                if fcl.collide(o, a, fcl.CollisionRequest(), fcl.CollisionResult()):
                    surface.add((i, j))
        check = world.capsule_collisions(caps)
        got = {(o.capsule, world.names.index(o.obstacle)) for o in check.overlaps
               if o.kind is OverlapKind.SURFACE}
        assert got == surface
        hits += bool(surface)
        if check:
            continue
        brute = min(fcl.distance(o, a, fcl.DistanceRequest(), fcl.DistanceResult())
                    for a in arm for o in objects)
        assert world.capsule_clearance(caps, refine=False).distance == brute
    assert 0 < hits < 60


def test_lazy_clearance_is_the_refined_clearance_within_its_slack():
    robot = robot_of([0.02, 0.016])
    world = _mixed_world()
    arm = ArmObjects()
    rng = np.random.default_rng(11)
    deferred = 0
    gaps = []
    for q in _random_configs(rng, 60):
        caps = arm_capsules(robot, q, 2e-4)
        lazy = world.lazy_clearance(caps, arm=arm)
        lower = lazy.lower
        deferred += not lazy.resolved
        exact = world.capsule_clearance(caps)
        assert lazy.exact().distance == exact.distance
        assert lazy.exact().obstacle == exact.obstacle
        assert lower <= exact.distance
        assert exact.distance - lower <= AXIS_SAMPLE_SPACING / 2  # no meshes here
        gaps.append(exact.distance - lower)
    assert deferred > 0
    assert np.median(gaps) < 1e-5  # the secant bounds make it tight


def test_section_clearances_are_each_sections_own_lazy_clearance():
    """The batched per-section query against one query per section on its own capsules
    (fresh FCL objects): the same lower bound, the same exact clearance; the capsule index
    counts in the whole chain. Overlaps (a mesh's containment too) and sections asked
    alone are included. Independently of FCL, a separated section's distance is the
    smallest over its capsules and the obstacles of the exact segment distance
    (planner.geometry.sdf) minus the radius, and its lower bound is not above that."""
    robot = robot_of([0.02, 0.016])
    primitives, with_mesh = _mixed_world(), _world_with_a_mesh()
    arm = ArmObjects()
    rng = np.random.default_rng(12)
    kinds = {"deferred": 0, "overlap": 0, "separated": 0}
    for n, q in enumerate(_random_configs(rng, 40)):
        world = with_mesh if n % 5 == 0 else primitives  # a mesh's depth is slow to find
        caps = arm_capsules(robot, q, 2e-4)
        for sections in ((0, 1), (1,), (0,)):
            batched = world.section_clearances(caps, sections, arm=arm,
                                               mesh_depth_spacing=2e-3)
            assert len(batched) == len(sections)
            for k, got in zip(sections, batched, strict=True):
                part = caps.section(k)
                alone = world.lazy_clearance(part, mesh_depth_spacing=2e-3)
                assert got.resolved == alone.resolved
                assert got.lower == alone.lower
                kinds["deferred"] += not got.resolved
                a, b = got.exact(), alone.exact()
                kinds["overlap"] += a.distance < 0.0
                assert (a.distance, a.obstacle, a.section) == (b.distance, b.obstacle, k)
                assert a.capsule == b.capsule + int(np.flatnonzero(caps.sections == k)[0])
                np.testing.assert_array_equal(a.point_arm, b.point_arm)
                np.testing.assert_array_equal(a.point_obstacle, b.point_obstacle)
                brute = min(float((segment_distance(shape, part.starts, part.ends)[0]
                                   - part.radii).min()) for shape in world.shapes)
                if a.distance > 0.0:
                    kinds["separated"] += 1
                    assert a.distance == pytest.approx(brute, abs=1e-7)
                    assert got.lower <= brute + 1e-12
    assert kinds["deferred"] > 0 and kinds["overlap"] > 0 and kinds["separated"] > 0


@pytest.mark.parametrize("shape", [
    Box("box", (0.06, 0.1, 0.04), _posed((0.0, 0.0, 0.0), (10.0, 20.0, 30.0))),
    Cylinder("cyl", 0.03, 0.12, _posed((0.0, 0.0, 0.0), (40.0, 0.0, 10.0))),
])
def test_sampled_lower_bound_is_below_the_exact_segment_distance_and_tight(shape):
    from planner.geometry.lower_bound import _sampled_lower_bound

    rng = np.random.default_rng(2)
    gaps = []
    for _ in range(300):
        a = rng.uniform(-0.12, 0.12, (3, 3))
        b = a + rng.normal(0.0, 0.03, (3, 3))
        r = rng.uniform(0.005, 0.02, 3)
        exact = float((segment_distance(shape, a, b)[0] - r).min())
        low = _sampled_lower_bound(shape, a, b, r)
        assert low <= exact
        assert exact - low <= AXIS_SAMPLE_SPACING / 2
        gaps.append(exact - low)
    assert np.median(gaps) < 1e-6


def test_penetration_of_a_sphere_centred_on_the_arm_axis_returns():
    """FCL's EPA never returns here (python-fcl 0.7); the NumPy depth is analytic:
    the axis ends at the sphere's centre, so the depth is its radius plus the arm's."""
    from kinematics import Robot as _Robot

    sec = cable_section()
    rb = _Robot.from_dict({"sections": [sec, sec]})
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.4]
    world = CollisionWorld.from_shapes([Sphere("ball", 0.05, pose_tuple(T))])
    c = world.min_distance(rb, np.array([[0.2, 0.0, 0.0], [0.2, 0.0, 0.0]]))
    assert c.distance == pytest.approx(-(0.05 + 0.015), abs=1e-9)
    # Translating the arm by point_obstacle - point_arm separates it: at the centre every
    # direction normal to the axis does (the axis then passes 0.065 m from the centre).
    push = c.point_obstacle - c.point_arm
    assert np.linalg.norm(push) == pytest.approx(0.065, abs=1e-6) and abs(push[2]) < 1e-9


def test_clearance_without_depth_only_says_which_pair_overlaps():
    """``depth=False``: an overlap is distance -inf at the pair ``capsule_collisions``
    reports first; a separated arm gets the same distance as with depth."""
    robot = robot_of([0.04])
    q = np.array([[0.3, 0.0, 0.0]])
    caps = arm_capsules(robot, q)
    for centre, hit in [((0.0, 0.0, 0.15), True), ((0.3, 0.0, 0.15), False)]:
        world = CollisionWorld.from_shapes([Box("crate", (0.1, 0.1, 0.1),
                                                pose_tuple(_shift(np.array(centre))))])
        quick = world.capsule_clearance(caps, refine=False, depth=False)
        full = world.capsule_clearance(caps, refine=False)
        if hit:
            first = world.capsule_collisions(caps).overlaps[0]
            assert quick.distance == -math.inf and full.distance < 0.0
            assert (quick.obstacle, quick.section, quick.capsule) == \
                (first.obstacle, first.section, first.capsule)
        else:
            assert quick.distance == full.distance > 0.0
    with pytest.raises(ValueError, match="depth=False needs refine=False"):
        world.capsule_clearance(caps, depth=False)


def test_a_restricted_world_answers_as_a_world_built_of_its_shapes(monkeypatch):
    """The meshes of a mixed world, restricted: the same clearances (distance, obstacle,
    witnesses) and overlaps as a world built from those meshes alone, on random capsules
    near, through and inside them, and no FCL geometry built for it."""
    torus = trimesh.creation.torus(major_radius=0.1, minor_radius=0.03)
    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.07)
    shifted = pose_tuple(_shift([0.3, 0, 0]))
    meshes = (Mesh.from_arrays("torus", torus.vertices, torus.faces, shifted),
              Mesh.from_arrays("ico", ico.vertices, ico.faces))
    mixed = CollisionWorld.from_shapes(
        [Box("box", (0.05, 0.05, 0.05), pose_tuple(_shift([0, 0.3, 0]))), *meshes])
    alone = CollisionWorld.from_shapes(meshes[::-1])

    def built(_shape):
        raise AssertionError("a restricted world builds no FCL geometry")

    monkeypatch.setattr("planner.geometry.world.fcl_geometry", built)
    part = mixed.restricted(meshes[::-1])
    assert part.names == ("ico", "torus")
    rng = np.random.default_rng(5)
    for _ in range(40):
        a = rng.uniform([-0.1, -0.15, -0.05], [0.45, 0.15, 0.05])
        b = a + rng.normal(size=3) * 0.05
        caps = ArmCapsules.from_segments([a], [b], float(rng.uniform(0.003, 0.02)))
        got, want = part.capsule_clearance(caps), alone.capsule_clearance(caps)
        assert (got.obstacle, got.distance) == (want.obstacle, want.distance)
        np.testing.assert_array_equal(got.point_arm, want.point_arm)
        assert part.capsule_collisions(caps).overlaps == alone.capsule_collisions(caps).overlaps


def test_a_restricted_world_takes_only_its_worlds_shapes():
    world = CollisionWorld.from_shapes([Sphere("ball", 0.05)])
    with pytest.raises(ValueError, match="only shapes of its world"):
        world.restricted([Sphere("ball", 0.06)])
    with pytest.raises(ValueError, match="only shapes of its world"):
        world.restricted([Sphere("other", 0.05)])
