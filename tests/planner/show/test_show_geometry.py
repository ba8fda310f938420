"""Drawn surfaces (planner/show/geometry.py) and what a drawing holds (planner/show/drawing.py),
checked against areas, volumes and distances derived by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kinematics.chain import backbone
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Sphere, pose_tuple
from planner.scene.model import scene_from_dict
from planner.show.drawing import (
    COLORS,
    Role,
    frame_drawings,
    still_drawing,
    view_bounds,
    waypoint_indices,
)
from planner.show.geometry import (
    box_polygons,
    capsule_polygons,
    clip_polygon,
    clip_polygons,
    cylinder_polygons,
    fan_triangles,
    shape_polygons,
    sphere_polygons,
    split_polygons,
    tube_frames,
    tube_polygons,
)


def area(polygons) -> float:
    """Sum of the polygons' areas (fan of cross products)."""
    total = 0.0
    for p in polygons:
        total += 0.5 * np.linalg.norm(sum(np.cross(p[i] - p[0], p[i + 1] - p[0])
                                          for i in range(1, len(p) - 1)))
    return total


def volume(polygons) -> float:
    """Enclosed volume by the divergence theorem: positive iff the polygons face out."""
    total = 0.0
    for p in polygons:
        for i in range(1, len(p) - 1):
            total += np.dot(p[0], np.cross(p[i], p[i + 1])) / 6.0
    return total


def ngon_area(n: int, r: float) -> float:
    return 0.5 * n * r * r * math.sin(2 * math.pi / n)


# ---- primitives ----
def test_box_faces_outward_with_exact_area_and_volume():
    polys = box_polygons((0.3, 0.2, 0.1))
    assert len(polys) == 6
    assert volume(polys) == pytest.approx(0.3 * 0.2 * 0.1, rel=1e-12)
    assert area(polys) == pytest.approx(2 * (0.06 + 0.03 + 0.02), rel=1e-12)


def test_split_polygons_into_cells_keeps_area_volume_and_orientation():
    polys = split_polygons(cylinder_polygons(0.05, 0.4, sides=16), cell=0.04)
    assert max(np.ptp(p, axis=0).max() for p in polys) <= 0.04 + 1e-12
    assert volume(polys) == pytest.approx(ngon_area(16, 0.05) * 0.4, rel=1e-9)
    assert len(split_polygons(box_polygons((1.0, 1.0, 1.0)), cell=0.25)) == 6 * 16


def test_cylinder_capsule_sphere_volumes_match_their_polyhedra():
    n, r, length = 24, 0.05, 0.4
    # prism on a regular n-gon
    assert volume(cylinder_polygons(r, length, sides=n)) == pytest.approx(
        ngon_area(n, r) * length, rel=1e-9)
    # the capsule lies between its inscribed polyhedron and the true capsule
    v_true = math.pi * r * r * length + 4 / 3 * math.pi * r ** 3
    v = volume(capsule_polygons(r, length, sides=n))
    assert 0.95 * v_true < v < v_true
    v = volume(sphere_polygons(r, sides=n))
    assert 0.95 * 4 / 3 * math.pi * r ** 3 < v < 4 / 3 * math.pi * r ** 3


def test_shape_polygons_apply_the_pose():
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # 90 deg about z
    T[:3, 3] = [1.0, 2.0, 3.0]
    v = np.concatenate(shape_polygons(Box("b", (0.4, 0.2, 0.1), pose_tuple(T))))
    np.testing.assert_allclose(v.min(axis=0), [0.9, 1.8, 2.95])
    np.testing.assert_allclose(v.max(axis=0), [1.1, 2.2, 3.05])
    v = np.concatenate(shape_polygons(Sphere("s", 0.1, pose_tuple(T))))
    np.testing.assert_allclose(np.linalg.norm(v - [1, 2, 3], axis=1), 0.1)
    v = np.concatenate(shape_polygons(Cylinder("c", 0.1, 0.6, pose_tuple(T))))
    np.testing.assert_allclose([v[:, 2].min(), v[:, 2].max()], [2.7, 3.3])
    v = np.concatenate(shape_polygons(Capsule("k", 0.1, 0.6, pose_tuple(T))))
    np.testing.assert_allclose([v[:, 2].min(), v[:, 2].max()], [2.6, 3.4])
    tet = Mesh.from_arrays("m", [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                           [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], pose_tuple(T))
    polys = shape_polygons(tet)
    assert len(polys) == 4 and volume(polys) == pytest.approx(1 / 6)


# ---- tubes ----
def test_tube_around_an_arc_is_round_untwisted_and_of_the_right_area():
    # one arc: s = 0.5 m, kappa = 4 1/m (bend 2 rad) towards phi = 30 deg
    kappa, s, r, sides, m = 4.0, 0.5, 0.02, 12, 41
    q = np.array([[s, kappa * math.cos(math.pi / 6), kappa * math.sin(math.pi / 6)]])
    pts, tans = backbone(q, None, m)
    pts, tans = np.ascontiguousarray(pts[0]), np.ascontiguousarray(tans[0])
    n = tube_frames(tans)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, tans), 0.0, atol=1e-12)
    # a torsion-free frame of a planar arc: the normal's component out of the bending
    # plane stays constant
    plane = np.cross(tans[0], tans[-1])
    plane /= np.linalg.norm(plane)
    np.testing.assert_allclose(n @ plane, n[0] @ plane, atol=1e-9)
    polys = tube_polygons(pts, tans, r, sides=sides, caps=False)
    ring = np.concatenate(polys)
    # every vertex at distance r from the backbone point it was made from
    d = np.min(np.linalg.norm(ring[:, None, :] - pts[None], axis=2), axis=1)
    np.testing.assert_allclose(d, r, rtol=1e-9)
    # Pappus: the surface of a tube of radius r about a curve of length s is 2 pi r s; the
    # polygon's perimeter is 2 n r sin(pi / n), the chords shorten the length slightly
    expect = 2 * sides * r * math.sin(math.pi / sides) * s
    assert area(polys) == pytest.approx(expect, rel=2e-3)


# ---- clipping ----
def test_clip_polygon_cuts_a_square_to_the_box():
    square = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    lo, hi = np.array([0.0, -0.5, -1.0]), np.array([2.0, 2.0, 1.0])
    cut = clip_polygon(square, lo, hi)
    assert area([cut]) == pytest.approx(1.0 * 1.5)
    assert np.all(cut >= lo - 1e-12) and np.all(cut <= hi + 1e-12)
    assert clip_polygon(square, np.array([2.0, 2.0, 2.0]), np.array([3.0, 3.0, 3.0])) is None
    inside = clip_polygons([square], np.array([[-2.0] * 3, [2.0] * 3]))
    assert len(inside) == 1 and inside[0] is square


def test_fan_triangles_keep_area_and_orientation():
    polys = box_polygons((1.0, 2.0, 3.0))
    v, f = fan_triangles(polys)
    assert f.shape == (12, 3)
    assert volume(list(v[f])) == pytest.approx(6.0)


def test_waypoint_indices_spread_and_keep_both_ends():
    np.testing.assert_array_equal(waypoint_indices(24, 5), [0, 6, 12, 17, 23])
    np.testing.assert_array_equal(waypoint_indices(3, 5), [0, 1, 2])
    np.testing.assert_array_equal(waypoint_indices(7, 1), [6])
    assert len(waypoint_indices(0, 5)) == 0
    with pytest.raises(ValueError):
        waypoint_indices(5, 0)


# ---- drawings ----
SCENE = {
    "version": 1, "name": "two",
    "robot": {"sections": [
        {"length": {"min": 0.1, "max": 0.4}, "diameter": 0.04,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.015,
                       "tension": {"min": 0, "max": 60}}},
        {"length": {"min": 0.1, "max": 0.4}, "diameter": 0.03,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.01,
                       "tension": {"min": 0, "max": 60}}}]},
    "start": [{"length": 0.3}, {"length": 0.25}],
    "obstacles": [
        {"name": "block", "kind": "box", "size": [0.1, 0.1, 0.1], "position": [-0.25, 0, 0.15]},
        {"name": "floor", "kind": "box", "size": [20, 20, 0.1], "position": [0, 0, -0.05]},
        {"name": "far", "kind": "sphere", "radius": 0.1, "position": [30, 0, 0]}],
    "goal": {"kind": "reach", "position": [0.25, 0.0, 0.1], "tolerance": 0.01},
}


def test_still_drawing_of_the_start():
    scene = scene_from_dict(SCENE)
    d = still_drawing(scene)
    arms = [s for s in d.surfaces if s.role is Role.ARM]
    assert len(arms) == 1 and arms[0].alpha == 1.0 and arms[0].color == COLORS[Role.ARM]
    assert d.curves == () and "start" in d.title
    np.testing.assert_allclose(d.goal, [0.25, 0, 0.1])
    # the far sphere is out of view; the 20 m floor is cut to the view
    names = [s.label for s in d.surfaces if s.role is Role.OBSTACLE]
    assert names == ["block", "floor"]
    lo, hi = d.bounds
    assert np.all(hi - lo < 2.0)
    for s in d.surfaces:
        v = np.concatenate(s.polygons)
        assert np.all(v >= lo - 1e-9) and np.all(v <= hi + 1e-9), s.label
    assert [role for _, role in d.legend] == [Role.ARM, Role.OBSTACLE, Role.GOAL]


def test_still_drawing_of_a_path_and_its_frames():
    scene = scene_from_dict(SCENE)
    start = np.array(scene.start)
    path = np.stack([start + np.array([[0, 0, 0], [0, k, 0]]) for k in np.linspace(0, 4, 9)])
    d = still_drawing(scene, path, status="solved", waypoints=3)
    arms = [s for s in d.surfaces if s.role is Role.ARM]
    assert [a.alpha for a in arms][-1] == 1.0 and all(a.alpha < 1 for a in arms[:-1])
    assert len(arms) == 3 and "solved" in d.title
    (tip,) = [c for c in d.curves if c.role is Role.TIP_PATH]
    T = scene.robot.tip_transform(path)
    np.testing.assert_allclose(tip.points, T[:, :3, 3], atol=1e-12)
    frames = frame_drawings(scene, path, status="solved")
    assert len(frames) == 9
    assert all(np.array_equal(f.bounds, d.bounds) for f in frames)
    # the travelled tip path grows by one waypoint per frame
    assert [len(f.curves[0].points) for f in frames] == list(range(1, 10))
    assert view_bounds(scene, np.zeros((1, 3))).shape == (2, 3)
