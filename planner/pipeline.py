"""The planner facade: :func:`plan` runs start check -> IK -> guesses -> NLP -> verify.

Flow: the start is checked (limits, collision via :class:`~planner.collision.CollisionWorld`,
statics via ``Statics.min_efforts``) -> ``INVALID_START``; goal-only IK
(:mod:`planner.ik`) -> ``UNREACHABLE_GOAL`` when the goal is provably out of reach,
``SOLVER_FAILED`` when no start led to a goal configuration; the straight line from the start to
the IK goal resampled to K waypoints is the plan if :func:`~planner.verification.verify` accepts
it (seed ``"straight"``); else the trajectory NLP from it (``"nlp:straight"``); else OMPL
guesses (:func:`planner.ompl_guess.ompl_path`, seeds derived from ``seed``), each refined by
the NLP (``"nlp:ompl:<planner>:<i>"``). The first verified path wins; ``success`` only if
verify accepts it. Same scene and seed -> same path (every random draw comes from a
``numpy.random.Generator`` seeded by ``seed``; IPOPT is deterministic).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from planner.collision import CollisionWorld
from planner.ik import IKStatus, solve_ik
from planner.nlp import BuiltProblem, PlannerWorkspace, initial_efforts, parameters, solve
from planner.result import PlanResult, PlanStatus
from planner.scene import Scene, WrapGoal
from planner.verification import Verification, verify

logger = logging.getLogger(__name__)

#: OMPL guesses tried after the straight line, at most.
OMPL_ATTEMPTS = 3


def straight_line(q_a: np.ndarray, q_b: np.ndarray, waypoints: int) -> np.ndarray:
    """``(waypoints, n_sections, 3)``: evenly spaced on the line in ``(s, kx, ky)``."""
    t = np.linspace(0.0, 1.0, waypoints)[:, None, None]
    return (1.0 - t) * np.asarray(q_a, float)[None] + t * np.asarray(q_b, float)[None]


def check_start(scene: Scene, workspace: PlannerWorkspace) -> str | None:
    """Why the start is invalid (limits, collision, statics), or None when it is fine."""
    robot, q = scene.robot, scene.start
    problems = robot.limit_violations(q)
    if problems:
        return "; ".join(problems)
    world = CollisionWorld.from_shapes(scene.obstacles)
    hit = world.in_collision(robot, q)
    if hit:
        return f"the start overlaps {', '.join(hit.obstacles)}"
    statics = workspace.statics(scene)
    if statics is not None:
        res = statics.min_efforts(q)
        if not res.feasible:
            return "; ".join(res.violations)
    return None


def _refine(scene: Scene, built: BuiltProblem, workspace: PlannerWorkspace,
            guess: np.ndarray, deadline: float, wrap_sign: float
            ) -> tuple[np.ndarray, dict, float]:
    """Trajectory NLP from ``guess`` ``(K, n, 3)``: ``(path, stats, seconds)``."""
    t0 = time.perf_counter()
    ctx = built.extra["ctx"]
    statics = workspace.statics(scene)
    Z = built.scaling.to_z(guess)
    K = guess.shape[0]
    mids = 0.5 * (guess[:-1] + guess[1:])
    efforts = [initial_efforts(statics, ctx, q) for q in guess[1:]]
    efforts += [initial_efforts(statics, ctx, q) for q in mids]
    x0 = np.concatenate([Z[1:].ravel(), *efforts])
    # step bound: 2.5 times the largest step of the guess, at least a tenth of the range
    steps = np.sqrt(((Z[1:] - Z[:-1]) ** 2).sum(axis=(1, 2)))
    step = max(2.5 * float(steps.max()), 0.1)
    p = parameters(scene, built, wrap_sign=wrap_sign, step=step)
    x, stats, _ = solve(built, p, x0, deadline)
    n = scene.robot.n_sections
    Zs = x[:3 * n * (K - 1)].reshape(K - 1, n, 3)
    path = np.concatenate([scene.start[None], built.scaling.to_q(Zs)])
    return path, stats, time.perf_counter() - t0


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
    tips = np.array([robot.tip_transform(q)[:3, 3] for q in path])
    lengths = np.array([robot.actuator_lengths(q) for q in path])
    if statics is not None:
        efforts = []
        for q in path:
            res = statics.min_efforts(q)
            efforts.append(res.efforts if res.feasible else np.full(len(names), np.nan))
        efforts_a = np.array(efforts)
        units = statics.layout.units
        cable_cols = [j for j, u in enumerate(units) if u == "N"]
        min_tension = (float(np.nanmin(efforts_a[:, cable_cols])) if cable_cols
                       and np.isfinite(efforts_a[:, cable_cols]).any() else math.nan)
    else:
        efforts_a = np.full((len(path), 0), np.nan)
        min_tension = math.nan
    v = verification
    return PlanResult(status, path, tips, lengths, efforts_a, tuple(names),
                      min_clearance=v.min_clearance if v else math.nan,
                      min_tension=min_tension, wrap_angle=v.wrap_angle if v else None,
                      tip_error=v.tip_error if v else None, seed=seed, timings=timings,
                      iterations=iterations, solver_status=solver_status, verification=v,
                      message=message or (status.message if v is None else
                                          f"{status.message} ({v.message})"))


def plan(scene: Scene, *, seed: int | None = None, time_limit: float | None = None,
         workspace: PlannerWorkspace | None = None, use_ompl: bool = True,
         ompl_path: Callable | None = None) -> PlanResult:
    """Plan a verified path for ``scene``.

    Args:
        scene: the problem.
        seed: random seed of IK starts and OMPL guesses; None takes ``scene.planner.seed``.
        time_limit: wall clock [s] of the whole plan; None takes ``scene.planner.time_limit``.
        workspace: per-process cache of built solvers (a fresh one when None: pass one in
            to reuse solvers across plans).
        use_ompl: try OMPL guesses after the straight line.
        ompl_path: the OMPL guess function (default :func:`planner.ompl_guess.ompl_path`).

    Returns:
        A :class:`PlanResult`; ``success`` iff verify accepted its path.
    """
    t_start = time.perf_counter()
    seed = scene.planner.seed if seed is None else int(seed)
    time_limit = scene.planner.time_limit if time_limit is None else float(time_limit)
    deadline = t_start + time_limit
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
        return _result(scene, workspace, status, path, v, seed=won, timings=timings,
                       iterations=iterations, solver_status=solver_status, message=message)

    # ---- start ----
    why = check_start(scene, workspace)
    if why is not None:
        return done(PlanStatus.INVALID_START, message=f"{PlanStatus.INVALID_START.message}: "
                    f"{why}")
    # ---- goal-only IK ----
    t0 = time.perf_counter()
    n_built = len(workspace)
    ik = solve_ik(scene, workspace, rng, deadline=deadline)
    timings["ik"] = time.perf_counter() - t0
    if len(workspace) > n_built:
        timings["build"] += workspace.ik(scene).build_seconds
    timings["ik_iterations"] = float(ik.iterations)
    if not ik.found:
        # Unreachable only when proven (beyond the arm's reach); a search that found no
        # goal configuration is a solver failure, not a proof.
        status = {IKStatus.TIME_LIMIT: PlanStatus.TIME_LIMIT,
                  IKStatus.OUT_OF_REACH: PlanStatus.UNREACHABLE_GOAL}.get(
                      ik.status, PlanStatus.SOLVER_FAILED)
        return done(status, message=f"{status.message}: {ik.status.value}")
    q_goal = ik.solutions[0]
    # ---- straight line ----
    t0 = time.perf_counter()
    guess = straight_line(scene.start, q_goal, K)
    v = verify(scene, guess)
    timings["verify"] += time.perf_counter() - t0
    if v.accepted:
        return done(PlanStatus.SOLVED, guess, v, won="straight")
    last: tuple[np.ndarray, Verification, str, int, str] | None = None
    wrap_sign = 1.0
    if isinstance(scene.goal, WrapGoal):
        from planner.verification import wrap_measures

        wrap_sign = 1.0 if wrap_measures(scene, q_goal)[0] >= 0 else -1.0
    # ---- NLP from the straight line, then from OMPL guesses ----
    guesses: list[tuple[str, Callable[[], np.ndarray | None]]] = [
        ("nlp:straight", lambda: guess)]
    if use_ompl:
        if ompl_path is None:
            from planner.ompl_guess import ompl_path as _ompl_path  # lazy: optional stage

            ompl_path = _ompl_path
        ompl_seeds = rng.integers(0, 2**31 - 1, OMPL_ATTEMPTS)
        for i, s in enumerate(ompl_seeds):
            def make(s: int = int(s)) -> np.ndarray | None:
                remaining = max(0.05, min(2.0, deadline - time.perf_counter()) / 2)
                return ompl_path(scene, q_goal, seed=s, time_limit=remaining, waypoints=K)
            guesses.append((f"nlp:ompl:RRTConnect:{i}", make))
    for label, make_guess in guesses:
        if time.perf_counter() > deadline:
            break
        t0 = time.perf_counter()
        g = make_guess()
        timings["guess"] += time.perf_counter() - t0
        if g is None:
            continue
        n_built = len(workspace)
        built = workspace.trajectory(scene, K)
        if len(workspace) > n_built:
            timings["build"] += built.build_seconds
        path, stats, secs = _refine(scene, built, workspace, np.asarray(g, float), deadline,
                                    wrap_sign)
        timings["solve"] += secs
        timings["trajectory_solves"] += 1
        t0 = time.perf_counter()
        v = verify(scene, path)
        timings["verify"] += time.perf_counter() - t0
        its, ret = int(stats.get("iter_count", 0)), str(stats.get("return_status", ""))
        logger.info("%s: %s, %d iterations, verify %s", label, ret, its, v.message)
        if v.accepted:
            return done(PlanStatus.SOLVED, path, v, won=label, iterations=its,
                        solver_status=ret)
        last = (path, v, label, its, ret)
    if last is None:
        status = (PlanStatus.TIME_LIMIT if time.perf_counter() > deadline
                  else PlanStatus.NO_INITIAL_GUESS)
        return done(status)
    path, v, label, its, ret = last
    if time.perf_counter() > deadline:
        status = PlanStatus.TIME_LIMIT
    elif ret in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        status = PlanStatus.VERIFICATION_FAILED
    else:
        status = PlanStatus.SOLVER_FAILED
    return done(status, path, v, won=label, iterations=its, solver_status=ret)
