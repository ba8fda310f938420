"""One constant-curvature arc: its transform, singularity-free.

Conventions (``shared/docs/kinematics-conventions.md``): the base tangent is +z; an arc of
length ``s`` [m], curvature ``kappa >= 0`` [1/m] in the bending plane at angle ``phi`` [rad]
about +z from +x (phi = 0 bends toward +x). The transform is Webster & Jones (2010) eq. (3),
the torsion-free frame ``T = Rz(phi) [Ry(kappa s), p] Rz(-phi)``.

Internally the arc is parameterised by the curvature vector ``(kx, ky) = kappa (cos phi,
sin phi)``, where straight is an ordinary point: with ``u = s kx``, ``v = s ky`` (the bend
angle vector) and ``theta^2 = u^2 + v^2``, ``R = I + A [w]x + B [w]x^2`` for ``w = (-v, u,
0)`` and ``p = s (B u, B v, A)``, ``A = sin(theta)/theta``, ``B = (1 - cos theta)/theta^2``.
``A`` and ``B`` are evaluated exactly on a clamped argument and by their Taylor series for
small ``theta^2``, so values, first and second derivatives are finite everywhere (CasADi's
``if_else`` evaluates both branches; neither may produce NaN).

Every function takes NumPy values (broadcast elementwise; results carry the batch axes
first) or CasADi symbols.
"""

from __future__ import annotations

from typing import Any

from kinematics import backend as bk

#: Below this ``theta^2`` [rad^2] the Taylor series of A and B replace the exact forms.
SERIES_THRESHOLD = 1e-2

# Taylor coefficients in theta^2: A = sum a_k t^k, B = sum b_k t^k, truncated after t^4;
# at t = 1e-2 the first omitted term is below 3e-18.
_A_COEFFS = (1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0)
_B_COEFFS = (0.5, -1.0 / 24.0, 1.0 / 720.0, -1.0 / 40320.0, 1.0 / 3628800.0)


def _poly(coeffs: tuple[float, ...], t: Any) -> Any:
    out = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        out = out * t + c
    return out


def bend_coefficients(theta_sq: Any) -> tuple[Any, Any]:
    """``A = sin(theta)/theta`` and ``B = (1 - cos theta)/theta^2`` as functions of theta^2.

    Args:
        theta_sq: ``theta^2`` [rad^2], >= 0, any shape or a CasADi expression.

    Returns:
        ``(A, B)``, same shape; finite with finite derivatives at ``theta_sq = 0``.
    """
    t_safe = bk.fmax(theta_sq, SERIES_THRESHOLD)
    theta = bk.sqrt(t_safe)
    a_exact = bk.sin(theta) / theta
    b_exact = (1.0 - bk.cos(theta)) / t_safe
    small = theta_sq < SERIES_THRESHOLD
    a = bk.where(small, _poly(_A_COEFFS, theta_sq), a_exact)
    b = bk.where(small, _poly(_B_COEFFS, theta_sq), b_exact)
    return a, b


def arc_transform_xy(s: Any, kx: Any, ky: Any) -> Any:
    """Homogeneous transform from an arc's base frame to its tip frame.

    Args:
        s: arc length [m].
        kx, ky: curvature vector components [1/m].

    Returns:
        ``(..., 4, 4)`` NumPy array (batch axes of the broadcast inputs first) or a 4x4
        CasADi matrix.
    """
    u = s * kx
    v = s * ky
    t2 = u * u + v * v
    a, b = bend_coefficients(t2)
    zero = 0.0 * s
    one = zero + 1.0
    return bk.matrix(
        [
            [1.0 - b * u * u, -b * u * v, a * u, s * b * u],
            [-b * u * v, 1.0 - b * v * v, a * v, s * b * v],
            [-a * u, -a * v, 1.0 - b * t2, s * a],
            [zero, zero, zero, one],
        ]
    )


def arc_transform(s: Any, kappa: Any, phi: Any) -> Any:
    """Webster & Jones (2010) eq. (3): the arc transform from ``(s, kappa, phi)``.

    Args:
        s: arc length [m]. kappa: curvature [1/m]. phi: bending-plane angle [rad].

    Returns:
        ``(..., 4, 4)`` NumPy array or a 4x4 CasADi matrix (see ``arc_transform_xy``).
    """
    s_, kx, ky = xy_from_polar(s, kappa, phi)
    return arc_transform_xy(s_, kx, ky)


def xy_from_polar(s: Any, kappa: Any, phi: Any) -> tuple[Any, Any, Any]:
    """``(s, kappa, phi) -> (s, kx, ky)`` with ``(kx, ky) = kappa (cos phi, sin phi)``."""
    return s, kappa * bk.cos(phi), kappa * bk.sin(phi)


def polar_from_xy(s: Any, kx: Any, ky: Any) -> tuple[Any, Any, Any]:
    """``(s, kx, ky) -> (s, kappa, phi)``; ``phi`` is in ``(-pi, pi]`` and 0 when straight.

    Not differentiable at ``kappa = 0``: never use ``phi`` as an optimisation variable.
    """
    return s, bk.sqrt(kx * kx + ky * ky), bk.atan2(ky, kx)
