"""The independent judge of a path: collisions, clearance, limits, statics and the goal.

:func:`verify` checks a path ``(K, n_sections, 3)`` against its scene with FCL and the
kinematic model, never with the optimiser's own constraint functions, in this order: the
path's shape and start, the goal at its last waypoint (:mod:`planner.verification.goal`),
limits and statics on a grid (:mod:`planner.verification.limits`), then the motion, proven
collision free between samples section by section (:mod:`planner.verification.batch_motion`,
primitives measured in NumPy many samples at a time, the default; or
:mod:`planner.verification.motion`, every obstacle with FCL one sample at a time, with
``VerifyOptions(engine="fcl")``).
Its options and verdict are in :mod:`planner.verification.result`, the worlds it measures
in :mod:`planner.verification.worlds`.
"""

from __future__ import annotations

import numpy as np

from kinematics import Robot, Statics
from planner.geometry.motion import section_displacement_bounds
from planner.scene.model import Scene
from planner.verification.batch_motion import BatchQueries, prove_motion_batched
from planner.verification.goal import GoalMeasures, goal_violations
from planner.verification.limits import check_statics, grid, limits_and_statics, statics_of
from planner.verification.motion import NOT_SAMPLED, MotionResult, SectionQueries, prove_motion
from planner.verification.result import (
    KeyedViolation,
    Verification,
    VerifyOptions,
    Violation,
    ViolationKind,
)
from planner.verification.worlds import Worlds

__all__ = ["verify"]

#: Shortest step between collision samples [m] when the scene asks no clearance.
_SPACING_WITHOUT_CLEARANCE = 5e-3


def verify(scene: Scene, path: np.ndarray, options: VerifyOptions | None = None, *,
           statics: Statics | None = None, deadline: float | None = None,
           worlds: Worlds | None = None) -> Verification:
    """Judge ``path`` ``(K, n_sections, 3)`` for ``scene`` (see the module docstring).

    Every violation is reported with its waypoint (or segment and fraction) and reason.
    ``statics``: a :class:`kinematics.Statics` of the scene's robot, gravity and payload to
    reuse (building one is costly; built here when None). ``deadline``: a
    ``time.perf_counter()`` value [s]; a check still running then stops and rejects the
    path with an ``INCOMPLETE`` violation (a path is accepted only when checked in full).
    ``worlds``: :meth:`Worlds.of` this very scene, to reuse (built here when None).

    Raises:
        ValueError: ``statics`` was built for another robot, gravity or payload, or
            ``worlds`` for another scene.
    """
    options = options or VerifyOptions()
    if worlds is not None and worlds.scene is not scene:
        raise ValueError("worlds were built for another scene")
    if statics is not None:
        check_statics(scene, statics)
    robot = scene.robot
    path = np.asarray(path, dtype=float)
    shape = _shape_violation(robot, path)
    if shape is not None:
        return Verification(False, (shape,), complete=False)
    keyed = _start_violations(scene, path)
    goal = goal_violations(scene, path[-1], path.shape[0])
    if options.first_violation and (keyed or goal[0]):
        return _finish(keyed, goal, NOT_SAMPLED)
    worlds = worlds or Worlds.of(scene)
    required = options.required(scene.planner.clearance)
    solver = statics_of(scene, statics)
    spacing = options.sample_spacing or (scene.planner.clearance or _SPACING_WITHOUT_CLEARANCE)
    bounds = section_displacement_bounds(robot, path[:-1], path[1:])  # (K - 1, n_sections)
    points = grid(path, bounds[:, -1], spacing)
    keyed += limits_and_statics(robot, solver, path, points, options.limit_tolerance)
    if options.first_violation and keyed:
        return _finish(keyed, goal, NOT_SAMPLED)
    if options.engine == "fcl":
        queries = SectionQueries(scene, required, worlds, options.mesh_depth_spacing)
        motion = prove_motion(queries, robot, path, bounds, spacing, options, deadline)
    else:
        batched = BatchQueries(scene, required, worlds, options.mesh_depth_spacing)
        motion = prove_motion_batched(batched, robot, path, bounds, spacing, options,
                                      deadline)
    return _finish(keyed + list(motion.violations), goal, motion)


def _shape_violation(robot: Robot, path: np.ndarray) -> Violation | None:
    """Why ``path`` is not a finite ``(K >= 1, n_sections, 3)`` array, or None."""
    n = robot.n_sections
    if path.ndim != 3 or path.shape[1:] != (n, 3) or path.shape[0] < 1 or \
            not np.all(np.isfinite(path)):
        return Violation(ViolationKind.SHAPE, f"expected a finite array (K, {n}, 3), got "
                         f"shape {path.shape}")
    return None


def _start_violations(scene: Scene, path: np.ndarray) -> list[KeyedViolation]:
    """The start's violation (sorted before everything else), if the path does not begin
    at the scene's start configuration."""
    if np.allclose(path[0], scene.start, rtol=0.0, atol=1e-9):
        return []
    return [((-1, 0.0, 0, 0), Violation(ViolationKind.START, "the first waypoint differs "
                                        "from the scene's start", 0))]


def _finish(keyed: list[KeyedViolation], goal: tuple[list[Violation], GoalMeasures],
            motion: MotionResult) -> Verification:
    """The verdict from the violations found along the path (``keyed``, sorted here), the
    goal's (:func:`goal_violations`) and the motion proof's statistics (``motion``;
    :data:`planner.verification.motion.NOT_SAMPLED` when it did not run)."""
    goal_found, (tip_error, direction_error, wrap) = goal
    keyed = sorted(keyed, key=lambda kv: kv[0])
    violations = [v for _, v in keyed] + goal_found
    violations.sort(key=lambda v: (v.waypoint is not None, v.waypoint or 0, v.t))
    return Verification(not violations, tuple(violations), motion.min_distance,
                        motion.proven, tip_error, direction_error, wrap, motion.samples,
                        motion.complete)
