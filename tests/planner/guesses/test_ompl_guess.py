"""OMPL initial guesses (planner.guesses.ompl_guess): validity, exact ends, determinism, errors.

The scene: a two-section cable arm (no stiffness, so no statics) standing straight up, a
goal bent to +y, and a ball placed where the straight configuration-space line passes
(at the tip of its midpoint), so the straight line collides and OMPL has to go around.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest

from planner.geometry.world import CollisionWorld
from planner.guesses.ompl_guess import InvalidEndpointError, ompl_path, ompl_solve
from planner.scene.model import Scene, scene_from_dict

GOAL = np.array([[0.16, 0.0, 6.0], [0.16, 0.0, 6.0]])
WAYPOINTS = 12


def _scene(ball: list[float]) -> Scene:
    def sec(d: float, off: float) -> dict:
        return {"length": {"min": 0.10, "max": 0.30}, "diameter": d,
                "actuation": {"kind": "cables", "count": 3, "offset": off, "angle": 0,
                              "tension": {"min": 0, "max": 60}}}
    return scene_from_dict({
        "version": 1, "name": "ball-in-the-way",
        "robot": {"base": {"position": [0, 0, 0]}, "sections": [sec(0.04, 0.015),
                                                                sec(0.03, 0.011)]},
        "start": [{"length": 0.2}, {"length": 0.2}],
        "obstacles": [{"name": "ball", "kind": "sphere", "radius": ball[3],
                       "position": ball[:3]}],
        "goal": {"kind": "reach", "position": [0.0, 0.22, 0.16]}})


@pytest.fixture(scope="module")
def scene() -> Scene:
    probe = _scene([5.0, 5.0, 5.0, 0.01])
    mid = probe.start + 0.5 * (GOAL - probe.start)
    tip = probe.robot.tip_transform(mid)[:3, 3]
    return _scene([*map(float, tip), 0.04])


@pytest.fixture(scope="module")
def solved(scene: Scene) -> np.ndarray:
    path = ompl_path(scene, GOAL, seed=1, time_limit=8.0, waypoints=WAYPOINTS)
    assert path is not None
    return path


def _dense(path: np.ndarray, per_segment: int = 25) -> list[np.ndarray]:
    return [a + t * (b - a) for a, b in itertools.pairwise(path)
            for t in np.linspace(0.0, 1.0, per_segment)]


def test_straight_line_collides(scene: Scene) -> None:
    world = CollisionWorld.from_shapes(scene.obstacles)
    line = np.array([scene.start, GOAL])
    assert any(world.in_collision(scene.robot, q) for q in _dense(line, 60))


def test_path_ends_shape_and_validity(scene: Scene, solved: np.ndarray) -> None:
    robot = scene.robot
    assert solved.shape == (WAYPOINTS, 2, 3)
    np.testing.assert_array_equal(solved[0], scene.start)
    np.testing.assert_array_equal(solved[-1], GOAL)
    world = CollisionWorld.from_shapes(scene.obstacles)
    for q in solved:
        assert robot.limit_violations(q) == []
        assert world.min_distance(robot, q).distance >= scene.planner.clearance * 0.9
    for q in _dense(solved):
        assert not world.in_collision(robot, q)
        assert robot.limit_violations(q) == []


def test_deterministic_per_seed(scene: Scene, solved: np.ndarray) -> None:
    """The same seed gives the identical path (to the bit); seed 2 another one (RRTConnect
    goes round the ball another way: the paths differ by 9 /m in a curvature, on every
    run measured)."""
    again = ompl_path(scene, GOAL, seed=1, time_limit=8.0, waypoints=WAYPOINTS)
    assert again is not None
    assert np.array_equal(again, solved)
    other = ompl_path(scene, GOAL, seed=2, time_limit=8.0, waypoints=WAYPOINTS)
    assert other is not None and other.shape == solved.shape
    assert not np.array_equal(other, solved)
    np.testing.assert_array_equal(other[[0, -1]], solved[[0, -1]])  # the same two ends


def test_goal_in_obstacle_raises_fast(scene: Scene) -> None:
    tip = scene.robot.tip_transform(GOAL)[:3, 3]
    blocked = _scene([*map(float, tip), 0.03])  # the ball swallows the goal's tip
    t = time.perf_counter()
    with pytest.raises(InvalidEndpointError) as err:
        ompl_path(blocked, GOAL, seed=0, time_limit=2.0, waypoints=5)
    assert err.value.which == "goal" and isinstance(err.value, ValueError)
    assert time.perf_counter() - t < 2.0


def test_unknown_and_refused_planner(scene: Scene) -> None:
    with pytest.raises(ValueError, match="RRTConnect"):
        ompl_path(scene, GOAL, seed=0, time_limit=1.0, planner_name="NoSuchPlanner",
                  waypoints=5)
    with pytest.raises(ValueError, match="deadlock"):
        ompl_path(scene, GOAL, seed=0, time_limit=1.0, planner_name="PRM", waypoints=5)


def test_asymptotically_optimal_planner_valid_path(scene: Scene) -> None:
    res = ompl_solve(scene, GOAL, seed=3, time_limit=8.0, planner_name="BITstar",
                     waypoints=WAYPOINTS, anytime_iterations=300)
    assert res.path is not None, res.status
    world = CollisionWorld.from_shapes(scene.obstacles)
    np.testing.assert_array_equal(res.path[0], scene.start)
    np.testing.assert_array_equal(res.path[-1], GOAL)
    for q in _dense(res.path):
        assert not world.in_collision(scene.robot, q)
    assert res.total_time < 8.0 + 5.0


def test_remembered_clear_configurations_keep_the_verdicts() -> None:
    """Validity skips FCL near configurations it found clear (by the displacement bound):
    along dense lines from octarm's start past its vehicle, wall and barrel, every verdict
    and reason is the one of the same test asking FCL every time."""
    from planner.guesses.ompl_guess import Validity
    from planner.scene.model import load_scene

    sc = load_scene("scenes/octarm.yaml")
    rng = np.random.default_rng(3)
    q0 = np.array(sc.start)
    states = []
    for _ in range(4):
        q1 = q0.copy()
        q1[:, 1:] += rng.uniform(-4.0, 4.0, (q0.shape[0], 2))
        states += list(np.linspace(q0, q1, 200))
    remembering, asking = Validity(sc), Validity(sc)
    asking.REMEMBERED = 0
    verdicts = [remembering.reasons(q) for q in states]
    assert verdicts == [asking.reasons(q) for q in states]
    assert any(verdicts) and not all(verdicts)  # both outcomes
    assert remembering.fcl_queries < asking.fcl_queries / 2


def _wrap_pole(pole_radius: float, sections: list[int]) -> Scene:
    import yaml

    with open("scenes/wrap-pole.yaml") as f:
        spec = yaml.safe_load(f)
    pole = next(o for o in spec["obstacles"] if o["name"] == "pole")
    pole["radius"] = pole_radius
    spec["goal"]["sections"] = sections
    return scene_from_dict(spec)


def test_a_wrap_goal_may_touch_its_object_as_verify_allows() -> None:
    """A goal of the example wrap that verify accepts (the IK's: its wrapping sections
    0-4 mm off the pole by :func:`wrap_measures`) is valid for OMPL too, as far as the pole
    goes; with a pole 6 mm thicker, all sections wrapping, they enter it (invalid); with only
    section 3 wrapping, section 2 (now bound to the clearance) is too near."""
    from planner.geometry.sdf import signed_distance
    from planner.guesses.ompl_guess import Validity
    from planner.nlp import PlannerWorkspace
    from planner.nlp.ik import goal_problems, solve_ik
    from planner.verification import wrap_measures

    sc = _wrap_pole(0.05, [2, 3])
    ik = solve_ik(sc, PlannerWorkspace(), np.random.default_rng(0))
    assert ik.found
    q = ik.solutions[0]
    assert goal_problems(sc, q) is None  # verify's verdict
    angle, gap = wrap_measures(sc, q)
    assert 0.0 < gap <= 0.004 and abs(angle) >= math.radians(300)
    assert not [r for r in Validity(sc).reasons(q) if "pole" in r]
    # every section wrapping a pole 6 mm thicker: they enter it by more than the chain's
    # inflation (1 mm), which is all a wrapping section's chain may overlap
    thick = _wrap_pole(0.056, [1, 2, 3])
    pts, _ = thick.robot.backbone(q, 50)  # independent: the backbone's own distance
    body = signed_distance(thick.obstacle("pole"), pts[0]) - thick.robot.sections[0].diameter / 2
    assert body.min() < -0.002
    assert any("section 1 is inside the wrapped pole" in r for r in Validity(thick).reasons(q))
    one = _wrap_pole(0.05, [3])
    assert any("section 2 is below the clearance from the wrapped pole" in r
               for r in Validity(one).reasons(q))


def test_a_wrap_goal_is_planned_to_its_pre_wrap_and_curled_onto() -> None:
    """For a wrap goal OMPL plans to the goal configuration's held pre-wrap (clear of the
    object), and the candidate curls from there onto the goal configuration."""
    from plan_scenes import SCENES

    from planner import load_scene
    from planner.context import PlanContext
    from planner.guesses.curl import CURL_STEPS
    from planner.guesses.ompl_guess import OmplGuesses
    from planner.nlp import PlannerWorkspace, SolverOptions
    from planner.options import PlanOptions

    scene = load_scene(f"{SCENES}/wrap-pole.yaml")
    q_goal = np.array([[0.2, 1.0, 0.0], [0.15, 20.0, 0.0], [0.15, 20.0, 0.0]])
    workspace = PlannerWorkspace(SolverOptions())
    options = PlanOptions().resolved(scene.planner.seed, 10.0, WAYPOINTS)
    ctx = PlanContext.create(scene, options, workspace, time.perf_counter()).with_goal(
        q_goal, 1.0, 1.0)
    targets = []

    def to_target(scene_, target, *, seed, time_limit, planner_name, waypoints):
        targets.append(np.array(target))
        return np.linspace(scene_.start, target, waypoints)

    cands = list(itertools.islice(OmplGuesses(to_target).propose(ctx), 1))
    # the target is the goal with the wrapping sections' curvature scaled by a curl step
    target = targets[0]
    np.testing.assert_array_equal(target[0], q_goal[0])
    np.testing.assert_array_equal(target[:, 0], q_goal[:, 0])
    scale = target[1, 1] / q_goal[1, 1]
    assert any(abs(scale - c) < 1e-12 for c in CURL_STEPS)
    np.testing.assert_allclose(target[1:, 1:], scale * q_goal[1:, 1:], rtol=1e-12)
    path = cands[0].path
    assert path.shape == (WAYPOINTS, 3, 3)
    np.testing.assert_array_equal(path[0], scene.start)
    np.testing.assert_array_equal(path[-1], q_goal)
