"""Refining a guess with the trajectory NLP: the step bounds of a guess (:func:`step_bound`)
and the solve from it, again with the solution's slots where it needs them
(:func:`refine`)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from planner.nlp.context import WRAP_TOUCH
from planner.nlp.deadline import InfeasibleStall
from planner.nlp.keys import points_per_section
from planner.nlp.layout import Scaling, slot_configs
from planner.nlp.options import EarlyStop
from planner.nlp.params import initial_efforts, parameters
from planner.nlp.slots import uncovered
from planner.nlp.solve import BuiltProblem, solve
from planner.nlp.status import SolveStatus, return_status
from planner.nlp.workspace import PlannerWorkspace
from planner.scene.model import Scene

logger = logging.getLogger(__name__)

#: Trajectory solves again with the slots of the solution (see :func:`refine`), at most.
SLOT_RETRIES = 2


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
    sample's displacement (the NLP's samples, :func:`planner.nlp.keys.points_per_section`) at
    most 2.5 times the largest of the guess's, and at least twice the largest section
    radius plus the clearance.

    Why in space too: a normalised step of the same size moves the arm by very different
    amounts across the workspace, and the NLP checks its rows at the waypoints and the
    midpoints only. A bound on the normalised step alone (however tight) still lets a
    path jump a thin obstacle between two waypoints, and a bound on the tip's step alone
    lets the middle of a section jump it; bounding every sample's step keeps the whole
    backbone's motion between waypoints short."""
    robot = scene.robot
    Z = Scaling.of(robot).to_z(guess)
    steps = np.sqrt(((Z[1:] - Z[:-1]) ** 2).sum(axis=(1, 2)))
    pts, _ = robot.backbone(np.asarray(guess, float), points_per_section(robot, scene.goal))
    pts = pts.reshape(len(guess), -1, 3)
    travel = np.linalg.norm(np.diff(pts, axis=0), axis=2)
    radius = max(sec.diameter for sec in robot.sections) / 2.0
    return StepBound(max(2.5 * float(steps.max()), 0.1),
                     max(2.5 * float(travel.max()), 2.0 * (radius + scene.planner.clearance)))


@dataclass(frozen=True)
class Refined:
    """A refined path: ``path`` ``(K, n, 3)`` [m, 1/m] (the start first), how the last
    solve ended (``status``; ``return_status`` IPOPT's own string, for reporting),
    ``iterations`` summed over the solves and ``seconds`` of wall clock in all."""

    path: np.ndarray
    status: SolveStatus
    return_status: str
    iterations: int
    seconds: float


def refine(scene: Scene, built: BuiltProblem, workspace: PlannerWorkspace,
           guess: np.ndarray, deadline: float, wrap_sign: float, step: StepBound,
           clearance: float | None = None, margin_scale: float = 1.0,
           early: EarlyStop | None = None, touch: float = WRAP_TOUCH,
           stall: InfeasibleStall | None = None) -> Refined:
    """The trajectory NLP ``built`` (:meth:`PlannerWorkspace.trajectory`) from ``guess``
    ``(K, n, 3)`` with steps bounded by ``step`` (:func:`step_bound`) keeping ``clearance``
    [m] (None: the scene's) with sample margins scaled by ``margin_scale``, the goal's
    winding sense ``wrap_sign`` (wrap goals), stopping once ``time.perf_counter()`` passes
    ``deadline`` [s]; ``early``: each solve may end at a feasible iterate whose cost has
    stalled (:class:`planner.nlp.options.EarlyStop`; the path's status is then
    :attr:`SolveStatus.FEASIBLE`); ``touch`` [m]: a wrap goal's least distance of the
    wrapping sections' samples from the object at the goal
    (:func:`planner.nlp.params.goal_params`); ``stall``: each solve ends where its
    infeasibility has stalled (:class:`~planner.nlp.deadline.InfeasibleStall`; the path's
    status is then :attr:`SolveStatus.STALLED`, and no solve follows it).

    The obstacle slots are the guess's (:mod:`planner.nlp.slots`); when the solution comes
    closer than its need to an obstacle outside its slots, it is solved again from there
    (warm) with the slots taken at the solution, at most :data:`SLOT_RETRIES` times."""
    t0 = time.perf_counter()
    ctx = built.context
    statics = workspace.statics(scene)
    Z = built.scaling.to_z(guess)
    mids = 0.5 * (guess[:-1] + guess[1:])
    efforts = initial_efforts(statics, ctx, np.concatenate([guess[1:], mids]))
    x = built.x_layout.pack(Z[1:], efforts)
    goal_q = guess[-1]
    keep = scene.planner.clearance if clearance is None else clearance
    need = ctx.slot_need(keep, margin_scale)
    path, iterations = np.asarray(guess, float), 0
    for attempt in range(1 + SLOT_RETRIES):
        slots = ctx.assign_slots(scene, slot_configs(path))
        p = parameters(scene, built, slots, wrap_sign=wrap_sign, step=step.z, travel=step.travel,
                       clearance=clearance, margin_scale=margin_scale, goal_q=goal_q,
                       touch=touch)
        x, stats, _ = solve(built, p, x, deadline, early=early, stall=stall)
        iterations += int(stats.get("iter_count", 0))
        if not np.all(np.isfinite(x)):  # whatever IPOPT says: this candidate ends here
            logger.warning("trajectory: the solver returned non-finite values (%s)",
                           return_status(stats))
            return Refined(path, SolveStatus.FAILED, "non-finite solution", iterations,
                           time.perf_counter() - t0)
        path = np.concatenate([scene.start[None], built.scaling.to_q(built.x_layout.z_of(x))])
        if (attempt == SLOT_RETRIES or time.perf_counter() > deadline
                or SolveStatus.from_ipopt(stats) is SolveStatus.STALLED
                or not uncovered(ctx.slotted(scene), ctx.points(slot_configs(path)), slots,
                                 need)):
            break
        logger.info("trajectory: a sample came near an obstacle outside its slots: "
                    "solving again with the solution's slots")
    return Refined(path, SolveStatus.from_ipopt(stats), return_status(stats), iterations,
                   time.perf_counter() - t0)
