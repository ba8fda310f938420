"""Mesh obstacles as conservative boxes (planner/geometry/convex.py), judged against the
exact mesh distances of planner.geometry.sdf and trimesh's own surface samples."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
import trimesh
from plan_scenes import SCENES

from planner.geometry import convex
from planner.geometry.convex import PieceStore, convex_pieces, decompose
from planner.geometry.sdf import signed_distance
from planner.geometry.shapes import Box, Mesh, pose_matrix, pose_tuple
from planner.scene.mesh import load_mesh

#: Major and tube radius [m] of the test ring (the hole's radius is their difference).
RING_R, RING_r = 0.07, 0.018


def _pose(rpy_deg: tuple[float, float, float], position: tuple[float, float, float]) -> tuple:
    T = np.eye(4)
    T[:3, :3] = trimesh.transformations.euler_matrix(*np.radians(rpy_deg))[:3, :3]
    T[:3, 3] = position
    return pose_tuple(T)


def _mesh(name: str, tm: trimesh.Trimesh, pose: tuple | None = None) -> Mesh:
    return Mesh.from_arrays(name, tm.vertices, tm.faces,
                            pose if pose is not None else _pose((0, 0, 0), (0, 0, 0)))


def ring(pose: tuple | None = None) -> Mesh:
    return _mesh("ring", trimesh.creation.torus(major_radius=RING_R, minor_radius=RING_r,
                                                major_sections=32, minor_sections=12), pose)


def blob(pose: tuple | None = None) -> Mesh:
    """A lumpy closed rock: an icosphere with seeded radial noise (about 8 cm across, in
    eight pieces or so)."""
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=0.04)
    radii = 1.0 + 0.35 * np.random.default_rng(6).uniform(-1.0, 1.0, len(sphere.vertices))
    return _mesh("blob", trimesh.Trimesh(sphere.vertices * radii[:, None], sphere.faces), pose)


def cube(pose: tuple | None = None) -> Mesh:
    return _mesh("cube", trimesh.creation.box(extents=(0.05, 0.08, 0.03)), pose)


def world_points(mesh: Mesh, local: np.ndarray) -> np.ndarray:
    T = pose_matrix(mesh.pose)
    return local @ T[:3, :3].T + T[:3, 3]


def nearest_box(boxes: tuple[Box, ...], points: np.ndarray) -> np.ndarray:
    """``(n,)`` [m]: the signed distance of every point to the nearest box."""
    return np.min([signed_distance(b, points) for b in boxes], axis=0)


MESHES = {"ring": ring, "blob": blob, "cube": cube}
POSE = _pose((20.0, -35.0, 60.0), (0.3, -0.2, 0.15))


@pytest.fixture(scope="module")
def pieces() -> dict[str, tuple[Mesh, tuple[Box, ...]]]:
    out = {}
    for name, make in MESHES.items():
        mesh = make(POSE)
        out[name] = (mesh, convex_pieces(mesh))
    return out


@pytest.mark.parametrize("name", sorted(MESHES))
def test_the_boxes_contain_the_meshs_surface(name: str, pieces: dict) -> None:
    """Every vertex, and 4000 points trimesh samples on the faces, lie inside some box
    (the boxes' own signed distance, in the world pose of the mesh)."""
    mesh, boxes = pieces[name]
    assert boxes and all(isinstance(b, Box) for b in boxes)
    assert [b.name for b in boxes] == [f"{name}#{i}" for i in range(len(boxes))]
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces)
    surface, _ = trimesh.sample.sample_surface(tm, 4000, seed=3)
    extent = float(np.ptp(mesh.vertices, axis=0).max())
    assert nearest_box(boxes, world_points(mesh, mesh.vertices)).max() <= 1e-12
    assert nearest_box(boxes, world_points(mesh, surface)).max() <= 1e-6 * extent


@pytest.mark.parametrize("name", sorted(MESHES))
def test_the_boxes_are_never_farther_than_the_mesh(name: str, pieces: dict) -> None:
    """At random points around the mesh (up to 5 cm beyond its bounds) outside it, the
    distance to the nearest box is at most the exact distance to the mesh: clearance kept
    from the boxes is kept from the mesh."""
    mesh, boxes = pieces[name]
    rng = np.random.default_rng(11)
    lo, hi = mesh.vertices.min(axis=0) - 0.05, mesh.vertices.max(axis=0) + 0.05
    pts = world_points(mesh, rng.uniform(lo, hi, (3000, 3)))
    exact = signed_distance(mesh, pts)
    outside = exact > 0.0
    assert outside.sum() > 1000
    assert (nearest_box(boxes, pts[outside]) <= exact[outside] + 1e-12).all()


def test_the_ring_keeps_its_hole_open_where_one_box_would_fill_it(pieces: dict) -> None:
    """The ring's centre lies outside every piece, by at least half the hole's radius
    (the hole is ``R - r`` = 52 mm wide each way); the ring's own bounding box holds it."""
    mesh, boxes = pieces["ring"]
    centre = world_points(mesh, np.zeros((1, 3)))
    assert len(boxes) >= 4
    assert nearest_box(boxes, centre)[0] >= 0.5 * (RING_R - RING_r)
    to_origin, extents = trimesh.bounds.oriented_bounds(mesh.vertices)
    whole = Box("whole", tuple(extents), pose_tuple(pose_matrix(mesh.pose)
                                                     @ np.linalg.inv(to_origin)))
    assert signed_distance(whole, centre)[0] < 0.0


def test_the_pieces_follow_the_meshs_pose() -> None:
    """The same mesh data at two poses: the same pieces, each moved by the pose."""
    here, there = blob(), blob(POSE)
    a, b = convex_pieces(here), convex_pieces(there)
    assert len(a) == len(b)
    for p, q in zip(a, b, strict=True):
        assert p.size == q.size
        np.testing.assert_allclose(pose_matrix(q.pose),
                                   pose_matrix(POSE) @ pose_matrix(p.pose), atol=1e-12)


def test_a_file_decomposes_to_the_same_pieces_every_time(tmp_path) -> None:
    """The shipped ring, loaded twice and decomposed twice (another mesh in between): the
    same boxes, bit for bit; and the cached copy equals a fresh decomposition."""
    first = load_mesh("ring", "ring.ply", SCENES / "meshes")
    again = load_mesh("ring", "ring.ply", SCENES / "meshes")
    a = decompose(first)
    decompose(blob())
    b = decompose(again)
    assert len(a) > 1
    np.testing.assert_array_equal(a.half_extents, b.half_extents)
    np.testing.assert_array_equal(a.poses, b.poses)
    assert convex_pieces(first, tmp_path) == convex_pieces(first)
    assert convex_pieces(first, tmp_path) == convex_pieces(first)  # now from the cache


def _raise(*args, **kwargs):
    raise RuntimeError("CoACD must not run")


def test_a_second_call_reads_the_cache(tmp_path, monkeypatch, caplog) -> None:
    import coacd

    mesh = ring(POSE)
    fresh = convex_pieces(mesh, tmp_path)
    entries = list(tmp_path.glob("*.json"))
    assert len(entries) == 1
    monkeypatch.setattr(coacd, "run_coacd", _raise)
    with caplog.at_level(logging.WARNING):
        assert convex_pieces(mesh, tmp_path) == fresh
        # the same data elsewhere and under another name: the same entry
        moved = Mesh.from_arrays("other", mesh.vertices, mesh.faces,
                                 (*POSE[:3], 0.5, *POSE[4:]))
        assert len(convex_pieces(moved, tmp_path)) == len(fresh)
    assert not caplog.records
    assert list(tmp_path.glob("*.json")) == entries


def test_a_store_reads_each_entry_once(tmp_path, monkeypatch) -> None:
    """One store asked many times for a mesh and for the same data elsewhere under another
    name: the entry is read once and CoACD never runs; the boxes are those of a fresh
    store, in the same order and with the same names."""
    import coacd

    mesh = blob(POSE)
    moved = Mesh.from_arrays("other", mesh.vertices, mesh.faces, _pose((0, 0, 90), (1, 0, 0)))
    want, want_moved = convex_pieces(mesh, tmp_path), convex_pieces(moved, tmp_path)
    reads = []
    real = convex._read

    def read(path, key):
        reads.append(path)
        return real(path, key)

    monkeypatch.setattr(convex, "_read", read)
    monkeypatch.setattr(coacd, "run_coacd", _raise)
    store = PieceStore(tmp_path)
    for _ in range(5):
        assert store.boxes(mesh) == want
        assert store.boxes(moved) == want_moved
    assert len(reads) == 1
    assert [b.name for b in store.boxes(moved)] == [f"other#{i}" for i in range(len(want))]
    assert PieceStore(tmp_path).boxes(mesh) == want and len(reads) == 2  # a new store reads


def test_a_store_without_a_directory_decomposes_each_mesh_once(tmp_path, monkeypatch) -> None:
    """Without a directory nothing is written, and each mesh's data is decomposed once
    per store; the kept pieces are read-only (every call shares them)."""
    made = []
    real = convex.decompose

    def decompose_once(mesh):
        made.append(mesh.name)
        return real(mesh)

    monkeypatch.setattr(convex, "decompose", decompose_once)
    monkeypatch.chdir(tmp_path)
    store = PieceStore(None)
    a, b = cube(), cube(POSE)
    first = store.pieces(a)
    assert all(store.pieces(m) is first for m in (a, b, a))
    assert store.pieces(blob()) is not first
    assert made == ["cube", "blob"]
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError):
        first.half_extents[0, 0] = 1.0
    with pytest.raises(ValueError):
        first.poses[0, 0, 0] = 1.0


@pytest.mark.parametrize("damage", ["garbage", "truncated", "other key", "nan", "negative",
                                    "sheared"])
def test_a_damaged_cache_entry_is_rebuilt(tmp_path, caplog, damage: str) -> None:
    mesh = blob()
    fresh = convex_pieces(mesh, tmp_path)
    (entry,) = tmp_path.glob("*.json")
    text = entry.read_text()
    data = json.loads(text)
    if damage == "garbage":
        entry.write_bytes(b"\x00\xffnot json")
    elif damage == "truncated":
        entry.write_text(text[: len(text) // 2])
    else:
        if damage == "other key":
            data["key"]["digest"] = "0" * 40
        elif damage == "nan":
            data["half_extents"][0][1] = float("nan")
        elif damage == "negative":
            data["half_extents"][0][0] = -0.01
        else:
            data["poses"][0][0][1] += 0.3  # no longer a rotation
        entry.write_text(json.dumps(data))
    with caplog.at_level(logging.WARNING, logger="planner.geometry.convex"):
        assert convex_pieces(mesh, tmp_path) == fresh
    assert "decomposed again" in caplog.text
    assert json.loads(entry.read_text()) == json.loads(text)  # rewritten whole


def test_an_open_mesh_is_one_box_with_a_warning(caplog) -> None:
    """A cube with two faces missing is not closed: one box, the bounding box of its
    vertices, with a warning that names the mesh."""
    tm = trimesh.creation.box(extents=(0.05, 0.08, 0.03))
    mesh = Mesh.from_arrays("lid", tm.vertices, tm.faces[:-2], POSE)
    with caplog.at_level(logging.WARNING, logger="planner.geometry.convex"):
        pieces = decompose(mesh)
    assert pieces.fallback and len(pieces) == 1
    assert "'lid'" in caplog.text and "one bounding box" in caplog.text
    (box,) = pieces.boxes(mesh)
    assert sorted(box.size) == pytest.approx([0.03, 0.05, 0.08], abs=1e-9)
    assert nearest_box((box,), world_points(mesh, mesh.vertices)).max() <= 1e-12


def test_a_failing_coacd_gives_one_box_with_a_warning(monkeypatch, caplog) -> None:
    import coacd

    monkeypatch.setattr(coacd, "run_coacd", _raise)
    mesh = ring()
    with caplog.at_level(logging.WARNING, logger="planner.geometry.convex"):
        pieces = decompose(mesh)
    assert len(pieces) == 1 and "CoACD failed" in pieces.fallback
    assert "must not run" in caplog.text
    (box,) = pieces.boxes(mesh)
    assert signed_distance(box, world_points(mesh, np.zeros((1, 3))))[0] < 0.0  # hole filled
    assert nearest_box((box,), world_points(mesh, mesh.vertices)).max() <= 1e-12


def test_a_flat_mesh_is_one_solid_box(caplog) -> None:
    """A closed surface of two coincident triangles has no volume: one box, of positive
    thickness, holding its vertices."""
    v = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.1, 0.1, 0.0]])
    f = np.array([[0, 1, 2], [2, 1, 3], [0, 2, 1], [2, 3, 1]])
    with caplog.at_level(logging.WARNING, logger="planner.geometry.convex"):
        pieces = decompose(Mesh.from_arrays("sheet", v, f))
    assert len(pieces) == 1 and pieces.fallback
    assert (pieces.half_extents > 0.0).all()
    (box,) = pieces.boxes(Mesh.from_arrays("sheet", v, f))
    assert signed_distance(box, v).max() <= 1e-12


def test_an_unwritable_cache_still_gives_the_pieces(tmp_path, caplog) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    mesh = cube()
    with caplog.at_level(logging.WARNING, logger="planner.geometry.convex"):
        got = convex_pieces(mesh, blocker / "cache")
    assert got == convex_pieces(mesh)
    assert "not cached" in caplog.text


def test_the_cache_key_holds_what_the_pieces_depend_on(tmp_path, monkeypatch) -> None:
    """Another CoACD version or other parameters: another entry, not the old one."""
    mesh = cube()
    threshold = convex.COACD_PARAMETERS["threshold"]
    PieceStore(tmp_path, coacd="1.0.14").pieces(mesh)
    PieceStore(tmp_path, coacd="9.9.9").pieces(mesh)
    monkeypatch.setattr(convex, "COACD_PARAMETERS", {**convex.COACD_PARAMETERS,
                                                     "threshold": 2 * threshold})
    PieceStore(tmp_path, coacd="1.0.14").pieces(mesh)
    keys = [json.loads(p.read_text())["key"] for p in tmp_path.glob("*.json")]
    assert len(keys) == 3
    assert {k["coacd"] for k in keys} == {"1.0.14", "9.9.9"}
    assert {k["parameters"]["threshold"] for k in keys} == {threshold, 2 * threshold}


def test_pieces_that_miss_the_surface_are_inflated_to_cover_it(monkeypatch) -> None:
    """CoACD's pieces shrunk by a fifth about their centroids miss the surface: the boxes
    grow until every vertex and face centroid is inside, by no more than the shrink moved
    a piece's farthest vertex (a vertex ``v`` of piece ``i`` is then within ``0.2 |v -
    c_i|`` of the shrunk piece, inside its box)."""
    real = convex._coacd_parts
    moved = []

    def shrunk(vertices, faces):
        parts = real(vertices, faces)
        out = []
        for p in parts:
            c = p.mean(axis=0)
            out.append(c + 0.8 * (p - c))
            moved.append(0.2 * np.linalg.norm(p - c, axis=1).max())
        return out

    monkeypatch.setattr(convex, "_coacd_parts", shrunk)
    mesh = ring(POSE)
    pieces = decompose(mesh)
    assert not pieces.fallback and len(pieces) > 1
    assert 0.0 < pieces.inflation <= max(moved) * (1 + 1e-6)
    boxes = pieces.boxes(mesh)
    centres = mesh.vertices[mesh.faces].mean(axis=1)
    for local in (mesh.vertices, centres):
        assert nearest_box(boxes, world_points(mesh, local)).max() <= 1e-12


def test_a_remeshed_surface_is_covered(monkeypatch) -> None:
    """Above :data:`PREPROCESS_FACES` CoACD remeshes the surface first (here forced on a
    lumpy blob): the boxes still hold every vertex of the original."""
    monkeypatch.setattr(convex, "PREPROCESS_FACES", 10)
    mesh = blob(POSE)
    pieces = decompose(mesh)
    assert not pieces.fallback and len(pieces) > 1
    boxes = pieces.boxes(mesh)
    assert nearest_box(boxes, world_points(mesh, mesh.vertices)).max() <= 1e-12
