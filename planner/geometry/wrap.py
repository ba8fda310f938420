"""Geometry of a whole-arm wrap: the winding angle of a backbone about an axis.

Winding angle (definition): project the backbone points ``x_0 .. x_M`` of the wrapping
sections, in order along the arm, onto the plane through ``axis_point`` normal to the unit
``axis_direction`` ``a``: ``r_j = (x_j - p) - ((x_j - p) . a) a``. The winding angle is the
sum of the signed angles between consecutive projections,
``W = sum_j atan2((r_j x r_{j+1}) . a, r_j . r_{j+1})`` [rad], positive counter-clockwise
about ``a``; the goal asks ``|W| >= angle``. It is differentiable wherever no ``r_j``
vanishes (the backbone stays off the axis, which a wrap around a solid object guarantees)
and consecutive samples turn by less than pi. Works on NumPy arrays and CasADi symbols.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from kinematics import backend as bk


def winding_angle(points: Any, axis_point: np.ndarray, axis_direction: np.ndarray) -> Any:
    """Signed winding angle [rad] of the polyline ``points`` about the axis.

    Args:
        points: ``(M, 3)`` NumPy array or an ``M x 3`` CasADi matrix [m], in arm order.
        axis_point: ``(3,)`` [m]. axis_direction: ``(3,)``, normalised here.
    """
    a = np.asarray(axis_direction, dtype=float)
    a = a / np.linalg.norm(a)
    p = np.asarray(axis_point, dtype=float)
    # Orthonormal basis (e1, e2) of the plane normal to a: angles are planar atan2s.
    helper = np.eye(3)[np.argmin(np.abs(a))]
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    if bk.is_symbolic(points):
        rel = points - ca.repmat(ca.DM(p).T, points.size1(), 1)
        x = ca.mtimes(rel, ca.DM(e1))
        y = ca.mtimes(rel, ca.DM(e2))
        total = 0.0
        for j in range(points.size1() - 1):
            total += ca.atan2(x[j] * y[j + 1] - y[j] * x[j + 1],
                              x[j] * x[j + 1] + y[j] * y[j + 1])
        return total
    rel = np.asarray(points, dtype=float) - p
    x, y = rel @ e1, rel @ e2
    cross = x[:-1] * y[1:] - y[:-1] * x[1:]
    dot = x[:-1] * x[1:] + y[:-1] * y[1:]
    return float(np.sum(np.arctan2(cross, dot)))
