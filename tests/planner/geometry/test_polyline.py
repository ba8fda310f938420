"""Points along polylines (planner/geometry/polyline.py)."""

from __future__ import annotations

import numpy as np

from planner.geometry.polyline import along, even_along


def test_even_points_on_an_l_shape_are_where_its_length_says() -> None:
    # legs of length 3 (along x) and 1 (along y): total 4; points every 1 of length
    u = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0]])
    np.testing.assert_allclose(even_along(u, 5),
                               [[0, 0], [1, 0], [2, 0], [3, 0], [3, 1]], atol=1e-15)
    # 3 points: the middle one, at length 2, is on the first leg (the corner is cut)
    np.testing.assert_allclose(even_along(u, 3), [[0, 0], [2, 0], [3, 1]], atol=1e-15)


def test_values_carried_along_interpolate_by_the_polylines_length() -> None:
    u = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [0.0, 2.0, 2.0]])
    values = np.array([[1.0], [3.0], [7.0]])  # e.g. tangents or efforts at the vertices
    # a quarter of the length (1 of 4) is halfway up the first leg: (1 + 3) / 2
    # three quarters (3 of 4) is halfway along the second leg: (3 + 7) / 2
    np.testing.assert_allclose(along(u, [0.25, 0.75], values), [[2.0], [5.0]])
