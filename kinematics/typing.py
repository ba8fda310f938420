"""Type aliases that carry shapes and units.

``Config``: ``(n_sections, 3)`` float, one row ``(s [m], kx [1/m], ky [1/m])`` per section,
proximal first, ``(kx, ky) = kappa (cos phi, sin phi)``.
``ConfigBatch``: ``(N, n_sections, 3)``, many configurations.
``Transform``: ``(4, 4)`` homogeneous transform (or ``(..., 4, 4)`` batched), metres.
``Lengths``: ``(n_cables,)`` cable (or chamber) lengths [m], section by section, cables in
pattern order.
``Tensions``: ``(n_cables,)`` [N], same order as ``Lengths``.
"""

from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

FloatArray: TypeAlias = npt.NDArray[np.float64]
#: A NumPy array or a CasADi SX/MX/DM expression.
ArrayOrSymbol: TypeAlias = Any
Config: TypeAlias = FloatArray
ConfigBatch: TypeAlias = FloatArray
Transform: TypeAlias = FloatArray
Lengths: TypeAlias = FloatArray
Tensions: TypeAlias = FloatArray
