"""Trajectory outputs and their timing (planner/output/trajectory.py), and the ``actuation.speed``
field."""

from __future__ import annotations

import csv
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest
from plan_scenes import one_section_yaml, write_scene

from kinematics.statics import effort_layout
from planner.output import trajectory as output
from planner.output.trajectory import (
    DEFAULT_SPEED,
    NPZ_KEYS,
    OutputFormatError,
    result_document,
    time_parameterise,
    write_result,
)
from planner.result import PlanResult, PlanStatus
from planner.scene.model import Scene, SceneError, load_scene
from planner.scene.schema import scene_schema

# Two sections in cm: cables with a speed of 2 cm/s, chambers without one (the default),
# and a central chamber on the first section.
SCENE = """\
version: 1
name: timed
units: {length: cm}
robot:
  sections:
    - length: {min: 10, max: 30}
      diameter: 4
      actuation: {kind: cables, count: 3, offset: 1.5, speed: 2, tension: {min: 0, max: 60}}
      stiffness: {bending: 0.05, axial: 200.0, rest_length: 20}
      pressure: {min: 0, max: 100000, area: 0.0004}
    - length: {min: 10, max: 30}
      diameter: 4
      actuation:
        kind: chambers
        count: 4
        offset: 1.2
        pressure: {min: 0, max: 200000, area: 0.0001}
      stiffness: {bending: 0.05, axial: 200.0, rest_length: 20}
start:
  - {length: 20}
  - {length: 20}
goal: {kind: reach, position: [10, 0, 30]}
"""

CABLES_ONLY = one_section_yaml("[0.1, 0, 0.2]", speed="0.01")


@pytest.fixture
def scene_file(tmp_path: Path) -> Path:
    return write_scene(tmp_path, SCENE, "timed.yaml")


@pytest.fixture
def scene(scene_file: Path) -> Scene:
    return load_scene(scene_file)


def make_result(scene: Scene, k: int = 5, status: PlanStatus = PlanStatus.SOLVED
                ) -> PlanResult:
    """A result whose arrays are computed from the scene's robot: a path from the start that
    bends and extends both sections."""
    robot = scene.robot
    start = np.array(scene.start)
    end = start + np.array([[0.02, 2.0, -1.0], [-0.01, 0.5, 3.0]])
    t = np.linspace(0.0, 1.0, k)[:, None, None]
    path = start + t * (end - start)
    T = robot.tip_transform(path)
    layout = effort_layout(robot)
    efforts = np.arange(k * len(layout.names), dtype=float).reshape(k, -1) + 0.5
    efforts[0, 0] = math.nan  # an unknown effort survives every format
    return PlanResult(status=status, path=path, tip_positions=T[:, :3, 3],
                      actuator_lengths=robot.actuator_lengths(path), efforts=efforts,
                      effort_names=layout.names, min_clearance=0.012, min_tension=0.5,
                      seed="straight", timings={"solve": 1.25, "total": 2.5}, iterations=17,
                      solver_status="Solve_Succeeded")


# ---- the speed field ----
def test_speed_is_read_in_the_scene_unit(scene: Scene):
    cables, chambers = (sec.actuation for sec in scene.robot.sections)
    assert cables.speed == pytest.approx(0.02)  # 2 cm/s
    assert chambers.speed is None


@pytest.mark.parametrize("value", [0, -1, "fast"])
def test_speed_must_be_a_positive_number(tmp_path: Path, value: object):
    path = tmp_path / "bad.yaml"
    path.write_text(CABLES_ONLY.replace("speed: 0.01", f"speed: {value}"))
    with pytest.raises(SceneError, match=r"actuation\.speed"):
        load_scene(path)


def test_schema_documents_speed_and_its_default():
    section = scene_schema()["properties"]["robot"]["properties"]["sections"]["items"]
    speed = section["properties"]["actuation"]["properties"]["speed"]
    assert speed["exclusiveMinimum"] == 0
    assert f"{DEFAULT_SPEED} m/s" in speed["description"]


# ---- timing ----
def test_two_waypoint_duration_is_the_largest_cable_change_over_the_speed(tmp_path: Path):
    path = tmp_path / "cables.yaml"
    path.write_text(CABLES_ONLY)
    robot = load_scene(path).robot
    q0 = np.array([[0.20, 0.0, 0.0]])
    q1 = np.array([[0.22, 3.0, -2.0]])
    change = np.max(np.abs(robot.actuator_lengths(q1) - robot.actuator_lengths(q0)))
    times = time_parameterise(robot, np.stack([q0, q1]))
    assert times[0] == 0.0
    assert times[1] == pytest.approx(change / 0.01, rel=1e-12)


def test_the_slowest_actuator_sets_each_segment(scene: Scene):
    robot = scene.robot
    result = make_result(scene, k=4)
    speeds = [0.02] * 3 + [DEFAULT_SPEED] * 4
    expected = [0.0]
    for a, b in zip(result.path[:-1], result.path[1:], strict=True):
        la, lb = robot.actuator_lengths(a), robot.actuator_lengths(b)
        need = [abs(y - x) / v for x, y, v in zip(la, lb, speeds, strict=True)]
        need.append(abs(b[0, 0] - a[0, 0]) / 0.02)  # section 1's central chamber: length s
        expected.append(expected[-1] + max(need))
    times = time_parameterise(robot, result.path)
    np.testing.assert_allclose(times, expected, rtol=1e-12)
    assert np.all(np.diff(times) > 0)
    # replaying lengths linearly in time keeps every actuator at or under its speed
    rates = np.abs(np.diff(result.actuator_lengths, axis=0)) / np.diff(times)[:, None]
    assert np.all(rates <= np.array(speeds) * (1 + 1e-9))


def test_a_pure_extension_is_limited_by_the_central_chamber(scene: Scene):
    robot = scene.robot
    q0 = np.array(scene.start)
    q1 = q0.copy()
    q1[0, 0] += 0.01  # straight sections: cables and the chamber all lengthen 1 cm
    times = time_parameterise(robot, np.stack([q0, q1]))
    assert times[1] == pytest.approx(0.01 / 0.02)


def test_a_path_that_stands_still_takes_no_time(scene: Scene):
    q = np.array(scene.start)
    np.testing.assert_array_equal(time_parameterise(scene.robot, np.stack([q, q, q])),
                                  [0.0, 0.0, 0.0])
    assert time_parameterise(scene.robot, np.zeros((0, 2, 3))).shape == (0,)
    with pytest.raises(ValueError, match="path must be"):
        time_parameterise(scene.robot, np.zeros((3, 1, 3)))


# ---- writers ----
def test_json_round_trips_with_versions_and_the_scene_hash(scene: Scene, scene_file: Path,
                                                           tmp_path: Path):
    result = make_result(scene)
    out = write_result(tmp_path / "plan.json", result, scene)
    doc = json.loads(out.read_text())
    assert doc["scene"] == {"name": "timed", "file": str(scene_file),
                            "sha256": hashlib.sha256(scene_file.read_bytes()).hexdigest()}
    assert set(output.VERSIONED_PACKAGES) <= set(doc["versions"])
    for name in ("tentacle-planner", "numpy", "casadi"):
        assert doc["versions"][name], name
    assert doc["versions"]["numpy"] == np.__version__
    assert (doc["status"], doc["success"], doc["seed"]) == ("solved", True, "straight")
    assert doc["timings"] == {"solve": 1.25, "total": 2.5}
    assert doc["waypoints"] == 5
    times = time_parameterise(scene.robot, result.path)
    np.testing.assert_allclose(doc["times"], times)
    assert doc["duration"] == pytest.approx(times[-1])
    np.testing.assert_allclose(doc["path"], result.path)
    np.testing.assert_allclose(doc["tip"]["positions"], result.tip_positions)
    np.testing.assert_allclose(doc["tip"]["rotations"],
                               scene.robot.tip_transform(result.path)[:, :3, :3])
    np.testing.assert_allclose(doc["actuator_lengths"], result.actuator_lengths)
    assert [a["name"] for a in doc["actuators"]] == scene.robot.actuator_names()
    assert [a["kind"] for a in doc["actuators"]] == ["cable"] * 3 + ["chamber"] * 4
    assert [a["speed"] for a in doc["actuators"]] == pytest.approx([0.02] * 3 + [0.05] * 4)
    efforts = np.array(doc["efforts"]["values"], dtype=float)  # null -> nan
    np.testing.assert_allclose(efforts, result.efforts)
    assert doc["efforts"]["names"] == list(result.effort_names)
    assert doc["efforts"]["units"] == ["N"] * 3 + ["Pa"] * 5
    assert doc["tensions"]["names"] == [f"section 1 cable {i}" for i in (1, 2, 3)]
    np.testing.assert_allclose(np.array(doc["tensions"]["values"], float), result.efforts[:, :3])
    assert doc["pressures"]["names"][-1] == "section 1 central chamber"
    np.testing.assert_allclose(doc["pressures"]["values"], result.efforts[:, 3:])


def test_csv_round_trips(scene: Scene, tmp_path: Path):
    result = make_result(scene)
    path = tmp_path / "plan.CSV"  # the extension is case-insensitive
    write_result(path, result, scene)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    names = scene.robot.actuator_names()
    assert header == (["time", "s1", "kx1", "ky1", "s2", "kx2", "ky2", "tip_x", "tip_y", "tip_z"]
                      + [f"length: {n}" for n in names]
                      + [f"effort: {n} [{u}]" for n, u in zip(
                          result.effort_names, ["N"] * 3 + ["Pa"] * 5, strict=True)])
    assert body.shape == (5, len(header))
    np.testing.assert_array_equal(body[:, 0], time_parameterise(scene.robot, result.path))
    np.testing.assert_array_equal(body[:, 1:7], result.path.reshape(5, 6))
    np.testing.assert_array_equal(body[:, 7:10], result.tip_positions)
    np.testing.assert_array_equal(body[:, 10:17], result.actuator_lengths)
    np.testing.assert_array_equal(body[:, 17:], result.efforts)  # exact, nan included


def test_npz_round_trips_without_pickle(scene: Scene, scene_file: Path, tmp_path: Path):
    result = make_result(scene)
    path = write_result(tmp_path / "plan.npz", result, scene)
    assert path.exists() and not (tmp_path / "plan.npz.npz").exists()
    with np.load(path, allow_pickle=False) as z:
        assert set(z.files) == set(NPZ_KEYS)
        np.testing.assert_array_equal(z["times"], time_parameterise(scene.robot, result.path))
        np.testing.assert_array_equal(z["path"], result.path)
        np.testing.assert_array_equal(z["tip_positions"], result.tip_positions)
        np.testing.assert_allclose(z["tip_rotations"],
                                   scene.robot.tip_transform(result.path)[:, :3, :3])
        np.testing.assert_array_equal(z["actuator_lengths"], result.actuator_lengths)
        np.testing.assert_array_equal(z["efforts"], result.efforts)
        assert list(z["actuator_names"]) == scene.robot.actuator_names()
        assert list(z["effort_names"]) == list(result.effort_names)
        assert list(z["effort_units"]) == ["N"] * 3 + ["Pa"] * 5
        np.testing.assert_allclose(z["actuator_speeds"], [0.02] * 3 + [0.05] * 4)
        assert (str(z["status"]), bool(z["success"]), str(z["seed"])) == (
            "solved", True, "straight")
        assert str(z["scene_name"]) == "timed"
        assert str(z["scene_sha256"]) == hashlib.sha256(scene_file.read_bytes()).hexdigest()
        assert json.loads(str(z["versions"]))["numpy"] == np.__version__
        assert json.loads(str(z["document"]))["waypoints"] == 5


@pytest.mark.parametrize("ext", [".json", ".csv", ".npz"])
def test_a_result_without_a_path_is_written_too(scene: Scene, tmp_path: Path, ext: str):
    n = scene.robot.n_sections
    result = PlanResult(status=PlanStatus.SOLVER_FAILED, path=np.zeros((0, n, 3)),
                        tip_positions=np.zeros((0, 3)), actuator_lengths=np.zeros((0, 7)),
                        efforts=np.zeros((0, 0)))
    path = write_result(tmp_path / f"none{ext}", result, scene)
    assert path.stat().st_size > 0
    doc = result_document(result, scene)
    assert (doc["status"], doc["waypoints"], doc["times"], doc["duration"]) == (
        "solver_failed", 0, [], 0.0)


@pytest.mark.parametrize("name", ["plan.txt", "plan", "plan.json.gz"])
def test_an_unknown_extension_is_refused_before_writing(scene: Scene, tmp_path: Path,
                                                        name: str):
    with pytest.raises(OutputFormatError, match=r"unknown output format.*\.json, \.csv, \.npz"):
        write_result(tmp_path / name, make_result(scene), scene)
    assert not (tmp_path / name).exists()
