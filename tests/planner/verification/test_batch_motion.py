"""The batched motion proof against the FCL one, on adversarial paths with known answers.

Every path below is judged by both engines (``VerifyOptions(engine=...)``), and the verdict
is the one the geometry dictates: a path that grazes an obstacle farther than the required
clearance (plus the capsules' slack) is accepted, one that comes closer or touches is
rejected; a path whose waypoints are clear but which passes through an obstacle between two
of them is rejected there; a jump (one long segment) is judged by its whole sweep. The true
distances come from dense samples of the backbone (closed-form arcs), never from the code
under test.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from kinematics import arc_transform_xy
from planner import load_scene, scene_from_dict
from planner.guesses.straight import straight_line
from planner.verification import VerifyOptions, ViolationKind, verify
from planner.verification.result import ENGINES

SECTION = {"length": {"min": 0.05, "max": 0.35}, "diameter": 0.02,
           "actuation": {"kind": "cables", "count": 3, "offset": 0.008,
                         "tension": {"min": 0, "max": 40}}}
RADIUS = SECTION["diameter"] / 2
A = np.array([[0.2, 5.0, 0.0]])  # bends toward +x
B = np.array([[0.2, 0.0, 5.0]])  # bends toward +y
CLEARANCE = 0.002
REQUIRED = 0.9 * CLEARANCE  # VerifyOptions().required(CLEARANCE)
#: The capsules lie within twice their radius tolerance outside the body.
SLACK = 2 * VerifyOptions().capsule_tolerance


def tip(q: np.ndarray) -> np.ndarray:
    """Tip of one section from the base at the origin, by the arc's closed form."""
    s, kx, ky = q[0]
    kappa = math.hypot(kx, ky)
    r = (1 - math.cos(kappa * s)) / kappa
    return np.array([r * kx / kappa, r * ky / kappa, math.sin(kappa * s) / kappa])


def backbone_sweep(path: np.ndarray, steps: int = 801, points: int = 200) -> np.ndarray:
    """``(steps * segments, points, 3)`` backbone points along the straight motion."""
    out = []
    for qa, qb in itertools.pairwise(path):
        for t in np.linspace(0.0, 1.0, steps):
            s, kx, ky = (qa + t * (qb - qa))[0]
            out.append([arc_transform_xy(f * s, kx, ky)[:3, 3]
                        for f in np.linspace(0.0, 1.0, points)])
    return np.array(out)


def scene(obstacles: list[dict], path: np.ndarray, clearance: float = CLEARANCE):
    s, kx, ky = path[0, 0]
    return scene_from_dict({
        "version": 1,
        "robot": {"sections": [SECTION]},
        "start": [{"length": float(s), "curvature": float(math.hypot(kx, ky)),
                   "direction": float(math.degrees(math.atan2(ky, kx)))}],
        "obstacles": obstacles,
        "goal": {"kind": "reach", "position": tip(path[-1]).tolist(), "tolerance": 1e-3},
        "planner": {"clearance": clearance}})


def judged(sc, path: np.ndarray) -> dict[str, object]:
    return {e: verify(sc, path, VerifyOptions(engine=e)) for e in ENGINES}


# ---- grazing a sphere ----

_SWEEP = backbone_sweep(np.stack([A, B]))
_MID = tip(0.5 * (A + B))
_OUT = np.array([_MID[0], _MID[1], 0.0]) / np.hypot(_MID[0], _MID[1])  # outward, level


def _sphere_at_gap(gap: float, radius: float = 0.03) -> tuple[dict, float]:
    """A sphere beside the tip's sweep whose true gap to the body is ``gap`` [m] (placed
    by a few secant steps on the dense sweep): ``(obstacle, true gap)``."""
    def true_gap(offset: float) -> float:
        c = _MID + offset * _OUT
        return float(np.linalg.norm(_SWEEP - c, axis=-1).min()) - radius - RADIUS

    x, g = _offset_at_gap(true_gap, radius + RADIUS + gap, gap)
    c = _MID + x * _OUT
    return {"name": "ball", "kind": "sphere", "radius": radius, "position": c.tolist()}, g


def _offset_at_gap(true_gap, x0: float, gap: float) -> tuple[float, float]:
    """The offset along ``_OUT`` where ``true_gap(offset)`` is ``gap`` [m], by a few secant
    steps from ``x0``: ``(offset, true gap there)``."""
    x1 = x0 + 0.001
    g0, g1 = true_gap(x0), true_gap(x1)
    for _ in range(8):
        if g1 == g0:
            break
        x0, x1 = x1, x1 + (gap - g1) * (x1 - x0) / (g1 - g0)
        g0, g1 = g1, true_gap(x1)
    return x1, g1


@pytest.mark.parametrize("gap, accepted", [
    (0.02, True),                      # far
    (REQUIRED + SLACK + 3e-4, True),   # grazing, just outside what is required
    (REQUIRED - 3e-4, False),          # grazing, just inside the required clearance
    (1e-4, False),                     # all but touching
    (-2e-4, False),                    # a shallow overlap between the waypoints
])
def test_a_path_that_grazes_an_obstacle(gap: float, accepted: bool) -> None:
    obstacle, true = _sphere_at_gap(gap)
    assert true == pytest.approx(gap, abs=2e-6)
    path = np.stack([A, 0.5 * (A + B), B]) if gap > 0.01 else np.stack([A, B])
    sc = scene([obstacle], path)
    for engine, v in judged(sc, path).items():
        assert v.accepted is accepted, (engine, v.message)
        if accepted:
            assert v.proven_clearance <= true + 1e-9, engine  # sound
            assert v.proven_clearance >= REQUIRED, engine
        else:
            kinds = {x.kind for x in v.violations}
            assert kinds <= {ViolationKind.CLEARANCE, ViolationKind.COLLISION}, engine
            if gap < 0.0:
                assert ViolationKind.COLLISION in kinds, engine
            assert all(x.waypoint == 0 and 0.0 < x.t < 1.0 for x in v.violations
                       if x.kind is ViolationKind.COLLISION), engine


# ---- passing through an obstacle between two samples ----

@pytest.mark.parametrize("obstacle", [
    # a 2 mm plate across the tip's sweep at mid-motion, 5 cm square
    {"name": "plate", "kind": "box", "size": [0.002, 0.05, 0.05],
     "position": _MID.tolist(),
     "rpy": [0.0, 0.0, math.degrees(math.atan2(_MID[1], _MID[0])) + 45.0]},
    # a 3 mm ball on the tip's path
    {"name": "pebble", "kind": "sphere", "radius": 0.003, "position": _MID.tolist()},
    # a thin rod (cylinder) standing across it
    {"name": "rod", "kind": "cylinder", "radius": 0.002, "length": 0.05,
     "position": _MID.tolist()},
    # a thin capsule lying across it
    {"name": "pin", "kind": "capsule", "radius": 0.0015, "length": 0.04,
     "position": _MID.tolist(), "rpy": [90.0, 0.0, 0.0]},
])
def test_a_path_through_an_obstacle_between_clear_waypoints_is_rejected(obstacle) -> None:
    path = np.stack([A, B])
    sc = scene([obstacle], path)
    # both waypoints are clear by far more than the clearance: their bodies stay 6 cm
    # from the middle tip, no obstacle reaches 3 cm from it
    ends = backbone_sweep(np.stack([A, A]), steps=1)[0], backbone_sweep(np.stack([B, B]),
                                                                           steps=1)[0]
    for pts in ends:
        assert float(np.linalg.norm(pts - _MID, axis=-1).min()) - RADIUS > 0.05
    for engine, v in judged(sc, path).items():
        assert not v.accepted, engine
        hits = [x for x in v.violations if x.kind in (ViolationKind.COLLISION,
                                                      ViolationKind.CLEARANCE)]
        assert hits and all(x.waypoint == 0 and 0.0 < x.t < 1.0 for x in hits), engine
        assert any(x.kind is ViolationKind.COLLISION for x in hits), engine
        assert any(obstacle["name"] in x.detail for x in hits), engine
        assert v.min_clearance < 0.0, engine


# ---- jumps ----

FAR_BACK = np.array([[0.3, -12.0, 3.0]])


def test_a_jump_through_an_obstacle_is_rejected_and_one_in_free_space_is_accepted() -> None:
    """One long segment from A to a configuration bent the other way: its sweep passes
    over the top; a ball there is hit, a ball off to the side is not."""
    path = np.stack([A, FAR_BACK])
    sweep = backbone_sweep(path, steps=401, points=100)
    top = sweep[200, -1]  # the tip halfway
    hit = {"name": "ball", "kind": "sphere", "radius": 0.01, "position": top.tolist()}
    side = top + np.array([0.0, 0.3, 0.0])
    miss = {"name": "ball", "kind": "sphere", "radius": 0.01, "position": side.tolist()}
    true_miss = float(np.linalg.norm(sweep - side, axis=-1).min()) - 0.01 - RADIUS
    assert true_miss > 0.05
    for engine, v in judged(scene([hit], path), path).items():
        assert not v.accepted and v.min_clearance < 0.0, engine
        assert any(x.kind is ViolationKind.COLLISION and x.waypoint == 0 and 0 < x.t < 1
                   for x in v.violations), engine
    for engine, v in judged(scene([miss], path), path).items():
        goal_only = [x for x in v.violations if x.kind is not ViolationKind.GOAL]
        assert not goal_only, (engine, v.message)
        assert REQUIRED <= v.proven_clearance <= true_miss + 1e-9, engine


def test_repeated_waypoints_and_a_single_waypoint() -> None:
    far = {"name": "ball", "kind": "sphere", "radius": 0.01, "position": [0.5, 0.5, 0.5]}
    for path in (np.stack([A, A, B, B]), np.stack([B])):
        sc = scene([far], path)
        verdicts = judged(sc, path)
        assert verdicts["fcl"].accepted == verdicts["batch"].accepted
        assert verdicts["batch"].min_clearance == pytest.approx(
            verdicts["fcl"].min_clearance, abs=2e-3)


# ---- scenes: both engines, straight lines in configuration space ----

def _bent_goal(start: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    q = np.array(start, float)
    q[:, 1:] += rng.uniform(-5.0, 5.0, q[:, 1:].shape)
    return q


@pytest.mark.parametrize("name", ["cluttered-reach", "wrap-pole", "octarm"])
def test_the_engines_agree_on_straight_lines_through_a_scene(name: str) -> None:
    sc = load_scene(f"scenes/{name}.yaml")
    rng = np.random.default_rng(21)
    outcomes = set()
    for _ in range(4):
        path = straight_line(sc.start, _bent_goal(sc.start, rng), 8)
        old, new = (verify(sc, path, VerifyOptions(engine=e)) for e in ("fcl", "batch"))
        assert old.accepted == new.accepted, (old.message, new.message)
        motion = {ViolationKind.COLLISION, ViolationKind.CLEARANCE}
        collides = [{x.kind for x in v.violations} & motion for v in (old, new)]
        assert bool(collides[0]) == bool(collides[1]), (old.message, new.message)
        outcomes.add(bool(collides[0]))
        if new.accepted:  # what is proven between samples is at most what is measured
            assert REQUIRED <= new.proven_clearance <= new.min_clearance + 1e-12
    assert outcomes  # (both kinds met across the scenes)


def test_the_engines_agree_where_meshes_are_involved() -> None:
    sc = load_scene("scenes/mesh-obstacles.yaml")
    rng = np.random.default_rng(3)
    for _ in range(2):
        path = straight_line(sc.start, _bent_goal(sc.start, rng), 6)
        old, new = (verify(sc, path, VerifyOptions(engine=e)) for e in ("fcl", "batch"))
        assert old.accepted == new.accepted, (old.message, new.message)


def test_stopping_at_the_first_violation_keeps_the_verdict_of_the_batched_engine() -> None:
    pebble = {"name": "pebble", "kind": "sphere", "radius": 0.003, "position": _MID.tolist()}
    path = np.stack([A, B])
    sc = scene([pebble], path)
    full = verify(sc, path)
    quick = verify(sc, path, VerifyOptions(first_violation=True))
    assert not full.accepted and not quick.accepted
    assert len(quick.violations) == 1 and not quick.complete
    assert str(quick.violations[0]) in {str(v) for v in full.violations}
    assert quick.samples <= full.samples


def test_an_unknown_engine_is_refused() -> None:
    with pytest.raises(ValueError, match="engine"):
        VerifyOptions(engine="gjk")


def test_measuring_in_chunks_changes_nothing(monkeypatch) -> None:
    import planner.verification.batch_motion as bm

    sc = load_scene("scenes/wrap-pole.yaml")
    path = straight_line(sc.start, _bent_goal(sc.start, np.random.default_rng(8)), 6)
    whole = verify(sc, path)
    monkeypatch.setattr(bm, "CHUNK", 5)
    chunked = verify(sc, path)
    assert chunked == whole


def test_a_path_through_a_mesh_between_clear_waypoints_is_rejected_by_both() -> None:
    """The pass-through case with a closed mesh (a 6 mm cube of 12 triangles) beside a far
    primitive: the mesh goes to FCL, the primitive to NumPy, in the batched engine."""
    import dataclasses

    import trimesh

    from planner.geometry.shapes import IDENTITY, Mesh

    cube = trimesh.creation.box(extents=[0.006] * 3)
    pose = list(IDENTITY)
    pose[3], pose[7], pose[11] = (float(x) for x in _MID)
    mesh = Mesh.from_arrays("cube", cube.vertices, cube.faces, tuple(pose))
    far = {"name": "ball", "kind": "sphere", "radius": 0.01, "position": [0.5, 0.5, 0.5]}
    path = np.stack([A, B])
    base = scene([far], path)
    sc = dataclasses.replace(base, obstacles=(*base.obstacles, mesh))
    for engine, v in judged(sc, path).items():
        assert not v.accepted, engine
        hits = [x for x in v.violations if x.kind is ViolationKind.COLLISION]
        assert hits and all(x.waypoint == 0 and 0.0 < x.t < 1.0 for x in hits), engine
        assert any("cube" in x.detail for x in hits), engine
    moved = dataclasses.replace(base, obstacles=(*base.obstacles, dataclasses.replace(
        mesh, pose=(*pose[:3], pose[3] + 0.2, *pose[4:]))))
    for engine, v in judged(moved, path).items():
        assert v.accepted, (engine, v.message)


def test_stopping_at_the_first_violation_measures_no_mesh_sample_past_it(monkeypatch) -> None:
    """A 30 mm cube that many samples of the motion overlap: the quick check reports one of
    the full check's violations and measures the depth of at most that one overlap (each
    costs a search over the mesh), and its statistics cover no more than the full check's."""
    import dataclasses

    import trimesh

    import planner.geometry.world as world
    from planner.geometry.shapes import IDENTITY, Mesh

    cube = trimesh.creation.box(extents=[0.03] * 3)
    pose = list(IDENTITY)
    pose[3], pose[7], pose[11] = (float(x) for x in _MID)
    mesh = Mesh.from_arrays("cube", cube.vertices, cube.faces, tuple(pose))
    path = np.stack([A, B])
    base = scene([], path)
    sc = dataclasses.replace(base, obstacles=(*base.obstacles, mesh))
    depths: list[int] = []
    original = world.deepest

    def counting(*args, **kw):
        depths.append(1)
        return original(*args, **kw)

    monkeypatch.setattr(world, "deepest", counting)
    full = verify(sc, path)
    n_full = len(depths)
    depths.clear()
    quick = verify(sc, path, VerifyOptions(first_violation=True))
    assert not full.accepted and not quick.accepted
    assert len(quick.violations) == 1 and not quick.complete
    assert str(quick.violations[0]) in {str(v) for v in full.violations}
    assert n_full > 1 and len(depths) <= 1
    assert quick.min_clearance >= full.min_clearance


def test_a_mesh_that_never_holds_the_least_margin_is_not_measured(monkeypatch) -> None:
    """A path that grazes a sphere (the proof splits the intervals near it many times)
    and a 30 mm cube 4 cm above the body's sweep: the cube's bounding-box bound is never
    the smallest margin, so the batched engine decides every interval without asking FCL
    about the cube, and keeps the FCL engine's verdict on the graze and on an overlap."""
    import dataclasses

    import trimesh

    import planner.geometry.world as world
    from planner.geometry.shapes import IDENTITY, Mesh

    cube = trimesh.creation.box(extents=[0.03] * 3)
    pose = list(IDENTITY)
    pose[3], pose[7], pose[11] = (float(x) for x in _MID + np.array([0.0, 0.0, 0.08]))
    mesh = Mesh.from_arrays("cube", cube.vertices, cube.faces, tuple(pose))
    path = np.stack([A, B])
    queries: list[int] = []
    original = world.CollisionWorld.section_clearances

    def counting(self, *args, **kw):
        queries.append(1)
        return original(self, *args, **kw)

    monkeypatch.setattr(world.CollisionWorld, "section_clearances", counting)
    for gap, accepted in ((REQUIRED + SLACK + 3e-4, True), (-2e-4, False)):
        ball, _ = _sphere_at_gap(gap)
        base = scene([ball], path)
        sc = dataclasses.replace(base, obstacles=(*base.obstacles, mesh))
        queries.clear()
        batched = verify(sc, path, VerifyOptions(engine="batch"))
        assert batched.accepted is accepted, batched.message
        assert batched.samples > 2 * len(path)  # the graze was split, not decided at once
        assert not queries
        assert verify(sc, path, VerifyOptions(engine="fcl")).accepted is accepted


def _ball_mesh_at_gap(gap: float, radius: float = 0.03):
    """A convex polyhedral ball (icosphere mesh) beside the tip's sweep whose true gap to
    the body is ``gap`` [m]: the dense sweep's signed distance to the polyhedron, from
    trimesh's point-triangle distance outside it and the face planes inside it (it is
    convex). ``(Mesh obstacle, true gap)``."""
    import trimesh

    from planner.geometry.shapes import IDENTITY, Mesh

    ball = trimesh.creation.icosphere(subdivisions=1, radius=radius)
    tri = ball.vertices[ball.faces]
    normals, offsets = ball.face_normals, np.einsum("ij,ij->i", ball.face_normals, tri[:, 0])
    r_in = float(offsets.min())
    sweep = _SWEEP.reshape(-1, 3)

    def true_gap(offset: float) -> float:
        c = _MID + offset * _OUT
        rel = sweep - c
        dist = np.linalg.norm(rel, axis=1)
        p = rel[dist <= dist.min() + (radius - r_in) + 1e-3]  # where the nearest can be
        height = p @ normals.T - offsets  # (P, F): > 0 outside a face's plane
        inside = (height <= 0.0).all(axis=1)
        signed = np.where(inside, height.max(axis=1), np.inf)
        out = np.flatnonzero(~inside)
        if out.size:
            pts = np.repeat(p[out], len(tri), axis=0)
            near = trimesh.triangles.closest_point(np.tile(tri, (out.size, 1, 1)), pts)
            signed[out] = np.linalg.norm(near - pts, axis=1).reshape(out.size, -1).min(axis=1)
        return float(signed.min()) - RADIUS

    x, g = _offset_at_gap(true_gap, radius + RADIUS + gap, gap)
    pose = list(IDENTITY)
    pose[3], pose[7], pose[11] = (float(v) for v in _MID + x * _OUT)
    return Mesh.from_arrays("ball", ball.vertices, ball.faces, tuple(pose)), g


@pytest.mark.parametrize("gap, accepted", [
    (0.02, True),                      # far: FCL's bound settles it
    (REQUIRED + SLACK + 3e-4, True),   # grazing: within FCL's window, the exact value
    (REQUIRED - 3e-4, False),
    (-2e-4, False),                    # a shallow overlap between the waypoints
])
def test_a_path_that_grazes_a_mesh(gap: float, accepted: bool) -> None:
    import dataclasses

    mesh, true = _ball_mesh_at_gap(gap)
    assert true == pytest.approx(gap, abs=2e-6)
    path = np.stack([A, 0.5 * (A + B), B]) if gap > 0.01 else np.stack([A, B])
    base = scene([], path)
    sc = dataclasses.replace(base, obstacles=(*base.obstacles, mesh))
    for engine, v in judged(sc, path).items():
        assert v.accepted is accepted, (engine, v.message)
        if accepted:
            assert REQUIRED <= v.proven_clearance <= true + 1e-9, engine
        elif gap < 0.0:
            assert ViolationKind.COLLISION in {x.kind for x in v.violations}, engine


def _overlapping_ball():
    """``(scene, path, true gap)``: the one-waypoint path at the middle configuration, which
    overlaps the polyhedral ball by 2 mm (the dense sweep's value)."""
    import dataclasses

    mesh, true = _ball_mesh_at_gap(-2e-3)
    path = (0.5 * (A + B))[None]
    base = scene([], path)
    return dataclasses.replace(base, obstacles=(*base.obstacles, mesh)), path, true


@pytest.mark.parametrize("spacing", [None, 1e-3, 5e-3])
def test_an_overlap_with_a_mesh_reports_its_depth_at_any_search_spacing(spacing) -> None:
    """Both engines reject the overlapping path and report its depth, within the capsules'
    slack, whatever the axis spacing of the depth search: the signed distance along a
    capsule's axis to a convex mesh has one wide basin, which the search finds exactly."""
    sc, path, true = _overlapping_ball()
    for engine in ENGINES:
        v = verify(sc, path, VerifyOptions(engine=engine, mesh_depth_spacing=spacing))
        assert not v.accepted, engine
        assert {x.kind for x in v.violations} == {ViolationKind.COLLISION}, engine
        assert v.min_clearance == pytest.approx(true, abs=2 * SLACK), (engine, v.min_clearance)


def test_the_depth_search_gets_the_spacing_asked_for(monkeypatch) -> None:
    import planner.geometry.penetration as penetration

    asked: list[float] = []
    search = penetration._mesh_penetration

    def spy(shape, tri, caps, i, j, spacing):
        asked.append(spacing)
        return search(shape, tri, caps, i, j, spacing)

    monkeypatch.setattr(penetration, "_mesh_penetration", spy)
    sc, path, _ = _overlapping_ball()
    for engine in ENGINES:
        for spacing, expected in ((None, VerifyOptions().capsule_tolerance), (4e-3, 4e-3)):
            asked.clear()
            verify(sc, path, VerifyOptions(engine=engine, mesh_depth_spacing=spacing))
            assert asked and set(asked) == {expected}, (engine, spacing, asked)


@pytest.mark.parametrize("spacing", [0.0, -1e-3, math.nan])
def test_a_depth_spacing_that_is_not_positive_is_refused(spacing) -> None:
    with pytest.raises(ValueError, match="mesh_depth_spacing"):
        VerifyOptions(mesh_depth_spacing=spacing)
