"""Follow-the-leader initial guesses: the tip leads along the goal shape's own backbone.

A continuum arm whose body follows its tip sweeps little more than the curve it finally
occupies, and that curve is clear (the goal configuration was verified). So for the
fractions ``f`` of :data:`FRACTIONS` of the goal backbone's arc length, a goal-only IK
(:func:`planner.nlp.ik.solve_ik`) puts the tip at the backbone's point at ``f`` (within
:data:`TOLERANCE`) with its tangent within :data:`ANGLE` of the backbone's there, under
every constraint of the scene. The configurations found, chained start -> ... -> goal in
the NLP's normalised coordinates and resampled to ``K`` waypoints evenly by length, are
the guess; the trajectory NLP and ``verify`` judge it like any other.

Reach goals only: the IK for a leader point is a reach problem.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from kinematics import Statics
from planner.context import Candidate, PlanContext
from planner.geometry.polyline import along, even_along
from planner.nlp import PlannerWorkspace, Scaling
from planner.nlp.ik import solve_ik
from planner.scene.model import ReachGoal, Scene

logger = logging.getLogger(__name__)

#: Fractions of the goal backbone's arc length the tip is led through.
FRACTIONS: tuple[float, ...] = (0.55, 0.65, 0.75, 0.85, 0.95)
#: Tip position tolerance [m] of a leader point.
TOLERANCE = 0.005
#: Tip tangent tolerance [rad] of a leader point.
ANGLE = math.radians(30.0)
#: IK starts per leader point.
STARTS = 4
#: Backbone samples per section used to measure the goal backbone.
SAMPLES = 33
#: The guess's IK solves may take this share of the time left before the solve deadline.
SHARE = 1.0 / 3.0


def leader_targets(scene: Scene, q_goal: np.ndarray
                   ) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(point (3,) [m], unit tangent (3,))`` of the goal backbone of ``q_goal``
    ``(n_sections, 3)`` at each fraction of :data:`FRACTIONS` of its arc length."""
    pts, tangents = scene.robot.backbone(np.asarray(q_goal, float), SAMPLES)
    pts, tangents = np.asarray(pts).reshape(-1, 3), np.asarray(tangents).reshape(-1, 3)
    both = along(pts, np.asarray(FRACTIONS), np.hstack([pts, tangents]))
    points, directions = both[:, :3], both[:, 3:]
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return list(zip(points, directions, strict=True))


def resample(scene: Scene, configs: list[np.ndarray], waypoints: int) -> np.ndarray:
    """``(waypoints, n_sections, 3)``: the polyline through ``configs`` (each ``(n_sections,
    3)``) in normalised coordinates, sampled evenly by its length; ends kept exactly."""
    scaling = Scaling.of(scene.robot)
    Z = np.array([scaling.to_z(q) for q in configs])
    G = even_along(Z.reshape(len(Z), -1), waypoints)
    path = scaling.to_q(G.reshape(waypoints, *Z.shape[1:]))
    path[0], path[-1] = configs[0], configs[-1]
    return path


def through_held(scene: Scene, vias: Iterable[np.ndarray], q_goal: np.ndarray,
                 waypoints: int, statics: Statics | None, samples: int = 48) -> np.ndarray:
    """``(waypoints, n_sections, 3)``: :func:`resample` of ``scene.start`` -> via ->
    ``q_goal`` for the first of ``vias`` (each ``(n_sections, 3)``; at least one) whose
    polyline ``statics`` holds at all of ``samples`` configurations evenly along it, else
    for the one held at the most of them; the first via when ``statics`` is None (no
    stiffness: nothing to hold)."""
    start, q_goal = np.asarray(scene.start, float), np.asarray(q_goal, float)
    via = most_held(vias, lambda v: resample(scene, [start, v, q_goal], samples), statics)
    return resample(scene, [start, via, q_goal], waypoints)


def most_held(candidates: Iterable[np.ndarray], samples_of: Callable[[np.ndarray], np.ndarray],
              statics: Statics | None) -> np.ndarray:
    """The first of ``candidates`` (at least one) whose configurations ``samples_of(c)``
    ``(S, n_sections, 3)`` ``statics`` all holds, else the one with the fewest unheld; the
    first when ``statics`` is None (no stiffness: nothing to hold)."""
    best: tuple[int, np.ndarray] | None = None
    for c in candidates:
        if statics is None:
            return c
        unheld = len(statics.unheld(samples_of(c)))
        if best is None or unheld < best[0]:
            best = (unheld, c)
        if unheld == 0:
            break
    assert best is not None, "no candidate given"
    return best[1]


def leader_guess(scene: Scene, workspace: PlannerWorkspace, q_goal: np.ndarray,
                 waypoints: int, rng: np.random.Generator, deadline: float
                 ) -> np.ndarray | None:
    """The follow-the-leader guess ``(waypoints, n_sections, 3)`` from ``scene.start`` to
    ``q_goal``, or None (not a reach goal, or no leader point found before ``deadline``
    [s, ``time.perf_counter()``])."""
    if not isinstance(scene.goal, ReachGoal):
        return None
    via = [np.asarray(scene.start, float)]
    for point, tangent in leader_targets(scene, q_goal):
        if time.perf_counter() > deadline:
            break
        led = dataclasses.replace(scene, goal=ReachGoal(point, TOLERANCE, tangent, ANGLE))
        ik = solve_ik(led, workspace, rng, starts=STARTS, deadline=deadline)
        if ik.found:
            via.append(ik.solutions[0])
    logger.info("follow-the-leader: %d of %d leader points found", len(via) - 1,
                len(FRACTIONS))
    if len(via) == 1:
        return None
    return resample(scene, [*via, np.asarray(q_goal, float)], waypoints)


@dataclass(frozen=True)
class FollowTheLeader:
    """The follow-the-leader guess (reach goals), a seed of the trajectory NLP; its IK
    solves may take :data:`SHARE` of the time left."""

    name: str = "leader"

    def propose(self, ctx: PlanContext) -> Iterator[Candidate]:
        if not isinstance(ctx.scene.goal, ReachGoal):
            return
        assert ctx.q_goal is not None
        path = leader_guess(ctx.scene, ctx.workspace, ctx.q_goal, ctx.waypoints, ctx.rng,
                            deadline=ctx.clock.share(SHARE))
        if path is not None:
            yield Candidate(path, self.name)
