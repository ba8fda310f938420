"""Hypothesis strategies for arcs and configurations.

Curvatures cover exactly straight, near straight (bend angle ``kappa s ~ 1e-8``), ordinary
bends, bends right around the Taylor-series threshold of ``arc.bend_coefficients``
(``theta^2 = 1e-2``) and bend angles above ``2 pi``.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

lengths = st.floats(min_value=0.01, max_value=0.6, allow_nan=False)
angles = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)


@st.composite
def bend_angles(draw) -> float:
    """A bend angle ``theta = kappa s`` [rad] >= 0 from the interesting regimes."""
    regime = draw(st.sampled_from(["straight", "near", "threshold", "ordinary", "large"]))
    if regime == "straight":
        return 0.0
    if regime == "near":
        return draw(st.floats(min_value=1e-9, max_value=1e-7))
    if regime == "threshold":
        return math.sqrt(1e-2) * draw(st.floats(min_value=0.98, max_value=1.02))
    if regime == "ordinary":
        return draw(st.floats(min_value=1e-3, max_value=3.0))
    return draw(st.floats(min_value=2 * math.pi, max_value=4.5 * math.pi))


@st.composite
def arcs(draw) -> tuple[float, float, float]:
    """``(s, kappa, phi)`` with the bend angle drawn by :func:`bend_angles`."""
    s = draw(lengths)
    theta = draw(bend_angles())
    return s, theta / s, draw(angles)


@st.composite
def arcs_xy(draw) -> tuple[float, float, float]:
    s, kappa, phi = draw(arcs())
    return s, kappa * math.cos(phi), kappa * math.sin(phi)


@st.composite
def configs(draw, min_sections: int = 1, max_sections: int = 3) -> np.ndarray:
    n = draw(st.integers(min_value=min_sections, max_value=max_sections))
    return np.array([draw(arcs_xy()) for _ in range(n)])


@st.composite
def cable_arcs(draw, max_bend: float = 2.5) -> tuple[float, float, float]:
    """Arcs a cable section can take: bend angle up to ``max_bend``, including straight."""
    s = draw(st.floats(min_value=0.05, max_value=0.4))
    regime = draw(st.sampled_from(["straight", "ordinary", "ordinary"]))
    theta = 0.0 if regime == "straight" else draw(st.floats(min_value=1e-2, max_value=max_bend))
    return s, theta / s, draw(angles)
