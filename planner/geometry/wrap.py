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


def plane_basis(axis_direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(e1, e2)``, each ``(3,)``: an orthonormal basis of the plane normal to
    ``axis_direction`` ``(3,)`` (normalised here), with ``e1 x e2`` along the axis."""
    a = np.asarray(axis_direction, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.eye(3)[np.argmin(np.abs(a))]
    e1 = np.cross(a, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(a, e1)


def winding_in_plane(points: Any, axis_point: Any, e1: Any, e2: Any) -> Any:
    """Signed winding angle [rad] of the polyline ``points`` about the axis through
    ``axis_point`` ``(3,)`` [m] normal to the plane of the orthonormal ``e1, e2`` ``(3,)``
    (:func:`plane_basis`), positive counter-clockwise about ``e1 x e2``.

    ``points``: ``(M, 3)`` NumPy array or an ``M x 3`` CasADi matrix [m], in arm order. With
    CasADi points the axis may be CasADi values too (parameters of an NLP, so that one
    built solver serves every axis)."""
    if bk.is_symbolic(points):
        rel = points - ca.repmat(ca.reshape(axis_point, 1, 3), points.size1(), 1)
        x = ca.mtimes(rel, ca.reshape(e1, 3, 1))
        y = ca.mtimes(rel, ca.reshape(e2, 3, 1))
        total = 0.0
        for j in range(points.size1() - 1):
            total += ca.atan2(x[j] * y[j + 1] - y[j] * x[j + 1],
                              x[j] * x[j + 1] + y[j] * y[j + 1])
        return total
    rel = np.asarray(points, dtype=float) - np.asarray(axis_point, dtype=float)
    x, y = rel @ np.asarray(e1, float), rel @ np.asarray(e2, float)
    cross = x[:-1] * y[1:] - y[:-1] * x[1:]
    dot = x[:-1] * x[1:] + y[:-1] * y[1:]
    return float(np.sum(np.arctan2(cross, dot)))


def winding_angle(points: Any, axis_point: np.ndarray, axis_direction: np.ndarray) -> Any:
    """Signed winding angle [rad] of the polyline ``points`` about the axis.

    Args:
        points: ``(M, 3)`` NumPy array or an ``M x 3`` CasADi matrix [m], in arm order.
        axis_point: ``(3,)`` [m]. axis_direction: ``(3,)``, normalised here.
    """
    e1, e2 = plane_basis(axis_direction)
    if bk.is_symbolic(points):
        return winding_in_plane(points, ca.DM(axis_point), ca.DM(e1), ca.DM(e2))
    return winding_in_plane(points, axis_point, e1, e2)
