"""The planner configurations a benchmark compares, and the record of one run.

Every configuration is a function ``(scene, *, seed, time_limit, workspace) -> Attempt``
with the same wall-clock ``time_limit`` [s] for everything it does (IK included), and is
judged by the same :func:`planner.verification.judge.verify`:

- ``pipeline``: :func:`planner.plan` (straight line, the straight line pushed clear, the
  growth along the goal's arc, the curl onto a wrapped object, NLP from the straight line
  and from those two, follow-the-leader guess + NLP, OMPL guesses + NLP);
- ``nlp-straight``: :func:`planner.plan` with :data:`NLP_STRAIGHT` (``use_ompl``, ``use_leader``,
  ``use_pushed``, ``use_arc``, ``use_curl`` off: the NLP from the straight-line guess only);
- ``ompl-rrtconnect``: IK for a goal configuration, then OMPL's RRTConnect with path
  simplification (:func:`planner.guesses.ompl_guess.ompl_solve`), then verify;
- ``ompl-bitstar``: the same with BIT* (asymptotically optimal, runs to its time or
  iteration cap);
- ``ompl-peer-rrtconnect``, ``ompl-peer-bitstar``, ``ompl-peer-aorrtc``: the OMPL-only
  peer (:mod:`planner.bench.peer`): the same IK, then OMPL in actuator space (the state
  is the normalised effort vector, the configuration its forward statics, so every state
  is held), a motion validator at verify's resolution, path simplification, verify.

A configuration may also be named ``"package.module:function"`` (a function with the
signature above, importable in the worker): tests use this to inject planners that hang or
crash.
"""

from __future__ import annotations

import enum
import importlib
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from planner.options import PlanOptions
from planner.scene.model import Scene, WrapGoal

#: Built-in configurations, in report order.
PLANNERS: tuple[str, ...] = ("pipeline", "nlp-straight", "ompl-rrtconnect", "ompl-bitstar",
                              "ompl-peer-rrtconnect", "ompl-peer-bitstar", "ompl-peer-aorrtc")


class BenchStatus(enum.Enum):
    """Outcome of one run; the order is the OMPL log's ``status`` enum (do not reorder)."""

    SOLVED = "solved: verify accepted the path"
    INVALID_START = "the start is in collision, outside a limit or not held"
    UNREACHABLE_GOAL = "the goal is provably out of reach"
    NO_INITIAL_GUESS = "no initial guess could be found"
    SOLVER_FAILED = "the optimiser or IK found no feasible answer"
    TIME_LIMIT = "the time limit ran out before a verified path"
    VERIFICATION_FAILED = "the returned path was rejected by verify"
    NO_PATH = "the sampling planner found no path in time"
    TIMEOUT = "the worker exceeded time limit + grace and was killed"
    CRASH = "the worker process died"
    ERROR = "the planner raised an exception"

    @property
    def message(self) -> str:
        return self.value


@dataclass(frozen=True)
class Attempt:
    """What a configuration returns: ``status``, the ``path`` ``(K, n, 3)`` it stands by
    (None when it has none), its verdict, IPOPT ``iterations`` of the winning solve, the
    winning initial guess label ``won`` and a human ``message``."""

    status: BenchStatus
    path: np.ndarray | None = None
    verification: Any = None
    iterations: int | None = None
    won: str | None = None
    message: str = ""
    nlp_converged: int | None = None
    nlp_rejected: int | None = None
    nlp_early: int | None = None
    nlp_early_rejected: int | None = None


@dataclass(frozen=True)
class RunRecord:
    """One line of ``results.jsonl``: problem x planner, measured the same for all.

    ``time`` [s] wall clock of the configuration (verify included, solver builds
    excluded: they are ``build_time``); ``path_length`` [m] of the tip polyline;
    ``smoothness`` OMPL's measure of it; ``clearance`` [m] verify's smallest obstacle
    distance; ``tip_error`` [m]; ``min_tension`` [N]; ``limit_utilisation`` (0 mid range, 1
    on a material limit); ``path`` ``K x n x 3`` nested lists (None without a path);
    ``nlp_converged`` trajectory NLP solves that converged (or stopped early at a feasible
    iterate) and ``nlp_rejected`` of those that verify rejected, ``nlp_early`` and
    ``nlp_early_rejected`` the same of the early stops alone (the pipeline's
    configurations). Unmeasured values are None.
    """

    problem: str
    family: str
    planner: str
    status: str
    solved: bool
    time: float
    seed: int
    time_limit: float
    path_length: float | None = None
    smoothness: float | None = None
    clearance: float | None = None
    tip_error: float | None = None
    min_tension: float | None = None
    limit_utilisation: float | None = None
    iterations: int | None = None
    winning_seed: str | None = None
    build_time: float = 0.0
    message: str = ""
    nlp_converged: int | None = None
    nlp_rejected: int | None = None
    nlp_early: int | None = None
    nlp_early_rejected: int | None = None
    path: list | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunRecord:
        names = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in d.items() if k in names})


def _finite(x: Any) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


# ---- the configurations ----
def _from_plan(result: Any) -> Attempt:
    path = result.path if result.path.size else None
    counts = {k: int(result.timings[k]) for k in ("nlp_converged", "nlp_rejected",
                                                   "nlp_early", "nlp_early_rejected")
              if k in result.timings}
    return Attempt(BenchStatus[result.status.name], path, result.verification,
                   result.iterations, result.seed, result.message, **counts)


#: The options of the ``pipeline`` configuration: :func:`planner.plan`'s defaults.
PIPELINE = PlanOptions()
#: The options of ``nlp-straight``: the NLP from the straight-line guess only.
NLP_STRAIGHT = PlanOptions(use_pushed=False, use_leader=False, use_arc=False, use_curl=False,
                           use_ompl=False)


def run_pipeline(scene: Scene, *, seed: int, time_limit: float, workspace: Any) -> Attempt:
    """The full pipeline, :func:`planner.plan` with :data:`PIPELINE`."""
    from planner.pipeline import plan

    return _from_plan(plan(scene, PIPELINE.replace(seed=seed, time_limit=time_limit),
                           workspace=workspace))


def run_nlp_straight(scene: Scene, *, seed: int, time_limit: float, workspace: Any
                     ) -> Attempt:
    """The NLP from the straight-line guess only (:data:`NLP_STRAIGHT`)."""
    from planner.pipeline import plan

    return _from_plan(plan(scene, NLP_STRAIGHT.replace(seed=seed, time_limit=time_limit),
                           workspace=workspace))


def _ompl_alone(scene: Scene, *, seed: int, time_limit: float, workspace: Any, label: str,
                solve: Callable[[np.ndarray, int, float], Attempt | tuple[Any, str]]
                ) -> Attempt:
    """What the OMPL-only configurations share: the start check, the IK goal
    configuration, ``solve(q_goal, seed, seconds_left)`` (an :class:`Attempt` when it
    refuses, else ``(path or None, OMPL's status)``), and verify as judge, all within
    ``time_limit`` [s] (verify cut at the deadline like the pipeline's)."""
    from planner.nlp.ik import IKStatus, goal_search
    from planner.pipeline import check_start
    from planner.verification import verify

    deadline = time.perf_counter() + time_limit
    why = check_start(scene, workspace)
    if why is not None:
        return Attempt(BenchStatus.INVALID_START, message=why)
    rng = np.random.default_rng(seed)
    ik = goal_search(scene, workspace, rng, deadline)  # as the plan's
    if not ik.found:
        status = {IKStatus.TIME_LIMIT: BenchStatus.SOLVER_FAILED,
                  IKStatus.OUT_OF_REACH: BenchStatus.UNREACHABLE_GOAL}.get(
                      ik.status, BenchStatus.SOLVER_FAILED)
        return Attempt(status, message=f"IK: {ik.status.value}")
    remaining = deadline - time.perf_counter()
    if remaining < 0.05:
        return Attempt(BenchStatus.TIME_LIMIT, message="no time left after IK")
    outcome = solve(ik.solutions[0], int(rng.integers(0, 2**31 - 1)), remaining)
    if isinstance(outcome, Attempt):
        return outcome
    path, ompl_status = outcome
    if path is None:
        status = BenchStatus.TIME_LIMIT if ompl_status == "killed" else BenchStatus.NO_PATH
        return Attempt(status, won=label, message=f"OMPL: {ompl_status}")
    v = verify(scene, path, statics=workspace.statics(scene), deadline=deadline)
    status = BenchStatus.SOLVED if v.accepted else BenchStatus.VERIFICATION_FAILED
    return Attempt(status, path, v, None, label, v.message)


def run_ompl(scene: Scene, *, seed: int, time_limit: float, workspace: Any,
             planner_name: str) -> Attempt:
    """IK goal configuration, one OMPL solve in configuration space with what is left of
    ``time_limit``, verify (see :func:`_ompl_alone`)."""
    from planner.guesses.ompl_guess import InvalidEndpointError, ompl_solve

    def solve(q_goal: np.ndarray, solve_seed: int, left: float) -> Attempt | tuple[Any, str]:
        try:
            res = ompl_solve(scene, q_goal, seed=solve_seed, time_limit=left,
                             planner_name=planner_name, waypoints=scene.planner.waypoints)
        except InvalidEndpointError as exc:
            return Attempt(BenchStatus.INVALID_START if exc.which == "start"
                           else BenchStatus.SOLVER_FAILED, message=str(exc))
        return res.path, res.status

    return _ompl_alone(scene, seed=seed, time_limit=time_limit, workspace=workspace,
                       label=f"ompl:{planner_name}", solve=solve)


def run_rrtconnect(scene: Scene, *, seed: int, time_limit: float, workspace: Any) -> Attempt:
    """OMPL alone: RRTConnect + simplification."""
    return run_ompl(scene, seed=seed, time_limit=time_limit, workspace=workspace,
                    planner_name="RRTConnect")


def run_bitstar(scene: Scene, *, seed: int, time_limit: float, workspace: Any) -> Attempt:
    """OMPL alone: BIT* (asymptotically optimal) at the same time limit."""
    return run_ompl(scene, seed=seed, time_limit=time_limit, workspace=workspace,
                    planner_name="BITstar")


def run_peer(scene: Scene, *, seed: int, time_limit: float, workspace: Any,
             planner_name: str) -> Attempt:
    """The peer configuration: IK goal configuration, one actuator-space OMPL solve
    (:func:`planner.bench.peer_worker.peer_solve`) with what is left of ``time_limit`` [s],
    verify as judge (see :func:`_ompl_alone`)."""
    from planner.bench.peer_worker import peer_solve

    label = f"ompl-peer:{planner_name}"
    if isinstance(scene.goal, WrapGoal):
        return Attempt(BenchStatus.ERROR, won=label, message="the peer plans reach goals only")

    def solve(q_goal: np.ndarray, solve_seed: int, left: float) -> Attempt | tuple[Any, str]:
        try:
            res = peer_solve(scene, q_goal, seed=solve_seed, time_limit=left,
                             planner_name=planner_name)
        except ValueError as exc:
            status = (BenchStatus.INVALID_START if str(exc).startswith("start")
                      else BenchStatus.SOLVER_FAILED)
            return Attempt(status, won=label, message=str(exc))
        return res.path, res.status

    return _ompl_alone(scene, seed=seed, time_limit=time_limit, workspace=workspace,
                       label=label, solve=solve)


def run_peer_rrtconnect(scene: Scene, *, seed: int, time_limit: float, workspace: Any
                        ) -> Attempt:
    """The OMPL peer with RRTConnect (:func:`run_peer`)."""
    return run_peer(scene, seed=seed, time_limit=time_limit, workspace=workspace,
                    planner_name="RRTConnect")


def run_peer_bitstar(scene: Scene, *, seed: int, time_limit: float, workspace: Any
                     ) -> Attempt:
    """The OMPL peer with BIT* (asymptotically optimal)."""
    return run_peer(scene, seed=seed, time_limit=time_limit, workspace=workspace,
                    planner_name="BITstar")


def run_peer_aorrtc(scene: Scene, *, seed: int, time_limit: float, workspace: Any
                    ) -> Attempt:
    """The OMPL peer with AORRTC (asymptotically optimal RRT-Connect)."""
    return run_peer(scene, seed=seed, time_limit=time_limit, workspace=workspace,
                    planner_name="AORRTC")


_BUILTIN: dict[str, Callable[..., Attempt]] = {
    "pipeline": run_pipeline, "nlp-straight": run_nlp_straight,
    "ompl-rrtconnect": run_rrtconnect, "ompl-bitstar": run_bitstar,
    "ompl-peer-rrtconnect": run_peer_rrtconnect, "ompl-peer-bitstar": run_peer_bitstar,
    "ompl-peer-aorrtc": run_peer_aorrtc}


def resolve(name: str) -> Callable[..., Attempt]:
    """The function of configuration ``name`` (built-in or ``"module:function"``).

    Raises:
        ValueError: unknown name, or a reference that does not import.
    """
    if name in _BUILTIN:
        return _BUILTIN[name]
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"planner {name!r} does not import: {exc}") from None
    raise ValueError(f"unknown planner {name!r}; choose from {', '.join(PLANNERS)} "
                     "or give module:function")


#: Solvers each built-in needs warm before its clock starts (a custom function may set
#: a ``needs`` attribute the same way; none by default).
NEEDS: dict[str, tuple[str, ...]] = {
    "pipeline": ("ik", "trajectory", "pushed"), "nlp-straight": ("ik", "trajectory"),
    "ompl-rrtconnect": ("ik",), "ompl-bitstar": ("ik",), "ompl-peer-rrtconnect": ("ik",),
    "ompl-peer-bitstar": ("ik",), "ompl-peer-aorrtc": ("ik",)}


def needs(name: str) -> tuple[str, ...]:
    """The solvers (``"ik"``, ``"trajectory"``, ``"pushed"``: the IK of the pushed line's
    waypoints) configuration ``name`` uses."""
    if name in NEEDS:
        return NEEDS[name]
    return tuple(getattr(resolve(name), "needs", ()))


def warm(scene: Scene, workspace: Any, solvers: tuple[str, ...] = ("ik", "trajectory")
         ) -> float:
    """Build (or find cached) ``solvers`` and the statics of ``scene``'s structure:
    seconds spent building (0 when all were cached)."""
    from planner.pipeline import build_solvers

    t0 = time.perf_counter()
    n = len(workspace)
    workspace.statics(scene)
    build_solvers(scene, workspace, scene.planner.waypoints, ik="ik" in solvers,
                  trajectory="trajectory" in solvers, pushed="pushed" in solvers)
    return time.perf_counter() - t0 if len(workspace) > n else 0.0


def measure(scene: Scene, planner: str, problem: str, family: str, seed: int,
            time_limit: float, attempt: Attempt, seconds: float, workspace: Any,
            build_time: float = 0.0) -> RunRecord:
    """The :class:`RunRecord` of ``attempt``, every measure computed the same way."""
    from planner.bench import metrics

    kw: dict[str, Any] = {}
    if attempt.path is not None:
        path = np.asarray(attempt.path, float)
        tips = metrics.tip_positions(scene.robot, path)
        v = attempt.verification
        kw = {"path_length": metrics.path_length(tips),
              "smoothness": metrics.smoothness(tips),
              "clearance": _finite(v.min_clearance) if v is not None else None,
              "tip_error": _finite(v.tip_error) if v is not None else None,
              "min_tension": _finite(metrics.min_cable_tension(workspace.statics(scene),
                                                               path)),
              "limit_utilisation": metrics.limit_utilisation(scene.robot, path),
              "path": path.tolist()}
    return RunRecord(problem=problem, family=family, planner=planner,
                     status=attempt.status.name.lower(),
                     solved=attempt.status is BenchStatus.SOLVED, time=float(seconds),
                     seed=int(seed), time_limit=float(time_limit),
                     iterations=attempt.iterations, winning_seed=attempt.won,
                     build_time=float(build_time), message=attempt.message[:500],
                     nlp_converged=attempt.nlp_converged, nlp_rejected=attempt.nlp_rejected,
                     nlp_early=attempt.nlp_early,
                     nlp_early_rejected=attempt.nlp_early_rejected, **kw)


def failure(status: BenchStatus, *, planner: str, problem: str, family: str, seed: int,
            time_limit: float, seconds: float, message: str) -> RunRecord:
    """The record of a run that produced nothing (timeout, crash, error)."""
    return RunRecord(problem=problem, family=family, planner=planner,
                     status=status.name.lower(), solved=False, time=float(seconds),
                     seed=int(seed), time_limit=float(time_limit), message=message[:500])
