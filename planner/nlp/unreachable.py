"""Certificates that a goal cannot be met, from bounds alone (no solve): :func:`unreachable`.

- **Reach beyond the reach bound**: the goal point is farther from the base than the sum
  of the sections' greatest lengths plus the tolerance (no backbone is longer).
- **Wrap out of reach**: the wrapped object's surface is farther from the base than the
  longest arm.
- **Wrap longer than the arm can wind**: a curve that keeps at least ``rho`` from an axis
  turns about it by at most its length over ``rho`` (each stretch ``ds`` turns it by at
  most ``ds / rho``). Where the object is a cylinder, a capsule or a box wound about its
  own axis (a cylinder's or capsule's local z, a box's local axis through its centre),
  and every point within the arm's reach projects onto the axis alongside the object's
  sides (the base's projection plus the longest arm lies inside the object's straight
  extent), every backbone point of a wrapping section that does not penetrate the object
  keeps at least the object's inscribed radius from the axis (the cylinder's or capsule's
  radius, half the box's smaller side across the axis). So the winding is at most the
  wrapping sections' greatest total length over that radius; a goal angle beyond it has
  no configuration. The bound leaves out the sections' own radii, so it holds for
  backbones that touch the object too.

Each certificate is a few vector operations: the plan reports the goal unreachable before
it builds or solves anything.
"""

from __future__ import annotations

import math

import numpy as np

from planner.geometry.sdf import signed_distance
from planner.geometry.shapes import Box, Capsule, Cylinder, Shape, pose_matrix
from planner.scene.model import ReachGoal, Scene, WrapGoal

__all__ = ["beyond_reach", "inscribed_radius", "unreachable"]

#: Relative slack of the winding bound's comparison (rounding in the scene's numbers).
WINDING_SLACK = 1e-9


def inscribed_radius(shape: Shape, axis_point: np.ndarray, axis_direction: np.ndarray,
                     base: np.ndarray, reach: float) -> float | None:
    """The least distance [m] from the axis (``axis_point``, unit ``axis_direction``,
    both ``(3,)`` in the world) of any point outside ``shape`` within ``reach`` [m] of
    ``base`` ``(3,)``, when the module docstring's conditions hold; else None (no bound).
    """
    if not isinstance(shape, Cylinder | Capsule | Box):
        return None
    T = pose_matrix(shape.pose)
    R, centre = T[:3, :3], T[:3, 3]
    a = np.asarray(axis_direction, float) / np.linalg.norm(axis_direction)
    local = R.T @ a  # the axis in the shape's frame
    k = int(np.argmax(np.abs(local)))
    if abs(abs(local[k]) - 1.0) > 1e-9:
        return None  # not along a local axis
    if isinstance(shape, Cylinder | Capsule) and k != 2:
        return None
    offset = R.T @ (np.asarray(axis_point, float) - centre)
    offset[k] = 0.0
    if np.linalg.norm(offset) > 1e-9:
        return None  # not through the centre line
    if isinstance(shape, Box):
        half = np.asarray(shape.size, float) / 2.0
        straight, radius = half[k], float(min(half[j] for j in range(3) if j != k))
    else:
        straight, radius = shape.length / 2.0, float(shape.radius)
    along = float(np.dot(np.asarray(base, float) - centre, a))
    if abs(along) + reach > straight:
        return None  # the arm can reach past an end, where points near the axis lie
    return radius


def beyond_reach(scene: Scene) -> str | None:
    """Why ``scene``'s goal lies beyond the arm's reach (a reach goal's point, or a wrap
    goal's object, farther from the base than the sections' greatest lengths allow), or
    None when it does not."""
    robot, goal = scene.robot, scene.goal
    base = robot.T_world_base[:3, 3]
    longest = robot.max_length
    if isinstance(goal, ReachGoal):
        d = float(np.linalg.norm(goal.position - base))
        if d > longest + goal.tolerance:
            return (f"the goal is {d:.4g} m from the base, beyond the arm's reach "
                    f"({longest:.4g} m, the sections' greatest lengths) plus the tolerance "
                    f"{goal.tolerance:.4g} m")
        return None
    assert isinstance(goal, WrapGoal)
    d = float(signed_distance(scene.obstacle(goal.object), base[None])[0])
    if d > longest:
        return (f"{goal.object!r} is {d:.4g} m from the base, beyond the arm's reach "
                f"({longest:.4g} m)")
    return None


def unreachable(scene: Scene) -> str | None:
    """Why no configuration can meet ``scene``'s goal (see the module docstring), or None
    when no certificate applies (the goal may still be unreachable)."""
    why = beyond_reach(scene)
    goal = scene.goal
    if why is not None or not isinstance(goal, WrapGoal):
        return why
    robot = scene.robot
    rho = inscribed_radius(scene.obstacle(goal.object), goal.axis_point, goal.axis_direction,
                           robot.T_world_base[:3, 3], robot.max_length)
    if rho is None or rho <= 0.0:
        return None
    wound = sum(robot.sections[k - 1].length[1] for k in goal.sections)
    most = wound / rho
    if goal.angle > most * (1.0 + WINDING_SLACK):
        return (f"sections {', '.join(map(str, goal.sections))} are at most {wound:.4g} m "
                f"long; kept {rho:.4g} m or more from the axis of {goal.object!r} (its "
                f"inscribed radius), they wind at most {math.degrees(most):.4g} deg about "
                f"it, less than the goal's {math.degrees(goal.angle):.4g} deg")
    return None
