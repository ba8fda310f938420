"""Tests of :mod:`planner.geometry.penetration`'s mesh depth: the inside test along a line
against one winding number per point, and the polished depth against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from planner.geometry import penetration
from planner.geometry.capsules import ArmCapsules
from planner.geometry.penetration import inside_along
from planner.geometry.penetration import penetration as pair_penetration
from planner.geometry.sdf import closest_points_on_triangles, inside_mesh
from planner.geometry.shapes import Mesh


def _torus() -> np.ndarray:
    m = trimesh.creation.torus(major_radius=0.1, minor_radius=0.03)
    return m.vertices[m.faces]


def _fine_box(half: float) -> trimesh.Trimesh:
    m = trimesh.creation.box((2 * half, 2 * half, 2 * half))
    for _ in range(3):
        m = m.subdivide()
    return m


@pytest.mark.parametrize("seed", range(4))
def test_inside_along_a_line_is_the_winding_number_of_every_point(seed) -> None:
    """Random lines through a torus (in and out of its tube and its hole, some grazing),
    sampled at random densities: the same inside/outside as a winding number per point."""
    tri = _torus()
    rng = np.random.default_rng(seed)
    for _ in range(40):
        a, b = rng.uniform(-0.15, 0.15, (2, 3))
        p = a + np.linspace(0.0, 1.0, int(rng.integers(2, 120)))[:, None] * (b - a)
        dist, _ = closest_points_on_triangles(tri, p)
        np.testing.assert_array_equal(inside_along(tri, p, dist), inside_mesh(tri, p))


def test_inside_along_one_winding_number_for_a_line_deep_inside(monkeypatch) -> None:
    """A line along the middle of the torus's tube (every point 3 cm from the surface,
    sampled every ~0.5 mm) is one run: one winding number, and inside."""
    tri = _torus()
    theta = np.linspace(0.0, 0.5, 60)
    p = 0.1 * np.stack([np.cos(theta), np.sin(theta), 0 * theta], axis=1)
    dist, _ = closest_points_on_triangles(tri, p)
    asked = []
    real = penetration.inside_mesh
    monkeypatch.setattr(penetration, "inside_mesh",
                        lambda t, q: asked.append(len(q)) or real(t, q))
    assert inside_along(tri, p, dist).all()
    assert asked == [1]


def test_inside_along_takes_no_points() -> None:
    assert inside_along(_torus(), np.zeros((0, 3)), np.zeros(0)).shape == (0,)


@pytest.mark.parametrize("offset", [0.0, 0.004, 0.011])
def test_mesh_depth_of_a_capsule_through_a_cube_is_the_closed_form(offset) -> None:
    """A capsule of radius r whose axis crosses a cube of half side h (a mesh of 768
    triangles) along x, ``offset`` off its centre in y: its deepest axis point is the
    cube's middle plane x = 0, ``h - offset`` inside, so the pair's signed distance is
    ``-(h - offset + r)``, with the witness on the face y = h."""
    h, r = 0.02, 0.003
    box = _fine_box(h)
    shape = Mesh.from_arrays("cube", box.vertices, box.faces)
    caps = ArmCapsules.from_segments([[-0.05, offset, 0.0]], [[0.06, offset, 0.0]], r)
    meshes = {0: (box.vertices[box.faces], box.bounds[0], box.bounds[1])}
    d, i, j, p_arm, p_obs = pair_penetration([shape], meshes, caps, 0, 0, 1e-3)
    assert (i, j) == (0, 0)
    assert d == pytest.approx(-(h - offset + r), abs=1e-9)
    # off centre, the deepest axis points are the plateau |x| <= offset, nearest the face
    # y = +h (at the centre all six faces are equally near)
    if offset > 0.0:
        assert abs(p_obs[0]) <= offset + 1e-9 and p_obs[1] == pytest.approx(h, abs=1e-12)
    assert np.linalg.norm(p_obs - p_arm) == pytest.approx(h - offset + r, abs=1e-9)
