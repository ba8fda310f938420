"""OMPL initial guesses: a configuration-space path from the start to a goal configuration.

:func:`ompl_path` plans with any OMPL geometric planner (RRTConnect by default) in the
robot's configuration space, simplifies the solution and resamples it to ``waypoints``
configurations ``(waypoints, n_sections, 3)`` of rows ``(s [m], kx, ky [1/m])``. It is an
*initial guess* for the optimiser, not a verified plan (:func:`planner.verification.judge.verify`
judges
the final path).

Coordinates. OMPL plans in normalised coordinates, a ``RealVectorStateSpace`` of dimension
``3 n``: per section ``u_s = (s - s_min) / (s_max - s_min)`` in ``[0, 1]`` and
``u_x, u_y = kx / k_max, ky / k_max`` in ``[-1, 1]``. In raw units the arc lengths (~0.1 m)
would be dwarfed by the curvatures (~50 1/m) or the reverse, whatever the metric.
``k_max = (2 / d) (s_max - s_min) / (s_max + s_min)`` is the largest curvature the
material limits (eqs. 2-3: ``s (1 + k d/2) <= s_max``, ``s (1 - k d/2) >= s_min``) allow at
any length (at ``s = (s_max + s_min) / 2``), so every valid state is inside the box. The
looser ``2 / d`` was tried first: with it 0 of 300 uniform samples of a three-section arm
were valid (the valid set is a double cone in each section's ``(u_s, u_x, u_y)``; with
``k_max`` it fills ~26 % of each section's box).

Validity of a state, cheapest test first: inside the material and actuator-length limits
(``robot.limit_violations`` empty); capsule-chain distance to every obstacle at least the
scene's ``planner.clearance`` (a margin, not mere non-collision: the optimiser refines
later), except for a wrap goal's object, which is held to what
:func:`planner.verification.judge.verify` requires (its wrapping sections may touch it, the
others keep the clearance less verify's slack, both less the chain's inflation: no goal
that verify accepts is invalid here); statically held
(``Statics.min_efforts(q).feasible``) when every section has stiffness. The distance
uses ``refine=False`` (FCL's GJK, up to ~0.35 mm optimistic for box and cylinder pairs)
and no penetration depth: about 1 ms instead of 3 ms per clear state and 20 ms per
overlapping one. Near a configuration found clear with room to spare
FCL is not asked at all (:class:`Validity`), and statics are decided in closed form where
they can be: on octarm a state costs ~1.1 ms instead of 2.7 ms, and BIT*'s first
solution came in 0.35 s instead of 0.65 s.

Edge resolution. OMPL checks an edge at states spaced ``L`` apart in normalised units.
:func:`edge_resolution` picks ``L`` so that the arm moves at most about half the clearance
per step: ``L = clearance / (2 g)`` with ``g`` the largest tip speed per normalised unit
(spectral norm of the tip Jacobian in normalised coordinates) at the start, the goal and
their midpoint. With every sample at least ``clearance`` away, the body then stays about
``clearance * 3/4`` away between samples (a factor 2 finer cost 4x the time: ~650 checks
per RRTConnect extension on a two-section arm). This is an estimate, not a proof: the
rigorous bound,
:func:`planner.geometry.motion.displacement_bound`, grows with the worst case over the whole box
(``~50 m`` per normalised unit for a 1 m arm) and would need ~10^4 checks per unit of
edge at ~2 ms each. The bound is reported (``OmplResult.max_step_bound``) for the steps
actually taken by the resampled path.

Determinism and processes. ``ompl.util.RNG.setSeed`` must be the first OMPL call in a
process, so every solve runs in a fresh worker process (the frozen
:class:`~planner.scene.model.Scene` pickles) that seeds OMPL first and imports nothing of OMPL
before. This module never imports OMPL in the calling process. Workers are forked by a
``multiprocessing`` fork server that has imported this module (and so NumPy, CasADi,
FCL, ...) but not OMPL: a worker starts in ~0.1 s instead of the ~1.3 s a freshly
spawned interpreter spends importing them (measured on 2 loaded cores), which matters
because a guess's time limit includes the start-up. The fork server is started once per
process, on the first solve.
Planners that stop at their first solution (RRTConnect, RRT, KPIECE1, ...) and the
fixed-iteration simplification make the path a function of ``(scene, q_goal, seed)``
alone, provided the solve finishes within its time. Asymptotically optimal planners
(:data:`ANYTIME_PLANNERS`) keep improving until stopped; they are stopped after
``anytime_iterations`` evaluations of the termination condition (or at the time limit,
whichever comes first), which is deterministic when the iteration cap is reached first.

Cost: a worker's start-up (interpreter, NumPy, FCL, CasADi imports, building the
collision world and statics) is ~0.5-1 s on one core; measured numbers are in the
project report. Timeouts: the worker gives ``solve`` what is left of ``time_limit`` after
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
import multiprocessing as mp
import os
import time
import traceback
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kinematics import Statics
from kinematics.robot import Robot
from planner.geometry.capsules import DEFAULT_TOLERANCE, ArmCapsules, arm_capsules
from planner.geometry.motion import displacement_bound
from planner.geometry.polyline import even_along
from planner.geometry.world import ArmObjects
from planner.scene.model import Scene, WrapGoal
from planner.verification.judge import VerifyOptions, Worlds

logger = logging.getLogger(__name__)

__all__ = ["ANYTIME_PLANNERS", "KILL_GRACE", "PLANNERS", "InvalidEndpointError", "OmplResult",
           "OmplWorkerError", "Validity", "edge_resolution", "ompl_path", "ompl_solve"]

#: OMPL geometric planners accepted by name (``ompl.geometric`` 2.0.1).
PLANNERS: tuple[str, ...] = ("AORRTC", "BFMT", "BITstar", "BKPIECE1", "FMT", "InformedRRTstar",
                             "KPIECE1", "LBKPIECE1", "RRT", "RRTConnect", "RRTstar",
                             "SORRTstar")
#: Planners refused, with the reason.
REFUSED_PLANNERS: dict[str, str] = {
    "PRM": "deadlocks with a Python validity checker (its roadmap thread needs the GIL)",
    "PRMstar": "deadlocks with a Python validity checker (its roadmap thread needs the GIL)",
}
#: Asymptotically optimal planners: they run until stopped (see the module docstring).
ANYTIME_PLANNERS: frozenset[str] = frozenset(
    {"AORRTC", "BITstar", "InformedRRTstar", "RRTstar", "SORRTstar", "BFMT", "FMT"})
#: Seconds the parent waits beyond ``time_limit`` before killing a worker.
KILL_GRACE = 5.0
#: Rounds of vertex reduction + close-vertex collapse in the simplification.
SIMPLIFY_ROUNDS = 3


class OmplWorkerError(RuntimeError):
    """The OMPL worker process failed; the message carries its traceback or exit code."""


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

def _scales(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """``(offset, scale)`` ``(n_sections, 3)``: ``q = offset + scale * u`` [m, 1/m]."""
    offset, scale = [], []
    for sec in robot.sections:
        s_min, s_max = sec.length
        k = 2.0 / sec.diameter * (s_max - s_min) / (s_max + s_min)
        offset.append((s_min, 0.0, 0.0))
        scale.append((s_max - s_min, k, k))
    return np.array(offset, dtype=float), np.array(scale, dtype=float)


def to_normalised(robot: Robot, q: np.ndarray) -> np.ndarray:
    """``(3 n,)`` normalised coordinates of configuration ``q`` ``(n_sections, 3)``."""
    offset, scale = _scales(robot)
    return ((np.asarray(q, dtype=float) - offset) / scale).ravel()


def from_normalised(robot: Robot, u: np.ndarray) -> np.ndarray:
    """Configuration ``(n_sections, 3)`` [m, 1/m] of normalised coordinates ``u`` ``(3 n,)``."""
    offset, scale = _scales(robot)
    return offset + scale * np.asarray(u, dtype=float).reshape(offset.shape)


def edge_resolution(robot: Robot, clearance: float, configs: list[np.ndarray]) -> float:
    """Normalised step ``L`` between checked states on an edge (see the module docstring).

    ``configs``: configurations ``(n_sections, 3)`` where the tip speed is sampled.
    """
    _, scale = _scales(robot)
    gain = 0.0
    for q in configs:
        J = np.asarray(robot.jacobian(q), dtype=float)[:3] * scale.ravel()[None, :]
        gain = max(gain, float(np.linalg.norm(J, 2)))
    clearance = clearance if clearance > 0.0 else 5e-3
    return clearance / (2.0 * max(gain, 1e-6))


# ---- validity ----

class Validity:
    """The state-validity test of this module, usable outside OMPL.

    ``__call__(q)`` takes ``(n_sections, 3)`` [m, 1/m] and returns a Python bool;
    :meth:`reasons` says why a configuration is invalid (empty when valid).

    The clearance test remembers the last :attr:`REMEMBERED` configurations it found clear,
    each with its spare distance ``room = D - clearance - sigma`` (``D`` the capsule
    chain's distance, ``sigma`` the chain's largest radius inflation). A configuration
    that :func:`~planner.geometry.motion.displacement_bound` puts within ``room`` of one of
    them keeps the
    clearance (the body moves at most that far, and the chain hugs the body within
    ``sigma``), so FCL is not asked. Statics use :meth:`Statics.batch` (closed form where the
    statics matrix is square; the same verdict as :meth:`Statics.min_efforts`).
    """

    #: Clear configurations remembered for the displacement test.
    REMEMBERED = 16

    def __init__(self, scene: Scene, clearance: float | None = None):
        self.robot = scene.robot
        self.clearance = scene.planner.clearance if clearance is None else float(clearance)
        # verify's worlds: the obstacles, and a wrap goal's object apart (its wrapping
        # sections may touch it)
        worlds = Worlds.of(scene)
        self.world, self.wrapped = worlds.main, worlds.wrapped
        goal = scene.goal
        self.wrapping = (frozenset(k - 1 for k in goal.sections)
                         if isinstance(goal, WrapGoal) else frozenset())
        robot = scene.robot
        self.statics = (Statics(robot, scene.gravity, scene.payload_mass)
                        if all(sec.stiffness is not None for sec in robot.sections) else None)
        self.checks = 0
        self.fcl_queries = 0
        self._arm, self._arm_wrapped = ArmObjects(), ArmObjects()
        self._clear = np.zeros((0, robot.n_sections, 3))
        self._room = np.zeros(0)

    def _keeps_clearance(self, q: np.ndarray) -> str | None:
        """Why ``q`` is closer than the clearance to an obstacle (or, wrapping sections,
        inside the wrapped object), None when it is not."""
        if len(self._room) and np.any(
                displacement_bound(self.robot, self._clear, q) <= self._room):
            return None
        self.fcl_queries += 1
        caps = arm_capsules(self.robot, q)
        room = math.inf
        if len(self.world):
            c = self.world.capsule_clearance(caps, refine=False, depth=False, arm=self._arm)
            if c.distance < self.clearance:
                return (f"distance {c.distance:.4g} m to {c.obstacle} is below the clearance "
                        f"{self.clearance:.4g} m")
            room = c.distance - self.clearance - DEFAULT_TOLERANCE
        if self.wrapped is not None:
            why, wrap_room = self._wrapped_clearance(caps)
            if why is not None:
                return why
            room = min(room, wrap_room)
        if room > 0.0 and self.REMEMBERED > 0:
            self._clear = np.concatenate([self._clear, q[None]])[-self.REMEMBERED:]
            self._room = np.append(self._room, room)[-self.REMEMBERED:]
        return None

    def _wrapped_clearance(self, caps: ArmCapsules) -> tuple[str | None, float]:
        """The wrapped object, as :func:`planner.verification.judge.verify` sees it: the other
        sections keep ``clearance (1 - clearance_slack)`` of :class:`VerifyOptions`, the
        wrapping ones may touch; the chain, up to :data:`DEFAULT_TOLERANCE` thicker than
        the body, may come that much nearer (the IK's goals, at the junction of a wrapping
        section with the section before it, are that near). Returns (why not, room):
        ``room`` [m] is how far the body may move and still pass (the displacement test:
        each distance less what it needs and the inflation)."""
        n = self.robot.n_sections
        required = VerifyOptions().required(self.clearance)
        room = math.inf
        for k, lazy in enumerate(self.wrapped.section_clearances(caps, range(n),
                                                                 arm=self._arm_wrapped)):
            touch = k in self.wrapping
            need = (0.0 if touch else required) - DEFAULT_TOLERANCE
            d = lazy.lower if lazy.lower >= need else lazy.exact().distance
            if d < need:
                what = ("inside" if touch else "below the clearance from")
                return (f"section {k + 1} is {what} the wrapped {lazy.exact().obstacle} "
                        f"(distance {d:.4g} m)"), 0.0
            room = min(room, d - need - DEFAULT_TOLERANCE)
        return None, room

    def reasons(self, q: np.ndarray) -> list[str]:
        """Every reason ``q`` ``(n_sections, 3)`` is invalid, cheapest test first (stops at
        the first failing test)."""
        self.checks += 1
        q = np.asarray(q, dtype=float)
        problems = self.robot.limit_violations(q)
        if problems:
            return problems
        if len(self.world) or self.wrapped is not None:
            why = self._keeps_clearance(q)
            if why is not None:
                return [why]
        if self.statics is not None:
            res = self.statics.batch(q[None])[0]
            if not res.feasible:
                return ["statics: " + "; ".join(res.violations)]
        return []

    def __call__(self, q: np.ndarray) -> bool:
        return not self.reasons(q)


# ---- public API ----

def ompl_path(scene: Scene, q_goal: np.ndarray, *, seed: int, time_limit: float,
              planner_name: str = "RRTConnect", waypoints: int) -> np.ndarray | None:
    """Collision-free configuration path from ``scene.start`` to ``q_goal`` found by OMPL.

    Args:
        scene: the problem (robot, start ``(n_sections, 3)``, obstacles, clearance, gravity,
            payload).
        q_goal: goal configuration ``(n_sections, 3)``, rows ``(s [m], kx, ky [1/m])``.
        seed: OMPL's random seed: same scene, goal and seed give the same path.
        time_limit: [s] for the whole call (worker start-up included); the worker is
            killed after ``time_limit + KILL_GRACE``.
        planner_name: an ``ompl.geometric`` planner, one of :data:`PLANNERS`.
        waypoints: rows of the result (>= 2).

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
                      planner_name=planner_name, waypoints=waypoints).path


def ompl_solve(scene: Scene, q_goal: np.ndarray, *, seed: int, time_limit: float,
               planner_name: str = "RRTConnect", waypoints: int,
               clearance: float | None = None, anytime_iterations: int = 1500) -> OmplResult:
    """:func:`ompl_path` with its diagnostics (:class:`OmplResult`).

    ``clearance`` [m] overrides the scene's margin; ``anytime_iterations`` caps the
    termination-condition evaluations of :data:`ANYTIME_PLANNERS` (determinism).
    """
    t0 = time.perf_counter()
    if planner_name in REFUSED_PLANNERS:
        raise ValueError(f"planner {planner_name!r} is not supported: "
                         f"{REFUSED_PLANNERS[planner_name]}; choose one of {', '.join(PLANNERS)}")
    if planner_name not in PLANNERS:
        raise ValueError(f"unknown OMPL planner {planner_name!r}; choose one of "
                         f"{', '.join(PLANNERS)}")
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
    reply = _run_worker(job, float(time_limit) - (time.perf_counter() - t0) + KILL_GRACE)
    total = time.perf_counter() - t0
    if reply is None:
        logger.warning("OMPL worker (%s, seed %d) exceeded %.1f s and was killed",
                       planner_name, seed, time_limit + KILL_GRACE)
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


# ---- the worker process ----

def _run_worker(job: dict[str, Any], timeout: float) -> dict[str, Any] | None:
    """Run :func:`_worker` in a fresh process forked by the fork server (see the module
    docstring); its reply, or None after killing it at ``timeout`` [s]."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload([__name__])
    receiver, sender = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_worker, args=(sender, job), daemon=True,
                       name=f"ompl-{job['planner_name']}-{job['seed']}")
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
            raise OmplWorkerError(f"the OMPL worker died without a reply (exit code "
                                  f"{proc.exitcode})") from None
    finally:
        receiver.close()
        if proc.is_alive():
            proc.join(5.0)
            if proc.is_alive():
                proc.kill()
                proc.join(5.0)
    if kind == "error":
        raise OmplWorkerError(f"the OMPL worker failed:\n{payload}")
    return payload


def _worker(conn: Any, job: dict[str, Any]) -> None:
    """Worker entry point: seed OMPL first, solve, send ``("ok", reply)`` or
    ``("error", traceback)``, leave with ``os._exit`` (skipping nanobind's leak report)."""
    code = 0
    try:
        from ompl import util as ou

        # must be the first OMPL call in the process; OMPL refuses 0 (warns, takes 1), so
        # seeds map one-to-one onto 1, 2, ...
        ou.RNG.setSeed(job["seed"] + 1)
        ou.setLogLevel(ou.LOG_NONE)
        message: tuple[str, Any] = ("ok", _solve(job))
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
    from ompl import geometric as og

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
    name = job["planner_name"]
    ss.setPlanner(getattr(og, name)(si))
    ss.setup()
    setup_done = time.time()

    remaining = job["deadline"] - time.time()
    solve_time = max(0.1 * job["time_limit"], 0.9 * remaining)
    ptc = ob.timedPlannerTerminationCondition(solve_time)
    if name in ANYTIME_PLANNERS:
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
    path = ss.getSolutionPath()
    t = time.perf_counter()
    simplifier = og.PathSimplifier(si)
    for _ in range(SIMPLIFY_ROUNDS):  # fixed work, no clock: deterministic
        changed = simplifier.reduceVertices(path)
        changed = simplifier.collapseCloseVertices(path) or changed
        if not changed:
            break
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
