"""The trajectory NLP's refine step: the slot retries and the step bounds it keeps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_pipeline import _cluttered_detour, _detour_scene

from planner.guesses.straight import straight_line
from planner.nlp import PlannerWorkspace
from planner.nlp.refine import StepBound, refine, step_bound
from planner.nlp.status import SolveStatus


def test_a_solution_near_an_unslotted_obstacle_is_solved_again_with_its_slots(monkeypatch):
    """When ``uncovered`` says a sample came near an obstacle outside its slots, the NLP is
    solved again from that solution (warm) with the slots taken there; iterations add up."""
    import planner.nlp.refine as nr
    from planner.nlp import slot_configs

    scene, q0, qg = _cluttered_detour()
    ws = PlannerWorkspace()
    built = ws.trajectory(scene, 12)
    ctx = built.context
    guess = straight_line(q0, qg, 12)
    step = nr.step_bound(scene, guess)
    calls: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    real_solve = nr.solve

    def solve(b, p, x0, deadline, **kw):
        x, stats, cost = real_solve(b, p, x0, deadline, **kw)
        calls.append((p, np.array(x0), x))
        return x, stats, cost

    monkeypatch.setattr(nr, "solve", solve)
    monkeypatch.setattr(nr, "uncovered", lambda *args: False)
    once = nr.refine(scene, built, ws, guess, float("inf"), 1.0, step)
    assert len(calls) == 1
    flags = iter([True, False])
    monkeypatch.setattr(nr, "uncovered", lambda *args: next(flags))
    calls.clear()
    twice = nr.refine(scene, built, ws, guess, float("inf"), 1.0, step)
    assert len(calls) == 2
    slots = built.p_layout.slots
    (p1, _, x1), (p2, x0_2, _) = calls
    np.testing.assert_array_equal(
        p1[slots], ctx.assign_slots(scene, slot_configs(guess)).params.ravel())
    np.testing.assert_array_equal(
        p2[slots], ctx.assign_slots(scene, slot_configs(once.path)).params.ravel())
    np.testing.assert_array_equal(x0_2, x1)  # warm: from the first solution
    assert twice.iterations > once.iterations
    assert twice.path.shape == once.path.shape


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
    from planner.nlp import SolverOptions, points_per_section

    scene, q0, qg = _detour_scene()
    ws = PlannerWorkspace()
    built = ws.trajectory(scene, 12)
    m = points_per_section(scene.robot, scene.goal)
    guess = straight_line(q0, qg, 12)
    bound = step_bound(scene, guess)
    radius = max(sec.diameter for sec in scene.robot.sections) / 2
    assert bound.travel == pytest.approx(max(2.5 * _travel_by_hand(guess, m).max(),
                                             2 * (radius + scene.planner.clearance)),
                                         rel=1e-9)
    r = refine(scene, built, ws, guess, float("inf"), 1.0, bound)
    assert r.status is SolveStatus.SUCCEEDED, r.return_status
    path = r.path
    # the rows are |dp|^2 - bound^2 <= 0, held to IPOPT's constraint tolerance
    viol = SolverOptions().constr_viol_tol
    steps = _travel_by_hand(path, m)
    assert steps.max() <= math.sqrt(bound.travel ** 2 + viol)
    tight = StepBound(bound.z, 0.95 * float(steps.max()))
    r2 = refine(scene, built, ws, guess, float("inf"), 1.0, tight)
    assert r2.status is SolveStatus.SUCCEEDED, r2.return_status
    path2 = r2.path
    steps2 = _travel_by_hand(path2, m)
    assert steps2.max() <= math.sqrt(tight.travel ** 2 + viol)
    assert steps2.max() > 0.99 * tight.travel  # the bound is what holds it


def _from_the_straight_line():
    """The detour scene's trajectory NLP from the straight line through its ball, solved to
    IPOPT's convergence: ``(scene, workspace, built, guess, step bound, refined)``."""
    scene, q0, qg = _detour_scene()
    ws = PlannerWorkspace()
    built = ws.trajectory(scene, 12)
    guess = straight_line(q0, qg, 12)
    step = step_bound(scene, guess)
    return scene, ws, built, guess, step, refine(scene, built, ws, guess, float("inf"), 1.0,
                                                 step)


def test_an_early_stop_ends_at_a_feasible_verified_path_in_fewer_iterations() -> None:
    """From the straight line through the detour scene's ball: IPOPT's own convergence,
    then the same solve stopped at the first feasible iterate whose cost stalled. The
    early stop says so, takes fewer iterations, and verify accepts its path."""
    from planner.nlp.options import EarlyStop
    from planner.verification import verify

    scene, ws, built, guess, step, full = _from_the_straight_line()
    early = refine(scene, built, ws, guess, float("inf"), 1.0, step, early=EarlyStop())
    assert full.status is SolveStatus.SUCCEEDED
    assert early.status is SolveStatus.FEASIBLE and early.status.converged
    assert early.return_status == "Feasible_Cost_Stalled"
    assert 0 < early.iterations < full.iterations
    assert verify(scene, early.path).accepted
    assert not verify(scene, guess).accepted  # the stop is not at the start


def test_a_solve_whose_infeasibility_stalls_ends_there_without_a_slot_retry(monkeypatch
                                                                           ) -> None:
    """From the straight line through the detour scene's ball, a stall rule that calls
    every iterate still 1 mm infeasible after the second a stall ends the solve at once
    (``Infeasibility_Stalled``, a handful of iterations where IPOPT's own convergence takes
    more), and no slot retry follows it even where one is asked for; a rule whose floor no
    violation reaches leaves the solve as it was."""
    import planner.nlp.refine as nr
    from planner.nlp.deadline import InfeasibleStall

    scene, ws, built, guess, step, full = _from_the_straight_line()
    never = refine(scene, built, ws, guess, float("inf"), 1.0, step,
                   stall=InfeasibleStall(floor=math.inf))
    assert never.status is full.status is SolveStatus.SUCCEEDED
    assert never.iterations == full.iterations
    np.testing.assert_array_equal(never.path, full.path)
    calls = []
    real_solve = nr.solve

    def solve(*args, **kw):
        calls.append(kw.get("stall"))
        return real_solve(*args, **kw)

    monkeypatch.setattr(nr, "solve", solve)
    monkeypatch.setattr(nr, "uncovered", lambda *args: True)  # would ask for a retry
    rule = InfeasibleStall(after=2, window=1, ratio=0.0, floor=1e-3)
    stalled = nr.refine(scene, built, ws, guess, float("inf"), 1.0, step, stall=rule)
    assert stalled.status is SolveStatus.STALLED and not stalled.status.converged
    assert stalled.return_status == "Infeasibility_Stalled"
    assert 0 < stalled.iterations <= 3 < full.iterations
    assert calls == [rule]  # one solve, the rule handed to it
