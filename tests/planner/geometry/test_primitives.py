"""Tests of :mod:`planner.geometry.primitives`: the point distances against each shape's
own signed distance (:func:`planner.geometry.sdf.signed_distance`), and the arrays'
columns against the shapes given."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.geometry.primitives import Primitives, point_distances
from planner.geometry.sdf import signed_distance
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Sphere, pose_tuple


def _pose(seed: int) -> tuple:
    """A random rigid pose (rotation and a shift within 0.3 m) as a flat 16-tuple."""
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = np.random.default_rng(seed).uniform(-0.3, 0.3, 3)
    return pose_tuple(T)


def test_point_distances_match_the_point_sdf() -> None:
    rng = np.random.default_rng(3)
    shapes = [Box("b", (0.1, 0.2, 0.3), _pose(1)), Sphere("s", 0.1, _pose(2)),
              Cylinder("c", 0.05, 0.2, _pose(3)), Capsule("k", 0.03, 0.1, _pose(4))]
    prims = Primitives.of(shapes)
    pts = rng.uniform(-0.4, 0.4, (500, 3))
    got = point_distances(prims, pts)
    for s in shapes:
        np.testing.assert_allclose(got[:, prims.names.index(s.name)], signed_distance(s, pts),
                                   atol=1e-14)


def test_meshes_are_not_primitives() -> None:
    mesh = Mesh.from_arrays("m", np.eye(3), np.array([[0, 1, 2]]))
    with pytest.raises(TypeError, match="not a primitive"):
        Primitives.of([mesh])


def test_primitives_say_where_each_column_came_from() -> None:
    """Grouped by kind, the columns keep the order within a kind, and ``source`` maps each
    column back to its shape's place in the order given."""
    shapes = [Sphere("s0", 0.1), Box("b0", (0.1, 0.1, 0.1)), Capsule("c0", 0.1, 0.2),
              Sphere("s1", 0.2), Box("b1", (0.2, 0.1, 0.1))]
    prims = Primitives.of(shapes)
    assert prims.names == ("b0", "b1", "s0", "s1", "c0")
    assert [shapes[j].name for j in prims.source] == list(prims.names)
