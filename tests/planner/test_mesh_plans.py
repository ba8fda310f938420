"""End to end: a mesh obstacle is planned around through its convex pieces, and the path
is judged against the mesh itself."""

from __future__ import annotations

import numpy as np
import trimesh

from kinematics import Robot
from planner.guesses.straight import straight_line
from planner.nlp import PlannerWorkspace
from planner.pipeline import plan
from planner.scene.model import scene_from_dict
from planner.verification import verify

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
