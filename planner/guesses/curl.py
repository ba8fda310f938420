"""Curling onto the object: a wrap goal reached through its own uncurled shape.

The wrapping sections of a wrap goal configuration lie on a circle about the object. The
same configuration with the wrapping sections' curvature scaled down by ``c < 1`` (the
*pre-wrap*; the sections before them unchanged) starts each wrapping arc at the same
point and tangent on a wider circle, and a wider circle through the same point with the
same tangent, bending the same way, contains the narrower one: while the wrapping
sections curl from ``c`` up to the goal's curvature they close in on the object without
crossing it (exactly so when they share one curvature vector). The guess goes from the
start to the pre-wrap, then curls to the goal; the trajectory NLP refines it and
``verify`` judges it like any other. Less curvature needs different cable tensions, so
``c`` is the first of :data:`CURL_STEPS` whose guess statics hold all along (sampled),
else the one with the fewest unheld samples. The OMPL guess of a wrap goal
(:mod:`planner.guesses.ompl_guess`) plans to a pre-wrap (:func:`held_pre_wrap`), clear of
the object, and curls from there (:func:`curled_onto`).

Wrap goals only.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from kinematics import Statics
from planner.context import Candidate, PlanContext
from planner.guesses.leader import most_held, resample, through_held
from planner.scene.model import Scene, WrapGoal

__all__ = ["CURL_STEPS", "CurlIn", "curl_in", "curled_onto", "held_pre_wrap", "pre_wrap"]

#: Candidate scales of the wrapping sections' curvature at the pre-wrap, in the order
#: tried (least curled first: farthest from the object).
CURL_STEPS: tuple[float, ...] = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
#: Configurations of a candidate guess (evenly along it) whose statics are checked.
STATICS_SAMPLES = 48


def pre_wrap(q_goal: np.ndarray, sections: tuple[int, ...], c: float) -> np.ndarray:
    """``q_goal`` ``(n_sections, 3)`` [m, 1/m] with the curvature vectors of the wrapping
    ``sections`` (1-based, as the scene's goal names them) scaled by ``c``."""
    q = np.array(q_goal, float)
    rows = [k - 1 for k in sections]
    q[rows, 1:] *= c
    return q


def curl_in(scene: Scene, q_goal: np.ndarray, waypoints: int,
            statics: Statics | None = None) -> np.ndarray | None:
    """The guess ``(waypoints, n_sections, 3)``: ``scene.start`` -> the pre-wrap of
    ``q_goal`` (its ``c`` chosen by ``statics`` as the module docstring says; the first
    of :data:`CURL_STEPS` without) -> ``q_goal``, resampled evenly in the NLP's normalised
    coordinates (:func:`planner.guesses.leader.resample`); None unless the goal is a
    wrap."""
    goal = scene.goal
    if not isinstance(goal, WrapGoal):
        return None
    pres = (pre_wrap(q_goal, goal.sections, c) for c in CURL_STEPS)
    return through_held(scene, pres, q_goal, waypoints, statics, STATICS_SAMPLES)


def held_pre_wrap(scene: Scene, q_goal: np.ndarray, statics: Statics | None) -> np.ndarray:
    """The pre-wrap ``(n_sections, 3)`` of the wrap goal configuration ``q_goal``: the first
    of :data:`CURL_STEPS` whose curl to ``q_goal`` ``statics`` holds all along (sampled),
    else the one held at the most samples; the first when ``statics`` is None. A planner
    that reaches it reaches the goal by the curl (:func:`curled_onto`)."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    pres = (pre_wrap(q_goal, goal.sections, c) for c in CURL_STEPS)
    return most_held(pres, lambda pre: resample(scene, [pre, q_goal], STATICS_SAMPLES),
                     statics)


def curled_onto(scene: Scene, path: np.ndarray, q_goal: np.ndarray, waypoints: int
                ) -> np.ndarray:
    """``(waypoints, n_sections, 3)``: ``path`` ``(K, n_sections, 3)`` to a pre-wrap, then
    the curl to ``q_goal``, resampled evenly in the NLP's normalised coordinates."""
    return resample(scene, [*np.asarray(path, float), np.asarray(q_goal, float)], waypoints)


@dataclass(frozen=True)
class CurlIn:
    """The curl onto the object through the goal's pre-wrap (:func:`curl_in`), for wrap
    goals."""

    name: str = "curl"

    def propose(self, ctx: PlanContext) -> Iterator[Candidate]:
        assert ctx.q_goal is not None
        path = curl_in(ctx.scene, ctx.q_goal, ctx.waypoints, ctx.workspace.statics(ctx.scene))
        if path is not None:
            yield Candidate(path, self.name)
