"""End-to-end plans: success is re-judged by verify; failures are reported as such."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import re

import numpy as np
import pytest
import yaml
from plan_scenes import narrow_passage, one_section

from planner.guesses.straight import straight_line
from planner.nlp import PlannerWorkspace, SolverOptions
from planner.nlp.refine import Refined
from planner.nlp.status import SolveStatus
from planner.pipeline import clearance_deficit, path_cost, plan, tunnels
from planner.result import PlanStatus
from planner.scene.model import Scene, load_scene, scene_from_dict
from planner.verification import VerifyOptions, Violation, ViolationKind, verify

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
    from planner.verification import wrap_measures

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


def test_wrap_of_a_pole_as_thin_as_the_sections() -> None:
    """wrap-thin-pole: a pole whose diameter is the wrapping sections' own (20 mm). The
    winding and the band are measured again from the independent forward kinematics of
    the benchmark's checker, about the pole's axis taken from its pose in the file."""
    from planner.bench.certified.indep_fk import backbone_points

    scene = load_scene(f"{SCENES}/wrap-thin-pole.yaml")
    goal, pole = scene.goal, scene.obstacle(scene.goal.object)
    assert all(2 * pole.radius == scene.robot.sections[k - 1].diameter
               for k in goal.sections)
    result = plan(scene, use_ompl=False)
    assert result.success, result.message
    v = verify(scene, result.path)
    assert v.accepted, v.message
    T = scene.robot.T_world_base
    fr = [np.linspace(0.0, 1.0, 65)] * scene.robot.n_sections
    pts = backbone_points(result.path[-1:], T[:3, :3], T[:3, 3], fr)
    wound = np.concatenate([pts[k - 1][0] for k in goal.sections])  # (130, 3), base to tip
    with open(f"{SCENES}/wrap-thin-pole.yaml") as fh:
        doc = yaml.safe_load(fh)
    entry = next(o for o in doc["obstacles"] if o["name"] == goal.object)
    _, pitch, yaw = np.radians(entry["rpy"])  # local z of Rz(yaw) Ry(pitch) Rx(roll)
    axis = np.array([np.cos(yaw) * np.sin(pitch), np.sin(yaw) * np.sin(pitch), np.cos(pitch)])
    rel = wound - np.asarray(entry["position"], float)
    radial = rel - np.outer(rel @ axis, axis)
    e1 = radial[0] / np.linalg.norm(radial[0])
    e2 = np.cross(axis, e1)
    turn = np.unwrap(np.arctan2(radial @ e2, radial @ e1))
    assert abs(turn[-1] - turn[0]) >= goal.angle
    surface = np.linalg.norm(radial, axis=1) - pole.radius
    radii = np.concatenate([np.full(65, scene.robot.sections[k - 1].diameter / 2)
                            for k in goal.sections])
    assert np.all(surface - radii <= goal.gap) and np.all(surface - radii >= 0.0)
    # the sections are not tested against each other (see the scene's header): this wrap
    # keeps its tip off section 1, where the wrap starts
    sections = scene.robot.sections
    apart = np.linalg.norm(pts[2][0][:, None] - pts[0][0][None], axis=2).min()
    assert apart >= (sections[0].diameter + sections[2].diameter) / 2


def test_unreachable_goal_is_reported_without_a_trajectory_solve() -> None:
    scene = scene_from_dict(_one_section([5.0, 0.0, 0.5]))
    ws = PlannerWorkspace()
    result = plan(scene, workspace=ws, use_ompl=False)
    assert result.status is PlanStatus.UNREACHABLE_GOAL
    assert result.timings["trajectory_solves"] == 0 and result.iterations is None
    assert len(ws) == 0  # not even the IK solver was built
    assert result.path.shape == (0, 1, 3)


def _start_in_a_ball() -> Scene:
    """One section whose straight start passes through a ball (``"ball"``)."""
    return scene_from_dict(_one_section([0.05, 0.0, 0.25], obstacles=[
        {"name": "ball", "kind": "sphere", "radius": 0.03, "position": [0.0, 0.0, 0.1]}]))


def test_invalid_start_inside_an_obstacle() -> None:
    result = plan(_start_in_a_ball(), use_ompl=False)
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


def _with_guess(monkeypatch, guess, seeds: tuple[str, ...]) -> None:
    """Plans use the straight line (judged as it is) and ``guess`` alone, the NLP refining
    ``seeds`` in that order."""
    import planner.pipeline as pp

    real = pp._guesses
    monkeypatch.setattr(pp, "_guesses", lambda options, ompl_path: {
        "straight": real(options, ompl_path)["straight"], guess.name: guess})
    monkeypatch.setattr(pp, "SEEDS", seeds)


def test_nlp_detours_where_the_straight_line_collides() -> None:
    scene, q0, qg = _detour_scene()
    # The straight line to the goal configuration is rejected by the judge ...
    assert not verify(scene, straight_line(q0, qg, 12)).accepted
    # ... the plan goes through the trajectory NLP and verify accepts its path.
    result = plan(scene, use_ompl=False, use_pushed=False, use_arc=False)
    assert result.success, result.message
    assert result.seed == "nlp:straight" and result.timings["trajectory_solves"] >= 1
    assert verify(scene, result.path).accepted
    assert result.min_clearance >= 0.9 * scene.planner.clearance


def test_converged_nlp_solutions_and_their_rejections_are_counted(monkeypatch) -> None:
    """``nlp_converged`` counts the trajectory solves IPOPT called converged and
    ``nlp_rejected`` those of them verify rejected: with the judge made to reject the
    first NLP path it sees (and only that), the plan still succeeds, with one rejection
    counted and one more converged solve than rejections."""
    import planner.context as pc

    scene, _, _ = _detour_scene()
    real = pc.verify
    rejected: list[int] = []

    def first_nlp_path_rejected(scene_, path, *args, **kwargs):
        v = real(scene_, path, *args, **kwargs)
        if len(path) > 2 and not rejected and v.accepted and not np.allclose(
                path, straight_line(path[0], path[-1], len(path))):
            rejected.append(1)
            why = Violation(ViolationKind.COLLISION, "rejected by the test")
            return dataclasses.replace(v, accepted=False, violations=(why,))
        return v

    monkeypatch.setattr(pc, "verify", first_nlp_path_rejected)
    result = plan(scene, use_ompl=False, use_pushed=False, use_arc=False)
    assert result.success and result.seed.startswith("nlp:")
    assert rejected == [1]
    assert result.timings["nlp_rejected"] == 1
    assert result.timings["nlp_converged"] == 2


def test_every_candidate_is_judged_inside_the_time_limit(monkeypatch) -> None:
    """verify gets the plan's deadline (the time limit, builds included), so
    a check cannot run past it (a cut check rejects its path, see test_verification); the
    NLP's solves stop earlier, leaving the check its time."""
    import time

    import planner.context as pc
    import planner.pipeline as pp

    scene, _, _ = _detour_scene()
    ws = PlannerWorkspace()
    plan(scene, use_ompl=False, use_arc=False, workspace=ws)  # builds the solvers
    seen = []
    real = pc.verify

    def spy(*args, **kwargs):
        seen.append(kwargs["deadline"])
        return real(*args, **kwargs)

    solve_deadlines = []
    real_refine = pp.refine

    def refine_spy(*args, **kwargs):
        solve_deadlines.append(args[4])
        return real_refine(*args, **kwargs)

    monkeypatch.setattr(pc, "verify", spy)
    monkeypatch.setattr(pp, "refine", refine_spy)
    t0 = time.perf_counter()
    result = plan(scene, use_ompl=False, use_arc=False, workspace=ws, time_limit=7.0)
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
    from planner.verification import Worlds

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
        return Refined(guess, SolveStatus.STOPPED, "User_Requested_Stop", 3, 0.0)

    monkeypatch.setattr(pp, "refine", stopped)
    result = plan(scene, use_ompl=False, use_leader=False, use_arc=False, use_pushed=False,
                  time_limit=60.0)
    assert result.timings["total"] < 60.0
    assert result.status is PlanStatus.TIME_LIMIT and not result.success
    assert result.solver_status == "User_Requested_Stop"


def _bent_line(ctx) -> np.ndarray:
    """The straight line to the goal configuration with its inner waypoints bent about y."""
    path = straight_line(ctx.scene.start, ctx.q_goal, ctx.waypoints)
    path[1:-1, :, 2] += 0.5
    return path


def _share_plan(monkeypatch, refine, time_limit: float):
    """Plan the detour scene with ``refine`` in place of the NLP's, the straight line's
    NLP seed first and then ``"other"`` (:func:`_bent_line`), no reserve beyond the
    tenth of the time limit, the solvers built beforehand: ``(result, the plan's solve
    deadline [s, perf_counter])``."""
    import time

    import planner.pipeline as pp
    from planner.context import Candidate

    class Other:
        name = "other"

        def propose(self, ctx):
            yield Candidate(_bent_line(ctx), self.name)

    scene, _, _ = _detour_scene()
    ws = PlannerWorkspace()
    ws.ik(scene)
    ws.trajectory(scene, scene.planner.waypoints)
    monkeypatch.setattr(pp, "refine", refine)
    monkeypatch.setattr(pp, "VERIFY_RESERVE", 0.0)
    _with_guess(monkeypatch, Other(), ("straight", "other"))
    result = plan(scene, workspace=ws, use_ompl=False, time_limit=time_limit)
    started = time.perf_counter() - result.timings["total"]
    return result, started + time_limit * (1.0 - pp.VERIFY_RESERVE_FRACTION)


def test_a_solve_its_share_stops_waits_for_the_other_seeds_then_goes_on(monkeypatch
                                                                        ) -> None:
    """The first seed's first solve may take ``SEED_SHARE`` of the time left: stopped
    there, the next seed is solved (its share of what is left then) before the first is
    solved again from its last path, to the solve deadline (``":later"``). Converged there
    but rejected, with the other seed's solve still paused, the plan has run out of time."""
    import time

    import planner.pipeline as pp

    scene, q0, qg = _detour_scene()
    wander = straight_line(q0, qg, scene.planner.waypoints)  # through the ball: rejected
    calls = []

    def refine(scene, built, workspace, guess, deadline, *args, **kwargs):
        calls.append((guess.copy(), deadline, time.perf_counter()))
        time.sleep(max(0.0, deadline - time.perf_counter()))  # runs to its deadline
        if len(calls) <= 2:
            return Refined(wander, SolveStatus.STOPPED, "User_Requested_Stop", 7, 0.0)
        return Refined(wander, SolveStatus.SUCCEEDED, "Solve_Succeeded", 9, 0.0)

    result, solve_deadline = _share_plan(monkeypatch, refine, 3.0)
    # the last solve converged (verify rejects it), but the other seed's was left paused
    assert not result.success and result.status is PlanStatus.TIME_LIMIT
    assert len(calls) >= 3  # a retry of the converged path may follow, at once
    (g0, d0, t0), (g1, d1, t1), (g2, d2, _) = calls[:3]
    assert not np.array_equal(g0, g1) and not np.array_equal(g1, wander)  # other's guess
    assert d0 - t0 == pytest.approx(pp.SEED_SHARE * (solve_deadline - t0), rel=0.1)
    assert d1 - t1 == pytest.approx(pp.SEED_SHARE * (solve_deadline - t1), rel=0.1)
    np.testing.assert_array_equal(g2, wander)  # the straight seed's last path
    assert d2 == pytest.approx(solve_deadline, abs=0.05)  # all the time left
    assert result.seed.startswith("nlp:straight:later")


def test_a_solve_whose_infeasibility_stalls_is_paused_as_its_share_would(monkeypatch
                                                                        ) -> None:
    """Each seed's first solve gets the stall rule (``SEED_STALL``). The straight seed's
    stalls at once, well inside its share: the next seed is solved before it, and it is
    solved again from its last path only after that one stalls too, without the rule and
    to the solve deadline (``":later"``)."""
    import planner.pipeline as pp

    scene, q0, qg = _detour_scene()
    line = straight_line(q0, qg, scene.planner.waypoints)
    first, second = line.copy(), line.copy()  # the stalled solves' paths (planes turned)
    first[1:-1, :, 2] += 0.05
    second[1:-1, :, 2] += 0.1
    calls = []

    def refine(scene, built, workspace, guess, deadline, *args, **kwargs):
        calls.append((guess.copy(), deadline, args[-1]))
        if len(calls) <= 2:
            path = first if len(calls) == 1 else second
            return Refined(path, SolveStatus.STALLED, SolveStatus.STALLED.value, 41, 0.0)
        return Refined(guess, SolveStatus.SUCCEEDED, "Solve_Succeeded", 9, 0.0)

    result, solve_deadline = _share_plan(monkeypatch, refine, 3.0)
    assert not result.success
    assert len(calls) >= 3
    (g0, _, s0), (g1, _, s1), (g2, d2, s2) = calls[:3]
    assert s0 is pp.SEED_STALL and s1 is pp.SEED_STALL
    assert not np.array_equal(g0, first)  # the straight seed's guess
    assert not np.array_equal(g1, first)  # the other seed's guess, not the paused path
    np.testing.assert_array_equal(g2, first)  # the straight seed's stalled path
    assert s2 is None
    assert d2 == pytest.approx(solve_deadline, abs=0.05)
    assert any(np.array_equal(g, second) for g, _, _ in calls[3:])  # the other's, later


def test_the_solves_from_a_solution_s_path_are_not_bounded_by_the_share(monkeypatch
                                                                       ) -> None:
    """Only a seed's first solve has the share: its early stop, rejected, goes on from its
    path (``":resumed"``) with the time up to the solve deadline."""
    import time

    import planner.pipeline as pp

    scene, q0, qg = _detour_scene()
    wander = straight_line(q0, qg, scene.planner.waypoints)  # through the ball: rejected
    calls = []

    def refine(scene, built, workspace, guess, deadline, *args, **kwargs):
        calls.append((deadline, time.perf_counter()))
        status = SolveStatus.FEASIBLE if len(calls) == 1 else SolveStatus.SUCCEEDED
        return Refined(wander, status, status.value, 5, 0.0)

    result, solve_deadline = _share_plan(monkeypatch, refine, 3.0)
    assert not result.success
    (d0, t0), (d1, _) = calls[:2]
    assert d0 - t0 == pytest.approx(pp.SEED_SHARE * (solve_deadline - t0), rel=0.1)
    assert d1 == pytest.approx(solve_deadline, abs=0.05)


def test_a_seed_solved_while_the_first_is_paused_ends_the_plan(monkeypatch) -> None:
    """The straight seed's solve runs out of its share; the next seed's NLP (the real one)
    solves and verify accepts it: the plan ends there, the paused solve never resumed."""
    import time

    import planner.pipeline as pp

    real = pp.refine
    calls = []

    def refine(scene, built, workspace, guess, deadline, *args, **kwargs):
        calls.append(guess.copy())
        if len(calls) == 1:
            time.sleep(max(0.0, deadline - time.perf_counter()))
            return Refined(guess, SolveStatus.STOPPED, "User_Requested_Stop", 7, 0.0)
        return real(scene, built, workspace, guess, deadline, *args, **kwargs)

    result, _ = _share_plan(monkeypatch, refine, 8.0)
    assert result.success and result.seed == "nlp:other", result.message
    assert len(calls) == 2
    assert verify(_detour_scene()[0], result.path).accepted


def test_the_goal_search_takes_its_share_of_the_time_and_says_so(monkeypatch) -> None:
    """The plan's IK gets ``GOAL_STARTS`` starts and ``GOAL_SHARE`` of the time: a search
    that ran out of its share is a solver failure that says so; one that ran out of the
    plan's whole time is a time limit."""
    import time

    import planner.nlp.ik as ik_module
    from planner.nlp.ik import GOAL_SHARE, GOAL_STARTS, IKResult, IKStatus

    scene, _, _ = _detour_scene()
    calls = []

    def no_goal(scene, workspace, rng, *, starts, deadline, worlds, wait=0.0):
        calls.append((time.perf_counter(), starts, deadline))
        time.sleep(wait)
        return IKResult(IKStatus.TIME_LIMIT)

    monkeypatch.setattr(ik_module, "solve_ik", no_goal)
    limit = 60.0
    t0 = time.perf_counter()
    # without the arc: its growth through the ball's side would be judged (and accepted)
    # before the goal search
    result = plan(scene, use_ompl=False, use_arc=False, time_limit=limit)
    now, starts, deadline = calls[0]
    assert starts == GOAL_STARTS
    # a share of what is left before the solve deadline (the limit less a reserve)
    assert t0 + GOAL_SHARE * 0.8 * limit < deadline < now + GOAL_SHARE * limit
    assert result.status is PlanStatus.SOLVER_FAILED and not result.success
    assert "used its share of the time" in result.message
    monkeypatch.setattr(ik_module, "solve_ik",
                        lambda *a, **kw: no_goal(*a, **kw, wait=0.6))
    result = plan(scene, use_ompl=False, use_arc=False, time_limit=0.5)
    assert result.status is PlanStatus.TIME_LIMIT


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
        return Refined(jump, SolveStatus.SUCCEEDED, "Solve_Succeeded", 1, 0.0)

    guess_clear = {"value": True}

    def fake_tunnels(scene, path, v, world):
        return "through ball" if path is jump or not guess_clear["value"] else None

    monkeypatch.setattr(pp, "refine", refine)
    monkeypatch.setattr(pp, "tunnels", fake_tunnels)
    result = plan(scene, use_ompl=False, use_leader=False, use_arc=False, use_pushed=False,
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
    plan(scene, use_ompl=False, use_leader=False, use_arc=False, use_pushed=False, time_limit=60.0)
    assert len(calls) == 1


def test_an_early_stop_verify_rejects_is_resumed_to_convergence(monkeypatch) -> None:
    """A solve stopped early whose path verify rejects goes on from that path with no
    early stop (``":resumed"``), without using up a clearance retry; both solves are
    counted, the early one as an early rejection."""
    import planner.pipeline as pp

    scene, q0, qg = _detour_scene()
    jump = straight_line(q0, qg, scene.planner.waypoints)  # through the ball
    real = pp.refine
    calls = []

    def refine(scene, built, workspace, guess, deadline, wrap_sign, step, clearance,
               margin_scale, early, touch, stall):
        calls.append((guess.copy(), early, stall))
        if len(calls) == 1:
            return Refined(jump, SolveStatus.FEASIBLE, SolveStatus.FEASIBLE.value, 4, 0.0)
        return real(scene, built, workspace, guess, deadline, wrap_sign, step, clearance,
                    margin_scale, early, touch, stall)

    monkeypatch.setattr(pp, "refine", refine)
    result = plan(scene, use_ompl=False, use_leader=False, use_arc=False, use_pushed=False)
    assert result.success and result.seed == "nlp:straight:resumed"
    assert len(calls) == 2
    assert calls[0][1] is not None and calls[1][1] is None
    assert calls[0][2] is pp.SEED_STALL and calls[1][2] is None  # the first solve's only
    np.testing.assert_array_equal(calls[1][0], jump)  # from the rejected path
    assert result.timings["nlp_early"] == 1 and result.timings["nlp_early_rejected"] == 1
    assert result.timings["nlp_converged"] == 2 and result.timings["nlp_rejected"] == 1


def test_an_early_stop_rejected_for_clearance_alone_is_retried_still_stopping_early(
        monkeypatch) -> None:
    """An early stop that verify rejects for clearance alone (``clearance_deficit`` says
    1 mm, ``tunnels`` finds no obstacle crossed) is solved again from its path with the
    clearance raised (``":clearance+1"``) and still stopping early; so is the next. Once the
    retries are used up, an early stop is resumed to convergence instead (no early stop),
    with the clearance it had."""
    import planner.pipeline as pp

    scene, q0, qg = _detour_scene()
    rejected = straight_line(q0, qg, scene.planner.waypoints)  # through the ball
    calls = []

    def refine(scene, built, workspace, guess, deadline, wrap_sign, step, clearance,
               margin_scale, early, touch, stall):
        calls.append((guess.copy(), clearance, early))
        status = SolveStatus.FEASIBLE if len(calls) <= 3 else SolveStatus.SUCCEEDED
        return Refined(rejected + 0.001 * len(calls), status, status.value, 5, 0.0)

    monkeypatch.setattr(pp, "refine", refine)
    monkeypatch.setattr(pp, "clearance_deficit", lambda scene, v: 0.001)
    monkeypatch.setattr(pp, "tunnels", lambda *args: None)
    result = plan(scene, use_ompl=False, use_leader=False, use_arc=False, use_pushed=False)
    assert not result.success
    assert len(calls) == 4
    c0 = scene.planner.clearance
    step = max(2.0 * 0.001, 0.25 * c0)
    early = calls[0][2]
    assert early is not None
    assert [c for _, c, _ in calls] == pytest.approx([c0, c0 + step, c0 + 2 * step,
                                                      c0 + 2 * step])
    assert [e for _, _, e in calls] == [early, early, early, None]
    for i in (1, 2, 3):  # each from the path before it
        np.testing.assert_allclose(calls[i][0], rejected + 0.001 * i)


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
    assert ws.trajectory(scene, 12).context.slots == 3
    fresh = plan(scene, use_ompl=False, use_arc=False)
    plan(other, use_ompl=False, use_arc=False, workspace=ws)
    again = plan(scene, use_ompl=False, use_arc=False, workspace=ws)
    assert fresh.success and fresh.seed == "nlp:straight"
    assert np.array_equal(fresh.path, again.path) and fresh.iterations == again.iterations


# ---- the spine: options, guesses, candidates ----

def test_options_and_keyword_overrides_give_the_same_plan(monkeypatch) -> None:
    """``plan(scene, PlanOptions(...))`` and today's keyword calls are one thing: the same
    path to the last bit, and an override replaces the option it names (the options the
    plan runs with are seen where its context is made)."""
    import planner.pipeline as pp
    from planner.options import PlanOptions

    seen = []
    real_create = pp.PlanContext.create

    def create(scene, options, workspace, t_start):
        seen.append(options)
        return real_create(scene, options, workspace, t_start)

    monkeypatch.setattr(pp.PlanContext, "create", create)
    scene, _, _ = _detour_scene()
    ws = PlannerWorkspace()
    by_keywords = plan(scene, workspace=ws, seed=5, use_ompl=False, use_leader=False)
    options = PlanOptions(seed=5, use_ompl=False, use_leader=False)
    by_options = plan(scene, options, workspace=ws)
    overridden = plan(scene, PlanOptions(seed=1, use_ompl=False), workspace=ws, seed=5,
                      use_leader=False)
    assert by_keywords.success
    for other in (by_options, overridden):
        assert other.status is by_keywords.status and other.seed == by_keywords.seed
        assert np.array_equal(other.path, by_keywords.path)
    want = PlanOptions(seed=5, time_limit=scene.planner.time_limit,
                       waypoints=scene.planner.waypoints, use_ompl=False, use_leader=False)
    assert seen == [want, want, want]


def test_the_waypoints_option_replaces_the_scenes() -> None:
    scene = load_scene(f"{SCENES}/octarm.yaml")
    result = plan(scene, use_ompl=False, waypoints=7)
    assert result.success, result.message
    assert result.path.shape == (7, 3, 3) and scene.planner.waypoints != 7
    assert verify(scene, result.path).accepted


def test_bad_options_are_refused_before_any_work() -> None:
    scene, _, _ = _detour_scene()
    ws = PlannerWorkspace()
    with pytest.raises(ValueError, match="ompl_planner"):
        plan(scene, workspace=ws, ompl_planner="NoSuchPlanner")
    with pytest.raises(TypeError):
        plan(scene, workspace=ws, no_such_knob=True)
    with pytest.raises(ValueError, match="compile"):
        plan(scene, workspace=ws, compile=True)  # a workspace built without it
    with pytest.raises(ValueError, match="obstacle_slots: 5, but the workspace given was "
                       "built with 3"):
        plan(scene, workspace=ws, obstacle_slots=5)
    assert len(ws) == 0


def test_the_slots_option_reaches_the_workspace_plan_makes(monkeypatch) -> None:
    """``obstacle_slots`` sets the slots of the workspace that ``plan`` makes; left open,
    the solver options' default stands; a workspace built with the same count is taken."""
    import planner.pipeline as pipeline

    made: list[SolverOptions] = []

    class Recording(PlannerWorkspace):
        def __init__(self, options: SolverOptions | None = None) -> None:
            made.append(options)
            super().__init__(options)

    monkeypatch.setattr(pipeline, "PlannerWorkspace", Recording)
    scene = _start_in_a_ball()  # the plan ends at its first check, after the workspace
    assert plan(scene, obstacle_slots=5).status is PlanStatus.INVALID_START
    assert plan(scene).status is PlanStatus.INVALID_START
    assert [o.obstacle_slots for o in made] == [5, SolverOptions().obstacle_slots]
    ws = PlannerWorkspace(SolverOptions(obstacle_slots=5))
    assert plan(scene, workspace=ws, obstacle_slots=5).status is PlanStatus.INVALID_START


def test_a_guess_is_one_class_behind_the_protocol(monkeypatch) -> None:
    """A new seed of the NLP is a class with ``propose(ctx)``: put in the list of guesses,
    its candidate is refined and judged like the others and named in the result."""
    from planner.context import Candidate

    scene, _, _ = _detour_scene()
    seen = []

    class Detour:
        name = "detour"

        def propose(self, ctx):
            seen.append((ctx.q_goal.copy(), ctx.waypoints))
            yield Candidate(straight_line(ctx.scene.start, ctx.q_goal, ctx.waypoints),
                            self.name)

    _with_guess(monkeypatch, Detour(), ("detour",))
    result = plan(scene, use_ompl=False, time_limit=60.0)
    assert seen and seen[0][1] == scene.planner.waypoints
    assert result.success, result.message
    assert result.seed.startswith("nlp:detour")
    assert verify(scene, result.path).accepted


def test_the_straight_line_guess_proposes_the_line_to_the_goal_configuration() -> None:
    from planner.context import PlanContext
    from planner.guesses.straight import StraightLine
    from planner.options import PlanOptions

    scene, q0, qg = _detour_scene()
    options = PlanOptions().resolved(0, 10.0, 5)
    ctx = PlanContext.create(scene, options, PlannerWorkspace(), 0.0).with_goal(qg, 1.0, 1.0)
    (cand,) = list(StraightLine().propose(ctx))
    assert cand.source == "straight" and cand.status is None and cand.iterations is None
    t = np.linspace(0.0, 1.0, 5)
    for k in range(5):  # q0 + t (qg - q0), by hand
        np.testing.assert_allclose(cand.path[k], q0 + t[k] * (qg - q0), rtol=0, atol=1e-15)


def test_the_clock_counts_builds_inside_the_limit_and_keeps_the_reserve() -> None:
    import time

    from planner.context import Clock

    now = time.perf_counter()
    clock = Clock(now + 10.0)
    clock.charge_build(2.0)
    assert clock.deadline == pytest.approx(now + 10.0) and clock.build == 2.0
    clock.reserve = 1.0
    assert clock.solve_deadline() == pytest.approx(now + 9.0)
    share = clock.share(0.5)  # half the time left before the solve deadline
    assert now + 4.0 < share <= now + 4.5 + 1e-3
    assert not clock.expired() and Clock(now - 1.0).expired()


@pytest.mark.parametrize("surface_gap", [-0.002, -0.0005, 0.001, 0.004])
def test_the_contact_depth_is_how_deep_the_wrapping_sections_enter_the_object(
        surface_gap: float) -> None:
    """wrap-pole's arm held straight up and a pole of radius 5 cm beside its wrapping
    sections 2 and 3 (z 0.35-0.55 m), ``surface_gap`` from the tip section's surface: by the
    closed form of a straight tube beside a parallel cylinder, section ``k`` enters it by
    ``R + r_k - x`` (``x`` the axes' distance), the thicker section 2 the deeper."""
    from plan_scenes import SCENES

    from planner.pipeline import contact_depth
    from planner.verification import Worlds

    doc = yaml.safe_load(open(f"{SCENES}/wrap-pole.yaml").read())
    radius = 0.018 / 2  # the tip section's
    doc["obstacles"] = [{"name": "pole", "kind": "cylinder", "radius": 0.05, "length": 0.2,
                         "position": [0.05 + radius + surface_gap, 0.0, 0.45]}]
    doc["goal"]["gap"] = 0.05
    scene = scene_from_dict(doc)
    q = np.array([[0.225, 0.0, 0.0], [0.17, 0.0, 0.0], [0.17, 0.0, 0.0]])
    depth = contact_depth(scene, q, Worlds.of(scene))
    x = 0.05 + radius + surface_gap
    r2 = scene.robot.sections[1].diameter / 2
    assert depth == pytest.approx(max(0.0, 0.05 + r2 - x, 0.05 + radius - x), abs=5e-6)
    reach = load_scene("scenes/octarm.yaml")
    assert contact_depth(reach, reach.start, Worlds.of(reach)) == 0.0


def test_the_entry_depth_is_how_deep_a_wrapping_section_enters_between_waypoints() -> None:
    """wrap-pole's arm with its tip section swung from bending 6 /m toward +y to 6 /m
    toward -y (straight halfway) beside a pole of radius 5 cm along its upper part (z
    0.47-0.67 m) whose surface is 1 mm inside the straight tip section's: both waypoints
    keep the section out of the pole, the motion between them does not, and by the closed
    form of a straight tube beside a parallel cylinder it enters by ``R + r_3 - x``."""
    from plan_scenes import SCENES

    from planner.pipeline import contact_depth, entry_depth
    from planner.verification import Worlds

    doc = yaml.safe_load(open(f"{SCENES}/wrap-pole.yaml").read())
    radius = 0.018 / 2  # the tip section's
    x = 0.05 + radius - 0.001
    doc["obstacles"] = [{"name": "pole", "kind": "cylinder", "radius": 0.05, "length": 0.2,
                         "position": [x, 0.0, 0.57]}]
    doc["goal"]["gap"] = 0.05
    scene = scene_from_dict(doc)
    worlds = Worlds.of(scene)
    path = np.array([[[0.225, 0.0, 0.0], [0.17, 0.0, 0.0], [0.17, 0.0, 6.0]],
                     [[0.225, 0.0, 0.0], [0.17, 0.0, 0.0], [0.17, 0.0, -6.0]]])
    assert contact_depth(scene, path[0], worlds) == contact_depth(scene, path[1], worlds) == 0
    v = verify(scene, path)  # the motion is judged though the path misses start and goal
    assert any(w.kind is ViolationKind.COLLISION and w.waypoint == 0 and 0.0 < w.t < 1.0
               for w in v.violations)
    assert entry_depth(scene, path, v, worlds) == pytest.approx(0.05 + radius - x, abs=5e-6)
    reach = load_scene("scenes/octarm.yaml")
    jump = np.stack([reach.start, reach.start])
    assert entry_depth(reach, jump, v, Worlds.of(reach)) == 0.0


def _context(scene: Scene):
    import time

    from planner.context import PlanContext
    from planner.options import PlanOptions

    options = PlanOptions().resolved(scene.planner.seed, scene.planner.time_limit,
                                     scene.planner.waypoints)
    return PlanContext.create(scene, options, PlannerWorkspace(), time.perf_counter())


def test_a_blocked_tip_line_judges_the_arc_before_the_goal_search(monkeypatch,
                                                                   tmp_path) -> None:
    """Where the tip's straight segment to the goal runs into the wall, the growth along
    the single arc is judged before the IK, and, accepted, ends the plan with no goal
    search: the path ends at the single arc itself."""
    import planner.pipeline as pipeline
    from planner.nlp.ik_starts import single_arc

    scene = narrow_passage(tmp_path)

    def no_search(*args, **kwargs):
        raise AssertionError("the goal search ran")

    monkeypatch.setattr(pipeline, "goal_search", no_search)
    result = plan(scene, use_ompl=False, time_limit=20.0)
    assert result.success, result.message
    assert result.seed == "arc"
    assert result.timings.get("ik", 0.0) == 0.0
    assert verify(scene, result.path).accepted
    np.testing.assert_allclose(result.path[-1], single_arc(scene), atol=1e-12)


def test_keep_best_keeps_an_arc_accepted_before_a_goal_search_that_fails(monkeypatch,
                                                                         tmp_path) -> None:
    """With ``keep_best`` an accepted arc does not end the plan; when the goal search that
    follows finds no goal, the arc is still the plan."""
    import planner.pipeline as pipeline
    from planner.nlp.ik import IKResult, IKStatus

    scene = narrow_passage(tmp_path)
    monkeypatch.setattr(pipeline, "goal_search",
                        lambda *args, **kwargs: IKResult(IKStatus.ALL_STARTS_FAILED))
    result = plan(scene, use_ompl=False, keep_best=True, time_limit=20.0)
    assert result.success, result.message
    assert result.seed == "arc"
    assert verify(scene, result.path).accepted


def test_the_arc_goes_first_only_where_the_tip_line_is_blocked_and_it_meets_the_goal(
        tmp_path) -> None:
    """The gate of the stage before the goal search: the tip's segment blocked by a
    primitive, and the single arc meeting the goal (position and tip direction)."""
    from planner.nlp.ik import goal_miss
    from planner.nlp.ik_starts import single_arc
    from planner.pipeline import _goal_free

    scene = narrow_passage(tmp_path)
    assert _goal_free(_context(scene))
    # no obstacle: the tip's segment is clear, the IK goes first
    assert not _goal_free(_context(dataclasses.replace(scene, obstacles=())))
    # a tip direction: the single arc's own tangent passes, one 90 deg off it does not
    tangent = scene.robot.tip_transform(single_arc(scene))[:3, 2]
    across = np.cross(tangent, [1.0, 0.0, 0.0] if abs(tangent[0]) < 0.9 else [0.0, 1.0, 0.0])
    for direction, expected in ((tangent, True), (across / np.linalg.norm(across), False)):
        goal = dataclasses.replace(scene.goal, direction=direction)
        assert _goal_free(_context(dataclasses.replace(scene, goal=goal))) is expected
    # cluttered-reach: primitives, and a single arc that meets the goal, but a clear tip
    # segment, so the IK goes first
    clutter = load_scene(f"{SCENES}/cluttered-reach.yaml")
    assert clutter.obstacles and goal_miss(clutter, single_arc(clutter)) is None
    assert not _goal_free(_context(clutter))


class _SlowCompile(PlannerWorkspace):
    """A workspace asked to compile whose builds each take ``seconds`` more (a compile
    stands in), built by the virtual machine of a second workspace (no C compiler runs)."""

    def __init__(self, seconds: float) -> None:
        super().__init__(SolverOptions(compile_derivatives=True))
        self.vm = PlannerWorkspace()
        self.seconds, self.built = seconds, []

    def _slow(self, kind: str, key: object, get):
        if (kind, key) not in self.built:
            self.built.append((kind, key))
            import time

            time.sleep(self.seconds)
        return get()

    def ik(self, scene):
        return self._slow("ik", self.vm.ik(scene).key, lambda: self.vm.ik(scene))

    def trajectory(self, scene, waypoints):
        built = self.vm.trajectory(scene, waypoints)
        return self._slow("trajectory", built.key, lambda: built)

    def statics(self, scene):
        return self.vm.statics(scene)


def test_a_compile_comes_before_the_time_limit_and_says_how_long() -> None:
    """Builds that take longer than the time limit, as a compile does: with ``compile`` the
    plan still has its whole limit after them, and reports them as ``compile``, none as a
    build inside the limit. Without the compile coming first the first build would outlast
    the limit and the plan would end there."""
    scene, _, _ = _detour_scene()
    ws = _SlowCompile(seconds=2.5)
    result = plan(scene, workspace=ws, compile=True, time_limit=2.0, use_ompl=False,
                  use_pushed=False, use_arc=False)
    assert result.success, result.message
    assert result.seed.startswith("nlp:")  # the trajectory NLP ran within the limit
    kinds = [kind for kind, _ in ws.built]
    assert kinds.count("ik") == 1 and kinds.count("trajectory") == 1
    assert result.timings["compile"] >= 2 * 2.5
    assert result.timings["build"] == 0.0
    # a plan without compile charges the same builds to its limit
    assert "compile" not in plan(scene, use_ompl=False, use_pushed=False,
                                 use_arc=False).timings


def test_a_compile_waits_for_the_start_and_the_goal_certificates() -> None:
    ws = _SlowCompile(seconds=0.0)
    assert plan(_start_in_a_ball(), workspace=ws, compile=True).status \
        is PlanStatus.INVALID_START
    assert ws.built == []
