"""Robot-level actuator maps: every actuator path through the sections it crosses.

An actuator is a :class:`Route`: it runs at a fixed angle ``psi`` and radius ``offset``
through sections ``first..last`` (0-based, inclusive). A cable ending in section ``k``
runs from the base, ``first = 0, last = k`` (straight routing through aligned guides: with
torsion-free frames it keeps its angle in every section); a pneumatic chamber spans only
its own section. Its length is the sum of each crossed section's path length
(:func:`kinematics.actuators.path_length_xy`), using that section's guide count.

The inverse is Jones & Walker's "untangle" (T-RO 22(6), 2006): recover section 1 from its
own actuators, subtract its contribution from every actuator that continues distally,
recover section 2, and so on.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from kinematics import backend as bk
from kinematics.actuators import lengths_to_arc, path_length_xy
from kinematics.arc import xy_from_polar
from kinematics.chain import section_params


@dataclass(frozen=True)
class Route:
    """One actuator's path: sections ``first..last`` (0-based), angle [rad], radius [m]."""

    first: int
    last: int
    psi: float
    offset: float


def route_lengths(
    q: Any, routes: Sequence[Route], segments: Sequence[int | None]
) -> Any:
    """Lengths [m] of every route for configuration ``q``.

    Args:
        q: ``(..., n_sections, 3)`` NumPy or ``n x 3`` CasADi configuration.
        routes: the actuators, in output order.
        segments: per section, straight cable segments (None: continuous model).

    Returns:
        ``(..., n_routes)`` NumPy array, or an ``n_routes x 1`` CasADi column.
    """
    lengths = []
    for route in routes:
        total = 0.0
        for k in range(route.first, route.last + 1):
            s, kx, ky = section_params(q, k)
            total = total + path_length_xy(s, kx, ky, route.offset, route.psi, segments[k])
        lengths.append(total)
    return bk.vector(lengths)


@dataclass(frozen=True)
class SectionActuators:
    """What the untangle needs of one section: its own actuators' indices into the route
    list, their pattern's radius and rotation, and the section's guide segments."""

    indices: tuple[int, ...]
    offset: float
    angle: float
    segments: int | None


def untangle(
    lengths: np.ndarray,
    routes: Sequence[Route],
    sections: Sequence[SectionActuators],
) -> np.ndarray:
    """Configuration ``(..., n_sections, 3)`` from every actuator length ``(..., n_routes)``.

    Section ``k`` is recovered from the routes ``sections[k].indices`` (those whose path
    ends in section ``k``) after subtracting the already recovered proximal sections'
    contributions. NumPy only; batched over leading axes.
    """
    lengths = np.asarray(lengths, dtype=float)
    remaining = lengths.copy()
    batch = lengths.shape[:-1]
    q = np.zeros((*batch, len(sections), 3))
    segments = [sec.segments for sec in sections]
    for k, sec in enumerate(sections):
        own = remaining[..., list(sec.indices)]
        s, kappa, phi = lengths_to_arc(own, sec.offset, sec.segments, sec.angle)
        q[..., k, :] = np.stack(np.broadcast_arrays(*xy_from_polar(s, kappa, phi)), axis=-1)
        for i, route in enumerate(routes):
            if route.first <= k < route.last:
                remaining[..., i] -= path_length_xy(
                    q[..., k, 0], q[..., k, 1], q[..., k, 2], route.offset, route.psi,
                    segments[k],
                )
    return q
