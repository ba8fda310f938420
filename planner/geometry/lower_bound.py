"""The lower bound a deferred clearance carries before its exact refinement.

:func:`lower_bound` bounds what :func:`planner.geometry.separation.refine` returns from
below without running it: FCL's exact pairs as they are, boxes exactly (closed form),
cylinders by :func:`_sampled_lower_bound` (rigorous: the signed distance of a convex solid
is convex and 1-Lipschitz along a segment), meshes by FCL's distance minus
:func:`planner.geometry.separation.refine_window` (FCL's capsule-mesh error, ~1e-5 m, is far
inside it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from planner.geometry.capsules import ArmCapsules
from planner.geometry.results import Pair
from planner.geometry.sdf import signed_distance
from planner.geometry.separation import EXACT_IN_FCL, BoxDistances, refine_window
from planner.geometry.shapes import Box, Cylinder, Shape

__all__ = ["AXIS_SAMPLE_SPACING", "lower_bound"]

#: Axis sample spacing [m] of the lower bound of a cylinder pair (:func:`_sampled_lower_bound`);
#: the bound is within half of it of the exact distance, usually far closer.
AXIS_SAMPLE_SPACING = 2e-4
#: Most samples along one capsule axis for that bound.
_MAX_AXIS_SAMPLES = 4097


def _sampled_lower_bound(shape: Shape, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> float:
    """Lower bound [m] on ``min_k (min_t f_k(t) - r_k)``, ``f_k(t) = sd(a_k + t (b_k - a_k))``
    for a box or cylinder ``shape`` (``sd``: :func:`planner.geometry.sdf.signed_distance`).

    ``f_k`` is sampled at spacing ``h <= AXIS_SAMPLE_SPACING``. Between two samples it lies
    above four lines: the Lipschitz cones of both samples (``sd`` is 1-Lipschitz, so
    ``|f_k'| <= |b_k - a_k|``) and, ``sd`` of a convex solid being convex, the extensions of
    the neighbouring secants. The smallest value of their upper envelope on the interval
    (at an end or where two lines cross) bounds ``f_k`` there from below, so the result is
    rigorous, and at most ``h / 2`` below the exact value (the cones alone give that).
    """
    length = np.linalg.norm(b - a, axis=1)
    m = int(min(_MAX_AXIS_SAMPLES,
                max(3, math.ceil(float(length.max()) / AXIS_SAMPLE_SPACING) + 1)))
    t = np.linspace(0.0, 1.0, m)
    pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
    f = signed_distance(shape, pts.reshape(-1, 3)).reshape(a.shape[0], m)
    h = t[1]  # in t: every interval [t_k, t_k + h], local coordinate u in [0, h]
    # f_k is convex: its minimum lies within one spacing of its smallest sample. Bound the
    # intervals around that sample (one more on each side, against rounding in the argmin).
    k = np.clip(f.argmin(axis=1)[:, None] + np.arange(-2, 2)[None], 0, m - 2)  # (K, 4)

    rows = np.arange(f.shape[0])[:, None]

    def at(j: np.ndarray) -> np.ndarray:
        return f[rows, np.clip(j, 0, m - 1)]

    f0, f1 = at(k), at(k + 1)
    lip = np.broadcast_to(length[:, None], k.shape)
    # Lines as (value at u = 0, slope): the cones of both samples, the secant of the
    # interval before extended forward and of the interval after extended backward (a
    # cone where there is no such interval).
    s_left = np.where(k >= 1, (f0 - at(k - 1)) / h, -lip)
    s_right = np.where(k + 2 <= m - 1, (at(k + 2) - f1) / h, lip)
    c = np.stack([f0, f1 - lip * h, f0, f1 - s_right * h])  # (4, K, 4)
    g = np.stack([-lip, lip, s_left, s_right])
    i, j = np.triu_indices(4, 1)
    ds = g[i] - g[j]
    cross = np.divide(c[j] - c[i], ds, out=np.zeros(ds.shape), where=ds != 0.0)
    u = np.concatenate([np.zeros((1, *k.shape)), np.full((1, *k.shape), h),
                        np.clip(cross, 0.0, h)])  # (8, K, 4): ends and crossings
    envelope = (c[None] + g[None] * u[:, None]).max(axis=1)  # (8, K, 4)
    low = envelope.min(axis=(0, 2)) - r
    return float(low.min()) - 1e-12 * (1.0 + float(np.abs(f).max()))  # rounding guard


def lower_bound(shapes: Sequence[Shape], caps: ArmCapsules, records: list[Pair],
                near: list[tuple[int, int]], boxes: BoxDistances) -> float:
    """Lower bound [m] on what :func:`planner.geometry.separation.refine` returns for
    ``records``: FCL's exact pairs as they are, the ``near`` box pairs exactly (``boxes``,
    from :func:`planner.geometry.separation.box_distances`), sampled bounds for cylinders,
    FCL's mesh distances minus the window."""
    lows = [r[0] for r in records if isinstance(shapes[r[2]], EXACT_IN_FCL)]
    best = min(r[0] for r in records)
    fcl_d = {(i, j): d for d, i, j, _, _ in records}
    by_shape: dict[int, list[int]] = {}
    for i, j in near:
        by_shape.setdefault(j, []).append(i)
    for j, idx in by_shape.items():
        shape = shapes[j]
        if isinstance(shape, Box):  # exact, in closed form: as cheap as a bound
            lows.append(min(boxes[i, j][0] for i in idx))
        elif isinstance(shape, Cylinder):
            ix = np.array(idx)
            lows.append(_sampled_lower_bound(shape, caps.starts[ix], caps.ends[ix],
                                            caps.radii[ix]))
        else:  # meshes: FCL's error (~1e-5 m) is far inside the window
            lows.append(min(fcl_d[i, j] for i in idx) - refine_window(best))
    return min(lows)
