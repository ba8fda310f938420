"""Material length limits of a section (seed section 5B, eqs. 2-4, corrected).

``diameter`` is the section's outer diameter ``d``: the outermost fibre has length
``s (1 + kappa d / 2) <= s_max`` and the innermost ``s (1 - kappa d / 2) >= s_min``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics import backend as bk


def length_limits(
    kappa: Any, s_min: float, s_max: float, diameter: float
) -> tuple[np.ndarray, np.ndarray]:
    """Admissible arc length ``lo <= s <= hi`` [m] at curvature ``kappa`` [1/m] (eqs. 2, 3).

    ``lo = s_min / (1 - kappa d/2)`` (``inf`` once ``kappa d/2 >= 1``), ``hi = s_max / (1 +
    kappa d/2)``. The interval is empty (``lo > hi``) beyond the maximum curvature.
    """
    half = np.asarray(kappa, dtype=float) * diameter / 2.0
    with np.errstate(divide="ignore"):
        lo = np.where(half < 1.0, s_min / np.where(half < 1.0, 1.0 - half, 1.0), np.inf)
    hi = s_max / (1.0 + half)
    return lo, hi


def curvature_limit(s: Any, s_min: float, s_max: float, diameter: float) -> np.ndarray:
    """Largest curvature [1/m] at arc length ``s`` [m] (eq. 4): ``min(kappa_l, kappa_m)``.

    ``kappa_m = (s_max/s - 1) 2/d`` and ``kappa_l = (1 - s_min/s) 2/d``; a negative value
    means ``s`` itself is outside ``[s_min, s_max]``. Peaks at ``s = (s_min + s_max)/2``.
    """
    s = np.asarray(s, dtype=float)
    return np.minimum(s_max / s - 1.0, 1.0 - s_min / s) * 2.0 / diameter


def material_constraints_xy(
    s: Any, kx: Any, ky: Any, s_min: float, s_max: float, diameter: float
) -> list[Any]:
    """Smooth inequalities ``g <= 0`` equivalent to eqs. (2)-(4), for NumPy or CasADi.

    ``[s - s_max, s_min - s, ((s d/2)^2 kappa^2 - (s_max - s)^2) / s_max^2,
    ((s d/2)^2 kappa^2 - (s - s_min)^2) / s_max^2]``: polynomial in ``(s, kx, ky)``, so
    differentiable at straight, unlike ``kappa = sqrt(kx^2 + ky^2)``. Scaled to O(1).
    """
    bend_sq = (s * diameter / 2.0) ** 2 * (kx * kx + ky * ky)
    scale = s_max * s_max
    return [
        (s - s_max) / s_max,
        (s_min - s) / s_max,
        (bend_sq - (s_max - s) ** 2) / scale,
        (bend_sq - (s - s_min) ** 2) / scale,
    ]


def within_material_limits(
    s: Any, kx: Any, ky: Any, s_min: float, s_max: float, diameter: float, tol: float = 1e-9
) -> Any:
    """NumPy bool: the arc ``(s, kx, ky)`` respects eqs. (2)-(4) to ``tol`` [m]."""
    half = np.hypot(kx, ky) * diameter / 2.0
    s = np.asarray(s, dtype=float)
    return bk.where(
        (s * (1.0 + half) <= s_max + tol) & (s * (1.0 - half) >= s_min - tol), True, False
    )
