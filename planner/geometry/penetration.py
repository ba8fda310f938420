"""Overlapping (capsule, obstacle) pairs and how deep they overlap.

Overlaps: FCL's narrow phase on every pair whose bounding box the capsule meets
(:func:`surface_pairs`), plus containment in a mesh (:func:`contained`). A mesh
(``fcl.BVHModel``) is a surface without inside: a capsule wholly inside a closed mesh
reports no collision and a positive distance in FCL, so the generalised winding number of
one axis point of every capsule whose box meets the mesh's box decides it (a capsule that
crosses no triangle is either wholly inside or wholly outside).

Penetration depth, in NumPy (:func:`penetration`). For a convex primitive, the capsule's
depth is ``r - min_t sd(a + t (b - a))`` (the signed distance along the axis is convex),
pushed out along the obstacle's normal. For a mesh, the deepest point of the capsule,
``max over axis points p of (depth(p) + r)``, found by sampling the axis at spacing ``<=
spacing`` and polishing the best sample within its bracket by rounds of evenly spaced
samples (a local search: exact, to ``8**-6`` of the bracket, when the deepest point's
basin is wider than the spacing, else within half the spacing); it is a lower bound on
the translational depth, exact for a ball in a convex mesh. FCL's signed distance is not
used: unsigned ``fcl.distance`` of overlapping shapes returns ``-1`` (a placeholder)
except capsule-capsule, the signed request still returns ``-1`` for a mesh, and its EPA
never returns for a capsule whose axis passes through a sphere's centre (python-fcl 0.7).

``meshes`` maps an obstacle's index to ``(local triangles (F, 3, 3), world AABB low (3,),
high (3,))`` [m] (:meth:`planner.geometry.world.CollisionWorld.__init__`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import fcl
import numpy as np

from planner.geometry.capsules import ArmCapsules
from planner.geometry.fcl_objects import ChainObjects
from planner.geometry.results import CollisionCheck, Overlap, OverlapKind, Pair
from planner.geometry.sdf import (
    closest_points_on_triangles,
    inside_mesh,
    segment_distance,
    signed_distance,
    to_local,
)
from planner.geometry.shapes import Mesh, Shape, pose_matrix

__all__ = [
    "MeshData",
    "collisions",
    "contained",
    "deepest",
    "inside_along",
    "outward_normal",
    "penetration",
    "surface_pairs",
]

#: Rounds and points per round of the polish of a mesh's deepest axis point: each round
#: narrows the bracket to two of its sixteen steps, 8**-6 of the first bracket (two axis
#: samples) in all.
_POLISH_ROUNDS = 6
_POLISH_POINTS = 17

#: Per mesh obstacle index: local triangles ``(F, 3, 3)`` and the world AABB ``(3,)``, ``(3,)``.
MeshData = Mapping[int, tuple[np.ndarray, np.ndarray, np.ndarray]]


def surface_pairs(objects: Sequence[fcl.CollisionObject], arm: ChainObjects,
                  bounds: np.ndarray) -> set[tuple[int, int]]:
    """(capsule, obstacle) pairs whose solids or mesh surfaces intersect: FCL's narrow
    phase on every pair whose bounding box the capsule meets (``bounds <= 0``)."""
    request = fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
    pairs: set[tuple[int, int]] = set()
    for i, j in zip(*np.nonzero(bounds <= 0.0), strict=True):
        result = fcl.CollisionResult()
        if fcl.collide(objects[j], arm.object(int(i)), request, result) and result.contacts:
            pairs.add((int(i), int(j)))
    return pairs


def contained(shapes: Sequence[Shape], meshes: MeshData, caps: ArmCapsules,
              surface: set[tuple[int, int]], asked: np.ndarray | None = None
              ) -> list[tuple[int, int]]:
    """(capsule, mesh) pairs where the capsule (one of those ``asked``, a mask, when
    given) lies wholly inside the mesh: no surface crossing and one axis point inside
    (winding number)."""
    out = []
    lo, hi = caps.aabbs()
    for j, (tri, m_lo, m_hi) in meshes.items():
        near = np.all((lo <= m_hi) & (hi >= m_lo), axis=1)
        if asked is not None:
            near &= asked
        cand = [i for i in np.flatnonzero(near) if (i, j) not in surface]
        if cand:
            inside = inside_mesh(tri, to_local(shapes[j], caps.starts[cand]))
            out += [(int(i), j) for i in np.asarray(cand)[inside]]
    return out


def collisions(shapes: Sequence[Shape], objects: Sequence[fcl.CollisionObject],
               meshes: MeshData, caps: ArmCapsules, arm: ChainObjects, bounds: np.ndarray,
               asked: np.ndarray | None = None) -> CollisionCheck:
    """Overlaps of the capsules (only those ``asked``, a mask, when given), sorted by
    (capsule, obstacle)."""
    pairs = surface_pairs(objects, arm, bounds)
    overlaps = [(i, j, OverlapKind.SURFACE) for i, j in sorted(pairs)]
    overlaps += [(i, j, OverlapKind.CONTAINED)
                 for i, j in contained(shapes, meshes, caps, pairs, asked)]
    overlaps.sort(key=lambda o: (o[0], o[1]))
    return CollisionCheck(tuple(Overlap(shapes[j].name, int(caps.sections[i]), i, kind)
                                for i, j, kind in overlaps), caps.max_inflation)


def outward_normal(shape: Shape, p: np.ndarray, axis: np.ndarray, h: float = 1e-7
                   ) -> np.ndarray:
    """Unit gradient of the signed distance of ``shape`` at world point ``p`` (3,) by
    central differences. Where it vanishes (a sphere's centre, a medial point) any
    direction normal to the capsule ``axis`` (3,) separates as well as any other: use one."""
    steps = h * np.eye(3)
    grad = (signed_distance(shape, p + steps) - signed_distance(shape, p - steps)) / (2 * h)
    norm = float(np.linalg.norm(grad))
    if norm > 0.5:
        return grad / norm
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    ortho = np.cross(axis, helper)
    return ortho / np.linalg.norm(ortho)


def penetration(shapes: Sequence[Shape], meshes: MeshData, caps: ArmCapsules, i: int,
                j: int, spacing: float) -> Pair:
    """Signed distance (<= 0) and witnesses of the overlapping pair (capsule ``i``,
    obstacle ``j``); ``spacing`` [m]: the axis sample spacing for a mesh."""
    shape = shapes[j]
    if isinstance(shape, Mesh):
        return _mesh_penetration(shape, meshes[j][0], caps, i, j, spacing)
    a, b, r = caps.starts[i], caps.ends[i], float(caps.radii[i])
    d, t = segment_distance(shape, a[None], b[None])
    p = a + t[0] * (b - a)
    normal = outward_normal(shape, p, b - a)
    depth_point = p - r * normal
    surface = p - float(d[0]) * normal
    return min(float(d[0]) - r, 0.0), i, j, depth_point, surface


def _mesh_penetration(shape: Mesh, tri: np.ndarray, caps: ArmCapsules, i: int, j: int,
                      spacing: float) -> Pair:
    """:func:`penetration` of a mesh ``shape`` with local triangles ``tri`` ``(F, 3, 3)``."""
    a, b, r = caps.starts[i], caps.ends[i], float(caps.radii[i])
    n = max(2, math.ceil(float(np.linalg.norm(b - a)) / spacing) + 1)
    t = np.linspace(0.0, 1.0, n)
    a_loc, b_loc = to_local(shape, np.stack([a, b]))

    axis = b_loc - a_loc
    centre = tri.mean(axis=1)
    ball = np.sqrt(((tri - centre[:, None, :]) ** 2).sum(axis=-1)).max(axis=1)

    def sdf(t: np.ndarray, faces: np.ndarray | slice = slice(None)
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = a_loc + t[:, None] * axis
        dist, near = closest_points_on_triangles(tri[faces], p)
        return np.where(inside_along(tri, p, dist), -dist, dist), p, near

    sd = sdf(t)[0]
    k = int(sd.argmin())
    # Polish inside the best sample's bracket (a local minimum of the signed distance):
    # each round samples the bracket at once and keeps the best sample's neighbours. The
    # best sample lies in the bracket, so every point of it is within the best's distance
    # plus the bracket's width of the surface, and its nearest triangle within that plus
    # half the width of the bracket's middle: only the triangles whose balls come that
    # near are measured (the inside test still counts every triangle).
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, n - 1)]
    best = abs(float(sd[k]))
    length = float(np.linalg.norm(axis))
    for _ in range(_POLISH_ROUNDS):
        grid = np.linspace(lo, hi, _POLISH_POINTS)
        half = 0.5 * (hi - lo) * length
        middle = a_loc + 0.5 * (lo + hi) * axis
        near_faces = np.flatnonzero(np.linalg.norm(centre - middle, axis=1) - ball
                                    <= (best + 3.0 * half) * (1.0 + 1e-9) + 1e-12)
        sd = sdf(grid, near_faces)[0]
        k = int(sd.argmin())
        best = abs(float(sd[k]))
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, _POLISH_POINTS - 1)]
    sd, p, near = sdf(np.array([grid[k]]))
    u = near[0] - p[0]
    nu = float(np.linalg.norm(u))
    u = u / nu if nu > 0.0 else np.array([1.0, 0.0, 0.0])
    into = -u if sd[0] < 0.0 else u  # from the axis point toward the deepest arm point
    T = pose_matrix(shape.pose)
    p_arm = T[:3, :3] @ (p[0] + r * into) + T[:3, 3]
    p_obs = T[:3, :3] @ near[0] + T[:3, 3]
    return min(float(sd[0]) - r, 0.0), i, j, p_arm, p_obs


def inside_along(tri: np.ndarray, points: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: which of the ``points`` ``(N, 3)``, in order along a line, lie inside
    the closed mesh of triangles ``tri`` ``(F, 3, 3)`` (same frame), given each point's
    unsigned distance to it ``dist`` ``(N,)`` [m]; :func:`~planner.geometry.sdf.inside_mesh`'s
    answer, with one winding number per run of neighbours.

    The open ball about a point through its nearest surface point meets no triangle, and
    the winding number of a closed mesh is constant off its surface, so two neighbours of
    which one lies in the other's ball are inside or outside together. A run of such
    neighbours takes its first point's winding number: an axis deep inside or far outside
    a mesh costs one winding number, not one per sample."""
    n = len(points)
    if n == 0:
        return np.zeros(0, bool)
    gap = np.linalg.norm(np.diff(points, axis=0), axis=1)
    linked = gap < np.maximum(dist[:-1], dist[1:]) * (1.0 - 1e-9)
    run = np.concatenate([[0], np.cumsum(~linked)])  # each point's run
    first = np.flatnonzero(np.concatenate([[True], ~linked]))
    return inside_mesh(tri, points[first])[run]


def deepest(shapes: Sequence[Shape], meshes: MeshData, caps: ArmCapsules,
            pairs: Iterable[tuple[int, int]], spacing: float) -> Pair:
    """The deepest of the overlapping (capsule, obstacle) ``pairs`` (the first of equals)."""
    return min((penetration(shapes, meshes, caps, i, j, spacing) for i, j in pairs),
               key=lambda r: r[0])
