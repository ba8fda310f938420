"""Curling onto the object through the pre-wrap (planner/guesses/curl.py)."""

from __future__ import annotations

import numpy as np
from plan_scenes import SCENES

from kinematics import Statics
from planner import load_scene
from planner.guesses.curl import CURL_STEPS, curl_in, curled_onto, held_pre_wrap, pre_wrap


def _scene_and_goal() -> tuple[object, np.ndarray, float]:
    """The example wrap (sections 2 and 3 wrap) with a goal built by hand: section 1 bent
    a little in the x-z plane, sections 2 and 3 on one circle of radius ``R`` in that
    plane (the same curvature vector); ``R``."""
    scene = load_scene(f"{SCENES}/wrap-pole.yaml")
    R = 0.05
    q = np.array([[0.2, 1.0, 0.0], [0.15, 1.0 / R, 0.0], [0.15, 1.0 / R, 0.0]])
    return scene, q, R


def _circle_centre(scene: object, q: np.ndarray) -> np.ndarray:
    """Centre (3,) of the circle through three backbone points of ``q``'s sections 2 and
    3 (the circumcentre of the triangle)."""
    pts = np.asarray(scene.robot.backbone(q, 33)[0])[1:].reshape(-1, 3)
    a, b, c = pts[0], pts[len(pts) // 3], pts[2 * len(pts) // 3]
    ab, ac = b - a, c - a
    n = np.cross(ab, ac)
    return a + (np.cross(n, ab) * (ac @ ac) + np.cross(ac, n) * (ab @ ab)) / (2 * (n @ n))


def _the_curl(scene: object, path: np.ndarray, q: np.ndarray, waypoints: int, least: int,
              lowest: float) -> list[tuple[np.ndarray, float]]:
    """The waypoints of ``path`` on the curl to ``q`` (section 1 and every length as the
    goal's) with their curvature scale, checked: the path runs from the start to ``q``
    through ``waypoints`` waypoints, at least ``least`` on the curl, each a scale in
    ``[lowest, 1]`` of the goal's wrapping curvature."""
    assert path.shape == (waypoints, 3, 3)
    np.testing.assert_array_equal(path[0], scene.start)
    np.testing.assert_array_equal(path[-1], q)
    curl = [p for p in path if np.allclose(p[0], q[0]) and np.allclose(p[:, 0], q[:, 0])]
    assert len(curl) >= least
    out = []
    for p in curl:
        scale = p[1, 1] / q[1, 1]
        assert lowest - 1e-9 <= scale <= 1.0 + 1e-12
        np.testing.assert_allclose(p[1:, 1:], scale * q[1:, 1:], rtol=1e-9)
        out.append((p, scale))
    return out


def test_the_pre_wrap_scales_only_the_wrapping_sections_curvature() -> None:
    scene, q, _ = _scene_and_goal()
    pre = pre_wrap(q, scene.goal.sections, 0.4)
    np.testing.assert_array_equal(pre[0], q[0])
    np.testing.assert_array_equal(pre[:, 0], q[:, 0])
    np.testing.assert_allclose(pre[1:, 1:], 0.4 * q[1:, 1:], rtol=1e-15)


def test_the_curl_closes_in_on_the_goal_circle_without_crossing_it() -> None:
    """From the pre-wrap on, the wrapping sections' backbone keeps at least ``R`` from the
    centre of the goal's circle (a wider circle through the same point with the same
    tangent contains it), and ends on it."""
    scene, q, R = _scene_and_goal()
    pts = np.asarray(scene.robot.backbone(q, 33)[0])
    wrap_pts = pts[1:].reshape(-1, 3)
    centre = _circle_centre(scene, q)
    np.testing.assert_allclose(np.linalg.norm(wrap_pts - centre, axis=1), R, atol=1e-9)
    statics = Statics(scene.robot, scene.gravity, scene.payload_mass)
    path = curl_in(scene, q, 16, statics)
    for p, _ in _the_curl(scene, path, q, 16, 3, CURL_STEPS[0]):
        d = np.linalg.norm(np.asarray(scene.robot.backbone(p, 33)[0])[1:].reshape(-1, 3)
                           - centre, axis=1)
        assert d.min() >= R - 1e-9


def test_a_reach_goal_gets_no_curl() -> None:
    scene = load_scene(f"{SCENES}/octarm.yaml")
    q = np.asarray(scene.start, float)
    assert curl_in(scene, q, 12) is None


class _UnheldBelow:
    """A statics stand-in: a configuration is unheld when its wrapping sections' curvature
    is less than ``c`` of the goal's."""

    def __init__(self, q_goal: np.ndarray, c: float) -> None:
        self.q_goal, self.c = q_goal, c

    def unheld(self, qs: np.ndarray) -> list[int]:
        scale = np.asarray(qs)[:, 1, 1] / self.q_goal[1, 1]
        return [i for i, s in enumerate(scale) if s < self.c - 1e-12]


def test_the_held_pre_wrap_is_the_least_curled_whose_curl_is_held() -> None:
    scene, q, _ = _scene_and_goal()
    for c in (0.0, 0.45, 0.75):
        pre = held_pre_wrap(scene, q, _UnheldBelow(q, c))
        expected = next(s for s in CURL_STEPS if s >= c)
        np.testing.assert_allclose(pre, pre_wrap(q, scene.goal.sections, expected), rtol=0)
    # none held all along: the least unheld, the most curled
    pre = held_pre_wrap(scene, q, _UnheldBelow(q, 0.95))
    np.testing.assert_allclose(pre, pre_wrap(q, scene.goal.sections, CURL_STEPS[-1]), rtol=0)


def test_a_path_to_the_pre_wrap_is_curled_onto_the_goal() -> None:
    """A path from the start to the pre-wrap, then the curl: it starts at the start, ends
    at the goal, and its last waypoints lie on the curl (section 1 and every length as the
    goal's, the wrapping curvature between the pre-wrap's and the goal's)."""
    scene, q, _ = _scene_and_goal()
    pre = pre_wrap(q, scene.goal.sections, 0.5)
    to_pre = np.linspace(scene.start, pre, 12)
    path = curled_onto(scene, to_pre, q, 12)
    assert len(_the_curl(scene, path, q, 12, 2, 0.5)) >= 2
