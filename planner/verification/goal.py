"""The goal at a path's final configuration: a reach goal's tip position and direction, a
wrap goal's winding angle and surface gap.
"""

from __future__ import annotations

import math

import numpy as np

from planner.geometry.sdf import signed_distance
from planner.geometry.wrap import winding_angle
from planner.scene.model import ReachGoal, Scene, WrapGoal
from planner.verification.result import Violation, ViolationKind

__all__ = ["GoalMeasures", "goal_violations", "wrap_measures"]

#: ``(tip error [m], direction error [rad], wrap angle [rad])``, None where n/a.
GoalMeasures = tuple[float | None, float | None, float | None]


def goal_violations(scene: Scene, last: np.ndarray, K: int
                    ) -> tuple[list[Violation], GoalMeasures]:
    """The goal's violations at the final configuration ``last`` ``(n_sections, 3)`` and
    ``(tip error [m], direction error [rad], wrap angle [rad])`` (None where n/a)."""
    robot, goal = scene.robot, scene.goal
    violations: list[Violation] = []
    tip_error = direction_error = wrap = None
    if isinstance(goal, ReachGoal):
        T = robot.tip_transform(last)
        tip_error = float(np.linalg.norm(T[:3, 3] - goal.position))
        if tip_error > goal.tolerance:
            got, limit = _apart(tip_error, goal.tolerance)
            violations.append(Violation(ViolationKind.GOAL, f"tip {got} m from the goal, "
                                        f"tolerance {limit} m", K - 1))
        if goal.direction is not None:
            cos = float(np.clip(T[:3, 2] @ goal.direction, -1.0, 1.0))
            direction_error = math.acos(cos)
            if direction_error > goal.direction_tolerance:
                got, limit = _apart(math.degrees(direction_error),
                                    math.degrees(goal.direction_tolerance))
                violations.append(Violation(
                    ViolationKind.GOAL, f"tip direction {got} deg off, tolerance {limit} deg",
                    K - 1))
    else:
        wrap, band = wrap_measures(scene, last)
        if abs(wrap) < goal.angle:
            got, limit = _apart(math.degrees(abs(wrap)), math.degrees(goal.angle))
            violations.append(Violation(ViolationKind.GOAL, f"winds {got} deg, at least "
                                        f"{limit} deg required", K - 1))
        if band > goal.gap + 1e-9:
            got, limit = _apart(band, goal.gap)
            violations.append(Violation(ViolationKind.GOAL, f"a wrapping section is {got} m "
                                        f"from {goal.object}, gap {limit} m", K - 1))
    return violations, (tip_error, direction_error, wrap)


def _apart(value: float, limit: float) -> tuple[str, str]:
    """``value`` and the ``limit`` it breaks, to 4 significant digits or as many more as
    tell them apart (a 20.004 deg error against a 20 deg tolerance reads "20.004")."""
    for digits in range(4, 12):
        a, b = f"{value:.{digits}g}", f"{limit:.{digits}g}"
        if a != b:
            return a, b
    return a, b


def wrap_measures(scene: Scene, q: np.ndarray, points_per_section: int = 64
                  ) -> tuple[float, float]:
    """``(winding angle [rad], largest surface gap [m])`` of the wrapping sections at
    ``q``: the gap is the largest distance from the arm's surface (backbone distance minus
    the radius) to the wrapped object's surface over the backbone samples."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    pts, _ = scene.robot.backbone(q, points_per_section)
    chosen = [k - 1 for k in goal.sections]
    ordered = np.concatenate([pts[k] for k in chosen])
    angle = winding_angle(ordered, goal.axis_point, goal.axis_direction)
    radii = np.concatenate([np.full(points_per_section, scene.robot.sections[k].diameter / 2)
                            for k in chosen])
    gap = signed_distance(scene.obstacle(goal.object), ordered) - radii
    return angle, float(gap.max())
