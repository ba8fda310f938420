"""Scene loading (planner/scene/model.py, scene_yaml.py, scene_mesh.py, scene_schema.py)."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import io
import logging
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from cli_helpers import run_cli
from plan_scenes import EXAMPLES, SCENES

from planner.cli import main as cli
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Sphere, pose_matrix
from planner.scene import mesh as scene_mesh
from planner.scene.model import (
    PlannerOptions,
    ReachGoal,
    Scene,
    SceneError,
    WrapGoal,
    load_scene,
    scene_from_dict,
)
from planner.scene.reader import YamlError, parse_yaml
from planner.scene.schema import scene_schema

# The examples of shared/docs/scene-format.md, exactly as written there: the reach scene,
# and the wrap goal (put into a three-section scene below).
DATA = Path(__file__).resolve().parents[1] / "data"
CONTRACT_EXAMPLE = (DATA / "contract-reach.yaml").read_text()
CONTRACT_WRAP_GOAL = (DATA / "contract-wrap-goal.yaml").read_text()

# A small valid scene; the error cases below edit single lines, so line numbers hold.
BASE_LINES = [
    "version: 1",                                                                 # 1
    "name: reach",                                                                # 2
    "robot:",                                                                     # 3
    "  sections:",                                                                # 4
    "    - length: {min: 0.10, max: 0.30}",                                       # 5
    "      diameter: 0.04",                                                       # 6
    "      actuation: {kind: cables, count: 3, offset: 0.015, tension: {min: 0, max: 60}}",
    "    - length: {min: 0.10, max: 0.30}",                                       # 8
    "      diameter: 0.03",                                                       # 9
    "      actuation: {kind: cables, count: 3, offset: 0.011, angle: 60, "  # 10
    "tension: {min: 0, max: 40}}",
    "start:",                                                                     # 11
    "  - {length: 0.20, curvature: 0.0, direction: 0}",                           # 12
    "  - {length: 0.20, curvature: 0.0, direction: 0}",                           # 13
    "obstacles:",                                                                 # 14
    "  - {name: wall, kind: box, size: [0.05, 0.30, 0.60], position: [0.10, -0.20, 0.30]}",
    "  - {name: pole, kind: cylinder, radius: 0.02, length: 0.5, position: [0.3, 0.1, 0.2], "
    "rpy: [90, 0, 0]}",                                                           # 16
    "goal:",                                                                      # 17
    "  kind: reach",                                                              # 18
    "  position: [0.30, 0.0, 0.30]",                                              # 19
    "  tolerance: 0.005",                                                         # 20
]


def base_text(**edits: str) -> str:
    """BASE_LINES with line ``N`` (1-based) replaced by ``edits[f"l{N}"]``; ``l21`` appends."""
    lines = list(BASE_LINES)
    for key, text in sorted(edits.items(), key=lambda kv: int(kv[0][1:])):
        n = int(key[1:])
        if n <= len(lines):
            lines[n - 1] = text
        else:
            lines.append(text)
    return "\n".join(lines) + "\n"


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """Work in tmp_path, so that errors name files exactly as the contract does."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


# ---- the example scenes ----
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_scene_loads_with_a_valid_start(path):
    scene = load_scene(path)
    raw = yaml.safe_load(path.read_text())
    assert scene.name == raw["name"] == path.stem
    assert scene.start.shape == (scene.robot.n_sections, 3)
    assert not scene.start.flags.writeable
    assert scene.robot.limit_violations(scene.start) == []
    assert scene.goal.kind == raw["goal"]["kind"]
    assert len(scene.obstacles) == len(raw.get("obstacles", []))
    assert scene.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    # The start tip is where the arcs say: same as composing the robot's own transform.
    tip = scene.robot.tip_transform(scene.start)[:3, 3]
    assert np.all(np.isfinite(tip))
    if isinstance(scene.goal, ReachGoal):  # goal within the fully extended arm's reach
        reach = sum(sec.length[1] for sec in scene.robot.sections)
        base = scene.robot.T_world_base[:3, 3]
        assert np.linalg.norm(scene.goal.position - base) < reach


def test_example_scenes_cover_the_brief():
    names = {p.name for p in EXAMPLES}
    assert {"reach-through-gap.yaml", "cluttered-reach.yaml", "wrap-pole.yaml",
            "mesh-obstacles.yaml", "air-octor.yaml", "octarm.yaml"} <= names
    cluttered = load_scene(SCENES / "cluttered-reach.yaml")
    kinds = {type(o) for o in cluttered.obstacles}
    assert len(cluttered.obstacles) >= 10 and kinds == {Box, Sphere, Cylinder, Capsule}
    meshes = load_scene(SCENES / "mesh-obstacles.yaml").obstacles
    assert {Path(m.source).suffix for m in meshes} == {".stl", ".obj", ".ply"}
    assert all(isinstance(m, Mesh) for m in meshes)
    wrap = load_scene(SCENES / "wrap-pole.yaml").goal
    assert isinstance(wrap, WrapGoal) and wrap.sections == (2, 3)


def test_air_octor_scene_matches_the_seed_robot():
    scene = load_scene(SCENES / "air-octor.yaml")
    robot = scene.robot
    assert robot.n_sections == 2
    assert all(sec.actuation.count == 3 and sec.actuation.kind.value == "cables"
               for sec in robot.sections)
    angles = [sec.actuation.angle for sec in robot.sections]
    assert math.degrees(angles[1] - angles[0]) == pytest.approx(60.0)
    shortest = sum(sec.length[0] for sec in robot.sections)
    longest = sum(sec.length[1] for sec in robot.sections)
    assert shortest == pytest.approx(0.10) and longest == pytest.approx(0.50)  # 5:1, in metres


def test_octarm_scene_uses_chambers():
    robot = load_scene(SCENES / "octarm.yaml").robot
    assert robot.n_sections == 3
    assert all(sec.actuation.kind.value == "chambers" and sec.actuation.pressure is not None
               for sec in robot.sections)


def test_make_meshes_rebuilds_the_committed_meshes(tmp_path):
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_meshes", SCENES / "make_meshes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main([str(tmp_path)])
    for name in ("rock.stl", "ring.ply", "pipe.obj"):
        fresh = trimesh.load(tmp_path / name, force="mesh")
        committed = trimesh.load(SCENES / "meshes" / name, force="mesh")
        assert fresh.is_watertight and committed.is_watertight
        np.testing.assert_allclose(fresh.vertices, committed.vertices, atol=1e-6)


# ---- the contract's examples, as written ----
@pytest.fixture
def contract_dir(tmp_path):
    (tmp_path / "meshes").mkdir()
    shutil.copy(SCENES / "meshes" / "rock.stl", tmp_path / "meshes" / "rock.stl")
    write(tmp_path, "reach.yaml", CONTRACT_EXAMPLE)
    return tmp_path


def test_contract_example_values(contract_dir):
    scene = load_scene(contract_dir / "reach.yaml")
    robot = scene.robot
    assert [sec.length for sec in robot.sections] == [(0.10, 0.30), (0.10, 0.30)]
    first, second = robot.sections
    assert first.actuation.segments == 8  # 7 guides -> 8 straight segments
    assert first.actuation.length == (0.08, 0.34)
    assert first.chamber.pressure == (0, 150000) and first.mass == 0.12
    assert second.actuation.angle == pytest.approx(math.radians(60))
    np.testing.assert_array_equal(scene.start, [[0.2, 0, 0], [0.2, 0, 0]])
    np.testing.assert_array_equal(scene.gravity, [0, 0, -9.81])
    assert scene.payload_mass == 0.05
    wall, _, ball, pole, bar, rock = scene.obstacles
    assert wall == Box("wall-left", (0.05, 0.30, 0.60), wall.pose)
    np.testing.assert_allclose(pose_matrix(wall.pose)[:3, 3], [0.10, -0.20, 0.30])
    assert ball.radius == 0.04
    # rpy [90, 0, 0] is a roll about x: the cylinder's local z axis becomes world -y.
    np.testing.assert_allclose(pose_matrix(pole.pose)[:3, 2], [0, -1, 0], atol=1e-12)
    assert (pole.radius, pole.length) == (0.02, 0.5)
    assert isinstance(bar, Capsule) and (bar.radius, bar.length) == (0.015, 0.3)
    raw = trimesh.load(SCENES / "meshes" / "rock.stl", force="mesh")
    np.testing.assert_allclose(rock.vertices, raw.vertices * 0.01)
    assert not rock.vertices.flags.writeable
    np.testing.assert_allclose(pose_matrix(rock.pose)[:3, 3], [0.3, -0.1, 0.0])
    goal = scene.goal
    assert isinstance(goal, ReachGoal)
    np.testing.assert_array_equal(goal.position, [0.30, 0.0, 0.30])
    np.testing.assert_array_equal(goal.direction, [1, 0, 0])
    assert goal.tolerance == 0.005
    assert goal.direction_tolerance == pytest.approx(math.radians(10))
    assert scene.planner == PlannerOptions(clearance=0.005, waypoints=24, seed=0, time_limit=10)


def test_contract_wrap_goal(contract_dir):
    text = CONTRACT_EXAMPLE.split("goal:")[0].replace(
        "start:", "    - length: {min: 0.10, max: 0.30}\n      diameter: 0.03\n"
        "      actuation: {kind: cables, count: 3, offset: 0.011, tension: {min: 0, max: 40}}\n"
        "start:\n  - {length: 0.20}", 1)
    path = write(contract_dir, "wrap.yaml", text + CONTRACT_WRAP_GOAL)
    scene = load_scene(path)
    goal = scene.goal
    assert isinstance(goal, WrapGoal) and goal.kind == "wrap"
    assert (goal.object, goal.sections) == ("pole", (2, 3))
    assert goal.angle == pytest.approx(math.radians(300)) and goal.gap == 0.004
    np.testing.assert_allclose(goal.axis_point, [0.3, 0.1, 0.2])
    np.testing.assert_allclose(goal.axis_direction, [0, -1, 0], atol=1e-12)


def test_wrap_axis_for_an_object_without_one(in_tmp):
    text = base_text(l18="  kind: wrap", l19="  object: wall", l20="  sections: [2]",
                     l21="  angle: 200", l22="  axis: {point: [1, 2, 3], direction: [0, 0, 2]}")
    goal = load_scene(write(in_tmp, "reach.yaml", text)).goal
    np.testing.assert_array_equal(goal.axis_point, [1, 2, 3])
    np.testing.assert_array_equal(goal.axis_direction, [0, 0, 1])
    assert goal.gap == 0.005  # project default, metres


# ---- units ----
CM_SCENE = """\
version: 1
units: {length: cm}
robot:
  base: {position: [0, 0, 10]}
  sections:
    - length: {min: 10, max: 30}
      diameter: 4
      actuation: {kind: cables, count: 3, offset: 1.5, tension: {min: 0, max: 60},
                  length: {min: 8, max: 34}}
      stiffness: {bending: 0.08, axial: 400.0, rest_length: 20}
      pressure: {min: 0, max: 150000, area: 0.0006}
      mass: 0.12
start:
  - {length: 20, curvature: 0.05, direction: 90}
gravity: [0, 0, -9.81]
obstacles:
  - {name: box, kind: box, size: [5, 30, 60], position: [10, -20, 30]}
  - {name: ball, kind: sphere, radius: 4, position: [25, 0, 35]}
  - {name: bar, kind: capsule, radius: 1.5, length: 30, position: [0, 25, 40]}
  - {name: rock, kind: mesh, file: rock.stl, scale: 2}
goal: {kind: reach, position: [30, 0, 30], tolerance: 0.5}
planner: {clearance: 0.5, waypoints: 12, time_limit: 3}
"""


def test_units_cm_scale_lengths_and_curvature(tmp_path):
    shutil.copy(SCENES / "meshes" / "rock.stl", tmp_path / "rock.stl")
    scene = load_scene(write(tmp_path, "cm.yaml", CM_SCENE))
    sec = scene.robot.sections[0]
    assert sec.length == pytest.approx((0.10, 0.30))
    assert sec.diameter == pytest.approx(0.04)
    assert sec.actuation.offset == pytest.approx(0.015)
    assert sec.actuation.length == pytest.approx((0.08, 0.34))
    assert sec.stiffness.rest_length == pytest.approx(0.20)
    # Derived quantities stay SI.
    assert sec.actuation.tension == (0, 60)
    assert (sec.stiffness.bending, sec.stiffness.axial) == (0.08, 400.0)
    assert sec.chamber.pressure == (0, 150000) and sec.chamber.area == 0.0006
    assert sec.mass == 0.12
    np.testing.assert_array_equal(scene.gravity, [0, 0, -9.81])
    # 0.05 1/cm = 5 1/m, bending plane at 90 deg: (s, kx, ky) = (0.2, 0, 5).
    np.testing.assert_allclose(scene.start, [[0.20, 0.0, 5.0]], atol=1e-12)
    # By hand: an arc of s = 0.2 m, kappa = 5 1/m toward +y, on a base 0.1 m up, ends at
    # (0, (1 - cos 1) / 5, 0.1 + sin 1 / 5).
    tip = scene.robot.tip_transform(scene.start)[:3, 3]
    np.testing.assert_allclose(tip, [0.0, (1 - math.cos(1.0)) / 5, 0.1 + math.sin(1.0) / 5],
                               atol=1e-12)
    box, ball, bar, rock = scene.obstacles
    assert box.size == pytest.approx((0.05, 0.30, 0.60))
    np.testing.assert_allclose(pose_matrix(box.pose)[:3, 3], [0.10, -0.20, 0.30])
    assert ball.radius == pytest.approx(0.04)
    assert (bar.radius, bar.length) == pytest.approx((0.015, 0.30))
    raw = trimesh.load(SCENES / "meshes" / "rock.stl", force="mesh")
    np.testing.assert_allclose(rock.vertices, raw.vertices * 2 * 0.01)  # scale x cm
    np.testing.assert_allclose(scene.goal.position, [0.30, 0.0, 0.30])
    assert scene.goal.tolerance == pytest.approx(0.005)
    assert scene.planner.clearance == pytest.approx(0.005)
    assert (scene.planner.waypoints, scene.planner.time_limit) == (12, 3)


def test_defaults_are_metres_whatever_the_units(tmp_path):
    shutil.copy(SCENES / "meshes" / "rock.stl", tmp_path / "rock.stl")
    text = CM_SCENE.replace(", tolerance: 0.5}", "}").replace("clearance: 0.5, ", "")
    scene = load_scene(write(tmp_path, "cm.yaml", text))
    assert scene.goal.tolerance == 0.005 and scene.planner.clearance == 0.005
    wrap = text.replace("goal: {kind: reach, position: [30, 0, 30]}",
                        "goal: {kind: wrap, object: bar, sections: [1], angle: 90}")
    assert load_scene(write(tmp_path, "wrap.yaml", wrap)).goal.gap == 0.005


def test_units_mm_and_m_give_the_same_scene(tmp_path):
    metres = base_text()
    millimetres = base_text(
        l2="name: reach\nunits: {length: mm}",
        l5="    - length: {min: 100, max: 300}", l6="      diameter: 40",
        l7="      actuation: {kind: cables, count: 3, offset: 15, tension: {min: 0, max: 60}}",
        l8="    - length: {min: 100, max: 300}", l9="      diameter: 30",
        l10="      actuation: {kind: cables, count: 3, offset: 11, angle: 60, "
            "tension: {min: 0, max: 40}}",
        l12="  - {length: 200, curvature: 0.004, direction: 30}",
        l13="  - {length: 200, curvature: 0.0, direction: 0}",
        l15="  - {name: wall, kind: box, size: [50, 300, 600], position: [100, -200, 300]}",
        l16="  - {name: pole, kind: cylinder, radius: 20, length: 500, "
            "position: [300, 100, 200], rpy: [90, 0, 0]}",
        l19="  position: [300, 0, 300]", l20="  tolerance: 5")
    metres = metres.replace("{length: 0.20, curvature: 0.0, direction: 0}",
                            "{length: 0.20, curvature: 4, direction: 30}", 1)
    a = load_scene(write(tmp_path, "m.yaml", metres))
    b = load_scene(write(tmp_path, "mm.yaml", millimetres))
    np.testing.assert_allclose(b.start, a.start, rtol=1e-12)
    for x, y in zip(a.robot.sections, b.robot.sections, strict=True):
        assert y.length == pytest.approx(x.length) and y.diameter == pytest.approx(x.diameter)
        assert y.actuation.offset == pytest.approx(x.actuation.offset)
        assert y.actuation.angle == pytest.approx(x.actuation.angle)
    for x, y in zip(a.obstacles, b.obstacles, strict=True):
        np.testing.assert_allclose(pose_matrix(x.pose), pose_matrix(y.pose), atol=1e-12)
    np.testing.assert_allclose(b.goal.position, a.goal.position)
    assert b.goal.tolerance == pytest.approx(a.goal.tolerance)


# ---- defaults, immutability, equality ----
def test_defaults_and_immutability(in_tmp):
    path = write(in_tmp, "plain.yaml", base_text(l2="# no name", l20="# no tol"))
    scene = load_scene(path)
    assert scene.name == "plain"  # the file's stem
    assert scene.planner == PlannerOptions() == PlannerOptions(0.005, 12, 0, 10.0)
    assert scene.goal.tolerance == 0.005 and scene.goal.direction is None
    assert scene.gravity is None and scene.payload_mass == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.name = "other"
    with pytest.raises(ValueError, match="read-only"):
        scene.start[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        scene.goal.position[0] = 1.0
    again = load_scene(path)
    assert again == scene and hash(again) == hash(scene)
    moved = load_scene(write(in_tmp, "plain.yaml", base_text(
        l2="# no name", l20="# no tol", l19="  position: [0.31, 0.0, 0.30]")))
    assert moved.goal != scene.goal and moved != scene
    assert scene.obstacle("pole").name == "pole"
    with pytest.raises(KeyError):
        scene.obstacle("nothing")


def test_scene_from_dict_matches_load_scene(in_tmp):
    path = write(in_tmp, "reach.yaml", base_text())
    data = yaml.safe_load(path.read_text())
    from_dict = scene_from_dict(data, source="reach.yaml")
    from_file = load_scene(path)
    assert from_dict.robot == from_file.robot and from_dict.goal == from_file.goal
    np.testing.assert_array_equal(from_dict.start, from_file.start)
    data["goal"]["kind"] = "fly"
    with pytest.raises(SceneError) as info:
        scene_from_dict(data)
    assert str(info.value) == "<dict>: goal.kind: must be one of reach, wrap, got 'fly'"
    assert info.value.line is None and info.value.path == ("goal", "kind")


def test_scene_from_dict_resolves_meshes_against_base_dir(tmp_path):
    data = yaml.safe_load(base_text())
    data["obstacles"].append({"name": "rock", "kind": "mesh", "file": "meshes/rock.stl"})
    scene = scene_from_dict(data, base_dir=SCENES)
    assert isinstance(scene.obstacles[-1], Mesh)
    with pytest.raises(SceneError, match=r"obstacles\[2\]\.file: cannot read meshes/rock.stl"):
        scene_from_dict(data, base_dir=tmp_path)


def test_goal_out_of_reach_is_logged(in_tmp, caplog):
    with caplog.at_level(logging.WARNING, logger="planner.scene.model"):
        load_scene(write(in_tmp, "far.yaml", base_text(l19="  position: [1.0, 0.0, 0.30]")))
    assert "beyond the arm's longest reach (0.600 m)" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="planner.scene.model"):
        load_scene(write(in_tmp, "near.yaml", base_text()))
    assert caplog.text == ""


# ---- errors: file, line, field path, message; exit code 3 ----
TOP_KEYS = "goal, gravity, name, obstacles, payload, planner, robot, start, units, version"
ERROR_CASES = {
    "length-max-below-min": (
        {"l8": "    - length: {min: 0.30, max: 0.20}"},
        "reach.yaml:8: robot.sections[1].length.max: must be greater than length.min (0.3)"),
    "unknown-top-level-key": (
        {"l14": "obstacle:"},
        f"reach.yaml:14: obstacle: unknown key (expected one of: {TOP_KEYS})"),
    "unknown-nested-key": (
        {"l15": "  - {name: wall, kind: box, size: [0.1, 0.1, 0.1], colour: red}"},
        "reach.yaml:15: obstacles[0].colour: unknown key (expected one of: kind, name, "
        "position, quaternion, rpy, size)"),
    "unknown-robot-key": (
        {"l6": "      diametre: 0.04"},
        "reach.yaml:6: robot.sections[0].diametre: unknown key (did you mean 'diameter'? "
        "expected one of: length, diameter, actuation, stiffness, pressure, mass)"),
    "wrong-type": (
        {"l16": "  - {name: pole, kind: cylinder, radius: thick, length: 0.5}"},
        "reach.yaml:16: obstacles[1].radius: must be a number, got a string"),
    "yaml-1.1-boolean-is-a-string": (
        {"l7": "      actuation: {kind: cables, count: 3, offset: 0.015, guides: yes, "
               "tension: {min: 0, max: 60}}"},
        "reach.yaml:7: robot.sections[0].actuation.guides: must be an integer, got a string"),
    "negative-size": (
        {"l15": "  - {name: wall, kind: box, size: [-0.05, 0.30, 0.60]}"},
        "reach.yaml:15: obstacles[0].size[0]: must be > 0, got -0.05"),
    "negative-radius": (
        {"l16": "  - {name: pole, kind: cylinder, radius: -0.02, length: 0.5}"},
        "reach.yaml:16: obstacles[1].radius: must be > 0, got -0.02"),
    "negative-tension": (
        {"l7": "      actuation: {kind: cables, count: 3, offset: 0.015, "
               "tension: {min: -1, max: 60}}"},
        "reach.yaml:7: robot.sections[0].actuation.tension.min: must be >= 0, got -1.0"),
    "start-outside-limits": (
        {"l13": "  - {length: 0.35, curvature: 0.0, direction: 0}"},
        "reach.yaml:13: start[1]: outside the robot's limits: section 2: outer fibre 0.35 m "
        "exceeds length.max 0.3 m (eq. 2)"),
    "start-too-curved": (
        {"l12": "  - {length: 0.20, curvature: 30, direction: 0}"},
        "reach.yaml:12: start[0]: outside the robot's limits: section 1: outer fibre 0.32 m "
        "exceeds length.max 0.3 m (eq. 2); section 1: inner fibre 0.08 m is below length.min "
        "0.1 m (eq. 3)"),
    "start-wrong-count": (
        {"l13": "# (one entry only)"},
        "reach.yaml:11: start: must have one entry per robot section (2), got 1"),
    "start-negative-curvature": (
        {"l12": "  - {length: 0.20, curvature: -1, direction: 0}"},
        "reach.yaml:12: start[0].curvature: must be >= 0, got -1 (bend the other way with "
        "direction + 180)"),
    "wrap-object-missing": (
        {"l18": "  kind: wrap", "l19": "  object: rod", "l20": "  sections: [1, 2]",
         "l21": "  angle: 300"},
        "reach.yaml:19: goal.object: no obstacle named 'rod' (obstacles: wall, pole)"),
    "wrap-section-missing": (
        {"l18": "  kind: wrap", "l19": "  object: pole", "l20": "  sections: [2, 3]",
         "l21": "  angle: 300"},
        "reach.yaml:20: goal.sections[1]: must be a section number 1..2 (1-based), got 3"),
    "wrap-section-zero-based": (
        {"l18": "  kind: wrap", "l19": "  object: pole", "l20": "  sections: [0, 1]",
         "l21": "  angle: 300"},
        "reach.yaml:20: goal.sections[0]: must be a section number 1..2 (1-based), got 0"),
    "wrap-axis-needed": (
        {"l18": "  kind: wrap", "l19": "  object: wall", "l20": "  sections: [2]",
         "l21": "  angle: 300"},
        "reach.yaml:17: goal.axis: is required: box 'wall' has no axis of its own (only "
        "cylinders and capsules do)"),
    "wrap-key-of-reach": (
        {"l18": "  kind: wrap", "l19": "  object: pole", "l20": "  sections: [2]",
         "l21": "  angle: 300\n  tolerance: 0.01"},
        "reach.yaml:22: goal.tolerance: unknown key (expected one of: angle, axis, gap, kind, "
        "object, sections)"),
    "wrap-object-not-a-name": (
        {"l18": "  kind: wrap", "l19": "  object: [pole]", "l20": "  sections: [1, 2]",
         "l21": "  angle: 300"},
        "reach.yaml:19: goal.object: no obstacle named ['pole'] (obstacles: wall, pole)"),
    "null-value": (
        {"l20": "  tolerance:"},
        "reach.yaml:20: goal.tolerance: has no value (null): give one, or leave the key out"),
    "null-in-robot": (
        {"l9": "      diameter: ~"},
        "reach.yaml:9: robot.sections[1].diameter: has no value (null): give one, or leave "
        "the key out"),
    "duplicate-obstacle-names": (
        {"l16": "  - {name: wall, kind: sphere, radius: 0.02, position: [0.3, 0.1, 0.2]}"},
        "reach.yaml:16: obstacles[1].name: duplicate obstacle name 'wall' (also obstacles[0])"),
    "version-missing": (
        {"l1": "# version: 1"},
        "reach.yaml:2: version: is required (write 'version: 1' first)"),
    "version-2": (
        {"l1": "version: 2"},
        "reach.yaml:1: version: unsupported format version 2: this tentacle-planner reads "
        "version 1"),
    "version-string": (
        {"l1": "version: '1'"},
        "reach.yaml:1: version: unsupported format version '1': this tentacle-planner reads "
        "version 1"),
    "rpy-and-quaternion": (
        {"l16": "  - {name: pole, kind: cylinder, radius: 0.02, length: 0.5, rpy: [90, 0, 0], "
                "quaternion: [1, 0, 0, 0]}"},
        "reach.yaml:16: obstacles[1].quaternion: give rpy or quaternion, never both"),
    "missing-goal-field": (
        {"l19": "# no position"},
        "reach.yaml:17: goal.position: is required"),
    "missing-goal": (
        {"l17": "# no goal", "l18": "#", "l19": "#", "l20": "#"},
        "reach.yaml:1: goal: is required"),
    "bad-goal-kind": (
        {"l18": "  kind: grasp"},
        "reach.yaml:18: goal.kind: must be one of reach, wrap, got 'grasp'"),
    "direction-tolerance-alone": (
        {"l21": "  direction_tolerance: 5"},
        "reach.yaml:21: goal.direction_tolerance: needs direction"),
    "zero-direction": (
        {"l21": "  direction: [0, 0, 0]"},
        "reach.yaml:21: goal.direction: must not be the zero vector"),
    "unknown-unit": (
        {"l2": "units: {length: inch}"},
        "reach.yaml:2: units.length: must be one of m, cm, mm, got 'inch'"),
    "waypoints-too-few": (
        {"l21": "planner: {waypoints: 1}"},
        "reach.yaml:21: planner.waypoints: must be >= 2, got 1"),
    "obstacle-kind": (
        {"l15": "  - {name: wall, kind: cone, radius: 0.1}"},
        "reach.yaml:15: obstacles[0].kind: must be one of box, sphere, cylinder, capsule, "
        "mesh, got 'cone'"),
    "block-style-nesting": (
        {"l5": "    - length:\n        min: 0.10\n        max: 0.05"},
        "reach.yaml:7: robot.sections[0].length.max: must be greater than length.min (0.1)"),
    "python-tag": (
        {"l2": "name: !!python/object/apply:os.system ['echo hacked > hacked.txt']"},
        "reach.yaml:2: tag !!python/object/apply:os.system is not allowed: scene files are "
        "loaded safely and use only plain YAML values"),
    "local-tag": (
        {"l20": "  tolerance: !metres 0.005"},
        "reach.yaml:20: tag !metres is not allowed: scene files are loaded safely and use only "
        "plain YAML values"),
    "duplicate-key": (
        {"l20": "  position: [0.1, 0.0, 0.30]"},
        "reach.yaml:20: duplicate key 'position'"),
    "yaml-syntax": (
        {"l15": "  - {name: wall, kind: box, size: [0.05, 0.30, 0.60}"},
        "reach.yaml:15: invalid YAML: expected ',' or ']', but got '}' (while parsing a flow "
        "sequence)"),
}


@pytest.mark.parametrize("case", ERROR_CASES, ids=str)
def test_error_names_file_line_and_field(case, in_tmp):
    edits, expected = ERROR_CASES[case]
    write(in_tmp, "reach.yaml", base_text(**edits))
    with pytest.raises(SceneError) as info:
        load_scene("reach.yaml")
    assert str(info.value) == expected
    assert isinstance(info.value, ValueError)
    assert info.value.file == "reach.yaml"
    assert info.value.line == int(expected.split(":")[1])
    code, out, err = run_cli("check", "reach.yaml")
    assert code == 3
    assert err == expected + "\n" and out == ""
    assert not (in_tmp / "hacked.txt").exists()


def test_base_scene_of_the_error_cases_is_valid(in_tmp):
    scene = load_scene(write(in_tmp, "reach.yaml", base_text()))
    assert scene.name == "reach" and len(scene.obstacles) == 2


def test_contract_error_example_exactly(in_tmp):
    text = base_text(l8="    - diameter: 0.03", l9="      actuation:",
                     l10="        kind: cables\n        count: 3\n        offset: 0.011\n"
                     "        tension: {min: 0, max: 40}\n      length: {min: 0.3, max: 0.2}")
    write(in_tmp, "reach.yaml", text)
    with pytest.raises(SceneError) as info:
        load_scene("reach.yaml")
    assert str(info.value) == ("reach.yaml:14: robot.sections[1].length.max: must be greater "
                               "than length.min (0.3)")


def test_error_names_the_path_as_given(tmp_path):
    path = write(tmp_path, "reach.yaml", base_text(l1="version: 3"))
    with pytest.raises(SceneError, match=rf"^{path}:1: version: unsupported"):
        load_scene(path)


@pytest.mark.parametrize("text, expected", [
    ("", "empty.yaml:1: the file holds no YAML document"),
    ("# only a comment\n", "empty.yaml:1: the file holds no YAML document"),
    ("- 1\n- 2\n", "empty.yaml:1: a scene must be a mapping (version, robot, start, goal, ...)"),
    ("version: 1\n---\nversion: 1\n", "empty.yaml:2: invalid YAML: expected a single document "
     "in the stream, but found another document"),
    ("version: 1\nname: \"open\n", "empty.yaml:3: invalid YAML: found unexpected end of stream "
     "(while scanning a quoted scalar started on line 2)"),
    ("version: 1\nname: !!binary aGVsbG8=\n", "empty.yaml:2: tag !!binary is not allowed: "
     "scene files are loaded safely and use only plain YAML values"),
    ("version: 1\nname: !!set {a, b}\n", "empty.yaml:2: tag !!set is not allowed: scene files "
     "are loaded safely and use only plain YAML values"),
    ("version: 1\nname: " + "[" * 3000 + "]" * 3000 + "\n",
     "empty.yaml: invalid YAML: nested too deeply"),
    ("version: 1\nname: a\x07b\n", "empty.yaml:2: invalid YAML: unacceptable character #x0007 "
     "(control characters are not allowed)"),
])
def test_documents_that_are_not_scenes(text, expected, in_tmp):
    write(in_tmp, "empty.yaml", text)
    with pytest.raises(SceneError) as info:
        load_scene("empty.yaml")
    assert str(info.value) == expected


def test_unreadable_scene_files(in_tmp):
    with pytest.raises(SceneError) as info:
        load_scene("missing.yaml")
    assert str(info.value) == "missing.yaml: cannot read scene file: No such file or directory"
    (in_tmp / "folder.yaml").mkdir()
    with pytest.raises(SceneError, match=r"^folder\.yaml: cannot read scene file: Is a directory$"):
        load_scene("folder.yaml")
    (in_tmp / "latin1.yaml").write_bytes(b"version: 1\nname: caf\xe9\n")
    with pytest.raises(SceneError, match=r"^latin1.yaml: not UTF-8 text \(byte 20\)$"):
        load_scene("latin1.yaml")


# ---- the YAML layer ----
def test_yaml_core_schema():
    data = parse_yaml("a: 1e-3\nb: 0x1F\nc: 0o17\nd: yes\ne: on\nf: ~\ng: True\n"
                      "h: 2001-12-14\ni: -.inf\nj: 1_000\nk: !!float 2\nl: '3'\n").data
    assert data == {"a": 0.001, "b": 31, "c": 15, "d": "yes", "e": "on", "f": None, "g": True,
                    "h": "2001-12-14", "i": -math.inf, "j": "1_000", "k": 2.0, "l": "3"}
    assert isinstance(data["k"], float)


def test_yaml_merge_keys_are_plain_keys():
    data = parse_yaml("base: &b {x: 1}\nother:\n  <<: *b\n  y: 2\n").data
    assert data["other"] == {"<<": {"x": 1}, "y": 2}


def test_yaml_aliases_are_shared_not_expanded():
    doc = "a: &a [1, 2]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join(['*' + chr(97 + i)] * 9)}]\n"
        for i in range(8))
    data = parse_yaml(doc).data  # 9**8 leaves if expanded; instant if shared
    assert data["i"][0][0][0][0][0][0][0][0] == [1, 2]


def test_yaml_line_lookup():
    located = parse_yaml("a:\n  b: [10, 20,\n      30]\n  c:\n    - {d: 1}\n")
    assert located.line_of(("a",)) == 1
    assert located.line_of(("a", "b")) == 2
    assert located.line_of(("a", "b", 2)) == 3
    assert located.line_of(("a", "c", 0, "d")) == 5
    assert located.line_of(("a", "missing", "deeper")) == 1  # the parent's line
    assert located.line_of(("a", "c", 7)) == 4
    with pytest.raises(YamlError) as info:
        parse_yaml("a: 1\nb:\n  c: 1\n  c: 2\n")
    assert (info.value.line, info.value.message) == (4, "duplicate key 'c'")


# ---- meshes ----
def mesh_scene(folder: Path, file: str, extra: str = "") -> Path:
    line = f"  - {{name: thing, kind: mesh, file: {file}{extra}, position: [0.5, 0, 0]}}"
    return write(folder, "reach.yaml", base_text(l16=line))


def mesh_error(folder: Path, file: str) -> str:
    mesh_scene(folder, file)
    with pytest.raises(SceneError) as info:
        load_scene("reach.yaml")
    assert info.value.path == ("obstacles", 1, "file") and info.value.line == 16
    assert cli.main(["check", "reach.yaml"], out=io.StringIO(), err=io.StringIO()) == 3
    return str(info.value)


@pytest.mark.parametrize("fmt", ["stl", "obj", "ply"])
def test_mesh_formats_load_relative_to_the_scene(fmt, tmp_path):
    sub = tmp_path / "meshes"
    sub.mkdir()
    box = trimesh.creation.box(extents=[2.0, 4.0, 6.0])
    box.export(sub / f"box.{fmt}")
    scene = load_scene(mesh_scene(tmp_path, f"meshes/box.{fmt}", ", scale: 0.5"))
    mesh = scene.obstacles[1]
    assert isinstance(mesh, Mesh) and len(mesh.faces) == 12
    np.testing.assert_allclose(mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0),
                               [1.0, 2.0, 3.0])
    assert Path(mesh.source) == sub / f"box.{fmt}"


def test_missing_mesh(in_tmp):
    assert mesh_error(in_tmp, "meshes/none.stl") == (
        "reach.yaml:16: obstacles[1].file: cannot read meshes/none.stl: No such file or "
        "directory")


def test_a_mesh_path_that_is_a_folder_or_a_device_is_refused_before_reading(in_tmp):
    """A folder named like a mesh, and a character device (a link to /dev/zero, which
    would never end), are refused as "not a file" without being opened."""
    (in_tmp / "folder.stl").mkdir()
    assert mesh_error(in_tmp, "folder.stl") == (
        "reach.yaml:16: obstacles[1].file: cannot read folder.stl: not a file")
    (in_tmp / "zero.stl").symlink_to("/dev/zero")
    assert mesh_error(in_tmp, "zero.stl") == (
        "reach.yaml:16: obstacles[1].file: cannot read zero.stl: not a file")


def test_non_watertight_mesh(in_tmp):
    box = trimesh.creation.box()
    box.update_faces(np.arange(len(box.faces)) > 0)  # drop one triangle: a hole
    assert not box.is_watertight
    box.export(in_tmp / "open.stl")
    assert mesh_error(in_tmp, "open.stl") == (
        "reach.yaml:16: obstacles[1].file: mesh open.stl is not a closed surface (not "
        "watertight): distances to it are undefined; close its holes")


@pytest.mark.parametrize("name, content, message", [
    ("zero.stl", b"", "mesh zero.stl is empty (0 bytes)"),
    ("points.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "mesh points.obj holds no triangles"),
    ("junk.stl", b"this is not an STL file\n" * 4, "mesh junk.stl holds no triangles"),
    ("junk.ply", b"nonsense\n", "cannot read mesh junk.ply: Not a ply file!"),
    ("rock.step", b"ISO-10303-21;\n", "unsupported mesh format '.step' of rock.step: use STL, "
     "OBJ or PLY"),
])
def test_empty_or_unreadable_mesh(name, content, message, in_tmp):
    (in_tmp / name).write_bytes(content)
    assert mesh_error(in_tmp, name) == f"reach.yaml:16: obstacles[1].file: {message}"


def test_oversized_mesh_file_is_refused_before_loading(in_tmp, monkeypatch):
    with open(in_tmp / "huge.stl", "wb") as f:  # sparse: no disk space used
        f.truncate(scene_mesh.MAX_MESH_BYTES + 1)

    def must_not_load(*args, **kwargs):
        raise AssertionError("the mesh was loaded")

    monkeypatch.setattr(trimesh, "load", must_not_load)
    assert mesh_error(in_tmp, "huge.stl") == (
        "reach.yaml:16: obstacles[1].file: mesh huge.stl is 64.0 MiB, more than the 64 MiB "
        "allowed: simplify it")


def test_mesh_with_too_many_faces(in_tmp):
    sphere = trimesh.creation.icosphere(subdivisions=7)  # 327,680 faces
    assert len(sphere.faces) > scene_mesh.MAX_MESH_FACES
    sphere.export(in_tmp / "dense.stl")
    assert (in_tmp / "dense.stl").stat().st_size < scene_mesh.MAX_MESH_BYTES
    assert mesh_error(in_tmp, "dense.stl") == (
        f"reach.yaml:16: obstacles[1].file: mesh dense.stl has {len(sphere.faces)} faces, more "
        "than the 200000 allowed: simplify it")


# ---- the JSON Schema agrees with the loader ----
@functools.cache
def _validator():
    import jsonschema  # a test dependency: the schema must be checked for real

    schema = scene_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_scenes_validate_against_the_schema(path):
    errors = list(_validator().iter_errors(yaml.safe_load(path.read_text())))
    assert errors == []


def test_contract_example_validates_against_the_schema():
    assert list(_validator().iter_errors(yaml.safe_load(CONTRACT_EXAMPLE))) == []
    wrap = yaml.safe_load(CONTRACT_EXAMPLE.split("goal:")[0] + CONTRACT_WRAP_GOAL)
    assert list(_validator().iter_errors(wrap)) == []


def _every_object(schema):
    if isinstance(schema, dict):
        if schema.get("type") == "object":
            yield schema
        for value in schema.values():
            yield from _every_object(value)
    elif isinstance(schema, list):
        for value in schema:
            yield from _every_object(value)


def test_schema_is_closed_everywhere():
    objects = list(_every_object(scene_schema()))
    assert len(objects) > 20
    assert all(o.get("additionalProperties") is False for o in objects)


MUTATIONS = {
    "unknown top-level key": lambda d: d.update(colour="red"),
    "unknown section key": lambda d: d["robot"]["sections"][0].update(colour="red"),
    "unknown obstacle key": lambda d: d["obstacles"][0].update(colour="red"),
    "version 2": lambda d: d.update(version=2),
    "no version": lambda d: d.pop("version"),
    "no goal": lambda d: d.pop("goal"),
    "bad unit": lambda d: d.update(units={"length": "inch"}),
    "negative radius": lambda d: d["obstacles"][1].update(radius=-1),
    "radius a string": lambda d: d["obstacles"][1].update(radius="big"),
    "negative size": lambda d: d["obstacles"][0].update(size=[-1, 1, 1]),
    "size of two": lambda d: d["obstacles"][0].update(size=[1, 1]),
    "rpy and quaternion": lambda d: d["obstacles"][1].update(quaternion=[1, 0, 0, 0]),
    "negative tension": lambda d: d["robot"]["sections"][0]["actuation"]["tension"].update(min=-1),
    "five cables": lambda d: d["robot"]["sections"][0]["actuation"].update(count=5),
    "cables without tension": lambda d: d["robot"]["sections"][0]["actuation"].pop("tension"),
    "chambers with tension": lambda d: d["robot"]["sections"][0]["actuation"].update(
        kind="chambers"),
    "negative curvature": lambda d: d["start"][0].update(curvature=-1),
    "start without length": lambda d: d["start"][0].pop("length"),
    "goal kind": lambda d: d["goal"].update(kind="grasp"),
    "direction_tolerance alone": lambda d: d["goal"].update(direction_tolerance=5),
    "waypoints 1": lambda d: d.update(planner={"waypoints": 1}),
    "seed a float": lambda d: d.update(planner={"seed": 1.5}),
    "wrap section 0": lambda d: d.update(goal={"kind": "wrap", "object": "pole",
                                               "sections": [0], "angle": 300}),
    "mesh of another format": lambda d: d["obstacles"].append(
        {"name": "m", "kind": "mesh", "file": "thing.step"}),
}


@pytest.mark.parametrize("mutation", MUTATIONS, ids=str)
def test_schema_and_loader_reject_the_same_mistakes(mutation):
    data = yaml.safe_load(base_text())
    assert list(_validator().iter_errors(data)) == []
    scene_from_dict(data)
    MUTATIONS[mutation](data)
    assert list(_validator().iter_errors(data)) != []
    with pytest.raises(SceneError):
        scene_from_dict(data)


def test_schema_documents_defaults_and_additions():
    schema = scene_schema()
    props = schema["properties"]
    assert props["version"] == {"const": 1}
    assert "project default" in props["name"]["description"]
    assert props["units"]["properties"]["length"]["enum"] == ["m", "cm", "mm"]
    planner = props["planner"]["properties"]
    defaults = PlannerOptions()
    assert f"default {defaults.waypoints}" in planner["waypoints"]["description"]
    assert f"default {defaults.clearance} m" in planner["clearance"]["description"]
    assert set(planner) == {f.name for f in dataclasses.fields(PlannerOptions)}


def test_scene_is_a_dataclass_with_the_documented_fields():
    assert [f.name for f in dataclasses.fields(Scene)] == [
        "name", "robot", "start", "obstacles", "goal", "planner", "gravity", "payload_mass",
        "source", "sha256"]
