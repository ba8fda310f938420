"""Pure-NumPy signed distances from points to obstacle shapes (negative inside).

Exact for the primitives: the standard box SDF, the sphere, the cylinder as a 2D box SDF
in (radial, axial) coordinates, the capsule as distance to its axis segment minus the
radius. For a closed :class:`~planner.geometry.shapes.Mesh` the magnitude is the exact distance to
the triangle surface and the sign comes from the generalised winding number (inside where
``|w| > 1/2``), which is robust to either face orientation; cost ``O(N F)``.

All functions take world-frame points ``(N, 3)`` [m] and return ``(N,)`` [m].
"""

from __future__ import annotations

from collections.abc import Callable
from functools import singledispatch

import numpy as np

from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Shape, Sphere, pose_matrix

#: Point-triangle pairs evaluated per chunk in the mesh routines (bounds memory).
_CHUNK_PAIRS = 1 << 20


def _closest_point(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``trimesh.triangles.closest_point``: the nearest point of each triangle ``(N, 3, 3)``
    to its point ``(N, 3)`` [m] (trimesh imported here: a slow import that scenes without
    meshes never need)."""
    import trimesh

    return trimesh.triangles.closest_point(triangles, points)


def to_local(shape: Shape, points: np.ndarray) -> np.ndarray:
    """World points ``(N, 3)`` -> the shape's frame, ``(N, 3)`` [m]."""
    T = pose_matrix(shape.pose)
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    return (p - T[:3, 3]) @ T[:3, :3]


def _box_sdf(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    d = np.abs(p) - half
    return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(axis=-1), 0.0)


@singledispatch
def signed_distance(shape: Shape, points: np.ndarray) -> np.ndarray:
    """Signed distance [m] from world points ``(N, 3)`` to ``shape``, ``(N,)``: positive
    outside, negative inside, zero on the surface."""
    raise TypeError(f"no signed distance for {type(shape).__name__}")


@singledispatch
def _local_sdf(shape: Shape, p: np.ndarray) -> np.ndarray:
    """Signed distance [m] of points ``p`` ``(N, 3)`` given in the frame of the primitive
    ``shape``, ``(N,)``."""
    raise TypeError(f"no local signed distance for {type(shape).__name__}")


@_local_sdf.register
def _(shape: Box, p: np.ndarray) -> np.ndarray:
    return _box_sdf(p, 0.5 * np.asarray(shape.size, float))


@_local_sdf.register
def _(shape: Sphere, p: np.ndarray) -> np.ndarray:
    return np.linalg.norm(p, axis=-1) - shape.radius


@_local_sdf.register
def _(shape: Cylinder, p: np.ndarray) -> np.ndarray:
    rz = np.stack([np.hypot(p[:, 0], p[:, 1]), p[:, 2]], axis=-1)
    return _box_sdf(rz, np.array([shape.radius, 0.5 * shape.length]))


@_local_sdf.register
def _(shape: Capsule, p: np.ndarray) -> np.ndarray:
    z = np.clip(p[:, 2], -0.5 * shape.length, 0.5 * shape.length)
    return np.linalg.norm(p - np.stack([0.0 * z, 0.0 * z, z], axis=-1), axis=-1) - shape.radius


@signed_distance.register(Box)
@signed_distance.register(Sphere)
@signed_distance.register(Cylinder)
@signed_distance.register(Capsule)
def _(shape: Shape, points: np.ndarray) -> np.ndarray:
    return _local_sdf(shape, to_local(shape, points))


@signed_distance.register
def _(shape: Mesh, points: np.ndarray) -> np.ndarray:
    tri = shape.vertices[shape.faces]
    p = to_local(shape, points)
    dist, _ = closest_points_on_triangles(tri, p)
    return np.where(inside_mesh(tri, p), -dist, dist)


def closest_points_on_triangles(triangles: np.ndarray,
                                points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest point of a triangle soup to each point, same frame as the inputs.

    Args:
        triangles: ``(F, 3, 3)`` vertices [m]. points: ``(N, 3)`` [m].

    Returns:
        ``(distance (N,), closest (N, 3))`` [m].
    """
    tri = np.asarray(triangles, float)
    p = np.asarray(points, float).reshape(-1, 3)
    n_f = tri.shape[0]
    dist = np.empty(p.shape[0])
    closest = np.empty_like(p)
    # Each triangle lies in the ball about its centroid through its farthest vertex, so a
    # triangle whose ball is farther from a point than the point's nearest vertex cannot
    # hold the nearest point: only the others are measured.
    centre = tri.mean(axis=1)
    radius = np.sqrt(((tri - centre[:, None, :]) ** 2).sum(axis=-1)).max(axis=1)
    verts = tri.reshape(-1, 3)
    step = max(1, _CHUNK_PAIRS // max(3 * n_f, 1))
    for i in range(0, p.shape[0], step):
        chunk = p[i:i + step]
        m = chunk.shape[0]
        nearest_vertex = np.sqrt(_squared_distances(chunk, verts).min(axis=1))
        to_ball = np.sqrt(_squared_distances(chunk, centre)) - radius
        pt, face = np.nonzero(to_ball <= nearest_vertex[:, None] * (1 + 1e-9) + 1e-12)
        c = _closest_point(tri[face], chunk[pt])
        d = np.sqrt(((c - chunk[pt]) ** 2).sum(axis=1))
        order = np.lexsort((d, pt))  # per point, its nearest triangle first
        first = order[np.r_[True, pt[order][1:] != pt[order][:-1]]]
        rows = pt[first]
        assert rows.size == m  # every point keeps (at least) its nearest vertex's faces
        dist[i + rows] = d[first]
        closest[i + rows] = c[first]
    return dist, closest


def _squared_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(len(a), len(b))`` squared distances between the rows of ``a`` and ``b``."""
    diff = a[:, None, :] - b[None, :, :]
    return np.einsum("ijk,ijk->ij", diff, diff)


def winding_numbers(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number of a triangle soup about each point, ``(N,)``.

    ``w = sum_f Omega_f / (4 pi)`` with the solid angle of Van Oosterom & Strackee (1983):
    about +-1 inside a closed mesh (sign from the face orientation), about 0 outside.
    """
    tri = np.asarray(triangles, float)
    p = np.asarray(points, float).reshape(-1, 3)
    out = np.empty(p.shape[0])
    step = max(1, _CHUNK_PAIRS // max(tri.shape[0], 1))
    for i in range(0, p.shape[0], step):
        v = tri[None] - p[i:i + step, None, None, :]  # (n, F, 3, 3)
        a, b, c = v[..., 0, :], v[..., 1, :], v[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        det = np.einsum("...i,...i->...", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("...i,...i->...", a, b) * lc
               + np.einsum("...i,...i->...", b, c) * la + np.einsum("...i,...i->...", c, a) * lb)
        out[i:i + step] = 2.0 * np.arctan2(det, den).sum(axis=-1) / (4.0 * np.pi)
    return out


def inside_mesh(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: points strictly inside the closed triangle mesh (``|w| > 1/2``)."""
    return np.abs(winding_numbers(triangles, points)) > 0.5


# ---- nearest points and segment minima ----

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def golden_min(f: Callable[[np.ndarray], np.ndarray], n: int,
               iterations: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """Minimise ``n`` convex functions of ``t in [0, 1]`` at once by golden-section search.

    Args:
        f: maps ``t`` ``(n,)`` to values ``(n,)`` (row ``i`` is function ``i``).
        n: number of functions. iterations: bracket shrinks by 0.618 per iteration
            (50: to 3.5e-11 of the interval).

    Returns:
        ``(t_min (n,), f_min (n,))``; the endpoints are checked too.
    """
    lo, hi = np.zeros(n), np.ones(n)
    x1, x2 = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(iterations):
        left = f1 < f2  # the minimum lies in [lo, x2]
        hi, lo = np.where(left, x2, hi), np.where(left, lo, x1)
        new = np.where(left, hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo))
        f_new = f(new)
        x1, x2, f1, f2 = (np.where(left, new, x2), np.where(left, x1, new),
                          np.where(left, f_new, f2), np.where(left, f1, f_new))
    cand_t = np.stack([np.zeros(n), np.ones(n), x1, x2])
    cand_f = np.stack([f(cand_t[0]), f(cand_t[1]), f1, f2])
    k = cand_f.argmin(axis=0)
    cols = np.arange(n)
    return cand_t[k, cols], cand_f[k, cols]


@singledispatch
def closest_surface_points(shape: Shape, points: np.ndarray) -> np.ndarray:
    """Nearest surface point [m] of ``shape`` to each world point ``(N, 3)`` **outside** it,
    ``(N, 3)`` world frame (for a mesh, exact for any point)."""
    raise TypeError(f"no closest point for {type(shape).__name__}")


def _to_world(shape: Shape, p_local: np.ndarray) -> np.ndarray:
    T = pose_matrix(shape.pose)
    return p_local @ T[:3, :3].T + T[:3, 3]


def _radial(p: np.ndarray, radius: float) -> np.ndarray:
    """Points at distance ``radius`` from the origin along each row of ``p``."""
    n = np.linalg.norm(p, axis=-1, keepdims=True)
    u = np.divide(p, n, out=np.tile([1.0, 0.0, 0.0], (p.shape[0], 1)), where=n > 0.0)
    return radius * u


@closest_surface_points.register
def _(shape: Box, points: np.ndarray) -> np.ndarray:
    h = 0.5 * np.asarray(shape.size, float)
    return _to_world(shape, np.clip(to_local(shape, points), -h, h))


@closest_surface_points.register
def _(shape: Sphere, points: np.ndarray) -> np.ndarray:
    return _to_world(shape, _radial(to_local(shape, points), shape.radius))


@closest_surface_points.register
def _(shape: Cylinder, points: np.ndarray) -> np.ndarray:
    p = to_local(shape, points)
    rho = np.hypot(p[:, 0], p[:, 1])[:, None]
    scale = np.divide(np.minimum(rho, shape.radius), rho, out=np.zeros_like(rho),
                      where=rho > 0.0)
    z = np.clip(p[:, 2:3], -0.5 * shape.length, 0.5 * shape.length)
    return _to_world(shape, np.hstack([p[:, :2] * scale, z]))


@closest_surface_points.register
def _(shape: Capsule, points: np.ndarray) -> np.ndarray:
    p = to_local(shape, points)
    foot = np.zeros_like(p)
    foot[:, 2] = np.clip(p[:, 2], -0.5 * shape.length, 0.5 * shape.length)
    return _to_world(shape, foot + _radial(p - foot, shape.radius))


@closest_surface_points.register
def _(shape: Mesh, points: np.ndarray) -> np.ndarray:
    _, c = closest_points_on_triangles(shape.vertices[shape.faces], to_local(shape, points))
    return _to_world(shape, c)


def box_segment_distance(a: np.ndarray, b: np.ndarray, half: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Exact distance from segments to an axis-aligned box outside them, in closed form.

    The squared distance from ``p(t) = a + t (b - a)`` to the box ``|x_i| <= half_i`` is
    ``g(t) = sum_i max(|p_i(t)| - half_i, 0)^2``: convex and quadratic between the (at
    most six) parameters where ``p_i(t) = +-half_i``. On each piece between those
    breakpoints (and ``t = 0, 1``) its minimum is at an end or at the stationary point
    of that piece's quadratic; the smallest of these candidates is ``min_t g``.

    Args:
        a, b: ``(K, 3)`` segment ends in the box's frame [m]. half: ``(3,)`` half sizes [m].

    Returns:
        ``(distance (K,), t (K,))``: [m] (``0`` where a segment meets the box, whose signed
        distance inside this does not give) and the segment fraction of the nearest point.
    """
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        cuts = np.concatenate([(half - a) / d, (-half - a) / d], axis=1)  # (K, 6)
    cuts = np.where(np.isfinite(cuts), np.clip(cuts, 0.0, 1.0), 0.0)
    knots = np.sort(np.concatenate([np.zeros((a.shape[0], 1)), cuts,
                                    np.ones((a.shape[0], 1))], axis=1), axis=1)  # (K, 8)
    mid = 0.5 * (knots[:, 1:] + knots[:, :-1])  # (K, 7): one point inside each piece
    p_mid = a[:, None, :] + mid[..., None] * d[:, None, :]
    # On a piece, axis i contributes (s (a_i + t d_i) - half_i)^2 where |p_i| > half_i
    # (s = its sign there) and nothing otherwise.
    sign = np.sign(p_mid)
    active = np.abs(p_mid) > half
    c0 = np.where(active, sign * a[:, None, :] - half, 0.0)  # value at t = 0 of s p_i - h_i
    c1 = np.where(active, sign * d[:, None, :], 0.0)  # its slope
    alpha, beta = (c1 * c1).sum(axis=-1), (c0 * c1).sum(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        stationary = np.where(alpha > 0.0, -beta / alpha, mid)
    stationary = np.clip(stationary, knots[:, :-1], knots[:, 1:])
    cand = np.concatenate([knots, stationary], axis=1)  # (K, 15)
    p = a[:, None, :] + cand[..., None] * d[:, None, :]
    g = (np.maximum(np.abs(p) - half, 0.0) ** 2).sum(axis=-1)
    j = g.argmin(axis=1)
    rows = np.arange(a.shape[0])
    return np.sqrt(g[rows, j]), cand[rows, j]


def segment_segment_closest(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest points of segment pairs ``p1 + s (q1 - p1)`` and ``p2 + t (q2 - p2)``, in
    closed form (Ericson, *Real-Time Collision Detection*, 5.1.9; degenerate and parallel
    segments included).

    Args:
        p1, q1, p2, q2: ``(N, 3)`` segment ends [m].

    Returns:
        ``(distance (N,), s (N,), t (N,))``: [m] and the fractions along each segment.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    tiny = 1e-300
    denom = a * e - b * b  # >= 0; 0 for parallel (or degenerate) segments
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where((denom > 1e-12 * a * e) & (a > tiny),
                     np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = np.where(e > tiny, (b * s + f) / e, 0.0)
        # t outside [0, 1] (or segment 2 a point): clamp t, then s is nearest to that point
        again = ((t < 0.0) | (t > 1.0) | (e <= tiny)) & (a > tiny)
        t = np.clip(t, 0.0, 1.0)
        s = np.where(again, np.clip((b * t - c) / a, 0.0, 1.0), s)
    gap = (p1 + s[:, None] * d1) - (p2 + t[:, None] * d2)
    return np.linalg.norm(gap, axis=1), s, t


def segment_triangle_distance(a: np.ndarray, b: np.ndarray, triangles: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray]:
    """Exact distance between segment-triangle pairs, in closed form.

    Two disjoint convex sets, a segment and a triangle, are nearest either at an end of the
    segment (point-triangle distance) or between the segment and an edge of the triangle
    (segment-segment distance): at a pair of points interior to both, the segment would be
    parallel to the triangle's plane, and then an end or an edge does as well. A segment
    that crosses the triangle (Moller-Trumbore) is at distance 0 at the crossing.

    Args:
        a, b: ``(N, 3)`` segment ends [m]. triangles: ``(N, 3, 3)`` vertices [m], pair
            ``i`` is segment ``i`` with triangle ``i``.

    Returns:
        ``(distance (N,), t (N,))``: [m] and the segment fraction of its nearest point.
    """
    tri = np.asarray(triangles, float)
    n = tri.shape[0]
    ends = _closest_point(np.concatenate([tri, tri]), np.concatenate([a, b]))
    cand_d = [np.linalg.norm(ends[:n] - a, axis=1), np.linalg.norm(ends[n:] - b, axis=1)]
    cand_t = [np.zeros(n), np.ones(n)]
    for k in range(3):
        d, s, _ = segment_segment_closest(a, b, tri[:, k], tri[:, (k + 1) % 3])
        cand_d.append(d)
        cand_t.append(s)
    # crossing: a + t (b - a) = v0 + u e1 + v e2 with u, v >= 0, u + v <= 1, t in [0, 1]
    e1, e2, dirn = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], b - a
    pvec = np.cross(dirn, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tvec = a - tri[:, 0]
        u = np.einsum("ij,ij->i", tvec, pvec) * inv
        qvec = np.cross(tvec, e1)
        v = np.einsum("ij,ij->i", dirn, qvec) * inv
        t = np.einsum("ij,ij->i", e2, qvec) * inv
        # (a segment in the triangle's plane, det = 0, meets it at an end or an edge)
        cross = (np.abs(det) > 0.0) & (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & \
            (t >= 0.0) & (t <= 1.0)
    cand_d.append(np.where(cross, 0.0, np.inf))
    cand_t.append(np.where(cross, t, 0.0))
    cd, ct = np.stack(cand_d), np.stack(cand_t)
    j = cd.argmin(axis=0)
    cols = np.arange(n)
    return cd[j, cols], ct[j, cols]


def segment_distance(shape: Shape, starts: np.ndarray,
                     ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest signed distance from each segment to ``shape`` and where it occurs.

    For a primitive (convex), ``t -> signed_distance(shape, a + t (b - a))`` is convex and
    golden-section search finds its minimum to ~1e-15 of the segment; a box's minimum
    outside it is found in closed form (:func:`box_segment_distance`), golden-section
    search only for segments that enter it. For a mesh, the minimum over its triangles of
    the closed-form segment-triangle distance (:func:`segment_triangle_distance`) is the
    exact unsigned distance (0 for a segment that crosses the surface; a segment wholly
    inside gets its distance to the surface, which the sign does not say).

    Args:
        starts, ends: ``(K, 3)`` world endpoints [m].

    Returns:
        ``(distance (K,), t (K,))``: [m] and the segment fraction of the nearest point.
    """
    a, b = np.asarray(starts, float).reshape(-1, 3), np.asarray(ends, float).reshape(-1, 3)
    if not isinstance(shape, Mesh):  # in the shape's frame: one transform, not one per step
        sdf = _local_sdf.dispatch(type(shape))
        a_loc, b_loc = to_local(shape, a), to_local(shape, b)

        def search(a_: np.ndarray, b_: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            t, d = golden_min(lambda t: sdf(shape, a_ + t[:, None] * (b_ - a_)), a_.shape[0])
            return d, t

        if not isinstance(shape, Box):
            return search(a_loc, b_loc)
        # a box: closed form outside, the search only where a segment enters it
        d, t = box_segment_distance(a_loc, b_loc, 0.5 * np.asarray(shape.size, float))
        inside = np.flatnonzero(d <= 0.0)
        if inside.size:
            d[inside], t[inside] = search(a_loc[inside], b_loc[inside])
        return d, t
    tri = shape.vertices[shape.faces]
    lo_t, hi_t = tri.min(axis=1), tri.max(axis=1)
    pa, pb = to_local(shape, a), to_local(shape, b)
    n = pa.shape[0]
    dist, t_out = np.full(n, np.inf), np.zeros(n)
    step = max(1, _CHUNK_PAIRS // max(tri.shape[0], 1))  # segments per chunk (memory)
    for i in range(0, n, step):
        ca_, cb = pa[i:i + step], pb[i:i + step]
        m = ca_.shape[0]
        # Upper bound per segment from three of its points; keep the triangles whose box
        # is within it (only those can hold the nearest point).
        bound = closest_points_on_triangles(
            tri, np.concatenate([ca_, 0.5 * (ca_ + cb), cb]))[0].reshape(3, m).min(axis=0)
        gap = np.maximum(np.maximum(lo_t[None] - np.maximum(ca_, cb)[:, None],
                                    np.minimum(ca_, cb)[:, None] - hi_t[None]), 0.0)
        seg, face = np.nonzero(np.linalg.norm(gap, axis=2)
                               <= bound[:, None] * (1 + 1e-9) + 1e-12)
        d, t = segment_triangle_distance(ca_[seg], cb[seg], tri[face])
        order = np.lexsort((d, seg))  # per segment, its nearest triangle first
        first = order[np.r_[True, seg[order][1:] != seg[order][:-1]]]
        dist[i + seg[first]], t_out[i + seg[first]] = d[first], t[first]
    return dist, t_out
