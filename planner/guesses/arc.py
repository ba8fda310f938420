"""Growth along the goal's arc: the follow-the-leader motion of a goal that is one circular
arc.

When every section of the goal configuration has the same curvature vector ``(kx, ky)``
(:func:`planner.nlp.ik_starts.single_arc`), the whole backbone is one circular arc from
the base. Changing only the section lengths keeps the backbone on that circle, so the arm
at the goal's curvature and shorter lengths is the first part of the goal's own arc, and
growing the lengths slides it along the arc to the goal: the arm only ever fills space the
goal configuration fills, the way a continuum arm is threaded through a hole or a port.
The guess goes from the start to the *via* (the goal's curvature, the section lengths part
of the way from the low end of their admissible ranges at that curvature to the goal's),
then grows the lengths to the goal's. Shorter sections need more cable tension to hold
the same curvature, so the via is the first whose guess statics hold all along (sampled)
of: the sections shortened one by one as far as statics holds (:func:`shortest_held`),
then all shortened alike by each of :data:`VIA_STEPS`; else the one with the fewest
unheld samples. The trajectory NLP refines the guess and ``verify`` judges it like any
other.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from kinematics import Statics
from kinematics.limits import length_limits
from planner.context import Candidate, PlanContext
from planner.guesses.leader import through_held
from planner.nlp.ik_starts import single_arc
from planner.scene.model import ReachGoal, Scene

__all__ = ["ARC_TOLERANCE", "ArcGrowth", "arc_growth", "is_single_arc"]

#: Largest difference [1/m] between two sections' curvature components, relative to the
#: largest curvature (at least 1 /m), for which a configuration counts as one arc.
ARC_TOLERANCE = 1e-6
#: Candidate vias, as fractions of the way from the shortest admissible lengths (plus
#: :data:`VIA_OFFSET` of the admissible range, off the material limit) to the goal's.
VIA_STEPS: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
VIA_OFFSET = 0.05
#: Configurations of a candidate guess (evenly along it) whose statics are checked.
STATICS_SAMPLES = 48
#: Lengths tried per section by :func:`shortest_held`.
LENGTH_STEPS = 16


def is_single_arc(q: np.ndarray) -> bool:
    """Whether every section of ``q`` ``(n_sections, 3)`` [m, 1/m] has the same curvature
    vector (to :data:`ARC_TOLERANCE`): its backbone is one circular arc."""
    k = np.asarray(q, float)[:, 1:]
    scale = max(1.0, float(np.abs(k).max()))
    return bool(np.all(np.abs(k - k[0]) <= ARC_TOLERANCE * scale))


def shortest_held(q_goal: np.ndarray, short: np.ndarray, statics: Statics) -> np.ndarray:
    """The via ``(n_sections, 3)`` at ``q_goal``'s curvature whose sections are shortened,
    one at a time from the base out and twice over, to the shortest of
    :data:`LENGTH_STEPS` lengths between ``short`` ``(n_sections,)`` [m] and their current
    length that ``statics`` still holds (the others kept); ``q_goal`` itself when no
    shorter one is held."""
    via = np.array(q_goal, float)
    for _ in range(2):
        for k in range(len(via)):
            trials = np.repeat(via[None], LENGTH_STEPS, axis=0)
            trials[:, k, 0] = np.linspace(short[k], via[k, 0], LENGTH_STEPS)
            held = [r.feasible for r in statics.batch(trials)]
            via[k, 0] = trials[held.index(True), k, 0] if any(held) else via[k, 0]
    return via


def arc_growth(scene: Scene, q_goal: np.ndarray, waypoints: int,
               statics: Statics | None = None) -> np.ndarray | None:
    """The guess ``(waypoints, n_sections, 3)``: ``scene.start`` -> a via (``q_goal``'s
    curvature, shorter sections; chosen by ``statics`` as the module docstring says, the
    shortest without) -> ``q_goal``, resampled evenly in the NLP's normalised coordinates
    (:func:`planner.guesses.leader.resample`); None when ``q_goal`` is not one arc."""
    q_goal = np.asarray(q_goal, float)
    if not is_single_arc(q_goal):
        return None
    kappa = float(np.hypot(*q_goal[0, 1:]))
    short = np.empty(len(q_goal))
    for k, sec in enumerate(scene.robot.sections):
        lo, hi = (float(v) for v in length_limits(kappa, *sec.length, sec.diameter))
        short[k] = min(lo + VIA_OFFSET * max(hi - lo, 0.0), q_goal[k, 0])
    vias = [_via(q_goal, short, t) for t in VIA_STEPS]
    if statics is not None:
        vias.insert(0, shortest_held(q_goal, short, statics))
    return through_held(scene, vias, q_goal, waypoints, statics, STATICS_SAMPLES)


def _via(q_goal: np.ndarray, short: np.ndarray, t: float) -> np.ndarray:
    """``q_goal`` with every section ``t`` of the way from ``short`` to its length."""
    via = np.array(q_goal, float)
    via[:, 0] = short + t * (q_goal[:, 0] - short)
    return via


@dataclass(frozen=True)
class ArcGrowth:
    """The growth along the goal's arc (:func:`arc_growth`): to the goal configuration when
    it is one arc, else (and before the goal search, ``ctx.q_goal`` None), for a reach
    goal, to the single arc to the goal (:func:`planner.nlp.ik_starts.single_arc`, when
    there is one; the judge decides whether it meets the goal, and the trajectory NLP
    takes a seed's last configuration as its goal's)."""

    name: str = "arc"

    def propose(self, ctx: PlanContext) -> Iterator[Candidate]:
        q_arc = ctx.q_goal if ctx.q_goal is not None and is_single_arc(ctx.q_goal) else None
        if q_arc is None and isinstance(ctx.scene.goal, ReachGoal):
            q_arc = single_arc(ctx.scene)
        if q_arc is None:
            return
        path = arc_growth(ctx.scene, q_arc, ctx.waypoints, ctx.workspace.statics(ctx.scene))
        if path is not None:
            yield Candidate(path, self.name)
