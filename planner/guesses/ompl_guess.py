"""OMPL initial guesses: a configuration-space path from the start to a goal configuration.

:func:`ompl_path` plans with any OMPL geometric planner (RRTConnect by default) in the
robot's configuration space, simplifies the solution and resamples it to ``waypoints``
configurations ``(waypoints, n_sections, 3)`` of rows ``(s [m], kx, ky [1/m])``. It is an
*initial guess* for the optimiser, not a verified plan
(:func:`planner.verification.judge.verify` judges the final path).

Coordinates. OMPL plans in normalised coordinates, a ``RealVectorStateSpace`` of dimension
``3 n``: per section ``u_s = (s - s_min) / (s_max - s_min)`` in ``[0, 1]`` and
``u_x, u_y = kx / k_max, ky / k_max`` in ``[-1, 1]``. In raw units the arc lengths (~0.1 m)
would be dwarfed by the curvatures (~50 1/m) or the reverse, whatever the metric.
``k_max = (2 / d) (s_max - s_min) / (s_max + s_min)`` is the largest curvature the
material limits (eqs. 2-3: ``s (1 + k d/2) <= s_max``, ``s (1 - k d/2) >= s_min``) allow at
any length (at ``s = (s_max + s_min) / 2``), so every valid state is inside the box, and
the box is no larger than it must be (the valid set is a double cone in each section's
``(u_s, u_x, u_y)``).

Validity of a state, cheapest test first: inside the material and actuator-length limits
(``robot.limit_violations`` empty); capsule-chain distance to every obstacle at least the
scene's ``planner.clearance`` (a margin, not mere non-collision: the optimiser refines
later), except for a wrap goal's object, which is held to what
:func:`planner.verification.judge.verify` requires (its wrapping sections may touch it, the
others keep the clearance less verify's slack, both less the chain's inflation: no goal
that verify accepts is invalid here); statically held
(``Statics.min_efforts(q).feasible``) when every section has stiffness. The distance
uses ``refine=False`` (FCL's GJK, up to ~0.35 mm optimistic for box and cylinder pairs)
and no penetration depth, which cost several times as much per state. Near a
configuration found clear with room to spare FCL is not asked at all (:class:`Validity`),
and statics are decided in closed form where they can be.

Edge resolution. OMPL checks an edge at states spaced ``L`` apart in normalised units.
:func:`edge_resolution` picks ``L`` so that the arm moves at most about half the clearance
per step: ``L = clearance / (2 g)`` with ``g`` the largest tip speed per normalised unit
(spectral norm of the tip Jacobian in normalised coordinates) at the start, the goal and
their midpoint. With every sample at least ``clearance`` away, the body then stays about
``clearance * 3/4`` away between samples. This is an estimate, not a proof: the rigorous
bound, :func:`planner.geometry.motion.displacement_bound`, grows with the worst case over
the whole box (``~50 m`` per normalised unit for a 1 m arm) and would need ~10^4 checks per
unit of edge. The bound is reported (``OmplResult.max_step_bound``) for the steps
actually taken by the resampled path.

Determinism and processes. ``ompl.util.RNG.setSeed`` must be the first OMPL call in a
process, so every solve runs in a fresh worker process (the frozen
:class:`~planner.scene.model.Scene` pickles) that seeds OMPL first and imports nothing of OMPL
before. This module never imports OMPL in the calling process. Workers are forked by a
``multiprocessing`` fork server that has imported this module (and so NumPy, CasADi,
FCL, ...) but not OMPL: a forked worker starts far sooner than a freshly spawned
interpreter that imports them all, which matters because a guess's time limit includes the
start-up. The fork server is started once per
process, on the first solve.
Planners that stop at their first solution (RRTConnect, RRT, KPIECE1, ...) and the
fixed-iteration simplification make the path a function of ``(scene, q_goal, seed)``
alone, provided the solve finishes within its time. Asymptotically optimal planners
(:data:`~planner.options.OMPL_ANYTIME_PLANNERS`) keep improving until stopped; they are
stopped after ``anytime_iterations`` evaluations of the termination condition (or at the time limit,
whichever comes first), which is deterministic when the iteration cap is reached first.

Timeouts: the worker gives ``solve`` what is left of ``time_limit`` after
its start-up (at least 10 % of it); the parent waits ``time_limit + KILL_GRACE`` seconds in
total, then kills the worker and returns None (logged). An exception in the worker is
re-raised in the parent as :class:`OmplWorkerError` with the remote traceback; a worker
that dies without answering raises it too (with its exit code).

OMPL 2.0 (nanobind) quirks handled here: a validity checker must return a Python ``bool``
(NumPy's makes ``solve`` fail with ``bad_cast``); ``list(state)`` crashes, so states are
read with ``state[0:n]``; an exception in a callback poisons the planner until
``clear()`` (the checker here never raises into OMPL: it records the error, answers
False, and the worker raises after ``solve``); ``solve`` holds the GIL (parallelise with
processes, as here); ``PRM``/``PRMstar`` deadlock with a Python validity checker (their
roadmap thread needs the GIL ``solve`` holds) and are refused; ``FMT`` overruns its time
limit (the parent's hard timeout bounds it); nanobind prints "leaked instances" at
interpreter exit, so the worker leaves with ``os._exit``.

Invalid endpoints: a start or goal that fails the validity test raises
:class:`InvalidEndpointError` (a ``ValueError``) before any worker starts, naming the
endpoint and the reasons; None means only "no exact solution within the time".
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.context import Candidate, PlanContext
from planner.geometry.motion import displacement_bound
from planner.guesses.curl import curled_onto, held_pre_wrap
from planner.guesses.ompl_space import Validity, edge_resolution
from planner.guesses.ompl_worker import OmplWorkerError, run_worker
from planner.options import ompl_planner_problem
from planner.scene.model import Scene, WrapGoal

logger = logging.getLogger(__name__)

__all__ = [
    "KILL_GRACE",
    "InvalidEndpointError",
    "OmplGuesses",
    "OmplResult",
    "OmplWorkerError",
    "Validity",
    "edge_resolution",
    "ompl_path",
    "ompl_solve",
]

#: OMPL guesses per plan, at most.
ATTEMPTS = 3
#: Each OMPL guess gets half the time left, at least this much [s] (worker start-up
#: included) when that much is left.
MIN_SECONDS = 2.0
#: Seconds the parent waits beyond ``time_limit`` before killing a worker.
KILL_GRACE = 5.0


class InvalidEndpointError(ValueError):
    """The start or goal configuration fails the validity test.

    Attributes: ``which`` (``"start"`` or ``"goal"``), ``reasons`` (human strings).
    """

    def __init__(self, which: str, reasons: list[str]):
        self.which, self.reasons = which, list(reasons)
        super().__init__(f"invalid {which} configuration: " + "; ".join(reasons))


@dataclass(frozen=True)
class OmplResult:
    """What one OMPL solve produced.

    Attributes:
        path: ``(waypoints, n_sections, 3)`` [m, 1/m] or None (no exact solution in time).
        status: OMPL's planner status text (``"Exact solution"``, ``"Timeout"``, ...), or
            ``"killed"`` when the parent had to kill the worker.
        vertices: states of the simplified OMPL path (0 without a path).
        startup_time: [s] from the parent starting the worker to OMPL being set up
            (process spawn, imports, collision world, statics).
        solve_time, simplify_time: [s] inside the worker; total_time: [s] in the parent.
        validity_checks: state validity evaluations during solve and simplification.
        resolution: OMPL's validity-checking resolution (fraction of the space extent).
        max_step_bound: largest :func:`~planner.geometry.motion.displacement_bound` [m] between
            consecutive returned waypoints (nan without a path).
    """

    path: np.ndarray | None
    status: str
    vertices: int = 0
    startup_time: float = math.nan
    solve_time: float = math.nan
    simplify_time: float = math.nan
    total_time: float = math.nan
    validity_checks: int = 0
    resolution: float = math.nan
    max_step_bound: float = math.nan
    planner_name: str = ""
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


# ---- normalised coordinates ----

# ---- public API ----

def ompl_path(scene: Scene, q_goal: np.ndarray, *, seed: int, time_limit: float,
              planner_name: str = "RRTConnect", waypoints: int,
              kill_after: float | None = None) -> np.ndarray | None:
    """Collision-free configuration path from ``scene.start`` to ``q_goal`` found by OMPL.

    Args:
        scene: the problem (robot, start ``(n_sections, 3)``, obstacles, clearance, gravity,
            payload).
        q_goal: goal configuration ``(n_sections, 3)``, rows ``(s [m], kx, ky [1/m])``.
        seed: OMPL's random seed: same scene, goal and seed give the same path.
        time_limit: [s] for the whole call (worker start-up included); the worker is
            killed after ``time_limit + KILL_GRACE``.
        planner_name: an ``ompl.geometric`` planner, one of
            :data:`~planner.options.OMPL_PLANNERS`.
        waypoints: rows of the result (>= 2).
        kill_after: [s] from the call, the latest the worker is killed (a caller's own
            deadline), if sooner than ``time_limit + KILL_GRACE``.

    Returns:
        ``(waypoints, n_sections, 3)``: first row the start, last row ``q_goal`` exactly,
        the simplified path's corners kept and the rest spread evenly along its length
        (normalised metric); None when no exact solution was found in time.

    Raises:
        ValueError: unknown or refused planner, bad shapes or ``waypoints < 2``;
            :class:`InvalidEndpointError` (a ValueError) for an invalid start or goal.
        OmplWorkerError: the worker raised or died.
    """
    return ompl_solve(scene, q_goal, seed=seed, time_limit=time_limit,
                      planner_name=planner_name, waypoints=waypoints,
                      kill_after=kill_after).path


def ompl_solve(scene: Scene, q_goal: np.ndarray, *, seed: int, time_limit: float,
               planner_name: str = "RRTConnect", waypoints: int,
               clearance: float | None = None, anytime_iterations: int = 1500,
               kill_after: float | None = None) -> OmplResult:
    """:func:`ompl_path` with its diagnostics (:class:`OmplResult`).

    ``clearance`` [m] overrides the scene's margin; ``anytime_iterations`` caps the
    termination-condition evaluations of :data:`~planner.options.OMPL_ANYTIME_PLANNERS`
    (determinism).
    """
    t0 = time.perf_counter()
    if (why := ompl_planner_problem(planner_name)) is not None:
        raise ValueError(why)
    if waypoints < 2:
        raise ValueError(f"waypoints must be >= 2, got {waypoints}")
    if not time_limit > 0.0:
        raise ValueError(f"time_limit must be positive, got {time_limit}")
    n = scene.robot.n_sections
    q_goal = np.asarray(q_goal, dtype=float)
    if q_goal.shape != (n, 3) or not np.all(np.isfinite(q_goal)):
        raise ValueError(f"q_goal must be a finite ({n}, 3) array, got shape {q_goal.shape}")
    validity = Validity(scene, clearance)
    for which, q in (("start", np.asarray(scene.start, dtype=float)), ("goal", q_goal)):
        problems = validity.reasons(q)
        if problems:
            raise InvalidEndpointError(which, problems)
    job = {"scene": scene, "q_goal": q_goal, "seed": int(seed), "time_limit": float(time_limit),
           "planner_name": planner_name, "waypoints": int(waypoints),
           "clearance": validity.clearance, "anytime_iterations": int(anytime_iterations),
           "deadline": time.time() + float(time_limit)}
    wait = float(time_limit) + KILL_GRACE
    if kill_after is not None:
        wait = min(wait, max(0.0, float(kill_after)))
    reply = run_worker(job, wait - (time.perf_counter() - t0))
    total = time.perf_counter() - t0
    if reply is None:
        logger.warning("OMPL worker (%s, seed %d) exceeded %.1f s and was killed",
                       planner_name, seed, wait)
        return OmplResult(None, "killed", total_time=total, planner_name=planner_name,
                          seed=int(seed))
    path = reply.pop("path")
    if path is not None:
        path[0] = scene.start
        path[-1] = q_goal
        reply["max_step_bound"] = float(displacement_bound(scene.robot, path[:-1],
                                                           path[1:]).max())
    startup = reply.pop("setup_done") - job["deadline"] + time_limit
    result = OmplResult(path, total_time=total, startup_time=startup,
                        planner_name=planner_name, seed=int(seed), **reply)
    logger.debug("OMPL %s seed %d: %s, %d vertices, start-up %.2f s, solve %.2f s, "
                 "simplify %.2f s, %d checks", planner_name, seed, result.status,
                 result.vertices, result.startup_time, result.solve_time,
                 result.simplify_time, result.validity_checks)
    return result


@dataclass(frozen=True)
class OmplGuesses:
    """:data:`ATTEMPTS` OMPL paths (``ompl_planner`` of the options), seeds of the
    trajectory NLP. Their seeds are drawn from the plan's generator when :meth:`propose` is
    called; each path gets half the time left, at least :data:`MIN_SECONDS` when that much
    is left, and none starts with less than a quarter of it.

    ``path_fn`` stands in for :func:`ompl_path` (same signature)."""

    path_fn: Callable[..., np.ndarray | None] | None = None

    @property
    def name(self) -> str:
        return "ompl"

    def propose(self, ctx: PlanContext) -> Iterator[Candidate]:
        seeds = [int(s) for s in ctx.rng.integers(0, 2**31 - 1, ATTEMPTS)]
        return self._paths(ctx, seeds)

    def _paths(self, ctx: PlanContext, seeds: list[int]) -> Iterator[Candidate]:
        assert ctx.q_goal is not None
        planner_name = ctx.options.ompl_planner
        fn = ompl_path if self.path_fn is None else self.path_fn
        # A wrap's goal configuration coils round its object, a narrow target for a
        # sampler: plan to its pre-wrap, clear of the object, and curl from there.
        wrap = isinstance(ctx.scene.goal, WrapGoal)
        target = (held_pre_wrap(ctx.scene, ctx.q_goal, ctx.workspace.statics(ctx.scene))
                  if wrap else ctx.q_goal)
        for i, seed in enumerate(seeds):
            if ctx.clock.expired():
                return
            label = f"ompl:{planner_name}:{i}"
            left = ctx.clock.left()
            if left < MIN_SECONDS / 4:
                continue
            budget = min(left, max(MIN_SECONDS, left / 2))
            # the plan's deadline bounds the worker too (its grace must not overrun it)
            limit = {} if self.path_fn is not None else {"kill_after": ctx.clock.left()}
            try:
                path = fn(ctx.scene, target, seed=seed, time_limit=budget,
                          planner_name=planner_name, waypoints=ctx.waypoints, **limit)
            except InvalidEndpointError as exc:
                # OMPL's validity test (a clearance margin on the start too) refuses an
                # endpoint that the start check and verify accept: no guess from it
                logger.warning("nlp:%s: no OMPL guess: %s", label, exc)
                continue
            if path is not None:
                path = np.asarray(path, float)
                if wrap:
                    path = curled_onto(ctx.scene, path, ctx.q_goal, ctx.waypoints)
                yield Candidate(path, label)
