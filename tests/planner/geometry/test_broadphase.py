"""The broad phase's bounds on capsule-mesh distances: below the exact distance, and close
to it near a rounded mesh (:mod:`planner.geometry.broadphase`)."""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from planner.geometry.broadphase import ObstacleBoxes, hull_planes
from planner.geometry.capsules import ArmCapsules
from planner.geometry.sdf import segment_distance
from planner.geometry.shapes import Mesh, pose_tuple

CENTRE = np.array([0.1, -0.05, 0.3])
RADIUS = 0.05


def _ball() -> Mesh:
    """A polyhedral ball of radius ``RADIUS`` about ``CENTRE``, turned (its local frame is
    not the world's)."""
    ico = trimesh.creation.icosphere(subdivisions=3, radius=RADIUS)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", (20.0, -35.0, 60.0), degrees=True).as_matrix()
    T[:3, 3] = CENTRE
    return Mesh.from_arrays("ball", ico.vertices, ico.faces, pose_tuple(T))


def _capsules_near(rng: np.random.Generator, count: int) -> ArmCapsules:
    """``count`` capsules 0-25 mm outside the ball's sphere (nearest point of the axis on
    the radial line through its middle), 5-40 mm long, at random directions."""
    radial = rng.normal(size=(count, 3))
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    along = rng.normal(size=(count, 3))
    along -= (along * radial).sum(axis=1, keepdims=True) * radial  # tangent to the sphere
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    radii = rng.uniform(0.005, 0.012, count)
    middle = CENTRE + radial * (RADIUS + radii + rng.uniform(0.0, 0.025, count))[:, None]
    half = 0.5 * rng.uniform(0.005, 0.04, count)[:, None]
    return ArmCapsules.from_segments(middle - half * along, middle + half * along, radii)


def test_the_hull_bound_is_below_the_exact_distance_and_near_it():
    """Against the exact capsule-mesh distance (NumPy segment-triangle distances, less the
    radius): never above it, and within 1 mm of it for nine in ten capsules (0.45 mm
    measured), where the posed box's bound alone is off by 15 mm at the median (a ball
    leaves its box's corners empty)."""
    mesh = _ball()
    caps = _capsules_near(np.random.default_rng(3), 400)
    exact = segment_distance(mesh, caps.starts, caps.ends)[0] - caps.radii
    boxes = ObstacleBoxes.of([mesh])
    with_hull = boxes.bounds(caps)[:, 0]
    box_only = ObstacleBoxes(boxes.rot, boxes.centre, boxes.half).bounds(caps)[:, 0]
    assert (with_hull <= exact + 1e-12).all()
    assert (box_only <= with_hull).all()
    gap = exact - with_hull
    assert np.quantile(gap, 0.9) < 1e-3
    assert np.quantile(exact - box_only, 0.5) > 1e-2


def test_hull_planes_hold_the_mesh_and_touch_it():
    """Every vertex is on the inner side of every plane, and every plane touches some
    vertex (a facet of the hull), with unit normals."""
    mesh = _ball()
    planes = hull_planes(mesh)
    assert planes is not None
    np.testing.assert_allclose(np.linalg.norm(planes[:, :3], axis=1), 1.0, rtol=1e-12)
    heights = mesh.vertices @ planes[:, :3].T + planes[:, 3]
    assert (heights <= 1e-12).all()
    np.testing.assert_allclose(heights.max(axis=0), 0.0, atol=1e-12)


def test_a_flat_mesh_has_no_hull_and_keeps_the_box_bound():
    """Coplanar vertices span no volume: no planes, and the bound is the box's."""
    flat = Mesh.from_arrays("sheet", [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]],
                            [[0, 1, 2]])
    assert hull_planes(flat) is None
    boxes = ObstacleBoxes.of([flat])
    assert boxes.hulls == ()
    caps = ArmCapsules.from_segments([[0.02, 0.02, 0.05]], [[0.03, 0.02, 0.05]], 0.01)
    exact = segment_distance(flat, caps.starts, caps.ends)[0] - caps.radii
    assert boxes.bounds(caps)[0, 0] <= exact[0] + 1e-12
