"""How the NLPs see a scene's obstacles (planner/nlp/keys.py): meshes as their convex
pieces, which go through the slots like any primitive and share the primitives' solvers;
a wrap goal's mesh object stays a mesh with rows of its own."""

from __future__ import annotations

import dataclasses
from collections import Counter

import numpy as np
import pytest
from plan_scenes import SCENES, one_section

from planner import scene_from_dict
from planner.geometry import convex
from planner.geometry.convex import PieceStore, convex_pieces
from planner.geometry.sdf import signed_distance
from planner.geometry.shapes import Box, Mesh
from planner.nlp import (
    PlannerWorkspace,
    SolverOptions,
    ordered_obstacles,
    problem_key,
    split_obstacles,
)
from planner.nlp.distance import N_SHAPE_PARAMS
from planner.nlp.keys import field_key, nlp_obstacles, piece_store, slot_count, slottable
from planner.nlp.params import dedicated_params, parameters, slots_at
from planner.nlp.slots import assign

MESHES = SCENES / "meshes"
RING = {"name": "ring", "kind": "mesh", "file": "ring.ply", "position": [0.15, 0.0, 0.2],
        "rpy": [0, 90, 0]}
ROCK = {"name": "rock", "kind": "mesh", "file": "rock.stl", "scale": 0.01,
        "position": [-0.15, 0.1, 0.05]}
BALL = {"name": "ball", "kind": "sphere", "radius": 0.02, "position": [0.0, 0.15, 0.2]}


@pytest.fixture(autouse=True, scope="module")
def cache(tmp_path_factory):
    """The pieces' cache (``$TENTACLE_CACHE/convex``) in a folder of this module's."""
    folder = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TENTACLE_CACHE", str(folder))
        yield folder


def _scene(obstacles: list[dict], goal: dict | None = None):
    doc = one_section([0.1, 0.0, 0.2], obstacles=obstacles)
    if goal is not None:
        doc["goal"] = goal
    return scene_from_dict(doc, base_dir=MESHES)


def _balls():
    """Five balls: more primitives than the IK's four slots and the trajectory's three."""
    return _scene([{**BALL, "name": f"ball{i}", "position": [0.05 * i, 0.2, 0.1]}
                   for i in range(5)])


def _mesh(scene, name: str) -> Mesh:
    mesh = scene.obstacle(name)
    assert isinstance(mesh, Mesh)
    return mesh


def test_the_nlps_see_each_mesh_as_its_pieces_in_its_place(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("TENTACLE_CACHE", str(tmp_path))
    scene = _scene([RING, BALL, ROCK])
    ring, ball, rock = scene.obstacles
    want = [*convex_pieces(ring), ball, *convex_pieces(rock)]
    assert nlp_obstacles(scene) == want
    assert len(want) > 4 and all(isinstance(o, Box) for o in want if o is not ball)
    # grouped by kind for the dedicated rows: the boxes (in order), then the sphere
    assert ordered_obstacles(scene) == [o for o in want if o is not ball] + [ball]
    assert slottable(scene) == want
    assert len(list((tmp_path / "convex").glob("*.json"))) == 2  # one entry per mesh


def _count_loads(monkeypatch) -> Counter:
    """Counts of the pieces' cache entries read and meshes decomposed, from now on."""
    loads: Counter = Counter()
    read, decompose = convex._read, convex.decompose

    def counted_read(path, key):
        loads["read"] += 1
        return read(path, key)

    def counted_decompose(mesh):
        loads["decompose"] += 1
        return decompose(mesh)

    monkeypatch.setattr(convex, "_read", counted_read)
    monkeypatch.setattr(convex, "decompose", counted_decompose)
    return loads


def test_a_workspace_takes_each_meshs_pieces_once_from_its_cache_dir(tmp_path,
                                                                      monkeypatch) -> None:
    """A workspace's pieces live in ``<SolverOptions.cache_dir>/convex``, not the default
    cache. However often its keys, its IK's context and the parameters ask for a plan's
    obstacles, each mesh is decomposed once; another workspace reads each entry once. The
    obstacles are those of a fresh store: the same, in the same order, with the same
    names."""
    default, mine = tmp_path / "default", tmp_path / "mine"
    monkeypatch.setenv("TENTACLE_CACHE", str(default))
    scene = _scene([RING, BALL, ROCK])
    loads = _count_loads(monkeypatch)
    ws = PlannerWorkspace(SolverOptions(cache_dir=str(mine)))
    built = ws.ik(scene)
    assert built.context.pieces is ws.pieces and built.key.slots
    for _ in range(3):
        assert ws.ik(scene) is built
        slots = slots_at(scene, built, scene.start[None])
        parameters(scene, built, slots)
        split_obstacles(scene, 3, ws.pieces)
    assert loads == {"decompose": 2}
    assert len(list((mine / "convex").glob("*.json"))) == 2
    assert not default.exists()

    loads.clear()
    again = PlannerWorkspace(SolverOptions(cache_dir=str(mine)))
    seen = nlp_obstacles(scene, again.pieces)
    for _ in range(3):
        assert again.trajectory(scene, 6).context.slotted(scene) == seen
        assert nlp_obstacles(scene, again.pieces) == seen
    assert loads == {"read": 2}
    fresh = nlp_obstacles(scene, PieceStore(mine / "convex"))
    assert seen == fresh and [o.name for o in seen] == [o.name for o in fresh]
    assert seen[0].name == "ring#0" and seen[-1].name.startswith("rock#")
    assert problem_key(scene, 6, 3, again.pieces) == problem_key(scene, 6, 3,
                                                                 piece_store(mine))
    assert not default.exists()


def test_a_mesh_scene_has_the_key_of_a_scene_of_primitives() -> None:
    """No mesh field in the key: with slots, the key of a scene of five balls; without,
    that of the scene with the pieces written out as boxes."""
    scene = _scene([RING, ROCK])
    balls = _balls()
    boxes = dataclasses.replace(scene, obstacles=tuple(nlp_obstacles(scene)))
    assert not any(isinstance(o, Mesh) for o in boxes.obstacles)
    for waypoints, slots in ((1, 4), (6, 3)):
        key = problem_key(scene, waypoints, slots)
        assert key.meshes == () and key.kinds == () and key.slots == slots
        assert key == problem_key(balls, waypoints, slots) == problem_key(boxes, waypoints,
                                                                          slots)
    key = problem_key(scene, 6, 0)
    assert key.slots == 0 and key.meshes == ()
    assert key.kinds == ("box",) * len(boxes.obstacles)
    assert key == problem_key(boxes, 6, 0)


def test_the_workspace_builds_no_mesh_field_and_shares_the_primitives_solver() -> None:
    scene = _scene([RING, ROCK])
    balls = _balls()
    ws = PlannerWorkspace()
    built = ws.ik(scene)
    assert not built.context.has_mesh and not built.context.mesh_fns
    assert ws.ik(balls) is built
    assert not ws._fields


def test_few_pieces_get_rows_of_their_own() -> None:
    """A scene of one mesh with no more pieces than slots: every piece is a dedicated box
    (no slots), with its shape parameters in the NLP's parameters."""
    scene = _scene([ROCK])
    pieces = convex_pieces(_mesh(scene, "rock"))
    slots = len(pieces) + 1
    assert slot_count(scene, slots) == 0
    dedicated, slotted = split_obstacles(scene, 0)
    assert dedicated == list(pieces) and slotted == []
    assert dedicated_params(scene, 0).size == N_SHAPE_PARAMS * len(pieces)


def test_the_slots_hold_the_pieces_nearest_each_point() -> None:
    """Points just off the ring's tube, on its far side from the ball: the nearest slotted
    obstacle is a piece of the ring, the one nearest by the boxes' exact distances."""
    scene = _scene([RING, BALL])
    _, slotted = split_obstacles(scene, 2)
    assert slotted == nlp_obstacles(scene)
    ring = _mesh(scene, "ring")
    T = np.array(ring.pose).reshape(4, 4)
    angles = np.linspace(0.0, 2.0 * np.pi, 7, endpoint=False)
    local = np.stack([0.07 * np.cos(angles), 0.07 * np.sin(angles),
                      np.full_like(angles, 0.018 + 0.01)], axis=1)
    pts = local @ T[:3, :3].T + T[:3, 3]
    got = assign(slotted, pts[None], 1)
    for j, p in enumerate(pts):
        d = [float(signed_distance(o, p[None])[0]) for o in slotted]
        assert got.index[0, j, 0] == int(np.argmin(d))
        assert slotted[got.index[0, j, 0]].name.startswith("ring#")


def test_a_wrap_goals_mesh_object_keeps_its_field_and_rows() -> None:
    """Wrapping the rock: it stays a mesh among the dedicated obstacles (its field in the
    key, its place in the goal's signature); the ring goes through the slots as pieces."""
    goal = {"kind": "wrap", "object": "rock", "sections": [1], "angle": 90,
            "axis": {"point": ROCK["position"], "direction": [0, 0, 1]}}
    scene = _scene([RING, ROCK], goal)
    rock = _mesh(scene, "rock")
    dedicated, slotted = split_obstacles(scene, 3)
    assert dedicated == [rock]
    assert slotted == list(convex_pieces(_mesh(scene, "ring")))
    key = problem_key(scene, 6, 3)
    assert key.meshes == (field_key(rock),) and key.kinds == ("mesh",)
    assert key.goal[:3] == ("wrap", (1,), 0)
    # without slots the ring's boxes come first, the wrapped mesh last
    dedicated, _ = split_obstacles(scene, 0)
    assert dedicated[-1] is rock and problem_key(scene, 6, 0).goal[2] == len(dedicated) - 1


def test_a_piece_named_like_the_wrapped_object_is_still_slotted() -> None:
    """A box named ``"ring#0"``, wrapped, and a mesh ``"ring"`` whose first piece is also
    called ``"ring#0"``: the wrapped object is the box itself, the piece stays slotted."""
    goal = {"kind": "wrap", "object": "ring#0", "sections": [1], "angle": 90,
            "axis": {"point": [0.1, 0.1, 0.1], "direction": [0, 0, 1]}}
    box = {"name": "ring#0", "kind": "box", "size": [0.02, 0.02, 0.2],
           "position": [0.1, 0.1, 0.1]}
    scene = _scene([RING, box], goal)
    dedicated, slotted = split_obstacles(scene, 2)
    assert dedicated == [scene.obstacle("ring#0")]
    assert slotted == list(convex_pieces(_mesh(scene, "ring")))
    assert slotted[0].name == "ring#0"
