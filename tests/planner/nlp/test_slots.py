"""Obstacle slots: the nearest primitives per sample, checked with sphere geometry by hand,
and their wiring into the trajectory NLP's rows."""

from __future__ import annotations

import numpy as np
import pytest
from plan_scenes import one_section

from planner import scene_from_dict
from planner.geometry.shapes import Sphere, pose_tuple
from planner.nlp import (
    PlannerWorkspace,
    SolverOptions,
    parameters,
    problem_key,
    slot_configs,
)
from planner.nlp.distance import GENERIC_EPS, GENERIC_SPREAD, generic_params
from planner.nlp.slots import assign, uncovered

CENTRES = np.array([[0.1, 0.0, 0.2], [-0.1, 0.05, 0.25], [0.0, 0.12, 0.1], [0.0, -0.1, 0.3]])
RADII = np.array([0.03, 0.02, 0.04, 0.025])


def _spheres() -> list[Sphere]:
    out = []
    for i, (c, r) in enumerate(zip(CENTRES, RADII, strict=True)):
        T = np.eye(4)
        T[:3, 3] = c
        out.append(Sphere(f"s{i}", float(r), pose_tuple(T)))
    return out


def _by_hand(points: np.ndarray) -> np.ndarray:
    """``(4, ...)``: |p - c| - r for every sphere."""
    return np.linalg.norm(points[None] - CENTRES[:, None, None], axis=-1) - RADII[:, None, None]


def test_assign_takes_the_nearest_in_order() -> None:
    rng = np.random.default_rng(2)
    pts = rng.uniform(-0.2, 0.4, (3, 7, 3))
    slots = assign(_spheres(), pts, 2)
    D = _by_hand(pts)
    want = np.argsort(D, axis=0)[:2].transpose(1, 2, 0)
    np.testing.assert_array_equal(slots.index, want)
    table = np.stack([generic_params(s) for s in _spheres()])
    np.testing.assert_array_equal(slots.params.reshape(3, 7, 2, -1), table[want])
    with pytest.raises(ValueError, match="5 slots for 4 obstacles"):
        assign(_spheres(), pts, 5)


def test_uncovered_sees_only_obstacles_outside_the_slots() -> None:
    shapes = _spheres()
    p = CENTRES[0] + [RADII[0] + 0.01, 0.0, 0.0]  # 10 mm off sphere 0
    pts = p[None, None]
    need = np.array([0.02])
    nearest = assign(shapes, pts, 1)
    assert nearest.index[0, 0, 0] == 0
    assert not uncovered(shapes, pts, nearest, need)  # sphere 0 is in the slot
    elsewhere = assign(shapes, CENTRES[3][None, None], 1)  # the slot holds sphere 3
    assert uncovered(shapes, pts, elsewhere, need)
    assert not uncovered(shapes, pts, elsewhere, np.array([0.005]))  # far enough
    assert not uncovered(shapes, pts, assign(shapes, pts, 4), need)  # every obstacle slotted


def _scene(n_spheres: int, waypoints: int = 4, shift: float = 0.0):
    doc = one_section([0.12, 0.0, 0.3], obstacles=[
        {"name": f"s{i}", "kind": "sphere", "radius": float(RADII[i]),
         "position": (CENTRES[i] + shift).tolist()} for i in range(n_spheres)])
    doc["planner"] = {"waypoints": waypoints}
    return scene_from_dict(doc)


def test_slots_only_where_they_cut_rows() -> None:
    assert problem_key(_scene(4), 4, 3).slots == 3
    assert problem_key(_scene(3), 4, 3).slots == 0  # as many obstacles as slots
    assert problem_key(_scene(4), 4, 0).slots == 0
    assert problem_key(_scene(4), 1, 0).kinds == ("sphere",) * 4
    assert problem_key(_scene(4), 4, 2).kinds == ()  # every sphere slotted


def test_slot_rows_are_distances_to_the_assigned_obstacles() -> None:
    """The clearance rows of every inner configuration of the trajectory NLP, slot by slot,
    against the sphere each sample's slot holds (assigned on another path than the one
    evaluated): ``|p - c| - r - need``, within the generic form's spread below. The solver
    was built for another scene (the same structure, its spheres elsewhere): the slots are
    the evaluated scene's."""
    scene = _scene(4)
    K = scene.planner.waypoints
    ws = PlannerWorkspace(SolverOptions(obstacle_slots=2))
    built = ws.trajectory(_scene(4, shift=0.05), K)
    assert ws.trajectory(scene, K) is built
    ctx = built.context
    assert ctx.slots == 2
    start = np.array(scene.start, float)
    bend = np.linspace(0, 1, K)[:, None, None]
    guess = start[None] + bend * [0.05, 6.0, 2.0]
    here = start[None] + bend * [0.08, -4.0, 5.0]
    slots = ctx.assign_slots(scene, slot_configs(guess))
    p = parameters(scene, built, slots, margin_scale=0.5)
    Z = built.scaling.to_z(here[1:])
    x = np.concatenate([Z.ravel(), np.full(2 * (K - 1) * ctx.nx, 0.5)])
    g = np.asarray(built.solver.get_function("nlp_g")(x, p)).ravel()
    configs = slot_configs(here)
    pts = ctx.points(configs)
    M = pts.shape[1]
    need = ctx.slot_need(0.0, 0.5)
    D = _by_hand(pts)
    block, count = built.inner_rows, 2 * K - 3
    assert block >= 2 * M
    # the final configuration's rows are an inner one's followed by the goal's
    for c in range(count + 1):
        mine = g[c * block + block - 2 * M:(c + 1) * block].reshape(2, M)
        for k in range(2):
            want = D[slots.index[c, :, k], c, np.arange(M)] - need
            gap = want - mine[k]
            assert gap.min() >= -1e-12
            assert gap.max() <= GENERIC_SPREAD * GENERIC_EPS


def test_parameters_refuse_slots_of_another_size() -> None:
    """A trajectory with slots needs the slots of its 2K - 2 configurations: none, or
    those of another waypoint count, would shift every later parameter."""
    scene = _scene(4)
    K = scene.planner.waypoints
    built = PlannerWorkspace(SolverOptions(obstacle_slots=2)).trajectory(scene, K)
    ctx = built.context
    path = np.repeat(np.array(scene.start, float)[None], K + 1, axis=0)
    with pytest.raises(ValueError, match="slot parameters"):
        parameters(scene, built, None)
    with pytest.raises(ValueError, match="slot parameters"):
        parameters(scene, built, ctx.assign_slots(scene, slot_configs(path)))
    good = parameters(scene, built, ctx.assign_slots(scene, slot_configs(path[:K])))
    assert good.size == built.solver.size1_in(built.solver.index_in("p"))


def test_one_ik_serves_every_scene_of_a_robot_with_more_primitives_than_slots() -> None:
    """The IK of scenes of the same robot whose obstacles differ in number, place and kind
    is one built solver (no build per scene) once they have more primitives than the IK's
    slots; with no more than that, every obstacle keeps rows of its own."""
    ws = PlannerWorkspace(SolverOptions(ik_slots=2))
    built = ws.ik(_scene(3))
    assert built.key.slots == 2 and built.key.kinds == ()
    assert ws.ik(_scene(4, shift=0.05)) is built
    doc = one_section([0.12, 0.0, 0.3], obstacles=[
        {"name": "b", "kind": "box", "size": [0.02, 0.02, 0.02], "position": [0.3, 0, 0.1]},
        {"name": "c", "kind": "capsule", "radius": 0.01, "length": 0.05,
         "position": [-0.3, 0, 0.1]},
        {"name": "s", "kind": "sphere", "radius": 0.01, "position": [0, 0.3, 0.1]}])
    assert ws.ik(scene_from_dict(doc)) is built
    assert len(ws) == 1
    assert ws.ik(_scene(2)).key.kinds == ("sphere", "sphere")


def test_the_ik_with_one_slot_keeps_clear_of_every_obstacle() -> None:
    """With one slot per sample, the IK's goal in ``scenes/cluttered-reach.yaml`` is still
    clear of every obstacle: verify accepts it, and every backbone sample (33 per section)
    keeps its section's radius plus the clearance from every obstacle, by the benchmark's
    independent kinematics and distances (``planner.bench.certified.indep_*``, written
    without the planner's code)."""
    from pathlib import Path

    import yaml

    from planner import load_scene
    from planner.bench.certified.indep_distance import signed_distance as indep_distance
    from planner.bench.certified.indep_fk import backbone_points
    from planner.bench.certified.indep_scene import read_scene
    from planner.nlp.ik import solve_ik
    from planner.verification import verify

    file = Path(__file__).resolve().parents[3] / "scenes" / "cluttered-reach.yaml"
    scene = load_scene(file)
    ws = PlannerWorkspace(SolverOptions(ik_slots=1))
    ik = solve_ik(scene, ws, np.random.default_rng(3))
    assert ws.ik(scene).key.slots == 1 and len(scene.obstacles) > 1
    assert ik.found
    q = ik.solutions[0]
    assert {v.kind.name for v in verify(scene, q[None]).violations} <= {"START"}
    data = read_scene(yaml.safe_load(file.read_text()), file.parent)
    fractions = [np.linspace(0.0, 1.0, 33)] * data.n
    points = backbone_points(q[None], data.base_R, data.base_p, fractions)
    for sec, pts in zip(scene.robot.sections, points, strict=True):
        for o in data.obstacles:
            d = indep_distance(o, pts.reshape(-1, 3))
            assert d.min() >= sec.diameter / 2 + scene.planner.clearance - 1e-6, o.name


def test_distances_of_mixed_kinds_keep_the_order_given() -> None:
    """Boxes, spheres, cylinders and capsules interleaved, posed at random: each row is its
    own shape's signed distance (:func:`planner.geometry.sdf.signed_distance`, per shape),
    whatever order the kinds come in, and ``assign`` indexes the shapes as given."""
    from scipy.spatial.transform import Rotation

    from planner.geometry.sdf import signed_distance
    from planner.geometry.shapes import Box, Capsule, Cylinder
    from planner.nlp.slots import distances

    rng = np.random.default_rng(3)

    def pose() -> tuple:
        T = np.eye(4)
        T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        T[:3, 3] = rng.uniform(-0.2, 0.2, 3)
        return pose_tuple(T)

    makers = [lambda k: Capsule(f"c{k}", 0.02, 0.1, pose()),
              lambda k: Box(f"b{k}", (0.05, 0.08, 0.03), pose()),
              lambda k: Sphere(f"s{k}", 0.04, pose()),
              lambda k: Cylinder(f"y{k}", 0.03, 0.12, pose())]
    shapes = [makers[int(rng.integers(4))](k) for k in range(12)]
    pts = rng.uniform(-0.3, 0.3, (2, 7, 3))
    want = np.stack([signed_distance(s, pts.reshape(-1, 3)).reshape(2, 7) for s in shapes])
    np.testing.assert_allclose(distances(shapes, pts), want, rtol=0, atol=1e-12)
    slots = assign(shapes, pts, 3)
    nearest = np.argsort(want, axis=0, kind="stable")[:3].transpose(1, 2, 0)
    np.testing.assert_array_equal(slots.index, nearest)
    np.testing.assert_array_equal(
        slots.params.reshape(2, 7, 3, -1)[0, 0, 0], generic_params(shapes[nearest[0, 0, 0]]))
