"""Path measures of a benchmark run, the same for every planner: pure functions.

``path`` is ``(K, n_sections, 3)`` configurations ``(s [m], kx, ky [1/m])``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kinematics import Robot


def tip_positions(robot: Robot, path: np.ndarray) -> np.ndarray:
    """``(K, 3)`` tip positions [m, world]."""
    return robot.tip_transform(np.asarray(path, float))[:, :3, 3]


def path_length(tips: np.ndarray) -> float:
    """Length of the tip's polyline [m] (``tips`` ``(K, 3)``)."""
    if len(tips) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(tips, axis=0), axis=1).sum())


def smoothness(tips: np.ndarray) -> float:
    """OMPL's ``PathGeometric::smoothness`` of the tip polyline [1/m^2]: the sum over
    interior vertices of ``(2 (pi - angle) / (a + b))^2`` (``a``, ``b`` the adjacent
    segment lengths, ``angle`` the vertex angle); 0 for a straight line, lower is
    smoother. Zero-length segments contribute nothing."""
    s = 0.0
    for i in range(2, len(tips)):
        a = float(np.linalg.norm(tips[i - 1] - tips[i - 2]))
        b = float(np.linalg.norm(tips[i] - tips[i - 1]))
        c = float(np.linalg.norm(tips[i] - tips[i - 2]))
        if a < 1e-12 or b < 1e-12:
            continue
        cos = (a * a + b * b - c * c) / (2.0 * a * b)
        if -1.0 < cos < 1.0:
            k = 2.0 * (math.pi - math.acos(cos)) / (a + b)
            s += k * k
    return s


def limit_utilisation(robot: Robot, path: np.ndarray) -> float:
    """Largest fraction of the material range used along the path, in [0, 1] inside the
    limits: per section and waypoint, how far the outer fibre ``s (1 + kappa d/2)`` has
    moved from the mid length towards ``length.max``, or the inner fibre
    ``s (1 - kappa d/2)`` towards ``length.min`` (eqs. 2-3); 1 means on a limit."""
    q = np.asarray(path, float)
    s = q[..., 0]
    kappa = np.hypot(q[..., 1], q[..., 2])
    half_d = np.array([sec.diameter / 2 for sec in robot.sections])
    lo = np.array([sec.length[0] for sec in robot.sections])
    hi = np.array([sec.length[1] for sec in robot.sections])
    mid = 0.5 * (lo + hi)
    outer = (s * (1 + kappa * half_d) - mid) / (hi - mid)
    inner = (mid - s * (1 - kappa * half_d)) / (mid - lo)
    return float(np.max(np.maximum(outer, inner)))


def min_cable_tension(statics: Any, path: np.ndarray) -> float:
    """Smallest holding cable tension over the path [N] (``statics`` a
    :class:`kinematics.Statics` or None); NaN without cables, statics, or a held sample."""
    if statics is None:
        return math.nan
    return statics.layout.min_tension(statics.held_efforts(np.asarray(path, float)))
