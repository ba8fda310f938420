"""Mesh distances of :mod:`planner.geometry.sdf` against brute force and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from planner.geometry.sdf import closest_points_on_triangles


@pytest.mark.parametrize("mesh", [
    trimesh.creation.icosphere(subdivisions=2, radius=0.03),
    trimesh.creation.torus(0.03, 0.01),
    trimesh.creation.box([0.05, 0.02, 0.03]),  # 12 large triangles
], ids=["ball", "torus", "box"])
def test_the_nearest_triangle_is_never_culled(mesh) -> None:
    """Only triangles whose bounding ball is nearer than the nearest vertex are measured:
    the distances and nearest points equal those over every point-triangle pair."""
    tri = mesh.vertices[mesh.faces]
    rng = np.random.default_rng(5)
    p = np.concatenate([rng.normal(size=(300, 3)) * 0.04,  # inside and out
                        mesh.vertices[:20] + 1e-9,  # at vertices
                        tri[:20].mean(axis=1)])  # on faces
    d, c = closest_points_on_triangles(tri, p)
    every = trimesh.triangles.closest_point(np.tile(tri, (len(p), 1, 1)),
                                            np.repeat(p, len(tri), axis=0))
    dist = np.linalg.norm(every - np.repeat(p, len(tri), axis=0), axis=1).reshape(len(p), -1)
    assert d == pytest.approx(dist.min(axis=1), abs=1e-15)
    assert np.linalg.norm(c - p, axis=1) == pytest.approx(d, abs=1e-15)


def test_a_point_beside_a_box_face_is_its_distance_from_the_plane() -> None:
    box = trimesh.creation.box([0.05, 0.02, 0.03])
    p = np.array([[0.0, 0.0, 0.015 + 0.007], [0.01, -0.005, -0.015 - 0.002]])
    d, c = closest_points_on_triangles(box.vertices[box.faces], p)
    assert d == pytest.approx([0.007, 0.002], abs=1e-15)
    assert c[:, 2] == pytest.approx([0.015, -0.015], abs=1e-15)
