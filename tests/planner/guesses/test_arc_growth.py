"""Growth along the goal's arc (planner/guesses/arc.py) and the single-arc IK start
(planner/nlp/ik_starts.py: single_arc)."""

from __future__ import annotations

import copy
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from plan_scenes import narrow_passage

from kinematics import Statics
from planner import plan, scene_from_dict
from planner.bench.certified.gen_robots import ROBOT
from planner.guesses.arc import arc_growth, is_single_arc
from planner.nlp import PlannerWorkspace
from planner.nlp.ik import solve_ik
from planner.nlp.ik_starts import single_arc
from planner.nlp.ik_starts import starts as start_stream
from planner.verification import verify


def _three(goal: list[float]) -> object:
    """The weightless three-section cable arm of the certified families (0.12-0.32 m each,
    rest 0.24 m, cable patterns turned 40 deg per section) reaching for ``goal``."""
    return scene_from_dict({
        "version": 1, "name": "three", "robot": copy.deepcopy(ROBOT),
        "start": [{"length": 0.23}] * 3,
        "goal": {"kind": "reach", "position": goal}})


def test_single_arc_is_the_circle_tangent_to_the_base_through_the_goal() -> None:
    # a circle of radius R in the base's x-z plane, tangent to z at the origin: the point
    # at turning angle th is (R (1 - cos th), 0, R sin th), reached after R th of arc
    R, th = 0.4, 1.4
    goal = [R * (1 - math.cos(th)), 0.0, R * math.sin(th)]
    scene = _three(goal)
    q = single_arc(scene)
    assert q is not None and is_single_arc(q)
    np.testing.assert_allclose(q[:, 1], 1.0 / R, rtol=1e-12)
    np.testing.assert_allclose(q[:, 2], 0.0, atol=1e-12)
    assert q[:, 0].sum() == pytest.approx(R * th, rel=1e-12)
    np.testing.assert_allclose(scene.robot.tip_transform(q)[:3, 3], goal, atol=1e-12)


def test_single_arc_turns_its_plane_towards_the_goal() -> None:
    R, th, phi = 0.5, 1.0, math.radians(130.0)
    r = R * (1 - math.cos(th))
    goal = [r * math.cos(phi), r * math.sin(phi), R * math.sin(th)]
    scene = _three(goal)
    q = single_arc(scene)
    assert q is not None
    np.testing.assert_allclose(q[0, 1:], [math.cos(phi) / R, math.sin(phi) / R], rtol=1e-12)
    np.testing.assert_allclose(scene.robot.tip_transform(q)[:3, 3], goal, atol=1e-12)


def test_no_single_arc_beyond_the_sections_lengths() -> None:
    # seed lengths 0.12 m to 0.97 of the rest length (cables only compress a section)
    assert single_arc(_three([0.0, 0.0, 0.71])) is None
    assert single_arc(_three([0.0, 0.0, 0.35])) is None
    assert single_arc(_three([0.0, 0.0, 0.6])) is not None


def test_is_single_arc_needs_one_curvature_vector() -> None:
    q = np.array([[0.2, 3.0, -1.0], [0.25, 3.0, -1.0], [0.1, 3.0, -1.0]])
    assert is_single_arc(q)
    q[2, 2] += 1e-3
    assert not is_single_arc(q)


def test_the_growth_slides_the_arm_along_the_goal_circle() -> None:
    R, th = 0.4, 1.4
    scene = _three([R * (1 - math.cos(th)), 0.0, R * math.sin(th)])
    q_goal = single_arc(scene)
    statics = Statics(scene.robot, scene.gravity, scene.payload_mass)
    path = arc_growth(scene, q_goal, 12, statics)
    assert path.shape == (12, 3, 3)
    np.testing.assert_array_equal(path[0], scene.start)
    np.testing.assert_array_equal(path[-1], q_goal)
    # the path ends growing at the goal's curvature: there only the lengths change, and
    # every backbone point lies on the circle of centre (R, 0, 0) in the x-z plane
    on_arc = np.all(np.abs(path[:, :, 1:] - q_goal[None, :, 1:]) < 1e-12, axis=(1, 2))
    first = int(np.argmax(on_arc))
    grow = path[first:]
    assert on_arc[first:].all() and len(grow) >= 3
    assert np.all(np.diff(grow[:, :, 0], axis=0) >= -1e-12)
    for q in grow:
        pts = np.asarray(scene.robot.backbone(q, 9)[0]).reshape(-1, 3)
        np.testing.assert_allclose(pts[:, 1], 0.0, atol=1e-12)
        np.testing.assert_allclose(np.hypot(pts[:, 0] - R, pts[:, 2]), R, atol=1e-9)
    # the arm grows by more than 5 cm along the arc, and every waypoint is held
    assert grow[0, :, 0].sum() < q_goal[:, 0].sum() - 0.05
    assert not statics.unheld(path)


def test_a_goal_that_is_not_one_arc_gets_no_growth() -> None:
    scene = _three([0.1, 0.0, 0.5])
    q = np.array([[0.2, 3.0, 0.0], [0.2, 1.0, 0.0], [0.2, 2.0, 0.0]])
    assert arc_growth(scene, q, 12) is None


def test_the_ik_takes_a_valid_single_arc_as_it_stands() -> None:
    """The second start (after the scene's own) is the single arc, judged as it stands:
    accepted, it is a goal exactly as built."""
    R, th = 0.4, 1.4
    scene = _three([R * (1 - math.cos(th)), 0.0, R * math.sin(th)])
    starts = itertools.islice(start_stream(scene, np.random.default_rng(0), None), 2)
    assert [(s.label, s.exact) for s in starts] == [("scene start", False), ("single arc", True)]
    res = solve_ik(scene, PlannerWorkspace(), np.random.default_rng(0), starts=2,
                   max_solutions=2)
    assert res.found
    assert any(np.array_equal(q, single_arc(scene)) for q in res.solutions)


def test_a_narrow_passage_is_threaded_by_the_growth(tmp_path: Path) -> None:
    """A certified narrow-passage problem (planner.bench.certified.gen_narrow: the goal
    through a square hole in a wall, its straight line blocked): planned by the growth
    along the goal's arc, which verify accepts as it stands."""
    scene = narrow_passage(tmp_path)
    result = plan(scene, use_ompl=False, time_limit=20.0)
    assert result.success, result.message
    assert result.seed == "arc"
    assert verify(scene, result.path).accepted
