"""The worker process of the OMPL peer (:mod:`planner.bench.peer`): forked by a fork
server that has not imported OMPL, it seeds OMPL's RNG first (OMPL's seed must be its
first call in a process), sets up the actuator-space problem, plans, simplifies and turns
the effort path into the configuration path, and sends its reply to the parent.

OMPL set-up: a ``RealVectorStateSpace`` over the normalised efforts (bounds ``[0, 1]``),
the state validity checker and an ``ob.MotionValidator`` subclass of
:class:`planner.bench.peer.PeerChecker` (the motion validator checks every interpolated
state of an edge in one batched query), the planner at OMPL's default settings, stopped at
the time limit (RRTConnect at its first solution; BIT* and AORRTC
:data:`planner.bench.peer.ANYTIME_EXTRA` termination checks after their first exact
solution, at most :data:`planner.bench.peer.ANYTIME_CAP`: a work cap, for determinism), then
path simplification (:data:`SIMPLIFY_ROUNDS` rounds of vertex reduction, rope shortcutting
and close-vertex collapse; fixed work, deterministic). After the deadline every state and
motion is invalid (OMPL only evaluates its termination condition between iterations).
The motion validator answers OMPL's ``checkMotion(s1, s2, lastValid)`` overload with the
verdict alone (its ``lastValid`` pair is not written: no planner used here asks for it).
A callback never raises into OMPL: it records the error, answers False, and the worker
raises after ``solve``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.bench.peer import (
    ANYTIME,
    ANYTIME_CAP,
    ANYTIME_EXTRA,
    KILL_GRACE,
    PeerChecker,
    PeerResult,
    goal_state,
)
from planner.guesses.ompl_worker import run_seeded
from planner.scene.model import Scene

logger = logging.getLogger(__name__)

#: Fraction of the time left after set-up kept from the solve (and from every check after
#: it) for the simplification, the configuration path and verify.
RESERVE = 0.25
#: Rounds of the simplification, at most (each stops early when nothing changes).
SIMPLIFY_ROUNDS = 3


class PeerWorkerError(RuntimeError):
    """The peer's worker process failed; the message carries its traceback or exit code."""


def run_worker(job: dict[str, Any], timeout: float) -> dict[str, Any] | None:
    """Run :func:`solve` on ``job`` in a process forked by the fork server, OMPL seeded
    first (:func:`planner.guesses.ompl_worker.run_seeded`); its reply, or None after killing
    it at ``timeout`` [s]."""
    return run_seeded(solve, job, timeout, preload=["planner.guesses.ompl_worker", __name__],
                      error=PeerWorkerError, name=f"peer-{job['planner_name']}-{job['seed']}")


def solve(job: dict[str, Any]) -> dict[str, Any]:
    """Set up and run OMPL in this process (seeded already); the reply: ``path`` ``(K, n,
    3)`` or None, ``status``, ``vertices``, ``solve_time``, ``simplify_time`` [s],
    ``states``, ``motions`` (checks made).

    OMPL's objects and the callbacks that close over them are made in one scope
    (:func:`_set_up`) and held together (:class:`_Problem`) until the reply is built, for
    the bindings' object lifetimes."""
    scene: Scene = job["scene"]
    checker = PeerChecker(scene)
    failure: list[BaseException] = []
    deadline = [job["deadline"]]
    problem = _set_up(job, checker, failure, deadline)
    ss = problem.ss
    ptc = _termination(problem, job, deadline)
    t = time.perf_counter()
    status = str(ss.solve(ptc))
    solve_time = time.perf_counter() - t
    if failure:
        raise failure[0]
    reply: dict[str, Any] = {"status": status, "solve_time": solve_time}
    if not ss.haveExactSolutionPath():
        reply.update(path=None, simplify_time=0.0, states=checker.states,
                     motions=checker.motions)
        return reply
    t = time.perf_counter()
    path = ss.getSolutionPath()
    _simplify(problem.si, path, deadline)
    deadline[0] = math.inf  # the path's states are rechecked below, whatever the time
    if failure:
        raise failure[0]
    u = np.array([problem.read(path.getState(i)) for i in range(path.getStateCount())])
    u[0], u[-1] = job["u_start"], job["u_goal"]
    simplify_time = time.perf_counter() - t
    reply.update(path=checker.path(u), vertices=len(u), simplify_time=simplify_time,
                 states=checker.states, motions=checker.motions)
    return reply


@dataclass
class _Problem:
    """The OMPL objects of one solve (``ss`` the ``SimpleSetup``, ``si`` its space
    information) with ``read`` (an OMPL state as ``(dim,)`` efforts) and ``keep``: the
    space, states, callbacks and validator they refer to, held for the whole solve."""

    ss: Any
    si: Any
    read: Callable[[Any], np.ndarray]
    keep: list[Any]


def _set_up(job: dict[str, Any], checker: PeerChecker, failure: list[BaseException],
            deadline: list[float]) -> _Problem:
    """The set-up problem of ``job``: the state space over the normalised efforts, the
    state validity checker and the batched motion validator of ``checker`` (both False
    once ``failure`` holds an error or after ``deadline[0]``, recording an error of
    ``checker`` in ``failure``), the start and goal states and the planner."""
    from ompl import base as ob
    from ompl import geometric as og

    dim = checker.map.dim

    def read(state: Any) -> np.ndarray:
        return np.array(state[0:dim], dtype=float)

    def is_valid(state: Any) -> bool:
        if failure or time.time() > deadline[0]:
            return False
        try:
            return bool(checker.check(read(state)[None])[0][0])
        except Exception as exc:
            failure.append(exc)
            return False

    class Motion(ob.MotionValidator):
        """Batched motion check of :meth:`PeerChecker.motion`."""

        def checkMotion(self, s1: Any, s2: Any, *last: Any) -> bool:
            if failure or time.time() > deadline[0]:
                return False
            try:
                return bool(checker.motion(read(s1), read(s2))[0])
            except Exception as exc:
                failure.append(exc)
                return False

    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(is_valid)
    si = ss.getSpaceInformation()
    validator = Motion(si)
    si.setMotionValidator(validator)
    start, goal = space.allocState(), space.allocState()
    for state, u in ((start, job["u_start"]), (goal, job["u_goal"])):
        for i in range(dim):
            state[i] = float(u[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(getattr(og, job["planner_name"])(si))
    ss.setup()
    return _Problem(ss, si, read, [space, bounds, is_valid, Motion, validator, start, goal])


def _termination(problem: _Problem, job: dict[str, Any], deadline: list[float]) -> Any:
    """The planner termination condition of ``job`` (see the module docstring); moves
    ``deadline[0]`` to keep :data:`RESERVE` of the time left. An anytime planner's
    callback is added to ``problem.keep``."""
    from ompl import base as ob

    remaining = job["deadline"] - time.time()
    # a quarter of what is left stays for simplification, the path and verify
    deadline[0] = job["deadline"] - RESERVE * remaining
    ptc = ob.timedPlannerTerminationCondition(max(0.05 * job["time_limit"],
                                                  (1.0 - RESERVE) * remaining))
    if job["planner_name"] in ANYTIME:
        pdef = problem.ss.getProblemDefinition()
        calls, first = [0], [math.inf]

        def enough() -> bool:
            calls[0] += 1
            if first[0] == math.inf and pdef.hasExactSolution():
                first[0] = calls[0]
            return calls[0] > min(ANYTIME_CAP, first[0] + ANYTIME_EXTRA)

        problem.keep.append(enough)
        ptc = ob.plannerOrTerminationCondition(ptc, ob.PlannerTerminationCondition(enough))
    return ptc


def _simplify(si: Any, path: Any, deadline: list[float]) -> None:
    """Simplify ``path`` in place: at most :data:`SIMPLIFY_ROUNDS` rounds, stopping when
    one changes nothing or after ``deadline[0]``."""
    from ompl import geometric as og

    simplifier = og.PathSimplifier(si)
    for _ in range(SIMPLIFY_ROUNDS):
        changed = simplifier.reduceVertices(path)
        changed = simplifier.ropeShortcutPath(path) or changed
        changed = simplifier.collapseCloseVertices(path) or changed
        if not changed or time.time() > deadline[0]:
            break


def peer_solve(scene: Scene, q_goal: np.ndarray, *, seed: int, time_limit: float,
               planner_name: str) -> PeerResult:
    """Plan from ``scene.start`` to ``q_goal`` ``(n_sections, 3)`` in actuator space with
    OMPL's ``planner_name`` in a worker process (:mod:`planner.bench.peer_worker`), within
    ``time_limit`` [s] (the worker is killed ``KILL_GRACE`` s later).

    Raises:
        ValueError: an invalid start or goal state (the message says which and why).
    """
    t0 = time.perf_counter()
    checker = PeerChecker(scene)
    u_start, why = goal_state(checker, np.asarray(scene.start, float))
    if u_start is None:
        raise ValueError("start: " + why)
    u_goal, why = goal_state(checker, np.asarray(q_goal, float))
    if u_goal is None:
        raise ValueError("goal: " + why)
    for which, u in (("start", u_start), ("goal", u_goal)):
        problems = checker.reasons(u)
        if problems:
            raise ValueError(f"{which}: " + "; ".join(problems))
    job = {"scene": scene, "u_start": u_start, "u_goal": u_goal, "seed": int(seed),
           "planner_name": planner_name, "time_limit": float(time_limit),
           "deadline": time.time() + float(time_limit)}
    reply = run_worker(job, float(time_limit) - (time.perf_counter() - t0) + KILL_GRACE)
    total = time.perf_counter() - t0
    if reply is None:
        logger.warning("peer worker (%s, seed %d) exceeded its time and was killed",
                       planner_name, seed)
        return PeerResult(None, "killed", total_time=total)
    path = reply.pop("path")
    if path is not None:
        path[0] = scene.start
        path[-1] = q_goal
    return PeerResult(path, total_time=total, **reply)
