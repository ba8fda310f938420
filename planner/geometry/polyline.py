"""Points along polylines, by length (initial guesses resampled to waypoints)."""

from __future__ import annotations

import numpy as np


def along(u: np.ndarray, fractions: np.ndarray, values: np.ndarray | None = None
          ) -> np.ndarray:
    """``(len(fractions), dim)``: ``values`` (default ``u``; ``(m, dim)``, one row per
    vertex) interpolated linearly at the given fractions (in ``[0, 1]``) of the length of
    the polyline ``u`` ``(m, d)``."""
    u = np.asarray(u, float)
    values = u if values is None else np.asarray(values, float)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(u, axis=0), axis=1))])
    at = np.asarray(fractions, float) * arc[-1]
    return np.stack([np.interp(at, arc, values[:, j]) for j in range(values.shape[1])],
                    axis=1)


def even_along(u: np.ndarray, count: int) -> np.ndarray:
    """``count`` points ``(count, dim)`` evenly spaced by length along the polyline ``u``
    ``(m, dim)``, both ends included (corners between them are cut)."""
    return along(u, np.linspace(0.0, 1.0, count))
