"""Curling onto the object through the pre-wrap (planner/guesses/curl.py)."""

from __future__ import annotations

import numpy as np
from plan_scenes import SCENES

from kinematics import Statics
from planner import load_scene
from planner.guesses.curl import CURL_STEPS, curl_in, pre_wrap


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
    assert path.shape == (16, 3, 3)
    np.testing.assert_array_equal(path[0], scene.start)
    np.testing.assert_array_equal(path[-1], q)
    curl = [p for p in path if np.allclose(p[0], q[0]) and np.allclose(p[:, 0], q[:, 0])]
    assert len(curl) >= 3
    for p in curl:
        scale = p[1, 1] / q[1, 1]
        assert CURL_STEPS[0] - 1e-12 <= scale <= 1.0 + 1e-12
        np.testing.assert_allclose(p[1:, 1:], scale * q[1:, 1:], rtol=1e-9)
        d = np.linalg.norm(np.asarray(scene.robot.backbone(p, 33)[0])[1:].reshape(-1, 3)
                           - centre, axis=1)
        assert d.min() >= R - 1e-9


def test_a_reach_goal_gets_no_curl() -> None:
    scene = load_scene(f"{SCENES}/octarm.yaml")
    q = np.asarray(scene.start, float)
    assert curl_in(scene, q, 12) is None
