"""Smooth mesh distance fields against the exact signed distance of ``planner.geometry.sdf``.

The example meshes are loaded as the scene loads them (scaled, posed); each field is built
once per module with the defaults. Points near the surface are made by offsetting random
surface points along the face normal, then kept by their exact distance.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from plan_scenes import SCENES
from scipy.spatial.transform import Rotation

from planner.geometry.sdf import closest_points_on_triangles, signed_distance
from planner.geometry.shapes import Mesh, pose_matrix, pose_tuple
from planner.nlp.mesh_field import MeshField, _Triangles, _unsigned_distance, build_mesh_field
from planner.scene.model import load_scene

SCENE = SCENES / "mesh-obstacles.yaml"
BAND = 0.03  # [m] test band around the surface
REL_BOUND = 0.4  # documented error bound in the band, in grid spacings (measured 0.35)
REL_BOUND_OUT = 0.25  # the same outside the mesh (measured 0.18)


@pytest.fixture(scope="module")
def meshes() -> dict[str, Mesh]:
    scene = load_scene(SCENE)
    return {name: scene.obstacle(name) for name in ("rock", "ring")}  # type: ignore[misc]


@pytest.fixture(scope="module")
def fields(meshes: dict[str, Mesh]) -> dict[str, MeshField]:
    # The ring at the default spacing (4.4 mm); the rock (default 2.5 mm) at 4 mm to keep
    # the module fast: the bounds are relative to the spacing.
    return {"ring": build_mesh_field(meshes["ring"]),
            "rock": build_mesh_field(meshes["rock"], spacing=0.004)}


def world(mesh: Mesh, local: np.ndarray) -> np.ndarray:
    T = pose_matrix(mesh.pose)
    return local @ T[:3, :3].T + T[:3, 3]


def near_surface(mesh: Mesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, 3)`` world points offset from random surface points by ``U(-BAND, BAND)``
    along the face normal (kept if the exact ``|d| < BAND``)."""
    tri = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    f = rng.choice(len(tri), size=n, p=area / area.sum())
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[f]
    p = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    nrm = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return world(mesh, p + rng.uniform(-BAND, BAND, (n, 1)) * nrm)


def evaluate(fn: ca.Function, pts: np.ndarray) -> np.ndarray:
    return np.asarray(fn.map(len(pts))(pts.T)).ravel()


def gradients(fn: ca.Function, pts: np.ndarray) -> np.ndarray:
    x = ca.MX.sym("x", 3)
    g = ca.Function("g", [x], [ca.gradient(fn(x), x)]).map(len(pts))
    return np.asarray(g(pts.T)).T


@pytest.mark.parametrize("name", ["rock", "ring"])
def test_band_error_and_sign(name: str, meshes: dict[str, Mesh],
                             fields: dict[str, MeshField]) -> None:
    mesh, fld = meshes[name], fields[name]
    pts = near_surface(mesh, 1500, np.random.default_rng(1))
    exact = signed_distance(mesh, pts)
    keep = np.abs(exact) < BAND
    got = evaluate(fld.function(), pts[keep])
    assert keep.sum() > 1000
    err = np.abs(got - exact[keep])
    assert np.max(err) < REL_BOUND * fld.spacing
    assert np.max(err[exact[keep] > 0]) < REL_BOUND_OUT * fld.spacing
    deep = np.abs(exact[keep]) > REL_BOUND * fld.spacing
    assert np.all(np.sign(got[deep]) == np.sign(exact[keep][deep]))
    assert (exact[keep][deep] < 0).sum() > 100  # both sides were tested
    assert fld.error_estimate < 2e-3
    assert fld.function().name() == f"sdf_{name}"


@pytest.mark.parametrize("name", ["rock", "ring"])
def test_gradient(name: str, meshes: dict[str, Mesh], fields: dict[str, MeshField]) -> None:
    mesh, fn = meshes[name], fields[name].function()
    rng = np.random.default_rng(2)
    pts = near_surface(mesh, 500, rng)
    exact = signed_distance(mesh, pts)
    # Outside and close to the surface: away from the medial axis, the SDF is smooth.
    pts = pts[(exact > 0.006) & (exact < 0.025)]
    grad = gradients(fn, pts)
    eps = 1e-4
    fd_exact = np.stack([(signed_distance(mesh, pts + eps * e)
                          - signed_distance(mesh, pts - eps * e)) / (2 * eps)
                         for e in np.eye(3)], axis=1)
    regular = np.abs(np.linalg.norm(fd_exact, axis=1) - 1.0) < 1e-3  # off the medial axis
    err = np.linalg.norm(grad - fd_exact, axis=1)[regular]  # both near unit length
    assert regular.sum() > 50
    assert np.median(err) < 0.08
    assert np.quantile(err, 0.9) < 0.3
    eps = 1e-6
    fd_fn = np.stack([(evaluate(fn, pts + eps * e) - evaluate(fn, pts - eps * e)) / (2 * eps)
                      for e in np.eye(3)], axis=1)
    assert np.max(np.abs(grad - fd_fn)) < 1e-6


def test_pose_is_applied(meshes: dict[str, Mesh]) -> None:
    base = meshes["rock"]
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [30, -50, 110], degrees=True).as_matrix()
    T[:3, 3] = [0.4, -0.2, 0.7]
    posed = Mesh.from_arrays("rock_posed", base.vertices, base.faces, pose_tuple(T))
    fld = build_mesh_field(posed, spacing=0.006)
    fn = fld.function()
    pts = near_surface(posed, 600, np.random.default_rng(3))
    exact = signed_distance(posed, pts)
    keep = np.abs(exact) < BAND
    assert np.max(np.abs(evaluate(fn, pts[keep]) - exact[keep])) < REL_BOUND * fld.spacing


@pytest.mark.parametrize("name", ["rock", "ring"])
def test_outside_grid_is_finite_lower_bound(name: str, meshes: dict[str, Mesh],
                                            fields: dict[str, MeshField]) -> None:
    mesh, fld = meshes[name], fields[name]
    fn = fld.function()
    rng = np.random.default_rng(4)
    centre = 0.5 * (fld.origin + fld.upper)
    dirs = rng.normal(size=(300, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    radii = rng.uniform(0.5, 1.0, (300, 1)) * np.linalg.norm(fld.upper - fld.origin)
    local = np.vstack([centre + dirs * radii, centre + dirs * 1e3,
                       fld.upper + np.array([1e-9, 0, 0]), fld.origin - np.array([0, 0, 1e-9])])
    pts = world(mesh, local)
    got = evaluate(fn, pts)
    exact = signed_distance(mesh, pts)
    assert np.all(np.isfinite(got))
    assert np.all(got <= exact + REL_BOUND_OUT * fld.spacing)
    assert np.all(got > 0.0)
    grad = gradients(fn, pts)
    assert np.all(np.isfinite(grad))


def test_symbolic_sx(fields: dict[str, MeshField], meshes: dict[str, Mesh]) -> None:
    fn = fields["ring"].function()
    x = ca.SX.sym("x", 3)
    d = fn(x)
    J, H = ca.jacobian(d, x), ca.hessian(d, x)[0]
    f = ca.Function("f", [x], [d, J, H])
    for p in (np.array([0.2, 0.0, 0.27]), np.array([0.25, 0.05, 0.3]), np.array([5.0, 5, 5])):
        val, jac, hes = (np.asarray(v) for v in f(p))
        assert np.all(np.isfinite(val)) and np.all(np.isfinite(jac)) and np.all(np.isfinite(hes))
        assert np.allclose(hes, hes.T, atol=1e-9)
    p = np.array([0.25, 0.05, 0.3])
    exact = float(signed_distance(meshes["ring"], p[None])[0])
    assert float(f(p)[0]) == pytest.approx(exact, abs=REL_BOUND * fields["ring"].spacing)


def test_invalid_arguments(meshes: dict[str, Mesh]) -> None:
    with pytest.raises(ValueError, match="spacing"):
        build_mesh_field(meshes["rock"], spacing=0.0)
    with pytest.raises(ValueError, match="grid nodes"):
        build_mesh_field(meshes["rock"], spacing=1e-4)


@pytest.mark.parametrize("name", ["rock", "ring", "pipe"])
def test_node_values_are_exact(name: str, meshes: dict[str, Mesh],
                               fields: dict[str, MeshField]) -> None:
    # The pruned, vectorised sampling gives the exact signed distance at the nodes: random
    # nodes of the whole grid and random nodes near the surface (where pruning matters).
    if name == "pipe":
        mesh = load_scene(SCENE).obstacle("pipe")
        fld = build_mesh_field(mesh)  # type: ignore[arg-type]
    else:
        mesh, fld = meshes[name], fields[name]
    rng = np.random.default_rng(5)
    shape = np.asarray(fld.shape)
    near = np.argwhere(np.abs(fld.values) < 2 * fld.spacing)
    idx = np.vstack([rng.integers(0, shape, size=(400, 3)),
                     near[rng.integers(0, len(near), size=400)]])
    local = fld.origin + fld.spacing * idx
    exact = signed_distance(mesh, world(mesh, local))  # type: ignore[arg-type]
    got = fld.values[idx[:, 0], idx[:, 1], idx[:, 2]]
    assert np.max(np.abs(got - exact)) < 1e-12
    assert (exact < 0).sum() > 50 and (exact > 0).sum() > 50


def test_pair_distance_kernel_against_reference() -> None:
    # Random and degenerate triangles (repeated vertex, collinear, a point, a sliver).
    rng = np.random.default_rng(6)
    tri = rng.normal(size=(60, 3, 3))
    tri[0, 1] = tri[0, 0]
    tri[1, 2] = 0.3 * tri[1, 0] + 0.7 * tri[1, 1]
    tri[2, :] = tri[2, 0]
    tri[3, 2] = 0.5 * (tri[3, 0] + tri[3, 1]) + 1e-6 * rng.normal(size=3)
    pts = 2.0 * rng.normal(size=(4000, 3))
    pts[:500] = tri[rng.integers(0, 60, 500), rng.integers(0, 3, 500)]  # on vertices
    faces = rng.integers(0, 60, size=4000)
    faces[:60] = np.arange(60)
    got = _Triangles(tri).distance(pts, np.arange(4000), faces)
    ref = np.array([closest_points_on_triangles(tri[f][None], p[None])[0][0]
                    for f, p in zip(faces, pts, strict=True)])
    assert np.max(np.abs(got - ref)) < 1e-12
    # The pruned minimum over all faces, for scattered points binned into cells.
    h = 0.1
    cells = np.floor((pts - pts.min(axis=0)) / h).astype(int)
    got = _unsigned_distance(tri, pts, cells)
    assert np.max(np.abs(got - closest_points_on_triangles(tri, pts)[0])) < 1e-12


@pytest.mark.parametrize("name", ["rock", "ring"])
def test_numpy_derivatives_equal_casadis_inside_and_outside_the_grid(
        name: str, fields: dict[str, MeshField]) -> None:
    """FieldDerivatives (and its Callback) against CasADi's own derivatives of the field's
    Function, at points inside the grid box and beyond it (the outer formula)."""
    from planner.nlp.field_derivatives import FieldDerivatives, FieldDerivativesCallback

    fld = fields[name]
    x = ca.MX.sym("x", 3)
    H, g = ca.hessian(fld.function()(x), x)
    rng = np.random.default_rng(4)
    lo, hi = fld.origin - 0.05, fld.upper + 0.05
    local = lo + rng.uniform(0.0, 1.0, (400, 3)) * (hi - lo)
    outside = np.any((local < fld.origin) | (local > fld.upper), axis=1)
    assert 50 < outside.sum() < 350
    T = pose_matrix(fld.pose)
    pts = local @ T[:3, :3].T + T[:3, 3]
    ref = ca.Function("ref", [x], [g, ca.vec(H)]).map(400)(pts.T)
    g_ref, h_ref = np.array(ref[0]).T, np.array(ref[1]).T.reshape(-1, 3, 3)
    grad, hess = FieldDerivatives(fld)(pts)
    np.testing.assert_allclose(grad, g_ref, atol=1e-12)
    np.testing.assert_allclose(hess, h_ref, atol=1e-9 * np.abs(h_ref).max())
    cb = FieldDerivativesCallback("d", FieldDerivatives(fld), 400)
    g_cb, h_cb = (np.array(a) for a in cb(pts.T))
    np.testing.assert_array_equal(g_cb, grad.T)
    np.testing.assert_array_equal(h_cb.T.reshape(-1, 3, 3), hess)
