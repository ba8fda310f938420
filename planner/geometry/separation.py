"""The nearest separated (capsule, obstacle) pair: FCL's distances, refined exactly.

:func:`distance_records` asks FCL for the distance of every pair the broad phase
(:mod:`planner.geometry.broadphase`) cannot rule out, nearest bound first. GJK (FCL's
capsule-box and capsule-cylinder distance) overestimates by up to ~3.5e-4 m for an arm
radius of 0.02 m (capsule-mesh ~1e-5 m), which is not conservative, so :func:`refine`
re-evaluates every pair within :func:`refine_window` of the best exactly in NumPy
(:func:`planner.geometry.sdf.segment_distance`); sphere and capsule pairs are exact in FCL.

FCL returns a pair's two nearest points in an order that depends on the pair's types
(shape-mesh: (mesh, shape) whatever the argument order), so the witnesses are assigned by
geometry (:func:`assign_witnesses`: the arm's lies on the capsule's surface).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import fcl
import numpy as np

from planner.geometry.capsules import ArmCapsules
from planner.geometry.fcl_objects import ChainObjects
from planner.geometry.results import Pair, pair_order
from planner.geometry.sdf import closest_surface_points, segment_distance
from planner.geometry.shapes import Box, Capsule, Shape, Sphere

__all__ = [
    "EXACT_IN_FCL",
    "assign_witnesses",
    "box_distances",
    "distance_records",
    "near_pairs",
    "refine",
    "refine_window",
    "separation",
]

#: FCL is exact for these obstacle types (capsule pairs): never re-evaluated.
EXACT_IN_FCL = (Sphere, Capsule)

#: Exact ``(distance [m], segment fraction of the nearest point)`` per (capsule, obstacle).
BoxDistances = dict[tuple[int, int], tuple[float, float]]


def refine_window(d: float) -> float:
    """``max(1e-3, 1 % |d|)`` [m]: the pairs within this of FCL's best distance ``d`` are
    re-evaluated exactly; it also bounds how far the refined answer is from ``d``."""
    return max(1e-3, 0.01 * abs(d))


def axis_distance(caps: ArmCapsules, i: int, p: np.ndarray) -> float:
    """Distance [m] from point ``p`` to capsule ``i``'s axis segment."""
    a, b = caps.starts[i], caps.ends[i]
    d = b - a
    dd = float(d @ d)
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((p - a) @ d) / dd))
    return float(np.linalg.norm(p - (a + t * d)))


def assign_witnesses(caps: ArmCapsules, i: int, p: np.ndarray, q: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Order FCL's two nearest points as (arm, obstacle): the arm's lies on capsule
    ``i``'s surface (FCL's order depends on the pair's types)."""
    r = float(caps.radii[i])
    if abs(axis_distance(caps, i, p) - r) <= abs(axis_distance(caps, i, q) - r):
        return np.asarray(p, float), np.asarray(q, float)
    return np.asarray(q, float), np.asarray(p, float)


def distance_records(objects: Sequence[fcl.CollisionObject], arm: ChainObjects,
                     bounds: np.ndarray, refine: bool, rows: np.ndarray | None = None
                     ) -> list[Pair]:
    """FCL's distance and witnesses of every pair the broad phase cannot rule out.

    The pairs are visited by increasing lower bound (``bounds`` ``(rows, obstacles)``, see
    :meth:`planner.geometry.broadphase.ObstacleBoxes.bounds`); the visit stops at the first
    bound above the best distance so far (plus the near-pair window with ``refine``): every
    pair left is farther than that, so the best pair and every pair within the window of it
    are among the records. ``objects``: the obstacles' FCL objects; ``rows``: the capsule
    index of each row of ``bounds`` (increasing; default the row itself)."""
    request = fcl.DistanceRequest(enable_nearest_points=True)
    records: list[Pair] = []
    best = math.inf
    n_obs = bounds.shape[1]
    flat = bounds.ravel()
    for k in np.argsort(flat, kind="stable"):
        limit = best + refine_window(best) if refine else best
        if flat[k] > limit:
            break
        i, j = divmod(int(k), n_obs)
        i = i if rows is None else int(rows[i])
        result = fcl.DistanceResult()
        d = float(fcl.distance(objects[j], arm.object(i), request, result))
        records.append((d, i, j, *result.nearest_points))
        best = min(best, d)
    return records


def near_pairs(shapes: Sequence[Shape], records: list[Pair]) -> list[tuple[int, int]]:
    """Pairs to re-evaluate exactly: within the window of the best, not exact in FCL."""
    best = min(r[0] for r in records)
    limit = best + refine_window(best)
    return sorted({(i, j) for d, i, j, _, _ in records if d <= limit
                   and not isinstance(shapes[j], EXACT_IN_FCL)})


def box_distances(shapes: Sequence[Shape], caps: ArmCapsules,
                  nears: list[list[tuple[int, int]]]) -> BoxDistances:
    """``(distance [m], segment fraction of the nearest point)`` of every (capsule, box)
    pair in ``nears``, exactly (:func:`planner.geometry.sdf.segment_distance`, one call per
    box): the deferred refinement's lower bound and, when refined, :func:`exact_pair`'s."""
    by_box: dict[int, list[int]] = {}
    for i, j in sorted({pair for near in nears for pair in near}):
        if isinstance(shapes[j], Box):
            by_box.setdefault(j, []).append(i)
    out: BoxDistances = {}
    for j, idx in by_box.items():
        ix = np.array(idx)
        d, t = segment_distance(shapes[j], caps.starts[ix], caps.ends[ix])
        pairs = zip((d - caps.radii[ix]).tolist(), t.tolist(), strict=True)
        out.update(zip(((i, j) for i in idx), pairs, strict=True))
    return out


def exact_pair(shape: Shape, caps: ArmCapsules, idx: np.ndarray, j: int,
               known: BoxDistances) -> Pair:
    """Nearest of capsules ``idx`` to obstacle ``j`` (``shape``), exactly (NumPy, see sdf):
    one vectorised segment query for all of them, unless ``known`` holds every pair's
    ``(distance, fraction)`` already."""
    a, b = caps.starts[idx], caps.ends[idx]
    if all((int(i), j) in known for i in idx):
        d, t = np.array([known[int(i), j] for i in idx]).T
    else:
        d, t = segment_distance(shape, a, b)
        d = d - caps.radii[idx]
    best = int(np.argmin(d))
    i, r = int(idx[best]), float(caps.radii[idx[best]])
    p = a[best] + t[best] * (b[best] - a[best])
    q = closest_surface_points(shape, p[None])[0]
    u = q - p
    nu = float(np.linalg.norm(u))
    p_arm = p + (r / nu) * u if nu > 0.0 else p
    return float(d[best]), i, j, p_arm, q


def refine(shapes: Sequence[Shape], caps: ArmCapsules, records: list[Pair],
           boxes: BoxDistances | None = None) -> Pair:
    """The nearest pair after re-evaluating the near ones exactly (``boxes``: box pairs
    already evaluated, see :func:`box_distances`)."""
    near = near_pairs(shapes, records)
    fcl_best = min((r for r in records if isinstance(shapes[r[2]], EXACT_IN_FCL)),
                   key=lambda r: r[0], default=None)
    by_shape: dict[int, list[int]] = {}
    for i, j in near:
        by_shape.setdefault(j, []).append(i)
    candidates = [exact_pair(shapes[j], caps, np.array(idx), j, boxes or {})
                  for j, idx in by_shape.items()]
    if fcl_best is not None:
        d, i, j, p, q = fcl_best
        candidates.append((d, i, j, *assign_witnesses(caps, i, p, q)))
    return min(candidates, key=pair_order)


def separation(shapes: Sequence[Shape], objects: Sequence[fcl.CollisionObject],
               caps: ArmCapsules, arm: ChainObjects, bounds: np.ndarray, refined: bool
               ) -> Pair:
    """Nearest separated pair: the broad phase + FCL's distances, optionally refined."""
    records = distance_records(objects, arm, bounds, refined)
    if not refined:
        d, i, j, p, q = min(records, key=pair_order)
        return (d, i, j, *assign_witnesses(caps, i, p, q))
    return refine(shapes, caps, records)
