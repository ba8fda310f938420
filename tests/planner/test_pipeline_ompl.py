"""End-to-end plan where only an OMPL guess leads to success (the straight line's NLP fails)."""

from __future__ import annotations

import math

import numpy as np

from kinematics import Robot
from planner.guesses.straight import straight_line
from planner.nlp import PlannerWorkspace
from planner.nlp.ik import solve_ik
from planner.pipeline import plan
from planner.result import PlanStatus
from planner.scene.model import scene_from_dict
from planner.verification import verify

#: Bending plane of the fin [deg]: start and goal are bent 55 deg either side of it.
FIN_DIRECTION = 15.0


def _fin_scene():
    """One cable section (0.1-0.3 m, rest 0.2 m, stiff axial backbone 3000 N/m, soft bending
    EI 0.01 N m^2) bent with ``kappa = 12 /m``, ``s = 0.17 m``; the start bends towards
    -40 deg, the goal (reach, the tip of the same arc bent towards 70 deg) is 110 deg further
    counterclockwise. A vertical plate ("fin", 1 cm thick, 9-35 cm up, in the plane through
    the arm's axis at 15 deg) stands between them: it reaches 25 cm (beyond the arm) from
    the axis on the 15 deg side and 8 cm on the 195 deg side; a "foot" closes the gap under
    it on the 15 deg side (from 4.5 cm off the axis down to the ground). Near-straight arms
    hit the fin (it covers the axis: even the shortest arm overlaps it), the short
    counterclockwise way (110 deg) is blocked (the fin above 9 cm, the foot below), and
    the only way is the long clockwise one (250 deg, through -90 and 180 deg) with the
    bend raised to ~17 /m, so that the arm passes under or beyond the fin's 195 deg end.

    Why the NLP from the straight line fails (measured, seed 0): the straight line in
    ``(s, kx, ky)`` crosses the fin near the axis; it is short (the same bend, 110 deg
    apart: 0.295 normalised units, largest step 0.059), so the NLP's step bound is
    2.5 * 0.059 = 0.147 and its 5 steps cover at most 0.74 units, while the detour is
    longer (the accepted path below is 0.93 units). IPOPT turns the path the right way
    (clockwise, bend up to ~19 /m), uses the whole length and stops
    ``Infeasible_Problem_Detected`` after 99 iterations with the last waypoint bent towards
    ~127 deg: verify rejects it, the tip 0.11 m from the goal (no clearance retry: the
    goal is violated). Why OMPL's guess succeeds: RRTConnect finds the clockwise detour
    (4 vertices, ~1000 validity checks); resampled to 6 waypoints its steps are long, so
    the NLP from it gets a step bound 2.5 times its largest step and converges
    (``Solve_Succeeded``, 16 iterations) to a path verify accepts.
    """
    section = {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.03,
               "actuation": {"kind": "cables", "count": 3, "offset": 0.01,
                             "tension": {"min": 0, "max": 50}},
               "stiffness": {"bending": 0.01, "axial": 3000.0, "rest_length": 0.2}}
    s, kappa, phi_start, phi_goal = 0.17, 12.0, -40.0, 70.0
    robot = Robot.from_dict({"sections": [section]})
    a = math.radians(phi_goal)
    q_goal = np.array([[s, kappa * math.cos(a), kappa * math.sin(a)]])
    goal = robot.tip_transform(q_goal)[:3, 3]
    d = np.array([math.cos(math.radians(FIN_DIRECTION)), math.sin(math.radians(FIN_DIRECTION)),
                  0.0])
    reach, back, thick, z0, z1, r0 = 0.25, 0.08, 0.01, 0.09, 0.35, 0.045
    fin = (reach - back) / 2 * d + [0.0, 0.0, (z0 + z1) / 2]
    foot = (reach + r0) / 2 * d + [0.0, 0.0, (z0 + 0.01) / 2]
    rpy = [0.0, 0.0, FIN_DIRECTION]
    return scene_from_dict({
        "version": 1, "name": "fin", "robot": {"sections": [section]},
        "start": [{"length": s, "curvature": kappa, "direction": phi_start}],
        "obstacles": [
            {"name": "fin", "kind": "box", "size": [reach + back, thick, z1 - z0],
             "position": fin.tolist(), "rpy": rpy},
            {"name": "foot", "kind": "box", "size": [reach - r0, thick, z0 + 0.01],
             "position": foot.tolist(), "rpy": rpy}],
        "goal": {"kind": "reach", "position": goal.tolist()},
        "planner": {"waypoints": 6, "clearance": 0.013, "time_limit": 20, "seed": 0}})


def test_only_the_ompl_guess_leads_to_success() -> None:
    scene = _fin_scene()
    ws = PlannerWorkspace()
    # the straight line to the pipeline's IK goal (same seed) sweeps through the fin
    ik = solve_ik(scene, ws, np.random.default_rng(scene.planner.seed))
    assert ik.found
    assert not verify(scene, straight_line(scene.start, ik.solutions[0],
                                           scene.planner.waypoints)).accepted
    # without OMPL (and the follow-the-leader and arc guesses): the NLP from the straight
    # line fails (see _fin_scene)
    straight = plan(scene, workspace=ws, use_ompl=False, use_leader=False, use_arc=False,
                    use_pushed=False)
    assert not straight.success, straight.message
    assert straight.status is PlanStatus.SOLVER_FAILED
    assert straight.seed is not None and straight.seed.startswith("nlp:straight")
    assert not verify(scene, straight.path).accepted
    # the judge stopped at its first violation: no clearance is reported for that path
    assert math.isnan(straight.min_clearance)
    assert straight.to_dict()["verification"]["complete"] is False
    # with OMPL: the first RRTConnect guess, refined by the NLP, is accepted
    result = plan(scene, workspace=ws, use_leader=False, use_arc=False, use_pushed=False)
    assert result.success, result.message
    assert result.seed is not None and result.seed.startswith("nlp:ompl:RRTConnect:")
    assert verify(scene, result.path).accepted
    # ... and it goes the long way round: some waypoint bends towards the third quadrant
    assert np.any((result.path[:, 0, 1] < 0) & (result.path[:, 0, 2] < 0))


def test_an_endpoint_that_ompl_refuses_costs_its_guesses_not_the_plan(caplog) -> None:
    """OMPL's validity is stricter than the plan's own start check (a clearance margin):
    when ``ompl_path`` refuses an endpoint, the plan goes on without those guesses, says so
    in the log, and reports the outcome of the others (here the straight line's failure)."""
    from planner.guesses.ompl_guess import InvalidEndpointError

    scene = _fin_scene()
    calls = []

    def refusing(scene_, q_goal, **kwargs):
        calls.append(kwargs["seed"])
        raise InvalidEndpointError("start", ["distance 0.01 m to fin is below the clearance"])

    with caplog.at_level("WARNING", logger="planner.pipeline"):
        result = plan(scene, ompl_path=refusing, use_leader=False, use_arc=False, use_pushed=False)
    assert calls  # every OMPL guess was asked for, and none raised out of plan
    assert not result.success and result.status is PlanStatus.SOLVER_FAILED
    assert result.seed is not None and result.seed.startswith("nlp:straight")
    assert sum("no OMPL guess: invalid start configuration" in r.getMessage()
               for r in caplog.records) == len(calls)
