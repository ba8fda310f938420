"""The OMPL worker process of :mod:`planner.guesses.ompl_guess`: forked by a fork server
that has imported this module but not OMPL, it seeds OMPL first, plans, simplifies and
resamples, and sends its reply to the parent.
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from planner.geometry.polyline import even_along
from planner.guesses.ompl_space import Validity, edge_resolution, from_normalised, to_normalised
from planner.options import OMPL_ANYTIME_PLANNERS
from planner.scene.model import Scene

logger = logging.getLogger(__name__)

#: Rounds of vertex reduction + close-vertex collapse in the simplification.
SIMPLIFY_ROUNDS = 3


class OmplWorkerError(RuntimeError):
    """The OMPL worker process failed; the message carries its traceback or exit code."""


# ---- the worker process ----

def run_worker(job: dict[str, Any], timeout: float) -> dict[str, Any] | None:
    """Run :func:`_solve` on ``job`` in a fresh process forked by the fork server (see the
    module docstring); its reply, or None after killing it at ``timeout`` [s]."""
    return run_seeded(_solve, job, timeout, preload=[__name__], error=OmplWorkerError,
                      name=f"ompl-{job['planner_name']}-{job['seed']}")


def run_seeded(solve: Callable[[dict[str, Any]], dict[str, Any]], job: dict[str, Any],
               timeout: float, *, preload: list[str], error: type[Exception], name: str
               ) -> dict[str, Any] | None:
    """``solve(job)`` in a process forked by the fork server, which has imported the
    modules ``preload`` (not OMPL), after seeding OMPL with ``job["seed"]``; its reply, or
    None after killing it at ``timeout`` [s].

    Raises:
        error: the worker raised (the message carries its traceback) or died without a
            reply (its exit code).
    """
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(preload)
    receiver, sender = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_worker, args=(sender, solve, job), daemon=True, name=name)
    with _main_module_hidden():
        proc.start()
    sender.close()
    try:
        if not receiver.poll(max(timeout, 0.1)):
            proc.kill()
            proc.join(5.0)
            return None
        try:
            kind, payload = receiver.recv()
        except EOFError:
            proc.join(5.0)
            raise error(f"the worker {name} died without a reply (exit code "
                        f"{proc.exitcode})") from None
    finally:
        receiver.close()
        if proc.is_alive():
            proc.join(5.0)
            if proc.is_alive():
                proc.kill()
                proc.join(5.0)
    if kind == "error":
        raise error(f"the worker {name} failed:\n{payload}")
    return payload


@contextmanager
def _main_module_hidden() -> Iterator[None]:
    """Hide where the caller's ``__main__`` module came from while a worker starts.

    multiprocessing imports the parent's main script in every forkserver child (to unpickle
    what it defines), which runs a script without an ``if __name__ == "__main__":`` guard
    again in the worker, plan and all: the worker dies and the parent sees a broken pipe.
    The worker runs functions of this package only, so it needs nothing from ``__main__``;
    without ``__file__`` and ``__spec__`` the child skips that import."""
    main = sys.modules.get("__main__")
    if main is None:
        yield
        return
    missing = object()
    saved = {k: getattr(main, k, missing) for k in ("__file__", "__spec__")}
    try:
        if saved["__file__"] is not missing:
            del main.__file__
        main.__spec__ = None
        yield
    finally:
        for key, value in saved.items():
            if value is missing:
                if hasattr(main, key):
                    delattr(main, key)
            else:
                setattr(main, key, value)


def _worker(conn: Any, solve: Callable[[dict[str, Any]], dict[str, Any]],
            job: dict[str, Any]) -> None:
    """Worker entry point: seed OMPL first, ``solve(job)``, send ``("ok", reply)`` or
    ``("error", traceback)``, leave with ``os._exit`` (skipping nanobind's leak report)."""
    code = 0
    try:
        from ompl import util as ou

        # must be the first OMPL call in the process; OMPL refuses 0 (warns, takes 1), so
        # seeds map one-to-one onto 1, 2, ...
        ou.RNG.setSeed(job["seed"] + 1)
        ou.setLogLevel(ou.LOG_NONE)
        message: tuple[str, Any] = ("ok", solve(job))
    except BaseException:
        message, code = ("error", traceback.format_exc()), 1
    try:
        conn.send(message)
        conn.close()
    finally:
        os._exit(code)


def _solve(job: dict[str, Any]) -> dict[str, Any]:
    """Set up and run OMPL in this (worker) process; the reply dict for the parent."""
    from ompl import base as ob

    scene: Scene = job["scene"]
    robot = scene.robot
    dim = 3 * robot.n_sections
    q_start = np.asarray(scene.start, dtype=float)
    q_goal = np.asarray(job["q_goal"], dtype=float)
    validity = Validity(scene, job["clearance"])
    failure: list[BaseException] = []

    deadline = [job["deadline"]]  # lifted (inf) once solve returns

    def is_valid(state: Any) -> bool:
        # After the deadline every state is invalid: OMPL evaluates its termination
        # condition only between iterations, and one edge can take ~1 s of checks.
        if failure or time.time() > deadline[0]:
            return False
        try:
            return bool(validity(from_normalised(robot, np.array(state[0:dim]))))
        except Exception as exc:
            failure.append(exc)
            return False

    ss, resolution = _setup(scene, q_goal, validity, is_valid, job["planner_name"])
    si = ss.getSpaceInformation()
    name = job["planner_name"]
    setup_done = time.time()

    remaining = job["deadline"] - time.time()
    solve_time = max(0.1 * job["time_limit"], 0.9 * remaining)
    ptc = ob.timedPlannerTerminationCondition(solve_time)
    if name in OMPL_ANYTIME_PLANNERS:
        calls = [0]

        def enough() -> bool:
            calls[0] += 1
            return calls[0] > job["anytime_iterations"]

        ptc = ob.plannerOrTerminationCondition(ptc, ob.PlannerTerminationCondition(enough))
    t = time.perf_counter()
    status = ss.solve(ptc)
    solved_in = time.perf_counter() - t
    deadline[0] = math.inf
    if failure:
        raise failure[0]
    status = str(status)
    if status == "Invalid start" and time.time() > job["deadline"]:
        # every state is invalid after the deadline: the start was never really checked
        status = "Timeout"
    reply: dict[str, Any] = {"status": status, "solve_time": solved_in,
                             "resolution": resolution, "setup_done": setup_done}
    if not ss.haveExactSolutionPath():
        reply.update(path=None, simplify_time=0.0, validity_checks=validity.checks)
        return reply
    t = time.perf_counter()
    path = _simplified(ss.getSolutionPath(), si)
    if failure:
        raise failure[0]
    if not path.check():
        raise RuntimeError("the simplified OMPL path is invalid")
    simplify_time = time.perf_counter() - t
    u = np.array([path.getState(i)[0:dim] for i in range(path.getStateCount())], dtype=float)
    u[0], u[-1] = to_normalised(robot, q_start), to_normalised(robot, q_goal)
    resampled = _resample(u, job["waypoints"])
    reply.update(path=np.array([from_normalised(robot, x) for x in resampled]),
                 vertices=len(u), simplify_time=simplify_time, validity_checks=validity.checks)
    return reply


def _setup(scene: Scene, q_goal: np.ndarray, validity: Validity, is_valid: Any,
           planner_name: str) -> tuple[Any, float]:
    """OMPL's ``SimpleSetup`` of the normalised space (bounds ``[0, 1]`` for lengths,
    ``[-1, 1]`` for curvatures), the validity checker, the edge resolution, the start and
    goal states and the planner; with the edge resolution (a fraction of the space's
    extent)."""
    from ompl import base as ob
    from ompl import geometric as og

    robot = scene.robot
    dim = 3 * robot.n_sections
    q_start = np.asarray(scene.start, dtype=float)
    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    for i in range(dim):
        bounds.setLow(i, 0.0 if i % 3 == 0 else -1.0)
        bounds.setHigh(i, 1.0)
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(is_valid)
    si = ss.getSpaceInformation()
    step = edge_resolution(robot, validity.clearance, [q_start, q_goal, (q_start + q_goal) / 2])
    resolution = min(0.01, step / space.getMaximumExtent())
    si.setStateValidityCheckingResolution(resolution)
    start, goal = space.allocState(), space.allocState()
    for state, q in ((start, q_start), (goal, q_goal)):
        u = to_normalised(robot, q)
        for i in range(dim):
            state[i] = float(u[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(getattr(og, planner_name)(si))
    ss.setup()
    return ss, resolution


def _simplified(path: Any, si: Any) -> Any:
    """``path`` simplified in place by :data:`SIMPLIFY_ROUNDS` rounds of vertex reduction
    and close-vertex collapse at most (fixed work, no clock: deterministic)."""
    from ompl import geometric as og

    simplifier = og.PathSimplifier(si)
    for _ in range(SIMPLIFY_ROUNDS):
        changed = simplifier.reduceVertices(path)
        changed = simplifier.collapseCloseVertices(path) or changed
        if not changed:
            break
    return path


def _resample(u: np.ndarray, count: int) -> np.ndarray:
    """``count`` points ``(count, dim)`` along the polyline ``u`` ``(m, dim)``.

    When ``count >= m`` every vertex is kept (so the straight moves between the returned
    points stay on the checked edges) and each edge gets a share of the ``count - 1``
    steps proportional to its length (at least one, largest remainders first), spread
    evenly on it. Otherwise (more corners than points) the points are spread evenly along
    the whole length and corners are cut (logged).
    """
    lengths = np.linalg.norm(np.diff(u, axis=0), axis=1)
    keep = lengths > 0.0
    if not np.all(keep):  # drop repeated vertices
        u = np.vstack([u[:1], u[1:][keep]])
        lengths = lengths[keep]
    if len(u) == 1:
        return np.repeat(u, count, axis=0)
    edges = len(lengths)
    if count - 1 >= edges:
        share = lengths / lengths.sum() * (count - 1 - edges)
        steps = 1 + np.floor(share).astype(int)
        order = np.argsort(-(share - np.floor(share)), kind="stable")
        steps[order[: count - 1 - int(steps.sum())]] += 1
        points = [u[:1]]
        for i, k in enumerate(steps):
            t = np.arange(1, k + 1)[:, None] / k
            points.append(u[i] + t * (u[i + 1] - u[i]))
        return np.vstack(points)
    logger.warning("the OMPL path has %d corners for %d waypoints: resampling cuts corners",
                   edges - 1, count)
    return even_along(u, count)


