"""What every stage of one plan shares: :class:`PlanContext` (built once per plan), its
:class:`Clock` (the deadline every stage asks) and the :class:`Candidate` paths the stages
hand on.

The context is frozen: a stage reads the scene, the options, the solver workspace, the
collision worlds of the judge and the random generator from it, and reports its time in
``timings``. The goal configuration is known only after the IK; :meth:`PlanContext.with_goal`
gives the context the later stages see.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from planner.nlp.status import SolveStatus
from planner.options import PlanOptions
from planner.scene.model import Scene
from planner.verification import Verification, VerifyOptions, Worlds, verify

if TYPE_CHECKING:
    from planner.nlp import BuiltProblem, PlannerWorkspace

__all__ = ["JUDGE", "Candidate", "Clock", "PlanContext"]

#: How candidates are judged: the same verdict as a full verify, stopping at the first
#: violation (a rejected candidate costs a fraction of a full check), with the depth of an
#: overlap with a mesh searched at 1 mm (the plan needs it only for its messages and the
#: clearance retries' step; at the capsule tolerance the search is most of a rejection).
JUDGE = VerifyOptions(first_violation=True, mesh_depth_spacing=1e-3)


@dataclass
class Clock:
    """The plan's deadline [s, ``time.perf_counter()``]: the start plus the time limit.

    Solver builds (once per problem structure, cached by the workspace) count against it
    like every other stage; ``build`` sums their seconds, for reporting. A build that has
    begun runs to its end (CasADi cannot stop one), so a plan whose first build outlasts
    the limit returns once that build is done. ``reserve`` [s] is the time an NLP solve
    leaves before the deadline so that its path can still be judged (set once the first
    check is timed)."""

    deadline: float
    build: float = 0.0
    reserve: float = 0.0

    def charge_build(self, seconds: float) -> None:
        """Count a build's ``seconds`` (the deadline stays where it is)."""
        self.build += seconds

    def expired(self) -> bool:
        """Is the deadline past?"""
        return time.perf_counter() > self.deadline

    def left(self) -> float:
        """Seconds to the deadline (negative when past)."""
        return self.deadline - time.perf_counter()

    def solve_deadline(self) -> float:
        """When an NLP solve must stop: the deadline less the reserve."""
        return self.deadline - self.reserve

    def share(self, fraction: float) -> float:
        """The deadline of a stage that may take ``fraction`` of the time left before the
        solve deadline."""
        now = time.perf_counter()
        return now + fraction * (self.solve_deadline() - now)


@dataclass(frozen=True)
class Candidate:
    """A path proposed or refined on the way to a plan.

    Attributes:
        path: ``(K, n_sections, 3)`` configurations ``(s [m], kx, ky [1/m])``.
        source: where it came from: ``"straight"``, ``"pushed"``, ``"nlp:leader"``,
            ``"nlp:ompl:RRTConnect:0:clearance+1"``, ... (reported as ``PlanResult.seed``).
        status: how the solve that made it ended; None when no solver ran (a guess judged
            as it is).
        return_status: IPOPT's own return status string of that solve, for reports.
        iterations: the solver's iterations (None when no solver ran).
        note: why the judge's verdict alone does not explain a rejection (e.g. the path
            passes through an obstacle between samples), else ``""``.
    """

    path: np.ndarray = field(repr=False)
    source: str
    status: SolveStatus | None = None
    return_status: str | None = None
    iterations: int | None = None
    note: str = ""


@dataclass(frozen=True)
class PlanContext:
    """Everything a stage of one plan needs, built once by :meth:`create`.

    Attributes:
        scene: the problem.
        options: the plan's options, resolved against the scene (no None fields).
        workspace: the solver workspace (built solvers, statics, collision objects).
        worlds: the judge's collision worlds of this scene.
        clock: the deadline.
        rng: the plan's random generator, seeded by ``options.seed``.
        timings: seconds per stage, filled in as the stages run.
        started: when the plan started [s, ``time.perf_counter()``].
        q_goal: ``(n_sections, 3)`` goal configuration, once the IK found one.
        margin_scale: the sample-margin scale the goal configuration was found with.
        wrap_sign: the winding direction of a wrap goal's configuration (+1 or -1).
    """

    scene: Scene
    options: PlanOptions
    workspace: PlannerWorkspace
    worlds: Worlds
    clock: Clock
    rng: np.random.Generator
    timings: dict[str, float]
    started: float
    q_goal: np.ndarray | None = None
    margin_scale: float = 1.0
    wrap_sign: float = 1.0

    @classmethod
    def create(cls, scene: Scene, options: PlanOptions, workspace: PlannerWorkspace,
               t_start: float) -> PlanContext:
        """The context of a plan started at ``t_start`` [s, ``time.perf_counter()``] with
        resolved ``options``."""
        assert options.time_limit is not None and options.seed is not None
        timings = {"build": 0.0, "ik": 0.0, "guess": 0.0, "solve": 0.0, "verify": 0.0,
                   "trajectory_solves": 0.0, "nlp_converged": 0.0, "nlp_rejected": 0.0,
                   "nlp_early": 0.0, "nlp_early_rejected": 0.0}
        return cls(scene, options, workspace, Worlds.of(scene, workspace.judging),
                   Clock(t_start + options.time_limit), np.random.default_rng(options.seed),
                   timings, t_start)

    def with_goal(self, q_goal: np.ndarray, margin_scale: float, wrap_sign: float
                  ) -> PlanContext:
        """This context with the goal configuration the later stages plan to."""
        return dataclasses.replace(self, q_goal=q_goal, margin_scale=margin_scale,
                                   wrap_sign=wrap_sign)

    @property
    def waypoints(self) -> int:
        """Configurations of a path."""
        assert self.options.waypoints is not None
        return self.options.waypoints

    def build(self, get: Callable[[], BuiltProblem]) -> BuiltProblem:
        """``get()`` a built problem from the workspace, a new build's time counted by the
        clock."""
        n_built = len(self.workspace)
        built = get()
        if len(self.workspace) > n_built:
            self.clock.charge_build(built.build_seconds)
        return built

    def judge(self, path: np.ndarray) -> Verification:
        """The judge's verdict on ``path`` ``(K, n, 3)`` within the deadline (time counted
        in ``timings["verify"]``)."""
        t0 = time.perf_counter()
        v = verify(self.scene, path, JUDGE, statics=self.workspace.statics(self.scene),
                   deadline=self.clock.deadline, worlds=self.worlds)
        self.timings["verify"] += time.perf_counter() - t0
        return v
