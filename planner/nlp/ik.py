"""Goal-only inverse kinematics: configurations that satisfy a scene's goal.

One configuration ``q`` ``(n_sections, 3)`` and its efforts, inside the material and
actuator-length limits, held by statics, clear of the obstacles, and at the goal (the IK
problem of :func:`planner.nlp.ik_problem.build_ik`), solved from several starts
(:mod:`planner.nlp.ik_starts`). The least squares of a reach goal without a tip direction is
solved first by a Gauss-Newton SQP (``sqpmethod`` + ``daqp``, convex QPs: cheaper than
IPOPT), and by IPOPT from the same start when that fails or verify rejects its goal. With a
tip direction the SQP tends to cycle on the direction cone, so IPOPT alone solves those.

Every start is solved in stages: first without the obstacles to get to the goal -- by the
SQP without the clearance rows where there is one, else by IPOPT with those rows disabled
(the clearance parameter set to :data:`FREE_CLEARANCE`, so ``d - need >= clearance`` always
holds). An SQP solution that keeps every clearance row anyway solves the full problem and
goes straight to the judge (which saves the full solve). Otherwise the full problem follows
from that solution, once per sample-margin scale of
:data:`planner.nlp.params.MARGIN_LADDER` (each from the previous solution) until the judge
accepts. The scene's start (reach goals) gets the SQP without the obstacles, and then,
unless the judge accepted its solution, the full problem directly. A start that meets the
goal by construction (``Start.exact``: the single arc to a reach goal) is judged as it
stands first, and is a goal configuration when the judge accepts it. Each candidate is
checked independently with :func:`planner.verification.judge.verify` as a one-waypoint path
(only its start-mismatch violation ignored), so a returned goal is one the judge accepts
(unless the caller asks for no judge, ``judge=False``, and judges what it builds of the
goals itself); the search stops at ``max_solutions`` accepted goals.

Unreachable goals are reported before any solve when the goal lies farther from the base
than the fully extended arm (plus tolerance), or after every start failed.
"""

from __future__ import annotations

import enum
import logging
import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from kinematics import Statics
from planner.nlp.ik_starts import SCENE_START, Start
from planner.nlp.ik_starts import starts as start_stream
from planner.nlp.params import MARGIN_LADDER, initial_efforts, parameters, slots_at
from planner.nlp.refine import SLOT_RETRIES
from planner.nlp.slots import Slots, uncovered
from planner.nlp.solve import clearance_holds, solve
from planner.nlp.unreachable import beyond_reach
from planner.nlp.workspace import PlannerWorkspace
from planner.scene.model import Scene, WrapGoal
from planner.verification import ViolationKind, Worlds, goal_violations, verify

logger = logging.getLogger(__name__)

#: Clearance parameter [m] of the first stage: every clearance row ``d - need >=
#: clearance`` holds for any configuration near the scene (obstacle rows disabled).
FREE_CLEARANCE = -1.0
#: A plan's search for its goal configuration (:func:`goal_search`) takes at most this
#: many starts and this share of the plan's time: goals deep in a narrow passage take tens
#: of random starts, and the path needs the rest of the time.
GOAL_STARTS = 48
GOAL_SHARE = 0.5


class IKStatus(enum.Enum):
    """Outcome of :func:`solve_ik`, with a human message."""

    FOUND = "found goal configurations"
    OUT_OF_REACH = "the goal is farther from the base than the fully extended arm"
    ALL_STARTS_FAILED = "no start led to a goal configuration"
    TIME_LIMIT = "the time limit ran out before a goal configuration was found"


@dataclass(frozen=True)
class IKResult:
    """``solutions``: goal configurations ``(n_sections, 3)`` [m, 1/m], best (lowest cost)
    first; ``margin_scales``: the sample-margin scale each was found with (the trajectory
    NLP needs no more margin than that, or its goal is out of its reach);
    ``iterations`` and ``seconds`` summed over all starts, ``check_seconds`` of those spent
    judging candidates with :func:`verify`; ``solves`` SQP and IPOPT runs;
    ``closest``: when none was found, why the judge rejected the best (lowest cost)
    candidate the solves converged to (None when no solve converged)."""

    status: IKStatus
    solutions: tuple[np.ndarray, ...] = ()
    costs: tuple[float, ...] = ()
    margin_scales: tuple[float, ...] = ()
    iterations: int = 0
    solves: int = 0
    seconds: float = 0.0
    returns: tuple[str, ...] = field(default=(), repr=False)
    closest: str | None = None
    check_seconds: float = 0.0

    @property
    def found(self) -> bool:
        return self.status is IKStatus.FOUND


def out_of_reach(scene: Scene) -> bool:
    """True when no configuration can possibly meet the goal: the goal point (reach) or the
    wrapped object's surface (wrap) is farther from the base than the longest arm
    (:func:`planner.nlp.unreachable.beyond_reach`)."""
    return beyond_reach(scene) is not None


def goal_problems(scene: Scene, q: np.ndarray, statics: Statics | None = None,
                  worlds: Worlds | None = None) -> str | None:
    """Why :func:`verify` rejects ``q`` as a one-waypoint path (the start aside), or None
    when it accepts it. ``statics``, ``worlds``: the scene's, to reuse (see
    :func:`verify`)."""
    v = verify(scene, np.asarray(q)[None], statics=statics, worlds=worlds)
    problems = [f"{x.kind.name.lower()}: {x.detail}" for x in v.violations
                if x.kind is not ViolationKind.START]
    return "; ".join(problems) or None


def goal_miss(scene: Scene, q: np.ndarray) -> str | None:
    """Why ``q`` ``(n_sections, 3)`` misses the goal itself (:func:`verify`'s goal check
    alone: tip position and direction, or winding and band), or None when it meets it."""
    violations, _ = goal_violations(scene, np.asarray(q, float), 1)
    return "; ".join(f"goal: {x.detail}" for x in violations) or None


class _FreeSolve(NamedTuple):
    """A solve without the obstacles (see :meth:`_Search.run_free`): ``z``, ``e``, whether
    it converged, its cost, and whether its solution ``kept`` every clearance row (it then
    solves the full problem)."""

    z: np.ndarray
    e: np.ndarray
    converged: bool
    cost: float
    kept: bool


class _Search:
    """The state of one :func:`solve_ik` call: the built IK, the accepted goals
    (``found``: ``(cost, q, mu)``), the rejected candidates (``(cost, why)``) and the
    counters of :class:`IKResult`."""

    def __init__(self, scene: Scene, workspace: PlannerWorkspace, deadline: float,
                 worlds: Worlds | None, sqp_only: bool, judge: bool) -> None:
        self.scene, self.deadline, self.judge = scene, deadline, judge
        self.built = workspace.ik(scene)
        self.statics = workspace.statics(scene)
        self.found: list[tuple[float, np.ndarray, float]] = []
        self.rejected: list[tuple[float, str]] = []
        self.iterations, self.solves, self.checking = 0, 0, 0.0
        self.returns: list[str] = []
        self.fast = self.built.gauss_newton is not None
        self.ipopt = not (self.fast and sqp_only)  # IPOPT after (or instead of) the SQP
        self.worlds = worlds or Worlds.of(scene, workspace.judging)  # for every candidate

    def slotted_at(self, p: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, Slots | None]:
        """``p`` with the obstacle slots taken at the scaled configuration ``z``
        (:func:`planner.nlp.params.slots_at`), and those slots; ``(p, None)`` when the IK
        has no slots."""
        slots = slots_at(self.scene, self.built, self.built.scaling.to_q(z)[None])
        if slots is None:
            return p, None
        return self.built.p_layout.replace(p, slots=slots.params.ravel()), slots

    def uncovered_at(self, p: np.ndarray, slots: Slots | None, z: np.ndarray) -> bool:
        """Whether a sample of ``z`` comes closer than its need (under ``p``'s clearance
        and margin scale) to an obstacle outside ``slots`` (never without slots)."""
        if slots is None:
            return False
        ctx, layout = self.built.context, self.built.p_layout
        need = ctx.slot_need(float(p[layout.clearance][0]), float(p[layout.margin_scale][0]))
        q = self.built.scaling.to_q(z)[None]
        return uncovered(ctx.slotted(self.scene), ctx.points(q), slots, need)

    def run_once(self, z0: np.ndarray, e0: np.ndarray, p: np.ndarray, gauss_newton: bool,
                 clearance: bool = True) -> tuple[np.ndarray, np.ndarray, bool, float]:
        """One solve from ``(z0, e0)``: ``(z, e, converged, cost)``. With the clearance rows
        and obstacle slots, the slots are taken at ``z0``, and taken again at the solution
        (solving again from there, at most :data:`planner.nlp.refine.SLOT_RETRIES` times)
        while a sample of the solution comes near an obstacle outside them."""
        layout = self.built.x_layout
        x = layout.pack(z0, e0)
        slots = None
        if clearance:
            p, slots = self.slotted_at(p, z0)
        for attempt in range(1 + SLOT_RETRIES):
            x, stats, cost = solve(self.built, p, x, self.deadline, gauss_newton, clearance)
            self.solves += 1
            self.iterations += int(stats.get("iter_count", 0))
            label = ("gn:" if gauss_newton else "") + ("" if clearance else "free:")
            self.returns.append(label + str(stats.get("return_status", "")))
            z = layout.z_of(x)[0]
            if (not clearance or attempt == SLOT_RETRIES or time.perf_counter() > self.deadline
                    or not self.uncovered_at(p, slots, z)):
                break
            logger.debug("IK: a sample came near an obstacle outside its slots: again")
            p, slots = self.slotted_at(p, z)
        return layout.z_of(x)[0], layout.e_of(x)[0], bool(stats.get("success")), cost

    def efforts(self, z0: np.ndarray) -> np.ndarray:
        return initial_efforts(self.statics, self.built.context,
                               self.built.scaling.to_q(z0)[None])[0]

    def run(self, z0: np.ndarray, e0: np.ndarray | None, p: np.ndarray,
            judge: tuple[str, float] | None = None
            ) -> tuple[np.ndarray, np.ndarray, bool, float, bool]:
        """Solve from ``(z0, e0)``: the Gauss-Newton SQP first, IPOPT when it fails (or,
        ``judge = (label, mu)``, when verify rejects its goal). ``(z, e, converged, cost,
        accepted)``; ``accepted`` is False without ``judge``."""
        e0 = self.efforts(z0) if e0 is None else e0
        if self.fast:
            z, e, ok, cost = self.run_once(z0, e0, p, True)
            if ok and (judge is None or self.consider(z, cost, *judge)):
                return z, e, True, cost, judge is not None
            if not self.ipopt:  # converged or not, as the SQP says (the ladder reads it)
                return z, e, ok, cost, False
        z, e, ok, cost = self.run_once(z0, e0, p, False)
        return z, e, ok, cost, judge is not None and self.consider(z, cost, *judge)

    def run_free(self, z0: np.ndarray, p: np.ndarray, fallback: bool = True,
                 sqp: bool = True) -> _FreeSolve:
        """Solve from ``z0`` without the obstacles: the Gauss-Newton SQP without the
        clearance rows (``sqp``), else (``fallback``) IPOPT with them disabled; ``kept``
        only for an SQP solution (checked against the clearance rows of ``p``)."""
        e0 = self.efforts(z0)
        z, e, ok, cost = z0, e0, False, math.inf
        if self.fast and sqp:
            z, e, ok, cost = self.run_once(z0, e0, p, True, clearance=False)
            if ok:
                x = self.built.x_layout.pack(z, e)
                p_at, slots = self.slotted_at(p, z)  # the obstacles nearest the solution
                kept = (clearance_holds(self.built, p_at, x)
                        and not self.uncovered_at(p_at, slots, z))
                return _FreeSolve(z, e, True, cost, kept)
        if fallback and self.ipopt:
            p_off = self.built.p_layout.replace(p, clearance=FREE_CLEARANCE)
            z, e, ok, cost = self.run_once(z0, e0, p_off, False)
        return _FreeSolve(z, e, ok, cost, False)

    def margin_held(self, z: np.ndarray, p: np.ndarray) -> float:
        """The largest sample-margin scale of :data:`MARGIN_LADDER` at which the scaled
        configuration ``z`` keeps every clearance row of the IK under ``p`` (with the
        slots taken at ``z``); the ladder's last when it keeps none, or when the IK has no
        Gauss-Newton SQP to evaluate its rows with."""
        if self.built.gauss_newton is None:
            return MARGIN_LADDER[-1]
        x = self.built.x_layout.pack(z, self.efforts(z))
        for mu in MARGIN_LADDER:
            p_mu, slots = self.slotted_at(self.built.p_layout.replace(p, margin_scale=mu), z)
            if clearance_holds(self.built, p_mu, x) and not self.uncovered_at(p_mu, slots, z):
                return mu
        return MARGIN_LADDER[-1]

    def consider(self, z: np.ndarray, cost: float, label: str, mu: float) -> bool:
        """Judge the candidate ``z`` (kept in ``found`` when accepted, else its reason in
        ``rejected``)."""
        q = self.built.scaling.to_q(z)
        t_check = time.perf_counter()
        problems = (goal_problems(self.scene, q, self.statics, self.worlds) if self.judge
                    else goal_miss(self.scene, q))
        self.checking += time.perf_counter() - t_check
        if problems is None:
            self.found.append((cost, q, mu))
            logger.debug("IK start %s: accepted", label)
            return True
        logger.debug("IK start %s: rejected (%s)", label, problems)
        self.rejected.append((cost, problems))
        return False

    def try_start(self, start: Start, z0: np.ndarray) -> bool:
        """Solve from ``start``, scaled to ``z0``, in stages (see the module docstring),
        after judging it as it stands when it is ``exact``; whether it gave an accepted
        goal."""
        # every full solve takes the slots again where it starts
        slots = slots_at(self.scene, self.built, self.built.scaling.to_q(z0)[None])
        p_full = parameters(self.scene, self.built, slots, wrap_sign=start.sign)
        if start.exact and self.consider(z0, 0.0, f"{start.label} (as it stands)",
                                         self.margin_held(z0, p_full)):
            return True
        accepted = False
        free = None  # stage 1's solution, when already computed
        if start.label == SCENE_START and not isinstance(self.scene.goal, WrapGoal):
            accepted, free = self._scene_start(z0, p_full, start.label)
        if not accepted and time.perf_counter() <= self.deadline:
            accepted = self._staged(z0, p_full, start.label, free)
        return accepted

    def _scene_start(self, z0: np.ndarray, p_full: np.ndarray, label: str
                     ) -> tuple[bool, _FreeSolve | None]:
        """The scene's start: the full problem directly (goals near the start), after its
        SQP without the obstacles when their rows stay inactive at its solution (cheaper
        than the full solve). ``(accepted, stage 1's solution or None)``."""
        free = self.run_free(z0, p_full, fallback=False) if self.fast else None
        accepted = free is not None and free.kept and self.consider(free.z, free.cost,
                                                                     label, 1.0)
        if not accepted:
            accepted = self.run(z0, None, p_full, (label, 1.0))[4]
        if not accepted and (free is None or not free.converged) and \
                time.perf_counter() <= self.deadline:
            free = self.run_free(z0, p_full, sqp=False)  # no SQP solution: IPOPT instead
        return accepted, free

    def _staged(self, z0: np.ndarray, p_full: np.ndarray, label: str,
                free: _FreeSolve | None) -> bool:
        """Stage 1: no obstacles (``free`` when already solved); stage 2: everything, from
        stage 1's solution, then down the sample-margin ladder from the last solution.

        The judge, not IPOPT's status, decides: the NLP's margins (smooth distances, effort
        margins) are stricter than verify, so a solve that IPOPT calls infeasible can still
        end at an accepted goal. A smaller margin is tried only after a solve that
        converged (to a goal the judge rejected): one that ran out of iterations or was
        found infeasible says nothing about the margin, and the next start is the better
        bet. Where stage 1's solution already keeps the clearance rows, it solves the full
        problem too: the judge's verdict on it is final for this start (smaller margins
        leave it where it is, and IPOPT from a rejected SQP goal would stop at the same
        point)."""
        judged = free is not None  # the scene's start: stage 1 done, a kept goal judged
        z, e, reached, cost, kept = free if judged else self.run_free(z0, p_full)
        accepted = False
        if kept and not judged:
            accepted = self.consider(z, cost, f"{label} (margin scale 1)", 1.0)
        # sqp_only: no stage 1 solution, no stage 2 (it would repeat the full SQP from
        # this start)
        ladder = () if kept or not (self.ipopt or reached) else MARGIN_LADDER
        for mu in ladder:
            if accepted or time.perf_counter() > self.deadline:
                break
            p_mu = self.built.p_layout.replace(p_full, margin_scale=mu)
            z, e, converged, _, accepted = self.run(
                z, e, p_mu, (f"{label} (margin scale {mu:g})", mu))
            if not converged:
                break
        return accepted

    def result(self, timed_out: bool, t0: float) -> IKResult:
        """The search's :class:`IKResult` (``t0``: its start, ``time.perf_counter()``)."""
        found = sorted(self.found, key=lambda c: c[0])
        seconds = time.perf_counter() - t0
        if found:
            status = IKStatus.FOUND
        else:
            status = IKStatus.TIME_LIMIT if timed_out else IKStatus.ALL_STARTS_FAILED
        rejected = self.rejected
        closest = None if found or not rejected else min(rejected, key=lambda r: r[0])[1]
        return IKResult(status, tuple(q for _, q, _ in found), tuple(c for c, _, _ in found),
                        tuple(mu for _, _, mu in found), self.iterations, self.solves,
                        seconds, tuple(self.returns), closest, self.checking)


def solve_ik(scene: Scene, workspace: PlannerWorkspace, rng: np.random.Generator, *,
             starts: int = 8, max_solutions: int = 1, deadline: float = math.inf,
             worlds: Worlds | None = None, sqp_only: bool = False, judge: bool = True
             ) -> IKResult:
    """Goal configurations of ``scene`` (see the module docstring).

    Args:
        scene: the problem; its goal and obstacles.
        workspace: holds the built IK solver (built on first use).
        rng: source of the random starts.
        starts: at most this many starts (each a few SQP and IPOPT solves).
        max_solutions: stop after this many verified goal configurations.
        deadline: ``time.perf_counter()`` value [s] after which no new solve starts.
        worlds: :meth:`Worlds.of` this scene, to judge the candidates in (built when None).
        sqp_only: where the Gauss-Newton SQP solves the problem (a reach goal without a tip
            direction), no IPOPT after it fails: quick failures, for callers with a fallback
            of their own (:mod:`planner.guesses.pushed`).
        judge: check each candidate with :func:`verify` (:func:`goal_problems`); False:
            accept a converged solve whose rows all hold when it meets the goal itself
            (:func:`goal_miss`), for callers that judge what they build of the
            goals anyway (:mod:`planner.guesses.pushed`: its whole path).
    """
    t0 = time.perf_counter()
    if out_of_reach(scene):
        return IKResult(IKStatus.OUT_OF_REACH, seconds=time.perf_counter() - t0)
    search = _Search(scene, workspace, deadline, worlds, sqp_only, judge)
    n = scene.robot.n_sections
    timed_out = False
    lo = np.tile([0.0, -0.99, -0.99], (n, 1))
    stream = start_stream(scene, rng, search.statics)
    for _ in range(starts):
        if time.perf_counter() > deadline:
            timed_out = True
            break
        start = next(stream)
        z0 = np.clip(search.built.scaling.to_z(start.q), lo, 1.0 - 1e-3)
        if search.try_start(start, z0) and len(search.found) >= max_solutions:
            break
    return search.result(timed_out, t0)


def goal_search(scene: Scene, workspace: PlannerWorkspace, rng: np.random.Generator,
                until: float, worlds: Worlds | None = None) -> IKResult:
    """A plan's goal configuration (the planner's and the OMPL peer's alike):
    :func:`solve_ik` with :data:`GOAL_STARTS` starts, stopping at :data:`GOAL_SHARE` of the
    time left before ``until`` (``time.perf_counter()`` seconds, the plan's deadline)."""
    now = time.perf_counter()
    return solve_ik(scene, workspace, rng, starts=GOAL_STARTS,
                    deadline=now + GOAL_SHARE * (until - now), worlds=worlds)
