"""Limits and statics along a path, on a uniform grid.

Limits (material eqs. 2-4, actuator lengths) and statics (efforts in range, cables only
pull) are checked on a grid (:func:`grid`): every waypoint, and each segment divided so
that no point of the arm moves more than ``spacing`` between grid points. Both checks are
vectorised over the grid and give the same violations as the per-point checks:

- Limits are screened over all points at once (:func:`_maybe_outside_limits`, the same
  :meth:`kinematics.Robot.limit_excess`); the per-point check runs where the screen cannot
  rule a violation out.
- Statics (:meth:`kinematics.Statics.unheld`, batched): where the efforts that balance a
  shape are unique up to independent one-dimensional trades (a square statics matrix;
  four cables per section), a point is held iff the bounds leave room for them, decided
  in closed form outside a guard band around the bounds (covering the LP's tolerances)
  and by one LP inside it; otherwise one LP decides 32 points at once and only the
  points of a block it does not hold get an LP each. Infeasible points report the
  violations of the closest efforts (see :meth:`kinematics.Statics.batch`).
"""

from __future__ import annotations

import math

import numpy as np

from kinematics import Robot, Statics
from planner.scene.model import Scene
from planner.verification.result import KeyedViolation, Violation, ViolationKind

__all__ = ["check_statics", "grid", "limits_and_statics", "statics_of"]


def check_statics(scene: Scene, statics: Statics) -> None:
    """Raise ValueError unless ``statics`` was built for the scene's robot, gravity and
    payload."""
    gravity = None if scene.gravity is None else np.asarray(scene.gravity, float)
    same_gravity = (statics.gravity is None) == (gravity is None) and (
        gravity is None or np.array_equal(statics.gravity, gravity))
    if statics.robot != scene.robot or not same_gravity or \
            statics.payload_mass != float(scene.payload_mass):
        raise ValueError("statics was built for another robot, gravity or payload")


def statics_of(scene: Scene, prebuilt: Statics | None) -> Statics | None:
    """The scene's statics solver (``prebuilt`` when given), or None when some section has
    no stiffness (then statics are not checked)."""
    robot = scene.robot
    if all(sec.stiffness is not None for sec in robot.sections):
        return prebuilt or Statics(robot, scene.gravity, scene.payload_mass)
    return None


def grid(path: np.ndarray, bounds: np.ndarray, spacing: float) -> list[tuple[int, float]]:
    """``[(segment, t)]``: the points of limits and statics, every waypoint and each segment
    divided so that the arm moves at most ``spacing`` [m] between neighbours (``bounds``
    ``(K - 1,)``: each segment's whole-arm displacement bound [m])."""
    out: list[tuple[int, float]] = []
    for i, bound in enumerate(bounds):
        steps = max(1, math.ceil(bound / spacing))
        out += [(i, float(t)) for t in np.linspace(0.0, 1.0, steps + 1)[:-1]]
    out.append((path.shape[0] - 1, 0.0))
    return out


def limits_and_statics(robot: Robot, statics: Statics | None, path: np.ndarray,
                       points: list[tuple[int, float]], tol: float) -> list[KeyedViolation]:
    """Limit and statics violations at the grid ``points`` of ``path`` ``(K, n_sections,
    3)``, vectorised; a point gets the straightforward per-point check wherever the
    vectorised one cannot decide. ``statics``: None skips the statics; ``tol`` [m]: the
    limits' tolerance."""
    qs = np.stack([path[i] if t == 0.0 else path[i] + t * (path[i + 1] - path[i])
                   for i, t in points])
    out: list[KeyedViolation] = []
    for n in np.flatnonzero(_maybe_outside_limits(robot, qs, tol)):
        i, t = points[n]
        out += [((i, t, 0, 0), Violation(ViolationKind.LIMITS, problem, i, t))
                for problem in robot.limit_violations(qs[n], tol=tol)]
    if statics is not None:
        for n, detail in _statics_failures(statics, qs):
            i, t = points[n]
            out.append(((i, t, 1, 0), Violation(ViolationKind.STATICS, detail, i, t)))
    return out


def _maybe_outside_limits(robot: Robot, qs: np.ndarray, tol: float) -> np.ndarray:
    """``(N,)`` bool: where :meth:`Robot.limit_violations` reports something, from the same
    :meth:`Robot.limit_excess` evaluated for all samples at once."""
    outer, inner, lengths = robot.limit_excess(qs)
    return (np.any(outer > tol, axis=1) | np.any(inner > tol, axis=1)
            | np.any(lengths > tol, axis=1))


def _statics_failures(statics: Statics, qs: np.ndarray) -> list[tuple[int, str]]:
    """``[(sample index, detail)]`` of every configuration no efforts in range hold
    (:meth:`Statics.unheld`, batched)."""
    return [(n, "; ".join(res.violations)) for n, res in statics.unheld(qs)]
