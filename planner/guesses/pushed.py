"""The straight line pushed clear: an initial guess that is often a plan by itself.

Where the straight line from the start to the goal configuration hits an obstacle, most of
it is still where a good path goes. So each interior waypoint ``q_k`` of the straight line
over ``K`` waypoints is replaced by a goal-only IK solution
(:func:`planner.nlp.ik.solve_ik`) for a reach goal at that waypoint's tip position, within
:data:`TIP_ROOM` of the arm's greatest length, under every constraint of the scene and with
the clearance raised by :data:`EXTRA_CLEARANCE` (the straight moves between two pushed
waypoints dip a little closer than the waypoints themselves). Each IK is the Gauss-Newton
SQP alone (``sqp_only``: where it fails, the trajectory NLP follows anyway, so IPOPT's
longer search is not worth its time), and its solution is not judged on its own
(``judge=False``: the whole path is judged). Each IK starts from, and is pulled towards
(the IK's small pull towards the scene's start), the previous pushed waypoint moved one
step along the line, so that neighbours go round an obstacle on the same side. Where
nothing needs pushing, the straight line comes back as it is (the SQP without the clearance
rows ends on each of its waypoints, and they keep those rows); after a push, the offset of
the arm's redundant freedom carries forward (only the tip is pulled back to the line) and
the last move, to the goal, takes it back. The path is the ``K`` waypoints themselves, not
resampled: a resampled polyline would cut its corners.

Pushing waypoints independently from the straight line's own waypoints lets neighbours
pass an obstacle on opposite sides (a jump the judge rejects); chained, they pass it on one
side. The price is the path: the NLP smooths and shortens a detour, a pushed line does not;
``keep_best`` (or ``use_pushed=False``) gives the NLP's path where it is found in time.

Reach goals only: every pushed waypoint is a reach problem.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from planner.context import Candidate, PlanContext
from planner.nlp import PlannerWorkspace
from planner.nlp.ik import solve_ik
from planner.scene.model import ReachGoal, Scene

logger = logging.getLogger(__name__)

#: A pushed waypoint's tip may lie this fraction of the arm's greatest length (the sum of
#: the sections' maximum lengths) from the straight line's tip there.
TIP_ROOM = 0.1
#: A pushed waypoint keeps the scene's clearance plus this fraction of it, and at least
#: :data:`EXTRA_CLEARANCE_MIN` [m] more: the straight moves between pushed waypoints dip
#: closer than the waypoints, and much more leaves the first waypoints, near the base's
#: support, no room.
EXTRA_CLEARANCE = 0.5
EXTRA_CLEARANCE_MIN = 1.0e-3
#: IK starts per pushed waypoint (the first is the previous pushed waypoint moved one step;
#: more starts push no more lines clear).
STARTS = 1
#: The pushed line's IK solves may take this share of the time left before the solve
#: deadline.
SHARE = 0.1


def waypoint_scene(scene: Scene, q: np.ndarray, tip: np.ndarray, clearance: float
                   ) -> Scene:
    """``scene`` with the start ``q`` ``(n_sections, 3)``, the clearance ``clearance`` [m]
    and, as its goal, ``tip`` ``(3,)`` [m] within :data:`TIP_ROOM` of the arm's greatest
    length: the IK problem of one pushed waypoint."""
    room = TIP_ROOM * scene.robot.max_length
    return dataclasses.replace(
        scene, goal=ReachGoal(tip, room), start=q,
        planner=dataclasses.replace(scene.planner, clearance=clearance))


def waypoint_problem(scene: Scene) -> Scene | None:
    """A scene with the structure of every pushed waypoint's IK problem (build its IK once,
    :meth:`PlannerWorkspace.ik`), or None for a goal that gets no pushed line."""
    if not isinstance(scene.goal, ReachGoal):
        return None
    return waypoint_scene(scene, scene.start, scene.goal.position, scene.planner.clearance)


def pushed_line(scene: Scene, workspace: PlannerWorkspace, q_goal: np.ndarray,
                waypoints: int, rng: np.random.Generator, deadline: float = math.inf
                ) -> np.ndarray | None:
    """The straight line from ``scene.start`` to ``q_goal`` ``(n_sections, 3)`` over
    ``waypoints`` waypoints, each interior one pushed clear (see the module docstring):
    ``(waypoints, n_sections, 3)``, or None (not a reach goal, or a waypoint for which no
    configuration was found before ``deadline`` [s, ``time.perf_counter()``])."""
    if not isinstance(scene.goal, ReachGoal):
        return None
    start, goal = np.asarray(scene.start, float), np.asarray(q_goal, float)
    keep = scene.planner.clearance
    clearance = keep + max(EXTRA_CLEARANCE * keep, EXTRA_CLEARANCE_MIN)
    step = (goal - start) / (waypoints - 1)
    path = [start]
    for k in range(1, waypoints - 1):
        tip = scene.robot.tip_transform(start + k * step)[:3, 3]
        ik = solve_ik(waypoint_scene(scene, path[-1] + step, tip, clearance), workspace, rng,
                      starts=STARTS, deadline=deadline, sqp_only=True, judge=False)
        if not ik.found:
            logger.info("pushed line: no configuration for waypoint %d of %d (%s)", k,
                        waypoints, ik.status.value)
            return None
        path.append(ik.solutions[0])
    return np.array([*path, goal])



@dataclass(frozen=True)
class PushedLine:
    """The straight line pushed clear, judged as a path of its own (reach goals with more
    than two waypoints). Its waypoints' IK problem is built once per structure and charged
    to the clock; its solves may take :data:`SHARE` of the time left."""

    name: str = "pushed"

    def propose(self, ctx: PlanContext) -> Iterator[Candidate]:
        scene, K = ctx.scene, ctx.waypoints
        if K <= 2 or not isinstance(scene.goal, ReachGoal) or ctx.clock.expired():
            return
        assert ctx.q_goal is not None
        ctx.build(lambda: ctx.workspace.ik(waypoint_problem(scene)))
        # its own generator, one draw of the plan's: later draws do not depend on how many
        # of its solves the deadline let run
        rng = np.random.default_rng(int(ctx.rng.integers(2**63)))
        path = pushed_line(scene, ctx.workspace, ctx.q_goal, K, rng,
                           deadline=ctx.clock.share(SHARE))
        if path is not None:
            yield Candidate(path, self.name)
