"""Surfaces to draw, as polygons: obstacles, tubes around a backbone, clipping to a box.

Pure functions on NumPy arrays, shared by every renderer of ``tentacle show`` (matplotlib
and three.js). A *polygon* is a ``(p, 3)`` float array of vertices [m, world], ``p >= 3``,
planar and convex, counter-clockwise seen from outside the solid (so its normal by the
right-hand rule points out). :func:`split_polygons` cuts large faces into cells of at most
``cell`` metres: painter's-algorithm renderers (matplotlib's 3-D axes) sort whole polygons
by depth, and small polygons sort correctly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Shape, Sphere, pose_matrix

Polygon = np.ndarray
"""``(p, 3)`` float vertices [m], planar, convex, counter-clockwise from outside."""

#: Facets around a circle (cylinders, capsules, spheres, tubes).
CIRCLE_SIDES = 24


# ---- primitives in their own frame ----
def box_polygons(size: Sequence[float]) -> list[Polygon]:
    """A box of full extents ``size`` ``(3,)`` [m] centred on the origin: six quads."""
    h = np.asarray(size, dtype=float) / 2.0
    e = np.diag(2.0 * h)  # edge vectors along x, y, z
    out: list[Polygon] = []
    for axis in range(3):
        u, v = e[(axis + 1) % 3], e[(axis + 2) % 3]  # u x v points along +axis
        top = -h.copy()
        top[axis] = h[axis]
        out.append(np.array([top, top + u, top + u + v, top + v]))        # +axis face
        out.append(np.array([-h, -h + v, -h + u + v, -h + u]))            # -axis face
    return out


def _revolution(profile_r: np.ndarray, profile_z: np.ndarray, sides: int) -> list[Polygon]:
    """The surface swept by the profile ``(r_i, z_i)`` about z (profile ordered from bottom
    to top, ``r >= 0``); quads, or triangles where the profile touches the axis."""
    t = np.linspace(0.0, 2.0 * np.pi, sides + 1)
    c, s = np.cos(t), np.sin(t)
    ring = np.stack([profile_r[:, None] * c, profile_r[:, None] * s,
                     np.broadcast_to(profile_z[:, None], (len(profile_r), sides + 1))],
                    axis=-1)  # (n_profile, sides + 1, 3)
    out: list[Polygon] = []
    for i in range(len(profile_r) - 1):
        for j in range(sides):
            quad = np.array([ring[i, j], ring[i, j + 1], ring[i + 1, j + 1], ring[i + 1, j]])
            if profile_r[i] == 0.0:
                quad = quad[[0, 2, 3]]
            elif profile_r[i + 1] == 0.0:
                quad = quad[[0, 1, 2]]
            out.append(quad)
    return out


def cylinder_polygons(radius: float, length: float, sides: int = CIRCLE_SIDES
                      ) -> list[Polygon]:
    """A cylinder of ``radius`` [m] and ``length`` [m] along z, centred; flat ends (fans of
    triangles)."""
    r = np.array([0.0, radius, radius, 0.0])
    z = np.array([-length / 2, -length / 2, length / 2, length / 2])
    return _revolution(r, z, sides)


def capsule_polygons(radius: float, length: float, sides: int = CIRCLE_SIDES
                     ) -> list[Polygon]:
    """A capsule: cylinder part of ``length`` [m] along z, centred, hemispherical caps."""
    ang = np.linspace(-np.pi / 2, 0.0, sides // 4 + 1)
    r_cap, z_cap = radius * np.cos(ang), radius * np.sin(ang)
    r_cap[0] = 0.0
    r = np.concatenate([r_cap, r_cap[::-1]])
    z = np.concatenate([z_cap - length / 2, -z_cap[::-1] + length / 2])
    return _revolution(r, z, sides)


def sphere_polygons(radius: float, sides: int = CIRCLE_SIDES) -> list[Polygon]:
    """A sphere of ``radius`` [m] centred on the origin."""
    ang = np.linspace(-np.pi / 2, np.pi / 2, sides // 2 + 1)
    r, z = radius * np.cos(ang), radius * np.sin(ang)
    r[0] = r[-1] = 0.0
    return _revolution(r, z, sides)


def shape_polygons(shape: Shape) -> list[Polygon]:
    """The surface of an obstacle in the world frame (its pose applied), with as few
    polygons as its shape needs (split them with :func:`split_polygons`)."""
    if isinstance(shape, Box):
        local = box_polygons(shape.size)
    elif isinstance(shape, Sphere):
        local = sphere_polygons(shape.radius)
    elif isinstance(shape, Cylinder):
        local = cylinder_polygons(shape.radius, shape.length)
    elif isinstance(shape, Capsule):
        local = capsule_polygons(shape.radius, shape.length)
    elif isinstance(shape, Mesh):
        local = list(np.asarray(shape.vertices, dtype=float)[np.asarray(shape.faces)])
    else:
        raise TypeError(f"cannot draw an obstacle of type {type(shape).__name__}")
    return transform_polygons(local, pose_matrix(shape.pose))


def transform_polygons(polygons: Sequence[Polygon], T: np.ndarray) -> list[Polygon]:
    """Every polygon mapped by the ``(4, 4)`` rigid transform ``T``."""
    R, t = T[:3, :3], T[:3, 3]
    return [p @ R.T + t for p in polygons]


# ---- tubes around a backbone ----
def tube_frames(tangents: np.ndarray) -> np.ndarray:
    """Rotation-minimising normals along a sampled curve: ``(m, 3)`` unit normals with
    ``normals[j] . tangents[j] = 0``. Each step rotates the previous normal by the rotation
    that takes ``tangents[j-1]`` onto ``tangents[j]`` about their cross product (discrete
    parallel transport), which is exact for the torsion-free frames of constant-curvature
    arcs sampled at their joints.

    Args:
        tangents: ``(m, 3)`` unit tangents.
    """
    t = np.asarray(tangents, dtype=float)
    first = np.eye(3)[int(np.argmin(np.abs(t[0])))]
    n = first - (first @ t[0]) * t[0]
    normals = [n / np.linalg.norm(n)]
    for j in range(1, len(t)):
        axis = np.cross(t[j - 1], t[j])
        sin, cos = float(np.linalg.norm(axis)), float(t[j - 1] @ t[j])
        n = normals[-1]
        if sin > 1e-12:
            k = axis / sin
            n = n * cos + np.cross(k, n) * sin + k * (k @ n) * (1.0 - cos)
        n = n - (n @ t[j]) * t[j]  # remove rounding drift
        normals.append(n / np.linalg.norm(n))
    return np.array(normals)


def tube_polygons(points: np.ndarray, tangents: np.ndarray, radius: float,
                  sides: int = CIRCLE_SIDES // 2, caps: bool = True) -> list[Polygon]:
    """A tube of ``radius`` [m] around a curve sampled at ``points`` ``(m, 3)`` [m] with unit
    ``tangents`` ``(m, 3)``: ``(m - 1) * sides`` quads, plus flat end caps if ``caps``."""
    p = np.asarray(points, dtype=float)
    t = np.asarray(tangents, dtype=float)
    n = tube_frames(t)
    b = np.cross(t, n)
    ang = np.linspace(0.0, 2.0 * np.pi, sides + 1)[:-1]
    # rings[j, i] = p_j + r (cos a_i n_j + sin a_i b_j): (m, sides, 3)
    rings = p[:, None, :] + radius * (np.cos(ang)[None, :, None] * n[:, None, :]
                                      + np.sin(ang)[None, :, None] * b[:, None, :])
    nxt = np.roll(np.arange(sides), -1)
    quads = np.stack([rings[:-1], rings[:-1][:, nxt], rings[1:][:, nxt], rings[1:]], axis=2)
    out = list(quads.reshape(-1, 4, 3))
    if caps:
        out += [rings[0][::-1].copy(), rings[-1].copy()]
    return out


# ---- clipping and bounds ----
def _clip_half(poly: Polygon, axis: int, bound: float, sign: float) -> Polygon | None:
    """The part of convex ``poly`` where ``sign * (x[axis] - bound) >= 0``, or None."""
    d = sign * (poly[:, axis] - bound)
    if np.all(d >= 0):
        return poly
    if np.all(d <= 0):
        return None
    kept = []
    for i in range(len(poly)):
        j = (i + 1) % len(poly)
        if d[i] >= 0:
            kept.append(poly[i])
        if (d[i] >= 0) != (d[j] >= 0):
            w = d[i] / (d[i] - d[j])
            kept.append(poly[i] + w * (poly[j] - poly[i]))
    return np.array(kept) if len(kept) >= 3 else None


def clip_polygon(polygon: Polygon, lo: np.ndarray, hi: np.ndarray) -> Polygon | None:
    """The part of a convex ``polygon`` inside the box ``[lo, hi]`` (Sutherland-Hodgman),
    or None when nothing of it is inside."""
    poly: Polygon | None = polygon
    for axis in range(3):
        for bound, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            poly = _clip_half(poly, axis, bound, sign)  # type: ignore[arg-type]
            if poly is None:
                return None
    return poly


def split_polygons(polygons: Sequence[Polygon], cell: float) -> list[Polygon]:
    """Every convex polygon cut into convex pieces no longer than ``cell`` [m] along any
    axis (halved along its longest extent until it is); orientation kept."""
    out: list[Polygon] = []
    todo = list(polygons)
    while todo:
        p = todo.pop()
        extent = np.ptp(p, axis=0)
        axis = int(np.argmax(extent))
        if extent[axis] <= cell:
            out.append(p)
            continue
        mid = float(p[:, axis].min() + extent[axis] / 2.0)
        todo += [h for h in (_clip_half(p, axis, mid, 1.0), _clip_half(p, axis, mid, -1.0))
                 if h is not None]
    return out


def clip_polygons(polygons: Sequence[Polygon], bounds: np.ndarray) -> list[Polygon]:
    """Every polygon clipped to ``bounds`` ``(2, 3)`` (rows min, max [m]); the ones wholly
    outside are dropped."""
    lo, hi = np.asarray(bounds, dtype=float)
    out = []
    for p in polygons:
        if np.all(p >= lo) and np.all(p <= hi):
            out.append(p)
            continue
        c = clip_polygon(p, lo, hi)
        if c is not None:
            out.append(c)
    return out


def polygons_bounds(polygons: Sequence[Polygon]) -> np.ndarray:
    """``(2, 3)`` axis-aligned bounds (rows min, max) of the vertices of ``polygons``."""
    if not polygons:
        raise ValueError("no polygons")
    v = np.concatenate(polygons)
    return np.stack([v.min(axis=0), v.max(axis=0)])


def grow_bounds(bounds: np.ndarray, margin: float) -> np.ndarray:
    """``bounds`` ``(2, 3)`` grown by ``margin`` [m] on every side."""
    b = np.asarray(bounds, dtype=float)
    return np.stack([b[0] - margin, b[1] + margin])


def intersect_bounds(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """The intersection of two ``(2, 3)`` boxes, or None when they do not overlap."""
    lo, hi = np.maximum(a[0], b[0]), np.minimum(a[1], b[1])
    return None if np.any(lo > hi) else np.stack([lo, hi])


def fan_triangles(polygons: Sequence[Polygon]) -> tuple[np.ndarray, np.ndarray]:
    """Convex polygons as one triangle mesh: ``vertices`` ``(V, 3)``, ``faces`` ``(F, 3)``
    int (fans from each polygon's first vertex; orientation kept)."""
    vertices, faces, start = [], [], 0
    for p in polygons:
        k = len(p)
        fan = np.stack([np.zeros(k - 2, int), np.arange(1, k - 1), np.arange(2, k)], axis=1)
        vertices.append(p)
        faces.append(fan + start)
        start += k
    if not vertices:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(vertices), np.concatenate(faces).astype(np.int64)
