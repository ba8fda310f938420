"""End to end: a mesh obstacle is planned around through its convex pieces, and the path
is judged against the mesh itself."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
import yaml

from kinematics import Robot
from planner.guesses.straight import straight_line
from planner.nlp import PlannerWorkspace, SolverOptions
from planner.pipeline import plan
from planner.scene.model import load_scene, scene_from_dict
from planner.verification import verify

SCENES = Path(__file__).resolve().parents[2] / "scenes"

SECTION = {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.03,
           "actuation": {"kind": "cables", "count": 3, "offset": 0.01,
                         "tension": {"min": 0, "max": 50}},
           "stiffness": {"bending": 0.05, "axial": 3000.0, "rest_length": 0.2}}


def test_a_mesh_on_the_straight_line_is_planned_around(tmp_path, monkeypatch) -> None:
    """Two cable sections; a lumpy mesh ball sits where the tip's straight sweep from the
    straight start to a goal bent toward +x passes halfway. The straight line collides
    with the mesh; the plan goes round it, without building a mesh field, and verify
    (FCL against the mesh's triangles) accepts the path."""
    monkeypatch.setenv("TENTACLE_CACHE", str(tmp_path))
    robot = Robot.from_dict({"sections": [SECTION, SECTION]})
    q0 = np.array([[0.195, 0.0, 0.0], [0.195, 0.0, 0.0]])
    qg = np.array([[0.18, 4.0, 0.0], [0.18, 4.0, 0.0]])
    centre = robot.tip_transform(0.5 * (q0 + qg))[:3, 3]
    goal = robot.tip_transform(qg)[:3, 3]
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.022)
    lumps = 1.0 + 0.15 * np.random.default_rng(2).uniform(-1.0, 1.0, len(sphere.vertices))
    trimesh.Trimesh(sphere.vertices * lumps[:, None], sphere.faces).export(tmp_path / "ball.stl")
    scene = scene_from_dict({
        "version": 1, "name": "mesh-detour", "robot": {"sections": [SECTION, SECTION]},
        "start": [{"length": 0.195}, {"length": 0.195}],
        "obstacles": [{"name": "ball", "kind": "mesh", "file": "ball.stl",
                       "position": centre.tolist()}],
        "goal": {"kind": "reach", "position": goal.tolist()},
        "planner": {"waypoints": 12}}, base_dir=tmp_path)
    assert not verify(scene, straight_line(q0, qg, 12)).accepted
    workspace = PlannerWorkspace()
    result = plan(scene, workspace=workspace, use_ompl=False, use_pushed=False)
    assert result.success, result.message
    assert result.timings["trajectory_solves"] >= 1
    check = verify(scene, result.path)
    assert check.accepted and check.min_clearance >= 0.9 * scene.planner.clearance
    assert not workspace._fields  # the optimiser saw boxes, no distance field
    assert list((tmp_path / "convex").glob("*.json"))


def test_the_example_ring_is_threaded_with_eight_slots(tmp_path, monkeypatch) -> None:
    """scenes/mesh-obstacles.yaml planned as its header says, with 8 obstacle slots: verify
    accepts the path, and the tip (the benchmark checker's independent forward kinematics,
    configurations interpolated linearly between waypoints) crosses the ring's plane
    inside its hole, a distal section's radius clear of the rim (the torus of
    scenes/make_meshes.py: major radius 70 mm, tube 18 mm; the ring's pose read from the
    file by the checker's reader). The time limit is raised from the scene's 20 s: this
    checks the slots, not the speed."""
    from planner.bench.certified.indep_fk import tip_poses
    from planner.bench.certified.indep_scene import rotation_rpy

    monkeypatch.setenv("TENTACLE_CACHE", str(tmp_path))
    scene = load_scene(SCENES / "mesh-obstacles.yaml")
    workspace = PlannerWorkspace(SolverOptions(obstacle_slots=8))
    result = plan(scene, workspace=workspace, obstacle_slots=8, time_limit=60.0)
    assert result.success, result.message
    check = verify(scene, result.path)
    assert check.accepted, check.message
    t = np.linspace(0.0, 1.0, 41)[:-1, None, None]
    qs = np.concatenate([(1 - t) * a + t * b for a, b in zip(result.path[:-1],
                                                             result.path[1:], strict=True)]
                        + [result.path[-1:]])
    T = scene.robot.T_world_base
    _, tips = tip_poses(qs, T[:3, :3], T[:3, 3])
    doc = yaml.safe_load((SCENES / "mesh-obstacles.yaml").read_text())
    ring = next(o for o in doc["obstacles"] if o["name"] == "ring")
    axis = rotation_rpy(ring["rpy"])[:, 2]  # the ring's axis: its local z
    rel = tips - np.asarray(ring["position"], float)
    side = rel @ axis
    crossings = np.nonzero(np.sign(side[:-1]) != np.sign(side[1:]))[0]
    assert len(crossings) >= 1
    for i in crossings:
        w = side[i] / (side[i] - side[i + 1])
        p = (1 - w) * rel[i] + w * rel[i + 1]
        off_axis = np.linalg.norm(p - (p @ axis) * axis)
        assert off_axis <= (0.070 - 0.018) - scene.robot.sections[1].diameter / 2
