"""Arc <-> actuator lengths for one section: cables (3 at 120 deg, 4 at 90 deg), chambers.

Actuator ``i`` sits at radius ``offset`` [m] from the backbone and angle
``psi_i = angle + pattern_i`` about the section's z axis, with ``pattern = (90, 210, 330)``
degrees for three actuators (cable 1 on +y) and ``(0, 90, 180, 270)`` for four.

Two models of the actuator path:
- continuous (pneumatic chambers, or cable guides ``n -> inf``):
  ``l = s (1 - r (kx cos psi + ky sin psi))``, linear in ``(s, s kx, s ky)``;
- chord, ``n`` straight cable segments between guides evenly spaced in arc length (``n`` =
  cable guides + 1, the seed's eq. (1)): ``l = 2 n sin(kappa s / 2n) (1/kappa - r cos(psi -
  phi))``, written here as ``s sinc(kappa s / 2n) (1 - r (kx cos psi + ky sin psi))`` so the
  straight case is exact. Valid while ``kappa s / 2n <= pi / 2``.

The inverse maps are the corrected eq. (1) of the seed (see the conventions doc).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics import backend as bk
from kinematics.arc import bend_coefficients, xy_from_polar

#: Actuator angles of the standard patterns [rad], before the section's pattern rotation.
PATTERNS: dict[int, tuple[float, ...]] = {
    3: tuple(np.deg2rad([90.0, 210.0, 330.0])),
    4: tuple(np.deg2rad([0.0, 90.0, 180.0, 270.0])),
}


def actuator_angles(count: int, angle: float = 0.0) -> np.ndarray:
    """``(count,)`` actuator angles ``psi_i`` [rad] of a pattern rotated by ``angle`` [rad]."""
    if count not in PATTERNS:
        raise ValueError(f"actuator count must be 3 or 4, got {count}")
    return np.asarray(PATTERNS[count]) + angle


def path_length_xy(
    s: Any, kx: Any, ky: Any, offset: float, psi: float, segments: int | None = None
) -> Any:
    """Length [m] of one actuator path at radius ``offset`` [m], angle ``psi`` [rad] through
    one section ``(s, kx, ky)``; ``segments=None`` is the continuous model, else the number
    ``n`` of straight segments. NumPy (broadcast) or CasADi."""
    shortening = 1.0 - offset * (kx * np.cos(psi) + ky * np.sin(psi))
    if segments is None:
        return s * shortening
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    half_chord_angle_sq = (s * s) * (kx * kx + ky * ky) / (4.0 * segments * segments)
    sinc, _ = bend_coefficients(half_chord_angle_sq)
    return s * sinc * shortening


def arc_to_lengths(
    s: Any,
    kappa: Any,
    phi: Any,
    offset: float,
    count: int = 3,
    segments: int | None = None,
    angle: float = 0.0,
) -> Any:
    """Lengths of a section's ``count`` actuators for the arc ``(s, kappa, phi)``.

    Args:
        s: arc length [m]. kappa: curvature [1/m]. phi: bending-plane angle [rad].
        offset: radial distance of the actuators from the backbone [m].
        count: 3 or 4. segments: straight segments per section, None for continuous.
        angle: rotation of the actuator pattern about z [rad].

    Returns:
        ``(..., count)`` NumPy array [m] (or a ``count x 1`` CasADi column).
    """
    s_, kx, ky = xy_from_polar(s, kappa, phi)
    return bk.vector(
        [path_length_xy(s_, kx, ky, offset, psi, segments) for psi in actuator_angles(count, angle)]
    )


def _asin_ratio(y: Any) -> Any:
    """``asin(y) / y``, exact at 0 (series below 1e-3) and finite for y in [0, 1]."""
    y_safe = bk.fmax(y, 1e-3)
    series = 1.0 + y * y / 6.0 + 3.0 * y**4 / 40.0
    return bk.where(y < 1e-3, series, bk.asin(bk.fmin(y_safe, 1.0)) / y_safe)


def lengths_to_arc(
    lengths: Any, offset: float, segments: int | None = None, angle: float = 0.0
) -> tuple[Any, Any, Any]:
    """Arc ``(s, kappa, phi)`` of a section from its 3 or 4 actuator lengths.

    Args:
        lengths: ``(..., 3)`` or ``(..., 4)`` lengths [m] in pattern order.
        offset: actuator radius [m]. segments: None (continuous) or straight segments ``n``.
        angle: the pattern's rotation [rad].

    Returns:
        ``(s [m], kappa [1/m], phi [rad])``; ``phi`` in (-pi, pi]; straight
        lengths give ``kappa = 0``, ``phi = 0`` exactly, not NaN. For four lengths the consistent
        case has ``l1 + l3 = l2 + l4``; otherwise their mean is used.
    """
    lengths = np.asarray(lengths, dtype=float)
    count = lengths.shape[-1]
    l = [lengths[..., i] for i in range(count)]
    total = sum(l)
    if count == 3:
        # g = l1^2 + l2^2 + l3^2 - l1 l2 - l2 l3 - l1 l3, written as differences: no
        # cancellation when the lengths are nearly equal (near straight).
        g = 0.5 * ((l[0] - l[1]) ** 2 + (l[1] - l[2]) ** 2 + (l[2] - l[0]) ** 2)
        root = np.sqrt(np.maximum(g, 0.0))
        kappa = 2.0 * root / (offset * total)
        phi_local = np.arctan2(np.sqrt(3.0) * (l[1] + l[2] - 2.0 * l[0]), 3.0 * (l[1] - l[2]))
        root_scaled = root / 3.0
    elif count == 4:
        dx, dy = l[2] - l[0], l[3] - l[1]
        root = np.sqrt(dx * dx + dy * dy)
        kappa = 2.0 * root / (offset * total)
        phi_local = np.arctan2(dy, dx)
        root_scaled = root / 4.0
    else:
        raise ValueError(f"need 3 or 4 lengths, got {count}")
    mean = total / count
    if segments is None:
        s = mean
    else:
        s = mean * _asin_ratio(root_scaled / (segments * offset))
    phi = np.pi - np.mod(np.pi - (phi_local + angle), 2.0 * np.pi)  # in (-pi, pi]
    phi = np.where(kappa > 0.0, phi, 0.0)
    return s, kappa, phi
