"""Follow-the-leader guesses (planner/guesses/leader.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from plan_scenes import STIFFNESS, cable_section, one_section

from planner import scene_from_dict
from planner.guesses.leader import (
    FRACTIONS,
    TOLERANCE,
    leader_guess,
    leader_targets,
    resample,
    through_held,
)
from planner.nlp import PlannerWorkspace, Scaling


def _scene(goal: list[float] | None = None) -> object:
    doc = one_section(goal or [0.05, 0.0, 0.18])
    doc["goal"].update({"direction": [1, 0, 0], "direction_tolerance": 30})
    return scene_from_dict(doc)


def test_targets_lie_on_the_goal_arc_at_its_length_fractions() -> None:
    # one arc in the x-z plane: s = 0.24 m, kappa = 5 /m; at arc length a its point is
    # ((1 - cos(kappa a)) / kappa, 0, sin(kappa a) / kappa), its tangent (sin, 0, cos)
    scene = _scene()
    s, kappa = 0.24, 5.0
    targets = leader_targets(scene, np.array([[s, kappa, 0.0]]))
    assert len(targets) == len(FRACTIONS)
    for f, (p, d) in zip(FRACTIONS, targets, strict=True):
        a = kappa * f * s
        # the samples' chords are shorter than the arc: points within a chord's sagitta
        np.testing.assert_allclose(p, [(1 - math.cos(a)) / kappa, 0.0, math.sin(a) / kappa],
                                   atol=2e-4)
        np.testing.assert_allclose(d, [math.sin(a), 0.0, math.cos(a)], atol=2e-3)
        assert np.linalg.norm(d) == pytest.approx(1.0)


def test_resample_is_even_in_normalised_coordinates_and_keeps_the_ends() -> None:
    scene = _scene()
    configs = [np.array([[0.2, 0.0, 0.0]]), np.array([[0.25, 2.0, 0.0]]),
               np.array([[0.2, 6.0, 1.0]])]
    path = resample(scene, configs, 9)
    assert path.shape == (9, 1, 3)
    np.testing.assert_array_equal(path[0], configs[0])
    np.testing.assert_array_equal(path[-1], configs[-1])
    Z = Scaling.of(scene.robot).to_z(path).reshape(9, -1)
    Zc = Scaling.of(scene.robot).to_z(np.array(configs)).reshape(3, -1)
    legs = np.linalg.norm(np.diff(Zc, axis=0), axis=1)
    du = legs.sum() / 8
    steps = np.linalg.norm(np.diff(Z, axis=0), axis=1)
    # even in length along the polyline: every step is du, but the one cutting the corner
    assert np.sum(~np.isclose(steps, du, rtol=1e-9)) <= 1
    assert np.all(steps <= du * (1 + 1e-9))
    # every sample lies on one of the two legs
    for z in Z:
        on = [np.linalg.norm((z - Zc[k]) - np.clip(np.dot(z - Zc[k], Zc[k + 1] - Zc[k])
                                                   / legs[k] ** 2, 0, 1) * (Zc[k + 1] - Zc[k]))
              for k in range(2)]
        assert min(on) < 1e-12


def test_the_guess_leads_the_tip_along_the_goal_backbone() -> None:
    from kinematics import Robot

    section = cable_section(stiffness={**STIFFNESS, "axial": 3000.0})
    q_goal = np.array([[0.18, 4.0, 0.0], [0.18, 4.0, 0.0]])  # held by the cables
    T = Robot.from_dict({"sections": [section, section]}).tip_transform(q_goal)
    scene = scene_from_dict({
        "version": 1, "name": "lead", "robot": {"sections": [section, section]},
        "start": [{"length": 0.195}, {"length": 0.195}],
        "goal": {"kind": "reach", "position": T[:3, 3].tolist(),
                 "direction": T[:3, 2].tolist()}})
    path = leader_guess(scene, PlannerWorkspace(), q_goal, 12, np.random.default_rng(0),
                        deadline=math.inf)
    assert path is not None and path.shape == (12, 2, 3)
    np.testing.assert_array_equal(path[0], scene.start)
    np.testing.assert_array_equal(path[-1], q_goal)
    # the tip passes within the leader tolerance of most leader points (those whose IK
    # found a configuration); the straight line passes none of them
    def passed(p: np.ndarray) -> int:
        tips = scene.robot.tip_transform(resample(scene, list(p), 400))[:, :3, 3]
        return sum(np.min(np.linalg.norm(tips - x, axis=1)) <= TOLERANCE + 1e-6
                   for x, _ in leader_targets(scene, q_goal))

    assert passed(path) >= 3
    assert passed(np.stack([scene.start, q_goal])) == 0


def test_no_guess_for_a_wrap_goal() -> None:
    from planner import load_scene

    scene = load_scene("scenes/wrap-pole.yaml")
    assert leader_guess(scene, PlannerWorkspace(), scene.start, 5,
                        np.random.default_rng(0), deadline=math.inf) is None


class _LengthStatics:
    """Holds a configuration iff its first section is at least ``shortest`` long."""

    def __init__(self, shortest: float) -> None:
        self.shortest = shortest

    def unheld(self, qs: np.ndarray) -> list[tuple[int, None]]:
        return [(i, None) for i, q in enumerate(qs) if q[0, 0] < self.shortest]


def test_through_held_takes_the_first_via_held_all_along_else_the_best() -> None:
    scene = _scene()  # starts straight at 0.19 m
    start, goal = np.asarray(scene.start, float), np.array([[0.25, 2.0, 0.0]])
    vias = [np.array([[s, 1.0, 0.0]]) for s in (0.12, 0.16, 0.2, 0.22)]

    def through(via: np.ndarray) -> np.ndarray:
        return resample(scene, [start, via, goal], 9)

    # held from 0.18 m: the vias at 0.12 and 0.16 m leave it, 0.2 m is the first held
    np.testing.assert_array_equal(through_held(scene, vias, goal, 9, _LengthStatics(0.18)),
                                  through(vias[2]))
    # of the vias at 0.12 and 0.16 m, held from 0.18 m, neither is held all along: the
    # polyline dips below 0.18 m for 0.12 of its 0.20 m of length through 0.12 m, for 0.04
    # of 0.12 m through 0.16 m, so the 0.16 m via keeps the most samples held
    np.testing.assert_array_equal(
        through_held(scene, vias[:2], goal, 9, _LengthStatics(0.18)), through(vias[1]))
    # no statics: the first via
    np.testing.assert_array_equal(through_held(scene, vias, goal, 9, None), through(vias[0]))
