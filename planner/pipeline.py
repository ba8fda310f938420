"""The planner facade: :func:`plan` runs check the start -> goal configurations -> candidates
-> refine -> judge -> result.

1. **Start**: limits, collision (:class:`~planner.geometry.world.CollisionWorld`) and
   statics; a start that fails is ``INVALID_START``.
2. **Goal configurations**: first the certificates of :mod:`planner.nlp.unreachable` (a
   reach goal beyond the reach bound, a wrap object out of reach or a winding longer than
   the wrapping sections: ``UNREACHABLE_GOAL`` with the reason, before anything is built),
   then, for a reach goal whose single circular arc from the base meets it
   (:func:`~planner.nlp.ik_starts.single_arc`) and whose tip's straight segment from the
   start is blocked, the growth along that arc judged as it stands (:data:`GOAL_FREE`: it
   needs no goal configuration, and an accepted one ends the plan without the IK, which
   in a narrow passage takes about ten times as long as judging the arc), then the
   goal-only IK (:mod:`planner.nlp.ik`); ``UNREACHABLE_GOAL`` only when the goal
   is provably out of reach, ``SOLVER_FAILED`` when no start led to a goal configuration.
3. **Direct candidates** (:data:`DIRECT`), judged as they are: the straight line in
   configuration space to the goal configuration (``"straight"``), then, for a reach goal,
   the growth along the one circular arc to the goal (``"arc"``,
   :mod:`planner.guesses.arc`: threads holes; one check, where the pushed line costs ten
   IK solves and a check; not again when judged before the goal search with the same
   arc) and the straight line pushed clear of the obstacles
   (``"pushed"``), or, for a wrap goal, the curl onto the object through the goal's
   uncurled shape (``"curl"``, :mod:`planner.guesses.curl`). The first accepted ends this
   stage.
4. **Refined candidates** (:data:`SEEDS`): the trajectory NLP from the curl
   (``"nlp:curl"``, wrap goals: the straight line to a wrap often runs through the object
   or the table, and its NLP then runs for hundreds of iterations), from the straight
   line (``"nlp:straight"``), from the growth along the arc (``"nlp:arc"``), from the
   follow-the-leader guess (``"nlp:leader"``) and from OMPL paths
   (``"nlp:ompl:<planner>:<i>"``), each judged after its solve. A solve ends at the
   first feasible iterate whose cost has stalled
   (:class:`~planner.nlp.options.EarlyStop`). A candidate rejected for clearance alone
   is solved again from itself keeping more clearance (``":clearance+<r>"``,
   :data:`CLEARANCE_RETRIES`; for a reach goal, an early stop's retry stops early too),
   unless it passes through an obstacle between its samples (:func:`tunnels`): then, if
   its guess went round the obstacle there, again from the guess with half the step
   bound (``":steps/2"``). An early stop that verify rejects for anything else (a path
   through an obstacle included), a wrap's, or one with the retries used up, goes on from
   its path to IPOPT's convergence (``":resumed"``). A wrap whose wrapping sections enter
   the object at the goal (an edge reaching between two samples, :func:`contact_depth`)
   or between two waypoints (:func:`entry_depth`) is solved again from itself with those
   samples kept farther off (``":touch+<r>"``). A seed's first solve may take
   :data:`SEED_SHARE` of the time left; one stopped there, or where its infeasibility has
   stalled (:data:`SEED_STALL`), is paused and solved again from its last path, with the
   time then left, once every seed has had its turn
   (``":later"``); a plan whose time runs out with paused solves left is a time limit.
5. **Result**: the first verified path (or, ``keep_best``, the one of least
   :func:`path_cost`); ``success`` only if the judge accepts it.

Candidates are judged with ``verify(first_violation=True)`` (the same verdict) inside the
time limit; a check cut by the deadline rejects its candidate (``TIME_LIMIT``). NLP solves
stop early enough to leave their check its time (:data:`VERIFY_RESERVE`). Solver builds
count against the time limit (``timings["build"]`` says how much of it they took), but
for ``compile``: the solvers are then compiled once the start and the goal's certificates
have been checked, and the time limit starts after (``timings["compile"]``). Every
random draw comes from one ``numpy.random.Generator`` seeded by the options' seed, in a
fixed order, and IPOPT is deterministic: the same scene, options and seed give the same
path when no solve is cut by the clock (or by its seed's share of it).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from planner.context import JUDGE, Candidate, PlanContext
from planner.geometry.batch import capsule_distances
from planner.geometry.capsules import arm_capsules
from planner.guesses.arc import ArcGrowth, is_single_arc
from planner.guesses.base import Guess
from planner.guesses.curl import CurlIn
from planner.guesses.leader import FollowTheLeader
from planner.guesses.pushed import PushedLine, waypoint_problem
from planner.guesses.straight import StraightLine
from planner.nlp import PlannerWorkspace, SolverOptions
from planner.nlp.context import WRAP_TOUCH
from planner.nlp.deadline import InfeasibleStall
from planner.nlp.ik import IKStatus, goal_miss, goal_search
from planner.nlp.ik_starts import single_arc
from planner.nlp.refine import refine, step_bound
from planner.nlp.status import SolveStatus
from planner.nlp.unreachable import unreachable
from planner.options import PlanOptions
from planner.result import PlanResult, PlanStatus
from planner.scene.model import ReachGoal, Scene, WrapGoal
from planner.verification import Verification, ViolationKind, Worlds, wrap_measures

logger = logging.getLogger(__name__)

__all__ = ["CLEARANCE_RETRIES", "DIRECT", "GOAL_FREE", "SEEDS", "build_solvers",
           "check_start", "clearance_deficit", "contact_depth", "entry_depth", "path_cost",
           "plan", "solver_options", "tunnels"]

#: Guesses judged as they are, in order; the first accepted ends the stage.
DIRECT: tuple[str, ...] = ("straight", "arc", "pushed", "curl")
#: Direct guesses judged before the goal search too, for a reach goal that the single
#: circular arc from the base meets (:func:`~planner.nlp.ik_starts.single_arc`) and whose
#: tip's straight segment from the start is blocked (:func:`_goal_free`): they need no goal
#: configuration (:class:`~planner.guesses.arc.ArcGrowth` grows along that arc).
GOAL_FREE: tuple[str, ...] = ("arc",)
#: Guesses the trajectory NLP refines, in order.
SEEDS: tuple[str, ...] = ("curl", "straight", "arc", "leader", "ompl")
#: A seed's first NLP solve may take this fraction of the time left before the solve
#: deadline; a solve that its share stops is paused, and solved again from its last path
#: once every seed has had its turn (one seed whose solve wanders does not starve the
#: others).
SEED_SHARE = 0.4
#: A seed's first NLP solve is also paused, as by its share, where its infeasibility has
#: stalled (:class:`~planner.nlp.deadline.InfeasibleStall`): such a solve seldom ends at a
#: path that verify accepts, and its share is the other seeds' time.
SEED_STALL = InfeasibleStall()
#: Re-solves of a candidate that verify rejected for clearance alone, each from the rejected
#: path with the clearance raised by twice the deficit (at least a quarter of the scene's),
#: or, for a path through an obstacle, from the guess with half the step bound, or, for a
#: wrap whose wrapping sections enter the object at the goal, from the rejected path with
#: their samples kept twice that depth farther off.
CLEARANCE_RETRIES = 2
#: The farthest a retry keeps a wrap goal's wrapping samples from the object at the goal,
#: as a fraction of the goal's gap (:func:`contact_depth`; the band must stay open).
TOUCH_CAP = 0.5
#: Configurations probed along a segment rejected for clearance (see :func:`tunnels`); a
#: retry follows only if none of them penetrates an obstacle.
TUNNEL_PROBES = 9
#: An NLP solve stops early enough to leave its path's check this many times the time the
#: first direct candidate's check took, and at least this fraction of the time limit (a
#: solve stops at an iteration's end, and a check near obstacles takes longer than a
#: rejection).
VERIFY_RESERVE = 2.0
VERIFY_RESERVE_FRACTION = 0.1


#: One step of :func:`_refinements`: a judged candidate.
_Refined = tuple[Candidate, Verification]


def _guesses(options: PlanOptions, ompl_path: Callable[..., Any] | None
             ) -> dict[str, Guess]:
    """The guesses these options use, by name."""
    out: dict[str, Guess] = {"straight": StraightLine()}
    if options.use_pushed:
        out["pushed"] = PushedLine()
    if options.use_leader:
        out["leader"] = FollowTheLeader()
    if options.use_arc:
        out["arc"] = ArcGrowth()
    if options.use_curl:
        out["curl"] = CurlIn()
    if options.use_ompl:
        from planner.guesses.ompl_guess import OmplGuesses  # lazy: optional stage

        out["ompl"] = OmplGuesses(ompl_path)
    return out


def check_start(scene: Scene, workspace: PlannerWorkspace, worlds: Worlds | None = None
                ) -> str | None:
    """Why the start is invalid (limits, collision, statics), or None when it is fine.
    ``worlds``: :meth:`Worlds.of` this scene, to reuse (built when None)."""
    robot, q = scene.robot, scene.start
    problems = robot.limit_violations(q)
    if problems:
        return "; ".join(problems)
    worlds = worlds or Worlds.of(scene, workspace.judging)
    hit = sorted({name for world in (worlds.main, worlds.wrapped) if world is not None
                  for name in world.in_collision(robot, q).obstacles})
    if hit:
        return f"the start overlaps {', '.join(hit)}"
    statics = workspace.statics(scene)
    if statics is not None:
        res = statics.batch(np.asarray(q, float)[None])[0]  # min_efforts' verdict
        if not res.feasible:
            return "; ".join(res.violations)
    return None


def path_cost(scene: Scene, path: np.ndarray) -> float:
    """What ``keep_best`` minimises: the tip's path length [m] along ``path`` ``(K, n, 3)``
    (waypoint to waypoint)."""
    tips = scene.robot.tip_transform(np.asarray(path, float))[:, :3, 3]
    return float(np.linalg.norm(np.diff(tips, axis=0), axis=1).sum())


def tunnels(scene: Scene, path: np.ndarray, v: Verification, worlds: Worlds
            ) -> str | None:
    """Does the motion ``path`` ``(K, n, 3)`` penetrate an obstacle of ``worlds`` on the
    segment of ``v``'s first clearance or collision violation (probed at
    :data:`TUNNEL_PROBES` configurations)? Says where (``"through <obstacle> (<depth> m
    deep) between waypoints i and i + 1"``), or None. A path that jumps through an
    obstacle between the NLP's samples keeps the clearance at all of them, so more
    clearance cannot cure it; a judge that stops at the first violation sees only the
    edge of the obstacle."""
    i = _violated_segment(path, v)
    if i is None:
        return None
    for q in _probes(path, i):
        for world in (worlds.main, worlds.wrapped):
            c = None if world is None else world.min_distance(scene.robot, q)
            if c is not None and c.distance < -2.0 * c.max_inflation:  # the tube overlaps
                return (f"through {c.obstacle} ({c.penetration_depth:.3g} m deep) between "
                        f"waypoints {i} and {i + 1}")
    return None


def contact_depth(scene: Scene, q: np.ndarray, worlds: Worlds) -> float:
    """How deep [m] a wrap goal's wrapping sections enter the wrapped object at the
    configuration ``q`` ``(n_sections, 3)`` (0 when they do not, and for a reach goal)."""
    goal = scene.goal
    if not isinstance(goal, WrapGoal) or worlds.wrapped is None:
        return 0.0
    caps = arm_capsules(scene.robot, np.asarray(q, float), JUDGE.capsule_tolerance)
    found = worlds.wrapped.section_clearances(caps, [k - 1 for k in goal.sections])
    return max(0.0, max(-c.exact().distance for c in found))


def entry_depth(scene: Scene, path: np.ndarray, v: Verification, worlds: Worlds) -> float:
    """How deep [m] a wrap goal's wrapping sections enter the wrapped object on the segment
    of ``v``'s first clearance or collision violation (the deepest of
    :data:`TUNNEL_PROBES` configurations along it, :func:`contact_depth`); 0 when they do
    not, and for a reach goal."""
    i = _violated_segment(path, v) if isinstance(scene.goal, WrapGoal) else None
    if i is None:
        return 0.0
    return max(contact_depth(scene, q, worlds) for q in _probes(path, i))


def _violated_segment(path: np.ndarray, v: Verification) -> int | None:
    """The first waypoint of the segment of ``v``'s first clearance or collision violation
    (the last segment for one at the final waypoint), or None."""
    where = next((x for x in v.violations if x.waypoint is not None
                  and x.kind in (ViolationKind.CLEARANCE, ViolationKind.COLLISION)), None)
    if where is None or len(path) < 2:
        return None
    return min(where.waypoint, len(path) - 2)


def _probes(path: np.ndarray, i: int) -> Iterator[np.ndarray]:
    """:data:`TUNNEL_PROBES` configurations evenly along segment ``i`` of ``path``, its
    ends included."""
    for t in np.linspace(0.0, 1.0, TUNNEL_PROBES):
        yield (1.0 - t) * path[i] + t * path[i + 1]


def clearance_deficit(scene: Scene, v: Verification) -> float | None:
    """How much [m] clearance ``v`` found missing when clearance (or contact) is all it
    rejected, else None: the required clearance minus the smallest distance checked."""
    kinds = {x.kind for x in v.violations}
    if not kinds or not kinds <= {ViolationKind.CLEARANCE, ViolationKind.COLLISION}:
        return None
    required = JUDGE.required(scene.planner.clearance)
    return max(required - min(v.min_clearance, v.proven_clearance), 0.0)


class _Outcome:
    """The plan's verified candidates so far: the first wins, or (``keep_best``) the one
    whose tip travels least; and the last rejected candidate, to report a failure."""

    def __init__(self, ctx: PlanContext) -> None:
        self.ctx = ctx
        self.best: tuple[float, Candidate, Verification] | None = None
        self.last: tuple[Candidate, Verification] | None = None

    def accept(self, cand: Candidate, v: Verification) -> bool:
        """Record an accepted candidate; True when it ends the plan (first path wins)."""
        if not self.ctx.options.keep_best:
            self.best = (0.0, cand, v)
            return True
        cost = path_cost(self.ctx.scene, cand.path)
        if self.best is None or cost < self.best[0]:
            self.best = (cost, cand, v)
        return False

    def reject(self, cand: Candidate, v: Verification) -> None:
        self.last = (cand, v)


def _timed(ctx: PlanContext, it: Iterator[Candidate]) -> Iterator[Candidate]:
    """``it``'s candidates, the time spent making them (less solver builds, which the
    clock counts) added to ``timings["guess"]``."""
    while True:
        t0, built = time.perf_counter(), ctx.clock.build
        cand = next(it, None)
        ctx.timings["guess"] += time.perf_counter() - t0 - (ctx.clock.build - built)
        if cand is None:
            return
        yield cand


def _refinements(ctx: PlanContext, seed: Candidate, share: float | None = None
                 ) -> Iterator[_Refined | None]:
    """The trajectory NLP from ``seed`` and its retries, each judged: yields every judged
    candidate; ends after an accepted one or when a retry cannot help. With ``share``, the
    first solve (from the seed's guess) may take that fraction of the time left before the
    solve deadline; when that stops it, or its infeasibility stalls (:data:`SEED_STALL`),
    its candidate is followed by None (a pause), and
    when the generator is next advanced it is solved again from its last path, to the solve
    deadline (``":later"``). The solves that go on from a solution's path (resumed after an
    early stop, retried for clearance or touch) are not bounded: they refine a path the
    NLP has already brought near feasibility."""
    scene = ctx.scene
    built = ctx.build(lambda: ctx.workspace.trajectory(scene, ctx.waypoints))
    guess = np.asarray(seed.path, float)
    start_path, clearance = guess, scene.planner.clearance
    step = step_bound(scene, start_path)  # the guess's: clearance retries keep it
    label = won = f"nlp:{seed.source}"
    wrap = isinstance(scene.goal, WrapGoal)
    early = ctx.workspace.options.early_stop
    attempt, first, touch = 0, True, WRAP_TOUCH
    while attempt <= CLEARANCE_RETRIES:
        if not first and ctx.clock.expired():
            return
        first = False
        deadline, stall = ctx.clock.solve_deadline(), None
        if share is not None:  # the first solve only: those from its paths make progress
            deadline, share, stall = min(deadline, ctx.clock.share(share)), None, SEED_STALL
        r = refine(scene, built, ctx.workspace, start_path, deadline,
                   ctx.wrap_sign, step, clearance, ctx.margin_scale, early, touch, stall)
        ctx.timings["solve"] += r.seconds
        ctx.timings["trajectory_solves"] += 1
        v = ctx.judge(r.path)
        cand = Candidate(r.path, won, r.status, r.return_status, r.iterations)
        logger.info("%s: %s, %d iterations, verify %s", won, r.return_status, r.iterations,
                    v.message)
        if v.accepted:
            yield cand, v
            return
        if r.status is SolveStatus.STALLED or (
                r.status is SolveStatus.STOPPED and deadline < ctx.clock.solve_deadline()
                and time.perf_counter() >= deadline):
            # stalled, or stopped by its share (its deadline reached, and that was the
            # share's, not the plan's): the other seeds take their turns before it goes on
            yield cand, v
            yield None
            start_path, won = r.path, f"{won}:later"
            continue
        stopped_early = r.status is SolveStatus.FEASIBLE
        # the retries follow a converged solve, and a reach's early stop while they last
        retry = not stopped_early or (not wrap and attempt < CLEARANCE_RETRIES)
        depth = 0.0
        if retry and wrap and touch < TOUCH_CAP * scene.goal.gap:
            depth = max(contact_depth(scene, r.path[-1], ctx.worlds),
                        entry_depth(scene, r.path, v, ctx.worlds))
        deficit = clearance_deficit(scene, v) if retry and depth == 0.0 else None
        through = None if deficit is None else tunnels(scene, r.path, v, ctx.worlds)
        if stopped_early and (not retry or deficit is None or through):
            # Stopped early and rejected where no retry applies: the same solve goes on
            # from there to IPOPT's convergence (no retry used up).
            yield cand, v
            start_path, early, won = r.path, None, f"{won}:resumed"
            continue
        attempt += 1
        if depth > 0.0:
            # A wrapping section enters the object at the goal (an edge reached between two
            # of its samples) or on the way there (between two waypoints). Again from this
            # path, its samples kept farther off.
            yield cand, v
            touch = min(touch + 2.0 * depth, TOUCH_CAP * scene.goal.gap)
            start_path, won = r.path, f"{label}:touch+{attempt}"
            continue
        if through:
            cand = Candidate(r.path, won, r.status, r.return_status, r.iterations,
                             f"the path passes {through}")
        yield cand, v
        if deficit is None:
            return
        if through:
            # More clearance cannot cure a jump through an obstacle. If the guess went round
            # it there (the same segment clear), again from the guess with half the step
            # bound (the midpoint samples then lie closer); a guess that passes through it
            # too is given up.
            if tunnels(scene, guess, v, ctx.worlds):
                logger.info("%s: the path passes through an obstacle, as its guess does", won)
                return
            logger.info("%s: the path passes through an obstacle: steps halved", won)
            step, start_path, won = step.halved(), guess, f"{won}:steps/2"
            continue
        # Rejected for clearance alone: again from this path, keeping more.
        clearance += max(2.0 * deficit, 0.25 * scene.planner.clearance)
        start_path, won = r.path, f"{label}:clearance+{attempt}"


def _goal_free(ctx: PlanContext) -> bool:
    """Whether the :data:`GOAL_FREE` guesses are judged before the goal search: for a
    reach goal that the single circular arc from the base meets as it stands (its tip
    position and direction; the judge decides the rest), when the straight segment from
    the start's tip to the goal, swept by the distal section's radius plus the scene's
    clearance, meets a primitive obstacle. Where that segment is clear, the IK's goal near
    the start usually leaves the straight line clear, which is cheaper than the arc and
    moves the arm less; meshes do not count (their scenes keep the IK first)."""
    scene = ctx.scene
    goal = scene.goal
    if not isinstance(goal, ReachGoal):
        return False
    prims = ctx.worlds.batched()[0].primitives
    if not len(prims):
        return False
    robot = scene.robot
    tip = robot.tip_transform(np.asarray(scene.start, float))[:3, 3]
    radius = robot.sections[-1].diameter / 2.0 + scene.planner.clearance
    _, lower = capsule_distances(prims, tip[None], np.asarray(goal.position, float)[None],
                                 np.array([radius]))
    if not float(lower.min()) < 0.0:
        return False
    q_arc = single_arc(scene)
    return q_arc is not None and goal_miss(scene, q_arc) is None


def _goal(ctx: PlanContext) -> PlanContext | PlanResult:
    """The context with the IK's goal configuration, or the failed plan's result."""
    scene = ctx.scene
    ctx.build(lambda: ctx.workspace.ik(scene))
    t0 = time.perf_counter()
    ik = goal_search(scene, ctx.workspace, ctx.rng, ctx.clock.solve_deadline(), ctx.worlds)
    ctx.timings["ik"] = time.perf_counter() - t0
    ctx.timings["ik_iterations"] = float(ik.iterations)
    if not ik.found:
        # Unreachable only when proven (beyond the arm's reach); a search that found no
        # goal configuration is a solver failure, not a proof (a time limit only when the
        # plan's clock ran out, not the search's share of it).
        if ik.status is IKStatus.TIME_LIMIT and not ctx.clock.expired():
            status = PlanStatus.SOLVER_FAILED
            why = "the goal search used its share of the time without finding a goal " \
                  "configuration"
        else:
            status = {IKStatus.TIME_LIMIT: PlanStatus.TIME_LIMIT,
                      IKStatus.OUT_OF_REACH: PlanStatus.UNREACHABLE_GOAL}.get(
                          ik.status, PlanStatus.SOLVER_FAILED)
            why = ik.status.value
        closest = f"; the closest candidate was rejected: {ik.closest}" if ik.closest else ""
        return _result(ctx, status, message=f"{status.message}: {why}{closest}")
    q_goal = ik.solutions[0]
    wrap_sign = 1.0
    if isinstance(scene.goal, WrapGoal):
        wrap_sign = 1.0 if wrap_measures(scene, q_goal)[0] >= 0 else -1.0
    return ctx.with_goal(q_goal, ik.margin_scales[0], wrap_sign)


def solver_options(options: PlanOptions) -> SolverOptions:
    """The solver options of the workspace :func:`plan` makes for ``options``: derivatives
    compiled with ``compile``, and ``obstacle_slots`` slots when set (else the default)."""
    slots = {} if options.obstacle_slots is None else {"obstacle_slots": options.obstacle_slots}
    return SolverOptions(compile_derivatives=options.compile, **slots)


def plan(scene: Scene, options: PlanOptions | None = None, *,
         workspace: PlannerWorkspace | None = None,
         ompl_path: Callable[..., Any] | None = None, **overrides: Any) -> PlanResult:
    """Plan a verified path for ``scene``.

    Args:
        scene: the problem.
        options: the plan's knobs (:class:`~planner.options.PlanOptions`; default: its
            defaults, the scene's seed, time limit and waypoints).
        workspace: per-process cache of built solvers (a fresh one when None: pass one in
            to reuse solvers across plans).
        ompl_path: stands in for :func:`planner.guesses.ompl_guess.ompl_path` (same
            signature).
        **overrides: fields of :class:`~planner.options.PlanOptions` that replace those of
            ``options`` (``plan(scene, seed=3, use_ompl=False)``).

    Raises:
        ValueError: an invalid option (an unknown or refused ``ompl_planner``, ...);
            ``compile`` or ``obstacle_slots`` with a ``workspace`` built otherwise.
        TypeError: an unknown option name.

    Returns:
        A :class:`PlanResult`; ``success`` iff verify accepted its path.
    """
    t_start = time.perf_counter()
    options = (options or PlanOptions()).replace(**overrides)
    options = options.resolved(scene.planner.seed, scene.planner.time_limit,
                               scene.planner.waypoints)
    if workspace is None:
        workspace = PlannerWorkspace(solver_options(options))
    elif options.compile and not workspace.options.compile_derivatives:
        raise ValueError("PlanOptions.compile: the workspace given was built without "
                         "compiled derivatives")
    elif (options.obstacle_slots is not None
          and options.obstacle_slots != workspace.options.obstacle_slots):
        raise ValueError(f"PlanOptions.obstacle_slots: {options.obstacle_slots}, but the "
                         f"workspace given was built with "
                         f"{workspace.options.obstacle_slots}")
    guesses = _guesses(options, ompl_path)
    ctx = PlanContext.create(scene, options, workspace, t_start)
    # ---- start ----
    why = check_start(scene, workspace, ctx.worlds)
    if why is not None:
        return _result(ctx, PlanStatus.INVALID_START,
                       message=f"{PlanStatus.INVALID_START.message}: {why}")
    # ---- goal configurations ----
    why = unreachable(scene)  # a certificate from bounds: nothing built or solved
    if why is not None:
        return _result(ctx, PlanStatus.UNREACHABLE_GOAL,
                       message=f"{PlanStatus.UNREACHABLE_GOAL.message}: {why}")
    if options.compile:
        ctx = _compiled_first(ctx)
    outcome = _Outcome(ctx)
    judged: dict[str, list[Candidate]] = {}
    if _goal_free(ctx) and (solved := _judge_direct(ctx, guesses, outcome, judged,
                                                      GOAL_FREE)) is not None:
        return solved
    goal = _goal(ctx)
    if isinstance(goal, PlanResult):
        # keep_best: an arc accepted before a goal search that failed is still the plan
        return goal if outcome.best is None else _final(ctx, outcome)
    ctx = goal
    if ("arc" in judged and is_single_arc(ctx.q_goal)
            and not np.array_equal(ctx.q_goal, single_arc(scene))):
        del judged["arc"]  # the growth along the goal's own arc, not the one judged
    # ---- candidates judged as they are ----
    if (solved := _judge_direct(ctx, guesses, outcome, judged)) is not None:
        return solved
    # ---- candidates refined by the NLP, then judged ----
    # a guess judged in full above is refined from the same candidates, not proposed again
    seeds = [iter(judged[n]) if n in judged else guesses[n].propose(ctx)
             for n in SEEDS if n in guesses]  # draws in plan order
    paused: list[Iterator[_Refined | None]] = []
    for proposals in seeds:
        for seed in _timed(ctx, _until_expired(ctx, proposals)):
            runs = _refinements(ctx, seed, SEED_SHARE)
            if (solved := _follow(ctx, runs, outcome, paused)) is not None:
                return solved
        if ctx.clock.expired():
            break
    while paused:  # every seed has had its turn: the paused solves go on, in order
        if time.perf_counter() >= ctx.clock.solve_deadline():
            break  # out of time with solves left: a time limit (see _final)
        if (solved := _follow(ctx, paused.pop(0), outcome, None)) is not None:
            return solved
    return _final(ctx, outcome, unfinished=bool(paused))


def _compiled_first(ctx: PlanContext) -> PlanContext:
    """``ctx`` started again once the solvers its plan builds are compiled
    (:attr:`PlanOptions.compile`): the IK, the pushed line's waypoint IK and the trajectory
    NLP, each loaded where compiled before. A compile takes a minute or two per structure
    and no build can be stopped, so it is not charged to the time limit, which it would
    outlast, leaving the plan no time; ``timings["compile"]`` says how long it took."""
    began = time.perf_counter()
    scene, workspace = ctx.scene, ctx.workspace
    build_solvers(scene, workspace, ctx.waypoints, pushed=ctx.options.use_pushed)
    now = time.perf_counter()
    fresh = PlanContext.create(scene, ctx.options, workspace, now)
    fresh.timings["compile"] = now - began
    return fresh


def build_solvers(scene: Scene, workspace: PlannerWorkspace, waypoints: int, *,
                  ik: bool = True, trajectory: bool = True, pushed: bool = True) -> None:
    """Build in ``workspace`` (or load, where compiled) the solvers a plan of ``scene``
    over ``waypoints`` waypoints builds: with ``ik`` the goal's IK, with ``trajectory`` the
    trajectory NLP, with ``pushed`` the IK of the pushed line's waypoints (reach goals)."""
    if ik:
        workspace.ik(scene)
    if trajectory:
        workspace.trajectory(scene, waypoints)
    if pushed and (problem := waypoint_problem(scene)) is not None:
        workspace.ik(problem)


def _follow(ctx: PlanContext, runs: Iterator[_Refined | None], outcome: _Outcome,
            paused: list[Iterator[_Refined | None]] | None) -> PlanResult | None:
    """Take the judged candidates of ``runs`` (:func:`_refinements`) into ``outcome`` until
    one ends the plan (its result), ``runs`` ends (None) or pauses (None; ``runs`` is
    appended to ``paused``)."""
    for step in runs:
        if step is None:
            if paused is None:
                raise RuntimeError("a resumed refinement paused again")
            paused.append(runs)
            return None
        cand, v = step
        _count_solve(ctx, cand, v)
        if not v.accepted:
            outcome.reject(cand, v)
        elif outcome.accept(cand, v):
            return _result(ctx, PlanStatus.SOLVED, cand, v)
    return None


def _count_solve(ctx: PlanContext, cand: Candidate, v: Verification) -> None:
    """Count a judged NLP solution in ``timings``: ``nlp_converged`` solves that IPOPT
    called converged or stopped early (:attr:`SolveStatus.FEASIBLE`), ``nlp_rejected`` of
    those that verify rejected (the NLP's rows missed something between or at its
    samples); ``nlp_early`` and ``nlp_early_rejected`` the same of the early stops alone."""
    if cand.status is None or not cand.status.converged:
        return
    ctx.timings["nlp_converged"] += 1
    ctx.timings["nlp_rejected"] += not v.accepted
    if cand.status is SolveStatus.FEASIBLE:
        ctx.timings["nlp_early"] += 1
        ctx.timings["nlp_early_rejected"] += not v.accepted


def _judge_direct(ctx: PlanContext, guesses: dict[str, Guess], outcome: _Outcome,
                  judged: dict[str, list[Candidate]], names: tuple[str, ...] = DIRECT
                  ) -> PlanResult | None:
    """Judge the candidates of the guesses ``names`` as they are, until one is
    accepted: the plan when that ends it (first path wins), else None. ``judged`` gets the
    candidates of every guess whose candidates were all judged, by name (the NLP refines
    them without proposing them again; a guess already in it is not judged again). The
    first check's time sets the clock's reserve: an NLP solve stops that much before the
    deadline, so that its path can still be judged."""
    for name in (n for n in names if n in guesses and n not in judged):
        made: list[Candidate] = []
        for cand in _timed(ctx, guesses[name].propose(ctx)):
            made.append(cand)
            t0 = time.perf_counter()
            v = ctx.judge(cand.path)
            if not ctx.clock.reserve:
                ctx.clock.reserve = max(VERIFY_RESERVE * (time.perf_counter() - t0),
                                        VERIFY_RESERVE_FRACTION * ctx.options.time_limit)
            logger.info("%s: verify %s", cand.source, v.message)
            if v.accepted:
                if outcome.accept(cand, v):
                    return _result(ctx, PlanStatus.SOLVED, cand, v)
                return None  # kept as the best so far; the NLP's candidates follow
        judged[name] = made
    return None


def _until_expired(ctx: PlanContext, it: Iterator[Candidate]) -> Iterator[Candidate]:
    """``it``'s candidates, none asked for once the clock has run out."""
    while not ctx.clock.expired():
        cand = next(it, None)
        if cand is None:
            return
        yield cand


def _final(ctx: PlanContext, outcome: _Outcome, unfinished: bool = False) -> PlanResult:
    """The result once every candidate is tried, or the time is up (``unfinished``: paused
    solves were left): the best verified, or why none was."""
    if outcome.best is not None:
        _, cand, v = outcome.best
        return _result(ctx, PlanStatus.SOLVED, cand, v)
    if outcome.last is None:
        expired = ctx.clock.expired()
        return _result(ctx, PlanStatus.TIME_LIMIT if expired else PlanStatus.NO_INITIAL_GUESS)
    cand, v = outcome.last
    if ctx.clock.expired() or unfinished or cand.status is SolveStatus.STOPPED:
        status = PlanStatus.TIME_LIMIT
    elif cand.status is not None and cand.status.converged:
        status = PlanStatus.VERIFICATION_FAILED
    else:
        status = PlanStatus.SOLVER_FAILED
    return _result(ctx, status, cand, v,
                   message=f"{status.message} ({v.message}; {cand.note})" if cand.note else "")


def _result(ctx: PlanContext, status: PlanStatus, cand: Candidate | None = None,
            verification: Verification | None = None, message: str = "") -> PlanResult:
    """The :class:`PlanResult` of ``status`` with ``cand``'s path (none when None)."""
    scene, timings = ctx.scene, ctx.timings
    timings["total"] = time.perf_counter() - ctx.started
    timings["build"] = ctx.clock.build
    robot = scene.robot
    n = robot.n_sections
    statics = ctx.workspace.statics(scene)
    names = statics.layout.names if statics is not None else ()
    seed = None if cand is None else cand.source
    iterations = None if cand is None else cand.iterations
    solver_status = None if cand is None else cand.return_status
    if cand is None or not np.all(np.isfinite(cand.path)):  # no path, or none to report
        empty = np.zeros((0, n, 3))
        return PlanResult(status, empty, np.zeros((0, 3)), np.zeros((0, robot.n_actuators)),
                          np.zeros((0, len(names))), tuple(names), seed=seed, timings=timings,
                          iterations=iterations, solver_status=solver_status,
                          verification=verification, message=message or status.message)
    path = cand.path
    tips = robot.tip_transform(path)[:, :3, 3]  # batched over the waypoints
    lengths = robot.actuator_lengths(path)
    if statics is not None:
        efforts_a = statics.held_efforts(path)
        min_tension = statics.layout.min_tension(efforts_a)
    else:
        efforts_a = np.full((len(path), 0), np.nan)
        min_tension = math.nan
    v = verification
    return PlanResult(status, path, tips, lengths, efforts_a, tuple(names),
                      # a check stopped at its first violation measured part of the path
                      min_clearance=v.min_clearance if v and v.complete else math.nan,
                      min_tension=min_tension, wrap_angle=v.wrap_angle if v else None,
                      tip_error=v.tip_error if v else None, seed=seed, timings=timings,
                      iterations=iterations, solver_status=solver_status, verification=v,
                      message=message or (status.message if v is None else
                                          f"{status.message} ({v.message})"))
