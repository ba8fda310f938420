"""End-to-end plans: success is re-judged by verify; failures are reported as such."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
import re

import numpy as np
import pytest
from plan_scenes import one_section

from planner.nlp.problems import PlannerWorkspace
from planner.pipeline import clearance_deficit, path_cost, plan, straight_line, tunnels
from planner.result import PlanStatus
from planner.scene.model import load_scene, scene_from_dict
from planner.verification.judge import VerifyOptions, ViolationKind, verify

SCENES = "scenes"


_one_section = one_section


def test_octarm_plan_is_verified() -> None:
    scene = load_scene(f"{SCENES}/octarm.yaml")
    result = plan(scene)
    assert result.success, result.message
    assert verify(scene, result.path).accepted
    assert result.path.shape == (scene.planner.waypoints, 3, 3)
    assert np.array_equal(result.path[0], scene.start)
    assert result.tip_error is not None and result.tip_error <= scene.goal.tolerance
    assert result.tip_positions.shape == (scene.planner.waypoints, 3)
    assert np.all(np.isfinite(result.efforts))
    assert result.seed is not None
    assert result.to_dict()["success"] is True


def test_wrap_pole_plan_is_verified_and_winds_far_enough() -> None:
    from planner.verification.judge import wrap_measures

    scene = load_scene(f"{SCENES}/wrap-pole.yaml")
    result = plan(scene, use_ompl=False)
    assert result.success, result.message
    v = verify(scene, result.path)
    assert v.accepted, v.message
    # the reported angle is the final configuration's, and reaches the goal's angle
    angle, band = wrap_measures(scene, result.path[-1])
    assert result.wrap_angle == pytest.approx(angle, abs=1e-12)
    assert abs(angle) >= scene.goal.angle and band <= scene.goal.gap
    assert np.array_equal(result.path[0], scene.start)


def test_unreachable_goal_is_reported_without_a_trajectory_solve() -> None:
    scene = scene_from_dict(_one_section([5.0, 0.0, 0.5]))
    ws = PlannerWorkspace()
    result = plan(scene, workspace=ws, use_ompl=False)
    assert result.status is PlanStatus.UNREACHABLE_GOAL
    assert result.timings["trajectory_solves"] == 0 and result.iterations is None
    assert len(ws) == 0  # not even the IK solver was built
    assert result.path.shape == (0, 1, 3)


def test_invalid_start_inside_an_obstacle() -> None:
    data = _one_section([0.05, 0.0, 0.25],
                        obstacles=[{"name": "ball", "kind": "sphere", "radius": 0.03,
                                    "position": [0.0, 0.0, 0.1]}])
    result = plan(scene_from_dict(data), use_ompl=False)
    assert result.status is PlanStatus.INVALID_START
    assert "ball" in result.message
    assert not result.success


def test_invalid_start_not_held_by_statics() -> None:
    """Longer than its rest length: only pushing cables could hold it."""
    data = _one_section([0.05, 0.0, 0.25], start_length=0.29)
    result = plan(scene_from_dict(data), use_ompl=False)
    assert result.status is PlanStatus.INVALID_START
    assert "push" in result.message


def test_plans_are_deterministic() -> None:
    scene = load_scene(f"{SCENES}/octarm.yaml")
    ws = PlannerWorkspace()
    a = plan(scene, seed=3, workspace=ws)
    b = plan(scene, seed=3, workspace=ws)
    assert a.success and b.success
    assert np.array_equal(a.path, b.path) and a.seed == b.seed


def test_straight_line_resampling() -> None:
    qa = np.array([[0.2, 0.0, 0.0]])
    qb = np.array([[0.3, 4.0, -2.0]])
    path = straight_line(qa, qb, 5)
    assert path.shape == (5, 1, 3)
    np.testing.assert_allclose(path[2], 0.5 * (qa + qb))
    np.testing.assert_allclose(np.diff(path, axis=0), np.broadcast_to((qb - qa) / 4, (4, 1, 3)))
    assert copy.deepcopy(path[0]).tolist() == qa.tolist()


def _detour_scene():
    """Two stiff-backboned cable sections; the tip's straight sweep from the straight start
    to a goal bent toward +x passes through a ball placed at the sweep's halfway tip."""
    from kinematics import Robot

    section = {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.03,
               "actuation": {"kind": "cables", "count": 3, "offset": 0.01,
                             "tension": {"min": 0, "max": 50}},
               "stiffness": {"bending": 0.05, "axial": 3000.0, "rest_length": 0.2}}
    robot = Robot.from_dict({"sections": [section, section]})
    q0 = np.array([[0.195, 0.0, 0.0], [0.195, 0.0, 0.0]])
    qg = np.array([[0.18, 4.0, 0.0], [0.18, 4.0, 0.0]])
    ball = robot.tip_transform(0.5 * (q0 + qg))[:3, 3]
    goal = robot.tip_transform(qg)[:3, 3]
    return scene_from_dict({
        "version": 1, "name": "detour", "robot": {"sections": [section, section]},
        "start": [{"length": 0.195}, {"length": 0.195}],
        "obstacles": [{"name": "ball", "kind": "sphere", "radius": 0.02,
                       "position": ball.tolist()}],
        "goal": {"kind": "reach", "position": goal.tolist()},
        "planner": {"waypoints": 12}}), q0, qg


def test_nlp_detours_where_the_straight_line_collides() -> None:
    scene, q0, qg = _detour_scene()
    # The straight line to the goal configuration is rejected by the judge ...
    assert not verify(scene, straight_line(q0, qg, 12)).accepted
    # ... the plan goes through the trajectory NLP and verify accepts its path.
    result = plan(scene, use_ompl=False, use_pushed=False)
    assert result.success, result.message
    assert result.seed == "nlp:straight" and result.timings["trajectory_solves"] >= 1
    assert verify(scene, result.path).accepted
    assert result.min_clearance >= 0.9 * scene.planner.clearance


def test_every_candidate_is_judged_inside_the_time_limit(monkeypatch) -> None:
    """verify gets the plan's deadline (the time limit, extended by solver builds only), so
    a check cannot run past it (a cut check rejects its path, see test_verification); the
    NLP's solves stop earlier, leaving the check its time."""
    import time

    import planner.pipeline as pp

    scene, _, _ = _detour_scene()
    ws = PlannerWorkspace()
    plan(scene, use_ompl=False, workspace=ws)  # builds the solvers
    seen = []
    real = pp.verify

    def spy(*args, **kwargs):
        seen.append(kwargs["deadline"])
        return real(*args, **kwargs)

    solve_deadlines = []
    real_refine = pp._refine

    def refine_spy(*args, **kwargs):
        solve_deadlines.append(args[4])
        return real_refine(*args, **kwargs)

    monkeypatch.setattr(pp, "verify", spy)
    monkeypatch.setattr(pp, "_refine", refine_spy)
    t0 = time.perf_counter()
    result = plan(scene, use_ompl=False, workspace=ws, time_limit=7.0)
    t1 = time.perf_counter()
    assert result.success and result.timings["build"] == 0.0
    assert len(seen) >= 2  # the straight line and the NLP's path
    assert all(t0 + 7.0 <= d <= t1 + 7.0 for d in seen)
    # the NLP stops early enough to leave its path's check a tenth of the limit at least
    assert solve_deadlines and all(d <= t1 + 7.0 - 0.7 for d in solve_deadlines)


def test_goal_within_reach_distance_but_not_found_is_a_solver_failure() -> None:
    """5 cm above the base: closer than the arm's length, so not provably out of reach
    by the arm-length test, but not reachable: cables only pull, so the total tension is
    F = 300 (0.2 - s) <= 30 N, the moment M <= r F (three cables), and the bend angle
    kappa s <= 60 s (0.2 - s) <= 0.6 rad; the tip then stays >= 0.1 sinc(0.3) > 9.8 cm from
    the base. The search fails without a proof: a solver failure, not "unreachable"."""
    scene = scene_from_dict(_one_section([0.0, 0.0, 0.05]))
    result = plan(scene, use_ompl=False, time_limit=30)
    assert result.status is PlanStatus.SOLVER_FAILED
    assert "no start led to a goal configuration" in result.message
    assert not result.success and result.path.shape == (0, 1, 3)
    # ... and it says how near the best candidate came: at least 9.8 - 5 cm off
    found = re.search(r"closest candidate was rejected: goal: tip ([0-9.e-]+) m from the goal",
                      result.message)
    assert found, result.message
    assert float(found.group(1)) >= 0.098 - 0.05


def test_keep_best_returns_the_shortest_verified_candidate() -> None:
    scene, _, _ = _detour_scene()
    ws = PlannerWorkspace()
    first = plan(scene, workspace=ws, use_ompl=False)
    best = plan(scene, workspace=ws, use_ompl=False, keep_best=True)
    assert first.success and best.success
    assert verify(scene, best.path).accepted
    # every candidate of the first run is a candidate of the second: never worse
    assert path_cost(scene, best.path) <= path_cost(scene, first.path) + 1e-12
    # the metric: the tip's path length, waypoint to waypoint
    tips = np.array([scene.robot.tip_transform(q)[:3, 3] for q in best.path])
    assert path_cost(scene, best.path) == pytest.approx(
        sum(np.linalg.norm(b - a) for a, b in itertools.pairwise(tips)), rel=1e-12)


def test_clearance_deficit_only_for_clearance_rejections() -> None:
    scene, q0, qg = _detour_scene()
    straight = straight_line(q0, qg, 12)
    v = verify(scene, straight)
    assert not v.accepted
    # the sweep hits the ball and ends at the goal: clearance (and contact) alone
    assert {x.kind for x in v.violations} <= {ViolationKind.CLEARANCE, ViolationKind.COLLISION}
    required = scene.planner.clearance * 0.9  # verify's default slack of 10 %
    deficit = clearance_deficit(scene, v)
    assert deficit == pytest.approx(required - min(v.min_clearance, v.proven_clearance))
    assert deficit > required  # it overlaps the ball: more than the clearance is missing
    # stopping short of the goal adds a goal violation: no clearance retry helps then
    assert clearance_deficit(scene, verify(scene, straight[:6])) is None


def test_an_unknown_ompl_planner_is_refused_before_planning() -> None:
    scene, _, _ = _detour_scene()
    with pytest.raises(ValueError, match="unknown OMPL planner 'Nope'"):
        plan(scene, ompl_planner="Nope")


def test_a_jump_through_an_obstacle_is_a_tunnel_a_close_pass_is_not() -> None:
    from planner.verification.judge import Worlds

    scene, q0, qg = _detour_scene()
    jump = np.stack([q0, qg])  # one segment, sweeping the tip through the ball
    v = verify(scene, jump, VerifyOptions(first_violation=True))
    assert not v.accepted
    where = tunnels(scene, jump, v, Worlds.of(scene))
    assert where is not None and where.startswith("through ball (")
    assert where.endswith("between waypoints 0 and 1")
    # the ball moved off the sweep's plane (y) so that the arm passes 2 mm from it
    ball = scene.obstacles[0]
    moved = dataclasses.replace(
        scene, obstacles=(dataclasses.replace(
            ball, pose=(*ball.pose[:7], ball.pose[7] + 0.02 + 0.015 + 0.002,
                        *ball.pose[8:])),))
    worlds = Worlds.of(moved)
    v = verify(moved, jump, VerifyOptions(first_violation=True))
    assert not v.accepted
    assert 0.0 < worlds.main.min_distance(moved.robot, 0.5 * (q0 + qg)).distance < 0.005
    assert {x.kind for x in v.violations} == {ViolationKind.CLEARANCE}
    assert tunnels(moved, jump, v, worlds) is None


def test_a_solve_stopped_by_its_deadline_is_a_time_limit(monkeypatch) -> None:
    """The NLP's deadline lies a reserve before the plan's: a solve the deadline callback
    stopped ran out of time, though the plan's clock has not yet."""
    import planner.pipeline as pp

    scene, _, _ = _detour_scene()

    def stopped(scene, built, workspace, guess, *args, **kwargs):
        return guess, {"return_status": "User_Requested_Stop", "iter_count": 3}, 0.0

    monkeypatch.setattr(pp, "_refine", stopped)
    result = plan(scene, use_ompl=False, use_leader=False, use_pushed=False,
                  time_limit=60.0)
    assert result.timings["total"] < 60.0
    assert result.status is PlanStatus.TIME_LIMIT and not result.success
    assert result.solver_status == "User_Requested_Stop"


def test_a_jump_the_guess_went_round_is_solved_again_with_shorter_steps(monkeypatch) -> None:
    """A path that passes through an obstacle where its guess did not is solved again
    from the guess with half the step bound (each time); a guess that passes through
    it too is given up at once."""
    import planner.pipeline as pp

    scene, q0, qg = _detour_scene()
    K = scene.planner.waypoints
    jump = straight_line(q0, qg, K)  # through the ball
    calls = []

    def refine(scene, built, workspace, guess, deadline, wrap_sign, step, *args, **kw):
        calls.append((guess.copy(), step))
        return jump, {"return_status": "Solve_Succeeded", "iter_count": 1}, 0.0

    guess_clear = {"value": True}

    def fake_tunnels(scene, path, v, world):
        return "through ball" if path is jump or not guess_clear["value"] else None

    monkeypatch.setattr(pp, "_refine", refine)
    monkeypatch.setattr(pp, "tunnels", fake_tunnels)
    result = plan(scene, use_ompl=False, use_leader=False, use_pushed=False,
                  time_limit=60.0)
    assert not result.success
    assert len(calls) == 1 + pp.CLEARANCE_RETRIES
    first_guess, step = calls[0]
    for i, (g, s) in enumerate(calls):
        np.testing.assert_array_equal(g, first_guess)  # always from the guess
        assert s.z == pytest.approx(step.z / 2**i)
        assert s.travel == pytest.approx(step.travel / 2**i)
    assert result.seed == "nlp:straight" + ":steps/2" * pp.CLEARANCE_RETRIES
    assert result.message.endswith("; the path passes through ball)")  # said, not hidden
    calls.clear()
    guess_clear["value"] = False
    plan(scene, use_ompl=False, use_leader=False, use_pushed=False, time_limit=60.0)
    assert len(calls) == 1


def _cluttered_detour(shift: float = 0.0):
    """The detour scene with three more balls out of the way (four primitives: more than
    the trajectory NLP's three slots), all four moved by ``shift`` [m] along y."""
    from planner.geometry.shapes import pose_matrix, pose_tuple

    scene, q0, qg = _detour_scene()
    ball = scene.obstacles[0]
    balls = []
    for i in range(4):
        T = pose_matrix(ball.pose).copy()
        T[:3, 3] += [-0.25 * i, shift, 0.0]
        balls.append(dataclasses.replace(ball, name=f"ball{i}", pose=pose_tuple(T)))
    return dataclasses.replace(scene, obstacles=tuple(balls)), q0, qg


def test_a_reused_workspace_plans_a_scene_as_a_fresh_one_does() -> None:
    """The trajectory solver is shared by every scene of its structure: planning another
    scene first (other obstacle positions, the same solver, built for that scene) changes
    nothing."""
    scene, _, _ = _cluttered_detour()
    other, _, _ = _cluttered_detour(shift=0.02)
    ws = PlannerWorkspace()
    assert ws.trajectory(other, 12) is ws.trajectory(scene, 12)
    assert ws.trajectory(scene, 12).extra["ctx"].slots == 3
    fresh = plan(scene, use_ompl=False)
    plan(other, use_ompl=False, workspace=ws)
    again = plan(scene, use_ompl=False, workspace=ws)
    assert fresh.success and fresh.seed == "nlp:straight"
    assert np.array_equal(fresh.path, again.path) and fresh.iterations == again.iterations


def test_a_solution_near_an_unslotted_obstacle_is_solved_again_with_its_slots(monkeypatch):
    """When ``uncovered`` says a sample came near an obstacle outside its slots, the NLP is
    solved again from that solution (warm) with the slots taken there; iterations add up."""
    import planner.pipeline as pipeline
    from planner.nlp.problems import slot_configs

    scene, q0, qg = _cluttered_detour()
    ws = PlannerWorkspace()
    built = ws.trajectory(scene, 12)
    ctx = built.extra["ctx"]
    guess = straight_line(q0, qg, 12)
    step = pipeline.step_bound(scene, guess)
    calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    real_solve = pipeline.solve

    def solve(b, p, x0, deadline):
        x, stats, cost = real_solve(b, p, x0, deadline)
        calls.append((p, np.array(x0), x))
        return x, stats, cost

    monkeypatch.setattr(pipeline, "solve", solve)
    monkeypatch.setattr(pipeline, "uncovered", lambda *args: False)
    once, stats_once, _ = pipeline._refine(scene, built, ws, guess, float("inf"), 1.0, step)
    assert len(calls) == 1
    flags = iter([True, False])
    monkeypatch.setattr(pipeline, "uncovered", lambda *args: next(flags))
    calls.clear()
    twice, stats_twice, _ = pipeline._refine(scene, built, ws, guess, float("inf"), 1.0, step)
    assert len(calls) == 2
    n = 3 * scene.robot.n_sections + 1  # the slots follow the start and the clearance
    size = ctx.slot_size * (2 * 12 - 2)
    (p1, _, x1), (p2, x0_2, _) = calls
    np.testing.assert_array_equal(
        p1[n:n + size], ctx.assign_slots(scene, slot_configs(guess)).params.ravel())
    np.testing.assert_array_equal(
        p2[n:n + size], ctx.assign_slots(scene, slot_configs(once)).params.ravel())
    np.testing.assert_array_equal(x0_2, x1)  # warm: from the first solution
    assert stats_twice["iter_count"] > stats_once["iter_count"]
    assert twice.shape == once.shape


def _arc_tip(q: np.ndarray) -> np.ndarray:
    """Tip [m] of the chain of arcs ``q`` ``(n, 3)`` from the base at the origin, composed
    by hand: each section a rotation ``Rz(phi) Ry(kappa s) Rz(-phi)`` and the chord
    ``Rz(phi) ((1 - cos kappa s) / kappa, 0, sin(kappa s) / kappa)``."""
    def rz(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def ry(a):
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    R, p = np.eye(3), np.zeros(3)
    for s_k, kx, ky in q:
        kappa, phi = math.hypot(kx, ky), math.atan2(ky, kx)
        th = kappa * s_k
        chord = (np.array([(1 - math.cos(th)) / kappa, 0.0, math.sin(th) / kappa])
                 if kappa > 1e-12 else np.array([0.0, 0.0, s_k]))
        p = p + R @ rz(phi) @ chord
        R = R @ rz(phi) @ ry(th) @ rz(-phi)
    return p


def _travel_by_hand(path: np.ndarray, m: int) -> np.ndarray:
    """``(K - 1,)``: the largest displacement [m] of any of ``m`` backbone samples per
    section (arc fractions ``j / (m - 1)``) between neighbouring waypoints, each sample the
    tip of the chain cut there (:func:`_arc_tip`)."""
    def samples(q):
        out = []
        for k in range(len(q)):
            for frac in np.linspace(0.0, 1.0, m):
                cut = np.array(q[:k + 1], float)
                cut[k, 0] *= frac
                out.append(_arc_tip(cut))
        return np.array(out)

    pts = np.array([samples(q) for q in path])
    return np.linalg.norm(np.diff(pts, axis=0), axis=2).max(axis=1)


def test_the_travel_bound_holds_the_nlp_path() -> None:
    """The trajectory NLP keeps every backbone sample's step (arcs composed by hand) within
    the bound it is given: step_bound's own for the detour, and a bound 0.95 times the
    largest step of that solution, which the NLP then reaches and keeps."""
    import planner.pipeline as pp
    from planner.nlp.problems import SolverOptions, points_per_section

    scene, q0, qg = _detour_scene()
    ws = PlannerWorkspace()
    built = ws.trajectory(scene, 12)
    m = points_per_section(scene.robot, scene.goal)
    guess = straight_line(q0, qg, 12)
    bound = pp.step_bound(scene, guess)
    radius = max(sec.diameter for sec in scene.robot.sections) / 2
    assert bound.travel == pytest.approx(max(2.5 * _travel_by_hand(guess, m).max(),
                                             2 * (radius + scene.planner.clearance)),
                                         rel=1e-9)
    path, stats, _ = pp._refine(scene, built, ws, guess, float("inf"), 1.0, bound)
    assert stats["return_status"] == "Solve_Succeeded", stats["return_status"]
    # the rows are |dp|^2 - bound^2 <= 0, held to IPOPT's constraint tolerance
    viol = SolverOptions().constr_viol_tol
    steps = _travel_by_hand(path, m)
    assert steps.max() <= math.sqrt(bound.travel ** 2 + viol)
    tight = pp.StepBound(bound.z, 0.95 * float(steps.max()))
    path2, stats2, _ = pp._refine(scene, built, ws, guess, float("inf"), 1.0, tight)
    assert stats2["return_status"] == "Solve_Succeeded", stats2["return_status"]
    steps2 = _travel_by_hand(path2, m)
    assert steps2.max() <= math.sqrt(tight.travel ** 2 + viol)
    assert steps2.max() > 0.99 * tight.travel  # the bound is what holds it
