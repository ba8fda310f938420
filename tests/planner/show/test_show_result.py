"""Reading plans back for drawing (planner/show/result.py), from files written by
planner.output.trajectory's own writers."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest

from kinematics.statics import effort_layout
from planner.output.trajectory import write_result
from planner.result import PlanResult, PlanStatus
from planner.scene.model import Scene, load_scene
from planner.show.result import ResultFileError, load_result

ONE = """\
version: 1
name: one
robot:
  sections:
    - length: {min: 0.10, max: 0.30}
      diameter: 0.04
      actuation: {kind: cables, count: CABLES, offset: 0.015, tension: {min: 0, max: 60}}
SECOND
start:
  - {length: 0.20}
START2
goal: {kind: reach, position: [0.05, 0, 0.19]}
"""
SECOND = """\
    - length: {min: 0.10, max: 0.30}
      diameter: 0.03
      actuation: {kind: cables, count: 3, offset: 0.01, tension: {min: 0, max: 60}}"""


def scene_file(tmp_path: Path, name: str, sections: int = 1, cables: int = 3) -> Path:
    text = ONE.replace("CABLES", str(cables))
    text = text.replace("SECOND\n", SECOND + "\n" if sections == 2 else "")
    text = text.replace("START2\n", "  - {length: 0.20}\n" if sections == 2 else "")
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def result_for(scene: Scene, k: int = 3) -> PlanResult:
    """``k`` waypoints bending the last section in x."""
    robot = scene.robot
    start = np.array(scene.start)
    bend = np.zeros_like(start)
    bend[-1, 1] = 1.0
    path = np.stack([start + bend * kx for kx in np.linspace(0.0, 3.0, k)])
    names = effort_layout(robot).names
    return PlanResult(status=PlanStatus.SOLVED, path=path,
                      tip_positions=robot.tip_transform(path)[:, :3, 3],
                      actuator_lengths=robot.actuator_lengths(path),
                      efforts=np.full((k, len(names)), 1.0), effort_names=names)


@pytest.mark.parametrize("ext", [".json", ".npz"])
def test_reads_back_what_tentacle_plan_writes(tmp_path, ext):
    scene = load_scene(scene_file(tmp_path, "one"))
    result = result_for(scene, k=4)
    out = write_result(tmp_path / f"plan{ext}", result, scene)
    plan = load_result(out, scene)
    np.testing.assert_array_equal(plan.path, result.path)
    assert plan.times.shape == (4,) and plan.times[0] == 0 and np.all(np.diff(plan.times) > 0)
    assert plan.status == "solved" and plan.source == str(out)


@pytest.mark.parametrize("ext", [".json", ".npz"])
def test_a_plan_for_another_robot_is_refused(tmp_path, ext):
    one = load_scene(scene_file(tmp_path, "one"))
    out = write_result(tmp_path / f"plan{ext}", result_for(one), one)
    two = load_scene(scene_file(tmp_path, "two", sections=2))
    with pytest.raises(ResultFileError, match="robot of 1 section, the scene's robot has 2"):
        load_result(out, two)
    four = load_scene(scene_file(tmp_path, "four", cables=4))
    with pytest.raises(ResultFileError, match="actuator"):
        load_result(out, four)


def test_bad_files_are_refused_with_the_file_named(tmp_path):
    scene = load_scene(scene_file(tmp_path, "one"))
    good = json.loads(Path(write_result(tmp_path / "p.json", result_for(scene), scene))
                      .read_text())

    def fails(name: str, text: str | bytes, match: str) -> None:
        path = tmp_path / name
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        with pytest.raises(ResultFileError, match=match) as info:
            load_result(path, scene)
        assert str(info.value).startswith(str(path))

    fails("x.json", "{", "not a JSON result")
    fails("x.json", json.dumps({"path": []}), "not a tentacle-planner result")
    fails("x.npz", b"not a zip", "not an NPZ result")
    fails("x.csv", "time\n", "unknown result format")
    fails("x.json", json.dumps({**good, "format_version": 99}), "version 99")
    fails("x.json", json.dumps({**good, "path": [[[0.2, None, 0.0]]] * 3}), "not finite")
    fails("x.json", json.dumps({**good, "path": [[0.2, 0.0, 0.0]]}), "shape")
    fails("x.json", json.dumps({**good, "times": [0.0]}), "times must have shape")
    with pytest.raises(ResultFileError, match="cannot read"):
        load_result(tmp_path / "missing.json", scene)


def test_an_empty_path_is_read_and_a_changed_scene_is_warned_about(tmp_path, caplog):
    path = scene_file(tmp_path, "one")
    scene = load_scene(path)
    empty = result_for(scene)
    empty = PlanResult(status=PlanStatus.SOLVER_FAILED, path=np.zeros((0, 1, 3)),
                       tip_positions=np.zeros((0, 3)), actuator_lengths=np.zeros((0, 3)),
                       efforts=np.zeros((0, len(empty.effort_names))),
                       effort_names=empty.effort_names)
    out = write_result(tmp_path / "empty.json", empty, scene)
    plan = load_result(out, scene)
    assert plan.path.shape == (0, 1, 3) and plan.status == "solver_failed"
    assert not caplog.records
    path.write_text(path.read_text().replace("name: one", "name: one-edited"))
    with caplog.at_level(logging.WARNING, logger="planner.show.result"):
        load_result(out, load_scene(path))
    assert "has changed since" in caplog.text
