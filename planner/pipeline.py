"""The planner facade: :func:`plan` runs start check -> IK -> guesses -> NLP -> verify.

Flow: the start is checked (limits, collision via :class:`~planner.geometry.world.CollisionWorld`,
statics via ``Statics.min_efforts``) -> ``INVALID_START``; goal-only IK
(:mod:`planner.nlp.ik`) -> ``UNREACHABLE_GOAL`` when the goal is provably out of reach,
``SOLVER_FAILED`` when no start led to a goal configuration; the straight line from the start to
the IK goal resampled to K waypoints is the plan if :func:`~planner.verification.judge.verify`
accepts
it (seed ``"straight"``); else, for a reach goal, the straight line pushed clear
(:mod:`planner.guesses.pushed`, ``"pushed"``) if verify accepts it; else the trajectory NLP from the
straight line (``"nlp:straight"``); else, for
a reach goal, from the follow-the-leader guess (:mod:`planner.guesses.leader`, ``"nlp:leader"``);
else OMPL guesses (:func:`planner.guesses.ompl_guess.ompl_path`, seeds derived from ``seed``), each
refined by the NLP (``"nlp:ompl:<planner>:<i>"``). The NLP runs at the sample-margin scale
the IK goal was found with; a candidate rejected for clearance alone is solved again from
itself with more clearance (``":clearance+<r>"`` appended, :data:`CLEARANCE_RETRIES`), unless
it passes through an obstacle (:func:`tunnels`): then, if its guess went round the obstacle
there, again from the guess with half the step bound (``":steps/2"``), else not at all.
Candidates are judged with
``verify(first_violation=True)`` (same verdict) inside the time limit (a check
cut by the deadline rejects its candidate: ``TIME_LIMIT``); NLP solves stop early enough to
leave their check its time (:data:`VERIFY_RESERVE`). The first verified path wins
(or, ``keep_best``, the one of least :func:`path_cost`); ``success`` only if verify accepts
it. Same scene and seed -> same path (every random draw comes from a
``numpy.random.Generator`` seeded by ``seed``; IPOPT is deterministic); wall-clock limits
can cut a solve at a different iteration, so determinism holds when solves end on their
own.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from planner.guesses.leader import leader_guess
from planner.guesses.pushed import pushed_line, waypoint_problem
from planner.nlp.ik import IKStatus, out_of_reach, solve_ik
from planner.nlp.problems import (
    BuiltProblem,
    PlannerWorkspace,
    Scaling,
    initial_efforts,
    parameters,
    points_per_section,
    slot_configs,
    solve,
)
from planner.nlp.slots import uncovered
from planner.result import PlanResult, PlanStatus
from planner.scene.model import ReachGoal, Scene, WrapGoal
from planner.verification.judge import Verification, VerifyOptions, ViolationKind, Worlds, verify

logger = logging.getLogger(__name__)

#: OMPL guesses tried after the straight line, at most.
OMPL_ATTEMPTS = 3
#: Each OMPL guess gets half the time left, at least this much [s] (worker start-up
#: included) when that much is left; none is started with less than a quarter of it.
OMPL_MIN_SECONDS = 2.0
#: The pushed straight line (:mod:`planner.guesses.pushed`) may take this share of the time left
#: (less the reserve of the final check) before its IK solves stop.
PUSHED_SHARE = 0.1
#: Re-solves of a candidate that verify rejected for clearance alone, each from the rejected
#: path with the clearance raised by twice the deficit (at least a quarter of the scene's),
#: or, for a path through an obstacle, from the guess with half the step bound.
CLEARANCE_RETRIES = 2
#: Trajectory solves again with the slots of the solution (see :func:`_refine`), at most.
SLOT_RETRIES = 2
#: IPOPT's return status when the deadline callback stopped it (the solve's deadline lies a
#: reserve before the plan's: the plan ran out of time although its clock has not yet).
STOPPED = "User_Requested_Stop"
#: The follow-the-leader guess (:mod:`planner.guesses.leader`) may take this share of the time
#: left before its IK solves stop.
LEADER_SHARE = 1.0 / 3.0
#: Configurations probed along a segment rejected for clearance (see :func:`tunnels`); a
#: retry follows only if none of them penetrates an obstacle.
TUNNEL_PROBES = 9
#: An NLP solve stops early enough to leave its path's check this many times the time the
#: straight line's check took, and at least this fraction of the time limit (a solve stops
#: at an iteration's end, and a check near obstacles takes longer than a rejection: on
#: reach-through-gap one iteration is ~0.3 s and its path's check ~0.4 s).
VERIFY_RESERVE = 2.0
VERIFY_RESERVE_FRACTION = 0.1
#: How candidates are judged: the same verdict as a full verify, stopping at the first
#: violation (a rejected candidate costs a fraction of a full check).
JUDGE = VerifyOptions(first_violation=True)


def straight_line(q_a: np.ndarray, q_b: np.ndarray, waypoints: int) -> np.ndarray:
    """``(waypoints, n_sections, 3)``: evenly spaced on the line in ``(s, kx, ky)``."""
    t = np.linspace(0.0, 1.0, waypoints)[:, None, None]
    return (1.0 - t) * np.asarray(q_a, float)[None] + t * np.asarray(q_b, float)[None]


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


class StepBound(NamedTuple):
    """The trajectory NLP's bounds on a step between waypoints: ``z``, the normalised
    step; ``travel`` [m], every backbone sample's displacement in space."""

    z: float
    travel: float

    def halved(self) -> StepBound:
        return StepBound(0.5 * self.z, 0.5 * self.travel)


def step_bound(scene: Scene, guess: np.ndarray) -> StepBound:
    """The trajectory NLP's step bounds for ``guess`` ``(K, n, 3)``: the normalised step at
    most 2.5 times the guess's largest, and at least a tenth of the range; every backbone
    sample's displacement (the NLP's samples, :func:`planner.nlp.problems.points_per_section`) at
    most 2.5 times the largest of the guess's, and at least twice the largest section
    radius plus the clearance.

    Why in space too: a normalised step of the same size moves the arm by very different
    amounts across the workspace, and the NLP checks its rows at the waypoints and the
    midpoints only. On mesh-clutter-0000 (suite) its path from the straight line jumped
    the ring's 36 mm rim between waypoints 7 and 8 with a tip step of 0.15 m, and with
    half and a third of the normalised bound it jumped it all the same (tip steps 0.22
    and 0.33 m); bounding the tip's step alone, the middle of the distal section still
    went through the rim (31 mm deep)."""
    robot = scene.robot
    Z = Scaling.of(robot).to_z(guess)
    steps = np.sqrt(((Z[1:] - Z[:-1]) ** 2).sum(axis=(1, 2)))
    pts, _ = robot.backbone(np.asarray(guess, float), points_per_section(robot, scene.goal))
    pts = pts.reshape(len(guess), -1, 3)
    travel = np.linalg.norm(np.diff(pts, axis=0), axis=2)
    radius = max(sec.diameter for sec in robot.sections) / 2.0
    return StepBound(max(2.5 * float(steps.max()), 0.1),
                     max(2.5 * float(travel.max()), 2.0 * (radius + scene.planner.clearance)))


def _refine(scene: Scene, built: BuiltProblem, workspace: PlannerWorkspace,
            guess: np.ndarray, deadline: float, wrap_sign: float, step: StepBound,
            clearance: float | None = None, margin_scale: float = 1.0
            ) -> tuple[np.ndarray, dict, float]:
    """Trajectory NLP from ``guess`` ``(K, n, 3)`` with steps bounded by ``step``
    (:func:`step_bound`) keeping ``clearance`` [m] (None: the scene's) with sample margins
    scaled by ``margin_scale``: ``(path, stats, seconds)``.

    The obstacle slots are the guess's (:mod:`planner.nlp.slots`); when the solution comes
    closer than its need to an obstacle outside its slots, it is solved again from there
    with the slots taken at the solution, at most :data:`SLOT_RETRIES` times."""
    t0 = time.perf_counter()
    ctx = built.extra["ctx"]
    statics = workspace.statics(scene)
    Z = built.scaling.to_z(guess)
    K = guess.shape[0]
    mids = 0.5 * (guess[:-1] + guess[1:])
    efforts = initial_efforts(statics, ctx, np.concatenate([guess[1:], mids]))
    x = np.concatenate([Z[1:].ravel(), efforts.ravel()])
    goal_q = guess[-1]
    keep = scene.planner.clearance if clearance is None else clearance
    need = ctx.slot_need(keep, margin_scale)
    n = scene.robot.n_sections
    path, iterations = np.asarray(guess, float), 0
    for attempt in range(1 + SLOT_RETRIES):
        slots = ctx.assign_slots(scene, slot_configs(path))
        p = parameters(scene, built, slots, wrap_sign=wrap_sign, step=step.z, travel=step.travel,
                       clearance=clearance, margin_scale=margin_scale, goal_q=goal_q)
        x, stats, _ = solve(built, p, x, deadline)
        iterations += int(stats.get("iter_count", 0))
        Zs = x[:3 * n * (K - 1)].reshape(K - 1, n, 3)
        path = np.concatenate([scene.start[None], built.scaling.to_q(Zs)])
        if (attempt == SLOT_RETRIES or time.perf_counter() > deadline
                or not uncovered(ctx.slotted(scene), ctx.points(slot_configs(path)), slots,
                                 need)):
            break
        logger.info("trajectory: a sample came near an obstacle outside its slots: "
                    "solving again with the solution's slots")
    return path, {**stats, "iter_count": iterations}, time.perf_counter() - t0


def _result(scene: Scene, workspace: PlannerWorkspace, status: PlanStatus, path: np.ndarray,
            verification: Verification | None, *, seed: str | None, timings: dict,
            iterations: int | None, solver_status: str | None, message: str = ""
            ) -> PlanResult:
    robot = scene.robot
    n = robot.n_sections
    statics = workspace.statics(scene)
    names = statics.layout.names if statics is not None else ()
    if path.size == 0:
        empty = np.zeros((0, n, 3))
        return PlanResult(status, empty, np.zeros((0, 3)), np.zeros((0, robot.n_actuators)),
                          np.zeros((0, len(names))), tuple(names), seed=seed, timings=timings,
                          iterations=iterations, solver_status=solver_status,
                          verification=verification, message=message or status.message)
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
    where = next((x for x in v.violations if x.waypoint is not None
                  and x.kind in (ViolationKind.CLEARANCE, ViolationKind.COLLISION)), None)
    if where is None:
        return None
    i = min(where.waypoint, len(path) - 2)
    for t in np.linspace(0.0, 1.0, TUNNEL_PROBES):
        q = (1.0 - t) * path[i] + t * path[i + 1]
        for world in (worlds.main, worlds.wrapped):
            c = None if world is None else world.min_distance(scene.robot, q)
            if c is not None and c.distance < -2.0 * c.max_inflation:  # the tube overlaps
                return (f"through {c.obstacle} ({c.penetration_depth:.3g} m deep) between "
                        f"waypoints {i} and {i + 1}")
    return None


def clearance_deficit(scene: Scene, v: Verification) -> float | None:
    """How much [m] clearance ``v`` found missing when clearance (or contact) is all it
    rejected, else None: the required clearance minus the smallest distance checked."""
    kinds = {x.kind for x in v.violations}
    if not kinds or not kinds <= {ViolationKind.CLEARANCE, ViolationKind.COLLISION}:
        return None
    required = JUDGE.required(scene.planner.clearance)
    return max(required - min(v.min_clearance, v.proven_clearance), 0.0)


@dataclass
class _Clock:
    """The plan's deadline [s, ``time.perf_counter()``]; solver builds (once per problem
    structure, cached by the workspace) extend it by their duration."""

    deadline: float
    build: float = 0.0

    def charge_build(self, seconds: float) -> None:
        self.build += seconds
        self.deadline += seconds

    def expired(self) -> bool:
        return time.perf_counter() > self.deadline


def plan(scene: Scene, *, seed: int | None = None, time_limit: float | None = None,
         workspace: PlannerWorkspace | None = None, use_ompl: bool = True,
         ompl_path: Callable | None = None, keep_best: bool = False,
         ompl_planner: str = "RRTConnect", use_leader: bool = True,
         use_pushed: bool = True) -> PlanResult:
    """Plan a verified path for ``scene``.

    Args:
        scene: the problem.
        seed: random seed of IK starts and OMPL guesses; None takes ``scene.planner.seed``.
        time_limit: wall clock [s] of the plan; None takes ``scene.planner.time_limit``.
            Building a solver for a problem structure the workspace has not seen (a one-off,
            cached; reported as ``timings["build"]``) extends it by the build's duration.
        workspace: per-process cache of built solvers (a fresh one when None: pass one in
            to reuse solvers across plans).
        use_ompl: try OMPL guesses after the straight line.
        ompl_path: the OMPL guess function (default :func:`planner.guesses.ompl_guess.ompl_path`),
            called as ``ompl_path(scene, q_goal, seed=, time_limit=, planner_name=,
            waypoints=)``.
        keep_best: try every guess within the time limit and return the verified path of
            least :func:`path_cost` (default: the first verified path).
        ompl_planner: the OMPL geometric planner of the guesses, one of
            :data:`planner.guesses.ompl_guess.PLANNERS`.
        use_leader: for a reach goal, try the follow-the-leader guess
            (:mod:`planner.guesses.leader`) after the straight line.
        use_pushed: for a reach goal, try the straight line pushed clear
            (:mod:`planner.guesses.pushed`) as a path of its own after the straight line.

    Raises:
        ValueError: an unknown or refused ``ompl_planner``.

    Returns:
        A :class:`PlanResult`; ``success`` iff verify accepted its path.
    """
    t_start = time.perf_counter()
    if use_ompl:
        from planner.guesses.ompl_guess import PLANNERS  # lazy: optional stage

        if ompl_planner not in PLANNERS:
            raise ValueError(f"unknown OMPL planner {ompl_planner!r}; choose one of "
                             f"{', '.join(PLANNERS)}")
    seed = scene.planner.seed if seed is None else int(seed)
    time_limit = scene.planner.time_limit if time_limit is None else float(time_limit)
    clock = _Clock(t_start + time_limit)
    workspace = PlannerWorkspace() if workspace is None else workspace
    K = scene.planner.waypoints
    timings: dict[str, float] = {"build": 0.0, "ik": 0.0, "guess": 0.0, "solve": 0.0,
                                 "verify": 0.0, "trajectory_solves": 0.0}
    rng = np.random.default_rng(seed)
    nothing = np.zeros((0, scene.robot.n_sections, 3))

    def done(status: PlanStatus, path: np.ndarray = nothing, v: Verification | None = None,
             *, won: str | None = None, iterations: int | None = None,
             solver_status: str | None = None, message: str = "") -> PlanResult:
        timings["total"] = time.perf_counter() - t_start
        timings["build"] = clock.build
        return _result(scene, workspace, status, path, v, seed=won, timings=timings,
                       iterations=iterations, solver_status=solver_status, message=message)

    def build(get: Callable[[], BuiltProblem]) -> BuiltProblem:
        n_built = len(workspace)
        built = get()
        if len(workspace) > n_built:
            clock.charge_build(built.build_seconds)
        return built

    worlds = Worlds.of(scene, workspace.judging)  # for every check of this plan

    def judge(path: np.ndarray) -> Verification:
        t0 = time.perf_counter()
        v = verify(scene, path, JUDGE, statics=workspace.statics(scene),
                   deadline=clock.deadline, worlds=worlds)
        timings["verify"] += time.perf_counter() - t0
        return v

    # ---- start ----
    why = check_start(scene, workspace, worlds)
    if why is not None:
        return done(PlanStatus.INVALID_START, message=f"{PlanStatus.INVALID_START.message}: "
                    f"{why}")
    # ---- goal-only IK ----
    if not out_of_reach(scene):
        build(lambda: workspace.ik(scene))
    t0 = time.perf_counter()
    ik = solve_ik(scene, workspace, rng, deadline=clock.deadline, worlds=worlds)
    timings["ik"] = time.perf_counter() - t0
    timings["ik_iterations"] = float(ik.iterations)
    if not ik.found:
        # Unreachable only when proven (beyond the arm's reach); a search that found no
        # goal configuration is a solver failure, not a proof.
        status = {IKStatus.TIME_LIMIT: PlanStatus.TIME_LIMIT,
                  IKStatus.OUT_OF_REACH: PlanStatus.UNREACHABLE_GOAL}.get(
                      ik.status, PlanStatus.SOLVER_FAILED)
        closest = f"; the closest candidate was rejected: {ik.closest}" if ik.closest else ""
        return done(status, message=f"{status.message}: {ik.status.value}{closest}")
    q_goal, margin_scale = ik.solutions[0], ik.margin_scales[0]
    # ---- straight line ----
    guess = straight_line(scene.start, q_goal, K)
    t0 = time.perf_counter()
    v = judge(guess)
    # An NLP solve stops this much before the deadline, so that its path can still be judged.
    reserve = max(VERIFY_RESERVE * (time.perf_counter() - t0),
                  VERIFY_RESERVE_FRACTION * time_limit)
    best: tuple[float, np.ndarray, Verification, str, int | None, str | None] | None = None

    def accept(path: np.ndarray, v: Verification, won: str, its: int | None = None,
               ret: str | None = None) -> PlanResult | None:
        """A verified candidate: the plan (first verified path wins), or, ``keep_best``,
        kept when its tip travels least so far (None: planning goes on)."""
        nonlocal best
        if not keep_best:
            return done(PlanStatus.SOLVED, path, v, won=won, iterations=its,
                        solver_status=ret)
        cost = path_cost(scene, path)
        if best is None or cost < best[0]:
            best = (cost, path, v, won, its, ret)
        return None

    if v.accepted and (result := accept(guess, v, "straight")) is not None:
        return result
    if (use_pushed and not v.accepted and K > 2 and isinstance(scene.goal, ReachGoal)
            and not clock.expired()):
        # its waypoints' IK (a reach goal without a tip direction): built once, charged
        build(lambda: workspace.ik(waypoint_problem(scene)))
        t0 = time.perf_counter()
        # its own generator, one draw of the plan's: later draws do not depend on how many
        # of its solves the deadline let run
        pushed = pushed_line(scene, workspace, q_goal, K,
                             np.random.default_rng(int(rng.integers(2**63))),
                             deadline=t0 + PUSHED_SHARE * (clock.deadline - reserve - t0))
        timings["guess"] += time.perf_counter() - t0
        if pushed is not None:
            v_pushed = judge(pushed)
            logger.info("pushed: verify %s", v_pushed.message)
            if v_pushed.accepted and (result := accept(pushed, v_pushed, "pushed")) is not None:
                return result
    last: tuple[np.ndarray, Verification, str, int, str, str] | None = None
    wrap_sign = 1.0
    if isinstance(scene.goal, WrapGoal):
        from planner.verification.judge import wrap_measures

        wrap_sign = 1.0 if wrap_measures(scene, q_goal)[0] >= 0 else -1.0
    # ---- NLP from the straight line, then from OMPL guesses ----
    guesses: list[tuple[str, Callable[[], np.ndarray | None]]] = [
        ("nlp:straight", lambda: guess)]
    if use_leader and isinstance(scene.goal, ReachGoal):
        def leader() -> np.ndarray | None:
            now = time.perf_counter()
            return leader_guess(scene, workspace, q_goal, K, rng,
                                deadline=now + LEADER_SHARE * (clock.deadline - reserve - now))
        guesses.append(("nlp:leader", leader))
    if use_ompl:
        from planner.guesses.ompl_guess import InvalidEndpointError  # lazy: optional stage

        if ompl_path is None:
            from planner.guesses.ompl_guess import ompl_path as _ompl_path

            ompl_path = _ompl_path
        ompl_seeds = rng.integers(0, 2**31 - 1, OMPL_ATTEMPTS)
        for i, s in enumerate(ompl_seeds):
            label = f"nlp:ompl:{ompl_planner}:{i}"

            def make(s: int = int(s), label: str = label) -> np.ndarray | None:
                left = clock.deadline - time.perf_counter()
                if left < OMPL_MIN_SECONDS / 4:
                    return None
                budget = min(left, max(OMPL_MIN_SECONDS, left / 2))
                try:
                    return ompl_path(scene, q_goal, seed=s, time_limit=budget,
                                     planner_name=ompl_planner, waypoints=K)
                except InvalidEndpointError as exc:
                    # OMPL's validity test (a clearance margin on the start too) refuses
                    # an endpoint that check_start and verify accept: no guess from it
                    logger.warning("%s: no OMPL guess: %s", label, exc)
                    return None
            guesses.append((label, make))
    for label, make_guess in guesses:
        if clock.expired():
            break
        t0 = time.perf_counter()
        g = make_guess()
        timings["guess"] += time.perf_counter() - t0
        if g is None:
            continue
        built = build(lambda: workspace.trajectory(scene, K))
        start_path, clearance = np.asarray(g, float), scene.planner.clearance
        step = step_bound(scene, start_path)  # the guess's: clearance retries keep it
        won = label
        for attempt in range(1 + CLEARANCE_RETRIES):
            if attempt and clock.expired():
                break
            path, stats, secs = _refine(scene, built, workspace, start_path,
                                        clock.deadline - reserve, wrap_sign, step,
                                        clearance, margin_scale)
            timings["solve"] += secs
            timings["trajectory_solves"] += 1
            v = judge(path)
            its, ret = int(stats.get("iter_count", 0)), str(stats.get("return_status", ""))
            logger.info("%s: %s, %d iterations, verify %s", won, ret, its, v.message)
            if v.accepted:
                if (result := accept(path, v, won, its, ret)) is not None:
                    return result
                break
            last = (path, v, won, its, ret, "")
            deficit = clearance_deficit(scene, v)
            if deficit is None:
                break
            through = tunnels(scene, path, v, worlds)
            if through:
                last = (path, v, won, its, ret, f"the path passes {through}")
                # More clearance cannot cure a jump through an obstacle. If the guess went
                # round it there (the same segment clear), again from the guess with half
                # the step bound (the midpoint samples then lie closer); a guess that
                # passes through it too is given up.
                if tunnels(scene, np.asarray(g, float), v, worlds):
                    logger.info("%s: the path passes through an obstacle, as its guess does",
                                won)
                    break
                logger.info("%s: the path passes through an obstacle: steps halved", won)
                step = step.halved()
                start_path = np.asarray(g, float)
                won = f"{won}:steps/2"
                continue
            # Rejected for clearance alone: again from this path, keeping more.
            clearance += max(2.0 * deficit, 0.25 * scene.planner.clearance)
            start_path = path
            won = f"{label}:clearance+{attempt + 1}"
    if best is not None:
        _, path, v, won, its, ret = best
        return done(PlanStatus.SOLVED, path, v, won=won, iterations=its, solver_status=ret)
    if last is None:
        status = PlanStatus.TIME_LIMIT if clock.expired() else PlanStatus.NO_INITIAL_GUESS
        return done(status)
    path, v, label, its, ret, note = last
    if clock.expired() or ret == STOPPED:
        status = PlanStatus.TIME_LIMIT
    elif ret in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        status = PlanStatus.VERIFICATION_FAILED
    else:
        status = PlanStatus.SOLVER_FAILED
    return done(status, path, v, won=label, iterations=its, solver_status=ret,
                message=f"{status.message} ({v.message}; {note})" if note else "")
