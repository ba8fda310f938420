"""The seed's Denavit-Hartenberg formulation of one arc (section 5A, after Jones & Walker).

Two rotations ``theta1, theta2`` point the frame at the tip, a translation ``d3`` (the
chord) reaches it, two rotations ``theta4, theta5`` align the frame with the tangent:
``A = Rz(theta1) Ry(theta2) Tz(d3) Ry(theta4) Rz(theta5)``, written as the standard D-H
table below. With the seed's parameters (``theta1 = phi``, ``theta2 = theta4 = -kappa s/2``,
``d3 = 2 sin(kappa s/2)/kappa``, ``theta5 = -phi``) this is the seed's matrix A, which
equals ``kinematics.arc_transform(s, kappa, phi + pi)``: the seed bends toward -x at
``phi = 0``. Use ``arc_transform`` (the project convention) everywhere else.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics import backend as bk
from kinematics.arc import bend_coefficients


def dh_link(theta: Any, d: Any, a: Any, alpha: Any) -> Any:
    """Standard D-H link transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``, ``(..., 4, 4)``."""
    ct, st = bk.cos(theta), bk.sin(theta)
    ca_, sa = np.cos(alpha), np.sin(alpha)
    zero = 0.0 * theta
    return bk.matrix(
        [
            [ct, -st * ca_, st * sa, a * ct],
            [st, ct * ca_, -ct * sa, a * st],
            [zero, zero + sa, zero + ca_, zero + d],
            [zero, zero, zero, zero + 1.0],
        ]
    )


def dh_table(theta1: Any, theta2: Any, d3: Any, theta4: Any, theta5: Any) -> list[tuple]:
    """Rows ``(theta, d, a, alpha)`` of the five-joint D-H table of one section."""
    half_pi = np.pi / 2.0
    return [
        (theta1, 0.0, 0.0, -half_pi),
        (theta2, 0.0, 0.0, half_pi),
        (0.0 * d3, d3, 0.0, -half_pi),
        (theta4, 0.0, 0.0, half_pi),
        (theta5, 0.0, 0.0, 0.0),
    ]


def dh_transform(theta1: Any, theta2: Any, d3: Any, theta4: Any, theta5: Any) -> Any:
    """Product of the D-H table's links: the section's base-to-tip transform."""
    T = None
    for row in dh_table(theta1, theta2, d3, theta4, theta5):
        link = dh_link(*row)
        T = link if T is None else bk.matmul(T, link)
    return T


def seed_dh_parameters(s: Any, kappa: Any, phi: Any) -> tuple[Any, Any, Any, Any, Any]:
    """The seed's joint values ``(theta1, theta2, d3, theta4, theta5)`` of an arc.

    ``d3 = 2 sin(kappa s/2)/kappa`` is evaluated as ``s sinc(kappa s/2)``: exact at straight.
    """
    half_bend = kappa * s / 2.0
    sinc, _ = bend_coefficients(half_bend * half_bend)
    return phi, -half_bend, s * sinc, -half_bend, -phi
