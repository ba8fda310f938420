"""Mesh obstacles in the certified families: the independent check's mesh distances
(``planner.bench.certified.indep_mesh``) against analytic ones and the planner's, its
inside test, and the ``mesh-clutter`` family (certified problems, files beside the scene,
byte-identical for the same seed, the report's re-check)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml

import planner
from planner.bench.certified import report
from planner.bench.certified.check import certify_blocked, certify_path
from planner.bench.certified.families import FAMILIES, generate_family
from planner.bench.certified.gen_robots import ROBOT
from planner.bench.certified.indep_distance import chain_signed_distance, signed_distance
from planner.bench.certified.indep_mesh import load_mesh, mesh_distance
from planner.bench.certified.indep_scene import read_scene
from planner.geometry import sdf
from planner.verification import VerifyOptions, ViolationKind

SCENES = Path(__file__).resolve().parents[3] / "scenes"
SEED = 11
COUNT = 2


def _write(tmp: Path, mesh: trimesh.Trimesh, name: str) -> Path:
    path = tmp / name
    data = mesh.export(file_type=path.suffix[1:])
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def _box_sdf(x: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(x) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


# ---- distances ----
def test_box_mesh_distance_is_the_analytic_box_distance(tmp_path: Path) -> None:
    """A box mesh written in centimetres (OBJ, read with scale 0.01): FCL's distance with
    the winding number's sign is the box's signed distance, inside and out, and 0 on it."""
    half = np.array([0.03, 0.05, 0.08])
    file = _write(tmp_path, trimesh.creation.box(extents=200 * half), "box.obj")
    mesh = load_mesh(file, 0.01)
    x = np.random.default_rng(0).uniform(-0.15, 0.15, (3000, 3))
    d = mesh_distance(mesh, x)
    np.testing.assert_allclose(d, _box_sdf(x, half), rtol=0.0, atol=1e-9)
    assert (d < 0).sum() > 50 and (d > 0).sum() > 1000
    on = mesh.triangles.mean(axis=1)  # face centroids
    np.testing.assert_allclose(mesh_distance(mesh, on), 0.0, atol=1e-12)


def test_icosphere_distance_within_its_faceting(tmp_path: Path) -> None:
    """A fine icosphere (5120 faces, STL): its signed distance lies between those of the
    balls it holds and is held by, ``rho - R <= d <= rho - r_in``, less than 0.1 mm
    apart."""
    file = _write(tmp_path, trimesh.creation.icosphere(subdivisions=4, radius=0.05), "s.stl")
    mesh = load_mesh(file)
    R = np.linalg.norm(mesh.vertices, axis=1).max()
    normals = np.cross(mesh.triangles[:, 1] - mesh.triangles[:, 0],
                       mesh.triangles[:, 2] - mesh.triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    r_in = np.abs(np.einsum("fi,fi->f", normals, mesh.triangles[:, 0])).min()
    assert 0.05 - 1e-6 < R and R - r_in < 1e-4
    rng = np.random.default_rng(1)
    u = rng.normal(size=(2000, 3))
    rho = rng.uniform(0.0, 0.12, 2000)
    d = mesh_distance(mesh, u / np.linalg.norm(u, axis=1)[:, None] * rho[:, None])
    assert np.all(d >= rho - R - 1e-12) and np.all(d <= rho - r_in + 1e-12)


def test_shipped_mesh_scene_matches_the_planner() -> None:
    """The meshes of scenes/mesh-obstacles.yaml (PLY ring, STL rock in cm, OBJ pipe), posed:
    the check's signed distances equal the planner's (exact distance, winding sign)."""
    doc = yaml.safe_load((SCENES / "mesh-obstacles.yaml").read_text())
    mine = read_scene(doc, SCENES)
    theirs = planner.load_scene(SCENES / "mesh-obstacles.yaml")
    rng = np.random.default_rng(2)
    for o in mine.obstacles:
        pts = o.p + rng.normal(scale=0.06, size=(400, 3))
        d = signed_distance(o, pts)
        np.testing.assert_allclose(d, sdf.signed_distance(theirs.obstacle(o.name), pts),
                                   atol=1e-9)
        assert (d < 0).any() and (d > 0).any()


def test_chains_carry_the_side_exactly(tmp_path: Path) -> None:
    """Random walks (2 mm steps) through a torus and its hole: the side carried along the
    chain gives the same signed distances as the winding number at every point."""
    _write(tmp_path, trimesh.creation.torus(0.05, 0.015), "ring.ply")
    doc = _scene_doc([{"name": "ring", "kind": "mesh", "file": "ring.ply",
                       "position": [0.01, 0.0, 0.3], "rpy": [30, 0, 0]}])
    ring = read_scene(doc, tmp_path).obstacles[0]
    rng = np.random.default_rng(3)
    steps = rng.normal(size=(60, 150, 3))
    steps *= 0.002 / np.linalg.norm(steps, axis=-1, keepdims=True)
    chains = ring.p + np.cumsum(steps, axis=1) + rng.uniform(-0.06, 0.06, (60, 1, 3))
    chains[:, 0] = ring.p + np.array([0.2, 0.0, 0.0])  # start outside the ball
    reach = np.full(chains.shape[1], 10.0)
    reach[0] = 0.1  # the first point (0.135 m from the ball) is left out
    d = chain_signed_distance(ring, chains, reach)
    assert np.all(d[:, 0] > 0.1)
    direct = signed_distance(ring, chains)
    np.testing.assert_allclose(d[:, 1:], direct[:, 1:], atol=1e-15)
    assert (direct < 0).sum() > 100 and (direct > 0).sum() > 100


def _scene_doc(obstacles: list[dict]) -> dict:
    """The certified families' three-section arm, straight up, among ``obstacles``."""
    return {"version": 1, "robot": copy.deepcopy(ROBOT),
            "start": [{"length": 0.2}, {"length": 0.2}, {"length": 0.2}],
            "obstacles": obstacles, "goal": {"kind": "reach", "position": [0, 0, 0.6]},
            "planner": {"clearance": 0.005}}


def test_arm_inside_a_closed_mesh_collides(tmp_path: Path) -> None:
    """The whole arm inside a closed box mesh 2 m wide, 30 cm or more from its surface: the
    distance FCL sees is positive, the check counts it as a collision all the same; the
    same arm beside the box is clear."""
    _write(tmp_path, trimesh.creation.box(extents=[2.0, 2.0, 2.0]), "room.stl")
    entry = {"name": "room", "kind": "mesh", "file": "room.stl", "position": [0, 0, 0.3]}
    doc = _scene_doc([entry])
    path = np.array([[[0.2, 0.0, 0.0]] * 3])
    cert = certify_path(doc, path, margin=2e-3, base_dir=tmp_path)
    assert not cert.ok and cert.min_distance < -0.3
    assert any("from mesh 'room'" in r for r in cert.reasons)
    blocked, where = certify_blocked(doc, np.concatenate([path, path]), tmp_path)
    assert blocked and "room" in where
    beside = _scene_doc([{**entry, "position": [1.2, 0.0, 0.3]}])
    cert = certify_path(beside, path, margin=2e-3, base_dir=tmp_path)
    assert cert.reasons == ("final waypoint: tip 0 mm from the goal, tolerance 5 mm",) or \
        cert.ok
    assert cert.min_distance > 0.15


# ---- the mesh-clutter family ----
@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("mesh-clutter")
    return out, generate_family("mesh-clutter", COUNT, SEED, out)


def _meshes(doc: dict) -> list[dict]:
    return [o for o in doc["obstacles"] if o["kind"] == "mesh"]


def test_mesh_clutter_files(generated: tuple[Path, list[dict]]) -> None:
    """Every mesh file is written beside its scene under the problem's id and referenced
    by that bare name; nothing else is written; meshes are about half the obstacles, the
    first blocker among them, each closed with 128-672 faces."""
    out, rows = generated
    assert FAMILIES["mesh-clutter"].feasible
    folder = out / "mesh-clutter"
    referenced = set()
    for row in rows:
        doc = yaml.safe_load(Path(row["file"]).read_text(encoding="utf-8"))
        meshes = _meshes(doc)
        assert 10 <= len(doc["obstacles"]) <= 20
        assert len(meshes) >= len(doc["obstacles"]) // 2
        assert next(o for o in doc["obstacles"] if o["name"] == "block0")["kind"] == "mesh"
        for o in meshes:
            assert o["file"] == f"{row['id']}.{o['name']}.{o['file'].rsplit('.', 1)[1]}"
            mesh = trimesh.load(folder / o["file"], force="mesh")
            assert mesh.is_watertight and 128 <= len(mesh.faces) <= 672
            assert np.linalg.norm(mesh.vertices, axis=1).max() <= 1.0
            referenced.add(o["file"])
    written = {p.name for p in folder.iterdir() if not p.name.endswith((".yaml", ".json"))}
    assert written == referenced
    assert {name.rsplit(".", 1)[1] for name in written} >= {"stl", "obj"}


def test_mesh_clutter_certified(generated: tuple[Path, list[dict]]) -> None:
    """The judge and the independent check accept the witness; both find the straight line
    in collision, and the first blocker (a mesh) alone blocks it."""
    for row in generated[1]:
        doc = yaml.safe_load(Path(row["file"]).read_text(encoding="utf-8"))
        witness = json.loads(Path(row["witness"]).read_text(encoding="utf-8"))
        folder = Path(row["file"]).parent
        scene = planner.load_scene(row["file"])
        path = np.asarray(witness["path"], float)
        assert planner.verify(scene, path).accepted
        cert = certify_path(doc, path, margin=witness["margin"], base_dir=folder)
        assert cert.ok, cert.reasons
        straight = np.stack([scene.start, path[-1]])
        quick = VerifyOptions(clearance_slack=1.0, first_violation=True)
        assert any(v.kind is ViolationKind.COLLISION
                   for v in planner.verify(scene, straight, quick).violations)
        assert certify_blocked(doc, straight, folder)[0]
        alone = {**doc, "obstacles": [o for o in doc["obstacles"] if o["name"] == "block0"]}
        blocked, where = certify_blocked(alone, straight, folder)
        assert blocked and "block0" in where
        assert not certify_blocked(alone, path, folder)[0]


def test_mesh_clutter_same_seed_same_bytes(generated: tuple[Path, list[dict]],
                                           tmp_path: Path) -> None:
    out, rows = generated
    again = generate_family("mesh-clutter", COUNT, SEED, tmp_path)
    a, b = out / "mesh-clutter", tmp_path / "mesh-clutter"
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir()) and len(names) > 4 * COUNT
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert [r["seed"] for r in rows] == [r["seed"] for r in again]


def test_report_rechecks_mesh_scenes(generated: tuple[Path, list[dict]]) -> None:
    """The report's independent re-check reads a mesh scene's files beside it (from any
    working directory): the witness passes, its first segment (short of the goal) fails."""
    row = generated[1][0]
    witness = json.loads(Path(row["witness"]).read_text(encoding="utf-8"))
    item = (row["file"], row["id"], "witness", witness["path"])
    assert report._certify_one(item)[1] is True
    first = witness["path"][:2]
    _, ok, reasons = report._certify_one((row["file"], row["id"], "first", first))
    assert ok is False and all(r.startswith("final waypoint") for r in reasons)
