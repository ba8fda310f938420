"""The straight line pushed clear (planner/guesses/pushed.py)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import yaml
from plan_scenes import SCENES

from planner import load_scene, plan, scene_from_dict
from planner.guesses.pushed import TIP_ROOM, pushed_line, waypoint_problem
from planner.guesses.straight import straight_line
from planner.nlp import PlannerWorkspace
from planner.nlp.ik import solve_ik
from planner.verification import verify


@pytest.fixture(scope="module")
def blocked() -> tuple[object, np.ndarray, PlannerWorkspace]:
    """scenes/cluttered-reach.yaml with a 25 mm ball placed on the straight line from the
    start to the IK's goal: at 90 % along the backbone of the configuration 60 % of the
    way (the straight line to that goal is clear without it)."""
    with open(SCENES / "cluttered-reach.yaml") as f:
        doc = yaml.safe_load(f)
    base = scene_from_dict(doc)
    ws = PlannerWorkspace()
    q_goal = solve_ik(base, ws, np.random.default_rng(0)).solutions[0]
    assert verify(base, straight_line(base.start, q_goal, 12)).accepted
    pts, _ = base.robot.backbone(0.4 * base.start + 0.6 * q_goal, 9)
    pts = np.asarray(pts).reshape(-1, 3)
    centre = pts[int(0.9 * (len(pts) - 1))]
    doc["obstacles"] = [*doc["obstacles"], {"name": "blocker", "kind": "sphere",
                                             "radius": 0.025, "position": centre.tolist()}]
    return scene_from_dict(doc), q_goal, ws


def test_a_blocked_straight_line_pushed_clear_is_accepted(blocked) -> None:
    scene, q_goal, ws = blocked
    K = scene.planner.waypoints
    line = straight_line(scene.start, q_goal, K)
    v_line = verify(scene, line)
    assert not v_line.accepted
    assert any("blocker" in v.detail for v in v_line.violations)
    path = pushed_line(scene, ws, q_goal, K, np.random.default_rng(0))
    assert path is not None and path.shape == (K, scene.robot.n_sections, 3)
    np.testing.assert_array_equal(path[0], scene.start)
    np.testing.assert_array_equal(path[-1], q_goal)
    assert verify(scene, path).accepted
    # every waypoint's tip stays within the room of the straight line's tip there (the
    # line's tips from the convex combination of the ends, not from the module)
    room = TIP_ROOM * sum(sec.length[1] for sec in scene.robot.sections)
    for k in range(K):
        t = k / (K - 1)
        q_line = (1 - t) * scene.start + t * q_goal
        gap = np.linalg.norm(scene.robot.tip_transform(path[k])[:3, 3]
                             - scene.robot.tip_transform(q_line)[:3, 3])
        assert gap <= room + 1e-9
    # and the path was pushed: some waypoint left the straight line
    assert np.max(np.abs(path - line)) > 1e-3


def test_the_plan_takes_the_pushed_line_and_without_it_the_nlp(blocked) -> None:
    scene, _, ws = blocked
    pushed = plan(scene, workspace=ws, use_ompl=False, use_leader=False, time_limit=60.0)
    assert pushed.success and pushed.seed == "pushed", pushed.message
    assert pushed.timings["trajectory_solves"] == 0 and pushed.iterations is None
    assert verify(scene, pushed.path).accepted
    nlp = plan(scene, workspace=ws, use_ompl=False, use_leader=False, use_pushed=False,
               time_limit=60.0)
    assert nlp.success and nlp.seed is not None and nlp.seed.startswith("nlp:straight"), \
        nlp.message
    assert nlp.timings["trajectory_solves"] >= 1
    assert verify(scene, nlp.path).accepted


def test_a_clear_straight_line_stays_where_it_is() -> None:
    scene = load_scene(SCENES / "cluttered-reach.yaml")
    ws = PlannerWorkspace()
    q_goal = solve_ik(scene, ws, np.random.default_rng(0)).solutions[0]
    line = straight_line(scene.start, q_goal, 12)
    assert verify(scene, line).accepted
    path = pushed_line(scene, ws, q_goal, 12, np.random.default_rng(0))
    assert path is not None
    np.testing.assert_allclose(path, line, atol=1e-6)


def test_no_pushed_line_for_a_wrap_goal() -> None:
    scene = load_scene(SCENES / "wrap-pole.yaml")
    assert waypoint_problem(scene) is None
    assert pushed_line(scene, PlannerWorkspace(), scene.start, 5,
                       np.random.default_rng(0), deadline=math.inf) is None


def test_a_deadline_already_past_gives_no_line_and_starts_no_solve(blocked, monkeypatch):
    import planner.guesses.pushed as pushed

    scene, q_goal, ws = blocked
    results = []

    def recorded(*args, **kwargs):
        results.append(solve_ik(*args, **kwargs))
        return results[-1]

    monkeypatch.setattr(pushed, "solve_ik", recorded)
    assert pushed_line(scene, ws, q_goal, scene.planner.waypoints, np.random.default_rng(0),
                       deadline=time.perf_counter() - 1.0) is None
    assert results and all(r.solves == 0 and not r.found for r in results)
