"""Suite files: strict parsing, seeded generation (determinism), well-posedness checks."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from plan_scenes import REPO, SCENES

from planner.bench.suite import (
    SuiteError,
    check_problem,
    generate,
    load_suite,
    planner_seed,
    problem_yaml,
    write_problem,
)
from planner.scene.model import load_scene, scene_from_dict
from planner.scene.reader import parse_yaml


def _suite(tmp_path: Path, body: str, name: str = "suite.yaml") -> Path:
    path = tmp_path / name
    path.write_text(f"version: 1\nname: t\nseed: 7\ntime_limit: 2\nfamilies:\n{body}")
    return path


FAMILIES = f"""\
  - name: arm
    base: {SCENES / 'octarm.yaml'}
    count: 4
    length_scales: [1.0, 0.96]
    obstacles: {{position: 0.02, size: 0.1, yaw: 10}}
    goal: {{position: 0.04}}
    fixed: [ground, vehicle]
  - name: clutter
    base: {SCENES / 'cluttered-reach.yaml'}
    count: 3
    fixed: [table]
    goal: {{position: 0.02}}
    clutter:
      counts: [0, 4]
      kind: sphere
      size: [0.012, 0.03]
      region: {{min: [-0.45, -0.45, 0.05], max: [0.55, 0.55, 0.85]}}
      keep_out: {{axis: 0.07, goal: 0.06}}
"""


def test_generation_is_deterministic_and_reproducible(tmp_path):
    suite = load_suite(_suite(tmp_path, FAMILIES))
    assert suite.size == 7 and [f.name for f in suite.families] == ["arm", "clutter"]
    first = [write_problem(tmp_path / "a", p) for p in generate(suite)]
    second = [write_problem(tmp_path / "b", p) for p in generate(suite)]
    assert [p.name for p in first] == [f"arm-{i:04d}.yaml" for i in range(4)] + [
        f"clutter-{i:04d}.yaml" for i in range(3)]
    for a, b in zip(first, second, strict=True):
        assert a.read_bytes() == b.read_bytes()
    # the written file is the problem: it loads and matches the generated scene
    problems = {p.id: p for p in generate(suite)}
    for path in first:
        scene = load_scene(path)
        assert not check_problem(scene)
        assert np.allclose(scene.start, problems[scene.name].scene.start)
    # variations happened: goals differ, variants alternate, clutter adds obstacles
    goals = {tuple(problems[f"arm-{i:04d}"].scene.goal.position) for i in range(4)}
    assert len(goals) == 4
    assert [problems[f"clutter-{i:04d}"].variant for i in range(3)] == [0, 1, 0]
    assert len(problems["clutter-0001"].scene.obstacles) == 12 + 4
    assert problems["arm-0001"].scene.robot != problems["arm-0000"].scene.robot
    assert problems["arm-0002"].scene.robot == problems["arm-0000"].scene.robot


def test_seeds_depend_on_the_suite_seed_and_id_only(tmp_path):
    suite = load_suite(_suite(tmp_path, FAMILIES))
    assert planner_seed(7, "arm-0001") == planner_seed(7, "arm-0001")
    assert planner_seed(7, "arm-0001") != planner_seed(8, "arm-0001")
    only = {p.id: p for p in generate(suite, families=("clutter",))}
    everything = {p.id: p for p in generate(suite)}
    for pid, p in only.items():  # same problem whatever else is generated
        assert problem_yaml(p, tmp_path / "x.yaml") == problem_yaml(everything[pid],
                                                                    tmp_path / "x.yaml")
        assert p.seed == everything[pid].seed


def test_ill_posed_problems_are_rejected():
    doc = parse_yaml((SCENES / "cluttered-reach.yaml").read_text()).data
    assert not check_problem(scene_from_dict(doc, SCENES))
    blocked = copy.deepcopy(doc)  # a ball around the arm's start
    blocked["obstacles"].append({"name": "blob", "kind": "sphere", "radius": 0.05,
                                 "position": [0.0, 0.0, 0.3]})
    assert any(r.startswith("start:") for r in check_problem(scene_from_dict(blocked, SCENES)))
    buried = copy.deepcopy(doc)  # the goal inside a box
    buried["obstacles"].append({"name": "crate2", "kind": "box", "size": [0.1, 0.1, 0.1],
                                "position": doc["goal"]["position"]})
    assert any("crate2" in r for r in check_problem(scene_from_dict(buried, SCENES)))
    far = copy.deepcopy(doc)
    far["goal"]["position"] = [2.0, 0.0, 0.4]
    assert "goal: beyond the fully extended arm" in check_problem(scene_from_dict(far, SCENES))
    wrap = parse_yaml((SCENES / "wrap-pole.yaml").read_text()).data
    assert not check_problem(scene_from_dict(wrap, SCENES))
    thin = copy.deepcopy(wrap)  # too thin for the sections' curvature limit
    thin["obstacles"][0]["radius"] = 0.005
    assert any("cannot bend" in r for r in check_problem(scene_from_dict(thin, SCENES)))


def test_a_family_that_is_never_well_posed_is_an_error(tmp_path):
    body = f"""\
  - name: stuck
    base: {SCENES / 'cluttered-reach.yaml'}
    count: 1
    clutter:
      counts: [3]
      kind: sphere
      size: [0.2, 0.25]
      region: {{min: [0.0, 0.0, 0.2], max: [0.0, 0.0, 0.4]}}
"""
    suite = load_suite(_suite(tmp_path, body))
    with pytest.raises(SuiteError, match="not well posed after"):
        list(generate(suite))


@pytest.mark.parametrize(("body", "line", "message"), [
    ("  - name: a b\n    base: x.yaml\n    count: 1\n", 6, "families[0].name: must be"),
    (f"  - name: a\n    base: {SCENES / 'octarm.yaml'}\n    count: 0\n", 8,
     "families[0].count: must be an integer >= 1"),
    (f"  - name: a\n    base: {SCENES / 'octarm.yaml'}\n    count: 1\n    colour: red\n", 9,
     "families[0].colour: unknown key"),
    ("  - name: a\n    base: missing.yaml\n    count: 1\n", 7,
     "families[0].base: base scene does not load"),
    (f"  - name: a\n    base: {SCENES / 'octarm.yaml'}\n    count: 1\n    fixed: [nope]\n",
     9, "families[0].fixed[0]: no obstacle 'nope'"),
])
def test_suite_errors_name_file_line_and_field(tmp_path, body, line, message):
    path = _suite(tmp_path, body)
    with pytest.raises(SuiteError) as info:
        load_suite(path)
    assert str(info.value).startswith(f"{path}:{line}: ")
    assert message in str(info.value)


def test_the_shipped_suite_is_valid_and_large_enough():
    suite = load_suite(REPO / "benchmarks" / "suites" / "continuum.yaml")
    assert suite.size >= 500
    assert {f.name for f in suite.families} >= {"gap-reach", "cluttered-reach",
                                                "mesh-clutter", "wrap-pole", "air-octor",
                                                "octarm"}
    first = {p.family: p for p in generate(suite, limit=1)}
    assert len(first) == len(suite.families)
    clutter = [p for p in generate(suite, families=("cluttered-reach",), limit=3)]
    assert [len(p.scene.obstacles) for p in clutter] == [12, 20, 28]
