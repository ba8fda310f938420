"""The values of the NLPs' parameter vectors: a scene's goal, its dedicated primitives, the
bounds and scales of a solve (:func:`parameters`), and the initial efforts of the
variable vector (:func:`initial_efforts`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from kinematics import Statics
from planner.geometry.convex import PieceStore
from planner.geometry.shapes import Mesh
from planner.geometry.wrap import plane_basis
from planner.nlp.context import WRAP_TOUCH
from planner.nlp.distance import shape_params
from planner.nlp.keys import split_obstacles
from planner.nlp.slots import Slots
from planner.scene.model import ReachGoal, Scene

if TYPE_CHECKING:
    from planner.nlp.context import Context
    from planner.nlp.solve import BuiltProblem

#: Fraction of the goal tolerances the optimiser aims inside (verify gets the rest).
GOAL_SAFETY = 0.6
#: A trajectory's reach goal admits its goal configuration from the IK (which may end
#: anywhere inside the scene's tolerances): each tolerance is at least that configuration's
#: error plus this fraction of the tolerance, and at most :data:`GOAL_CAP` of it.
GOAL_ROOM = 0.2
#: The largest fraction of a reach tolerance the optimiser may use.
GOAL_CAP = 0.95
#: Extra winding [rad] asked of the optimiser beyond the goal's angle.
WRAP_EXTRA = math.radians(3.0)
#: Sample-margin scales ``mu`` tried in turn when a solve ends where verify rejects it:
#: the full quarter spacing, then a sixteenth (a tight passage leaves no room for the full
#: margin, while the samples alone let the tube between them dip too close).
MARGIN_LADDER: tuple[float, ...] = (1.0, 0.25)


def dedicated_params(scene: Scene, slots: int, store: PieceStore | None = None
                     ) -> np.ndarray:
    """``(15 k,)``: :func:`planner.nlp.distance.shape_params` of the ``k`` primitives among
    the dedicated obstacles (:func:`planner.nlp.keys.split_obstacles`, meshes' pieces from
    ``store``)."""
    rows = [shape_params(o) for o in split_obstacles(scene, slots, store)[0]
            if not isinstance(o, Mesh)]
    return np.concatenate(rows) if rows else np.zeros(0)


def goal_params(scene: Scene, wrap_sign: float = 1.0, goal_q: np.ndarray | None = None,
                touch: float = WRAP_TOUCH) -> np.ndarray:
    """The goal's parameters (:data:`planner.nlp.layout.N_REACH_PARAMS` or
    :data:`planner.nlp.layout.N_WRAP_PARAMS`). A reach goal's tolerances are
    :data:`GOAL_SAFETY` of the scene's; with ``goal_q`` ``(n_sections, 3)``, a configuration
    the final waypoint must be able to take (the IK's goal), they are widened to admit it
    with room (:data:`GOAL_ROOM`, :data:`GOAL_CAP`): a final waypoint with no feasible point
    nearby makes the NLP degenerate (its multipliers diverge), and the IK's goal may lie
    outside the tolerances the safety factor asks. ``touch`` [m]: the least distance a
    wrap goal's wrapping sections' samples keep from the object at the goal, less their
    radii (more than :data:`planner.nlp.context.WRAP_TOUCH` where an edge reached between
    two samples of a solution, :func:`planner.pipeline.contact_depth`)."""
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        direction = goal.direction if goal.direction is not None else np.array([0, 0, 1.0])
        tol, angle = GOAL_SAFETY * goal.tolerance, GOAL_SAFETY * goal.direction_tolerance
        if goal_q is not None:
            T = scene.robot.tip_transform(np.asarray(goal_q, float))
            err = float(np.linalg.norm(T[:3, 3] - goal.position))
            tol = min(max(tol, err + GOAL_ROOM * goal.tolerance), GOAL_CAP * goal.tolerance)
            if goal.direction is not None:
                off = math.acos(float(np.clip(np.dot(T[:3, 2], direction), -1.0, 1.0)))
                angle = min(max(angle, off + GOAL_ROOM * goal.direction_tolerance),
                            GOAL_CAP * goal.direction_tolerance)
        return np.concatenate([goal.position, [tol], direction, [math.cos(angle)]])
    e1, e2 = plane_basis(goal.axis_direction)
    return np.concatenate([[goal.angle + WRAP_EXTRA, goal.gap, wrap_sign],
                           goal.axis_point, e1, e2, [touch]])


def slots_at(scene: Scene, built: BuiltProblem, qs: np.ndarray) -> Slots | None:
    """The obstacle slots of ``built`` at configurations ``qs`` ``(C, n_sections, 3)`` (its
    slotted obstacles nearest their samples), or None when ``built`` has no slots. The IK
    takes them where each solve starts (``C = 1``)."""
    if not built.key.slots:
        return None
    return built.context.assign_slots(scene, np.asarray(qs, float))


def parameters(scene: Scene, built: BuiltProblem, slots: Slots | None, *,
               wrap_sign: float = 1.0,
               step: float = 1.0, travel: float | None = None, margin_scale: float = 1.0,
               clearance: float | None = None, goal_q: np.ndarray | None = None,
               touch: float = WRAP_TOUCH) -> np.ndarray:
    """The parameter vector of ``built`` for ``scene`` (laid out by ``built.p_layout``,
    :class:`planner.nlp.layout.ParameterLayout`): ``slots`` of its configurations
    (``built.context.assign_slots(scene, slot_configs(path))`` of a trajectory,
    :func:`slots_at` of an IK's configuration; None for a problem without slots),
    ``step`` bounds the normalised step between waypoints (trajectory), ``travel`` [m]
    every backbone sample's displacement between them (trajectory; None: twice the arm's
    length, which no step exceeds),
    ``margin_scale`` is ``mu`` of the sample margins,
    ``clearance`` [m] replaces the scene's ``planner.clearance`` when given, ``goal_q`` and
    ``touch``: see :func:`goal_params`.

    Raises:
        ValueError: ``slots`` of another number of configurations or slots."""
    given = np.zeros(0) if slots is None else slots.params.ravel()
    want = built.p_layout.n_slots
    if given.size != want:
        raise ValueError(f"{given.size} slot parameters for a problem with {want}")
    start_z = built.scaling.to_z(scene.start)
    clearance = scene.planner.clearance if clearance is None else float(clearance)
    return built.p_layout.pack(
        start=start_z, clearance=clearance, slots=given,
        obstacles=dedicated_params(scene, built.key.slots, built.context.pieces),
        goal=goal_params(scene, wrap_sign, goal_q, touch), step=step,
        travel=2.0 * scene.robot.max_length if travel is None else travel,
        margin_scale=margin_scale)


def initial_efforts(statics: Statics | None, ctx: Context, qs: np.ndarray) -> np.ndarray:
    """Scaled efforts ``(N, nx)`` holding each configuration of ``qs`` ``(N, n_sections,
    3)`` (:meth:`kinematics.Statics.batch`: the least-force LP's, in closed form when the
    statics matrix is square; clipped into range)."""
    if statics is None:
        return np.zeros((len(qs), 0))
    x = np.array([res.efforts for res in statics.batch(qs)]).reshape(len(qs), ctx.nx)
    e = (x - ctx.e_lo) / ctx.e_w
    return np.clip(np.where(np.isfinite(e), e, 0.5), 0.0, 1.0)
