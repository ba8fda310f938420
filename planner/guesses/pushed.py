"""The straight line pushed clear: an initial guess that is often a plan by itself.

Where the straight line from the start to the goal configuration hits an obstacle, most of
it is still where a good path goes. So each interior waypoint ``q_k`` of the straight line
over ``K`` waypoints is replaced by a goal-only IK solution (:func:`planner.nlp.ik.solve_ik`)
for a reach goal at that waypoint's tip position, within :data:`TIP_ROOM` of the arm's
greatest length, under every constraint of the scene and with the clearance raised by
:data:`EXTRA_CLEARANCE` (the straight moves between two pushed waypoints dip a little
closer than the waypoints themselves). Each IK is the Gauss-Newton SQP alone (``sqp_only``:
where it fails, IPOPT would take ~0.25 s per waypoint on gap-reach, and the trajectory NLP
follows anyway), and its solution is not judged on its own (``judge=False``: 3-5 ms each
on a loaded machine, 60 % of a waypoint's time; the whole path is judged). Each IK
starts from, and is pulled towards (the IK's small pull towards the scene's start), the
previous pushed waypoint moved one step along the line, so that neighbours go round an
obstacle on the same side. Where nothing needs pushing, the straight line comes back as it
is (the SQP without the clearance rows ends on each of its waypoints, and they keep those
rows); after a push, the offset of the arm's redundant freedom carries forward (only the
tip is pulled back to the line) and the last move, to the goal, takes it back. The path is
the ``K`` waypoints themselves, not resampled: a resampled polyline would cut its corners.

Measured on the 9 of the first 120 cluttered-reach suite problems whose straight line is
not free (one run each): every pushed path accepted by ``verify``; the plans took 0.10-0.27
s instead of 0.6-5 s through the trajectory NLP, and their tips travel 1.07-1.09 times as
far as the NLP's paths'. Variants on those 9: 5 pushed points resampled to 12 waypoints, 7
accepted (corners cut); twice the clearance instead of 1.5 times, none (the first waypoint,
next to the table the base stands on, finds nothing). Trying the scene's own clearance
where 1.5 times found nothing rescued no path (9 cluttered-reach, 9 gap-reach and 5
air-octor problems), so it is not done. Pushed independently from the straight line's own
waypoints, neighbours passed a 10 mm ball of a two-section arm on opposite sides (a jump
``verify`` rejects); chained, they pass it on one side, but there the moves between them
still come 0.5-1.3 mm too close, and the trajectory NLP is left to solve it.

The price is the path: the NLP smooths and shortens a detour, a pushed line does not. In
the whole suite on e3b4774 (1040 runs, against the NLP of the same problems in the same
run): air-octor 41 of its 66 solved plans pushed, its plans a median 0.62 times as long in
time, the pushed plans' tips travelling a median 1.13 (at most 1.16) times as far and
OMPL's smoothness measure of their tip paths 18 times the NLP's (cluttered-reach 1.08 and
11 times, gap-reach 1.11 and 30 times). ``keep_best`` (or ``use_pushed=False``) gives the
NLP's path where it is found in time.

Reach goals only: every pushed waypoint is a reach problem.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np

from planner.nlp.ik import solve_ik
from planner.nlp.problems import PlannerWorkspace
from planner.scene.model import ReachGoal, Scene

logger = logging.getLogger(__name__)

#: A pushed waypoint's tip may lie this fraction of the arm's greatest length (the sum of
#: the sections' maximum lengths) from the straight line's tip there.
TIP_ROOM = 0.1
#: A pushed waypoint keeps the scene's clearance plus this fraction of it, and at least
#: :data:`EXTRA_CLEARANCE_MIN` [m] more (measured on cluttered-reach: 1.5 times the 5 mm
#: clearance accepted 9 of 9 paths, twice it none: the base sits on the table).
EXTRA_CLEARANCE = 0.5
EXTRA_CLEARANCE_MIN = 1.0e-3
#: IK starts per pushed waypoint (the first is the previous pushed waypoint moved one step;
#: on 6 gap-reach and 9 cluttered-reach problems, 2 starts pushed no more lines clear).
STARTS = 1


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

