"""How far the arm can move between two configurations: the bound verification rests on.

Between waypoints the robot moves on the straight line ``q(t) = q_a + t (q_b - q_a)`` in
``(s, kx, ky)`` (conventions doc). For any material point of the arm -- on the backbone or
up to a radius ``r`` off it -- the speed in ``t`` is bounded by

    |dX/dt| <= sum_i [ |ds_i| (1 + kappa_i (D_i + r)) + |dk_i| s_i (s_i/2 + D_i + r) ],

with ``ds_i, dk_i`` the section's change over the segment (``|dk|`` the norm of the
curvature-vector change), ``s_i, kappa_i`` their largest values on the segment (at an end:
both are convex along a line), ``D_i`` the largest total length of the sections distal
to section ``i`` and ``r`` the largest radius.

Derivation: changing section ``i`` moves the frame at its tip with linear speed at most
``|ds_i| + (s_i^2/2) |dk_i|`` (the tip is ``int_0^s R(sigma k) e_z dsigma`` and the
differential of the rotation exponential has norm <= 1) and angular speed at most
``kappa_i |ds_i| + s_i |dk_i|``; every point distal to it lies within ``D_i + r`` of that
tip (a straight distance is at most the arc length along the backbone, plus the radius).
A point inside section ``i`` itself is bounded by the same terms with ``D_i = 0``, so by
them as written. So the body at any ``t`` in ``[t_1, t_2]`` lies within
``bound * |t_2 - t_1|`` of the body at ``t_1`` (Hausdorff), and any distance to an obstacle
changes by at most that much.

Per section (:func:`section_displacement_bounds`): the points of sections ``1..k`` depend
on those sections only, so the same sum over ``i <= k`` with ``D_i`` the length of the
sections ``i+1..k`` and ``r`` their largest radius bounds how far any point of the first
``k`` sections moves. The base section typically moves far less than the tip;
:func:`planner.verification.judge.verify` proves each section's clearance with its own
bound.
"""

from __future__ import annotations

import numpy as np

from kinematics import Robot


def section_displacement_bounds(robot: Robot, q_a: np.ndarray, q_b: np.ndarray
                                ) -> np.ndarray:
    """``(..., n_sections)``: entry ``k`` bounds the distance [m] any point of the body of
    sections ``0..k`` (0-based) travels from ``q_a`` to ``q_b`` ``(..., n_sections, 3)``
    along the straight line (module docstring); nondecreasing in ``k``, the last entry is
    :func:`displacement_bound`. Leading axes broadcast."""
    q_a = np.asarray(q_a, dtype=float)
    q_b = np.asarray(q_b, dtype=float)
    n = q_a.shape[-2]
    ds = np.abs(q_b[..., 0] - q_a[..., 0])
    dk = np.hypot(q_b[..., 1] - q_a[..., 1], q_b[..., 2] - q_a[..., 2])
    s_max = np.maximum(q_a[..., 0], q_b[..., 0])
    kappa_max = np.maximum(np.hypot(q_a[..., 1], q_a[..., 2]), np.hypot(q_b[..., 1], q_b[..., 2]))
    radius = np.maximum.accumulate([sec.diameter / 2.0 for sec in robot.sections[:n]])  # r_k
    ends = np.cumsum(s_max, axis=-1)
    # D[..., k, i]: length of the sections i+1..k, for i <= k (0 elsewhere, masked below)
    distal = np.maximum(ends[..., :, None] - ends[..., None, :], 0.0)
    reach = distal + radius[:, None]
    terms = (ds[..., None, :] * (1.0 + kappa_max[..., None, :] * reach)
             + dk[..., None, :] * s_max[..., None, :] * (s_max[..., None, :] / 2.0 + reach))
    return np.sum(np.where(np.tri(n, dtype=bool), terms, 0.0), axis=-1)


def displacement_bound(robot: Robot, q_a: np.ndarray, q_b: np.ndarray) -> float | np.ndarray:
    """Largest distance [m] any point of the arm body travels from ``q_a`` to ``q_b``
    ``(..., n_sections, 3)`` along the straight line (see the module docstring): a float
    for single configurations, else one bound per pair of the broadcast leading axes."""
    bound = section_displacement_bounds(robot, q_a, q_b)[..., -1]
    return float(bound) if bound.ndim == 0 else bound
