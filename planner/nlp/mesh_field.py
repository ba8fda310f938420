"""Smooth signed-distance fields of mesh obstacles for the optimiser (CasADi + IPOPT).

The NLPs use a field for a wrap goal's mesh object only, whose rows need the distance to
the surface itself (the wrapping band's upper edge); every other mesh enters them as its
convex pieces (:mod:`planner.geometry.convex`, :func:`planner.nlp.keys.nlp_obstacles`).

A :class:`MeshField` samples the exact signed distance of a closed
:class:`~planner.geometry.shapes.Mesh` (:mod:`planner.geometry.sdf`: exact triangle distance, sign
from the
generalised winding number) on a regular grid over the mesh's bounding box plus a margin,
in the mesh's own frame, and fits a tensor-product cubic B-spline through the samples
(not-a-knot, interpolating: ``C2`` inside the grid box). :func:`mesh_distance_function`
wraps it as a ``casadi.Function`` of a world point with exact first and second derivatives.
:class:`FieldDerivatives` computes the same gradients and Hessians in NumPy for many points
at once (a fraction of the cost of CasADi's B-spline derivatives), for the NLPs' Hessians
(:func:`planner.nlp.context.mesh_data`).

Defaults: spacing ``h`` = largest extent / :data:`CELLS_PER_EXTENT` (40), margin
``max(MARGIN_CELLS h, MIN_MARGIN)`` = ``max(4 h, 4 cm)`` so that the planner's clearance
band (arm radius + clearance, about 2.5 cm) lies inside the grid; at most
:data:`MAX_GRID_POINTS` (80^3) nodes, the spacing grows to fit.

Accuracy (an empirical bound, not a proof): ``|interpolated - exact|`` is at most
**0.4 h in the band, 0.25 h outside** the mesh (the tests check it); the largest errors lie
near the medial axis, where the exact SDF has a kink. Gradients off the medial axis agree
with those of the exact SDF to a few per cent. :attr:`MeshField.error_estimate` records
the error measured at build time.

Sampling is exact but pruned, coarse to fine over blocks of 16^3, 8^3, 4^3 and 2^3 cells
and then the nodes: a block (centre ``c``, radius ``r``) keeps only the candidate triangles
of its parent with ``dist(c, f) <= dist(c, mesh) + 2 r``, the only ones that can hold a
node's nearest point, so each node tests a handful of triangles instead of all of them
(the node values equal
:func:`planner.geometry.sdf.signed_distance` to ~1e-16 m). The point-triangle distance is computed
in each face's own 2D frame, vectorised over all the pairs of a level (no Python loop per
block). The sign is propagated between neighbouring nodes that cannot be separated by the
surface (``d_a + d_b > h``), so the winding number is evaluated once per connected region
(valid for a closed mesh, which the scene loader guarantees; an open mesh falls back to
the winding number at every node).

Outside the grid box, with ``q`` the nearest point of the box and ``s = |p - q|``, the
value is ``sqrt(S(q)^2 + s^2 + 2 m s)`` (``m`` the smallest margin): a proven lower bound
of the true distance (``|p - x|^2 >= |q - x|^2 + s^2 + 2 s m`` for every ``x`` of the mesh,
by the projection property; the interpolation error of ``S(q)`` carries over unchanged),
continuous at the box, increasing outward, never NaN; its
gradient jumps at the box surface (only ``C0`` there; the box is at least ``m`` from the
mesh, where clearance constraints are inactive).
"""

from __future__ import annotations

import logging
import math
import re
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import trimesh
from scipy.interpolate import make_interp_spline
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from planner.geometry.sdf import winding_numbers
from planner.geometry.shapes import Mesh, Pose, pose_matrix

logger = logging.getLogger(__name__)

#: Default spacing = largest bounding-box extent / this.
CELLS_PER_EXTENT = 40
#: Default margin in cells beyond the bounding box (at least :data:`MIN_MARGIN`).
MARGIN_CELLS = 4
#: Smallest default margin [m]: covers arm radius (<= 2 cm) + clearance (0.5 cm).
MIN_MARGIN = 0.04
#: Most grid nodes (80^3); the default spacing grows to respect it.
MAX_GRID_POINTS = 80**3
#: Coarsest block level of the pruned distance sampling: blocks of ``2^level`` cells a side.
_TOP_LEVEL = 4
#: Point-triangle pairs per batch of the distance kernel (bounds memory).
_CHUNK_PAIRS = 1 << 18
#: Random points per kind (uniform / near the surface) in the build-time error check.
_CHECK_POINTS = 1500


@dataclass(frozen=True, eq=False)
class MeshField:
    """A sampled signed-distance grid of one mesh, in the mesh's frame; immutable.

    Attributes:
        name: the mesh's name. pose: ``T_world_shape`` flat 16-tuple (from the mesh).
        origin: ``(3,)`` [m] first grid node (shape frame). spacing: ``h`` [m], same on
            every axis. shape: nodes per axis ``(nx, ny, nz)``. margin: ``(3,)`` [m]
            smallest distance from the mesh's bounding box to the grid box, per axis.
        values: ``(nx, ny, nz)`` exact signed distances at the nodes [m], read-only.
        knots: three knot vectors of the cubic spline. coefficients: ``(nx, ny, nz)``
            B-spline coefficients, read-only.
        error_estimate: max ``|spline - exact|`` [m] measured at build time on random
            points (uniform in the grid box and in cells near the surface).
        build_seconds: wall time of the build [s].
    """

    name: str
    pose: Pose
    origin: np.ndarray = field(repr=False)
    spacing: float
    shape: tuple[int, int, int]
    margin: np.ndarray = field(repr=False)
    values: np.ndarray = field(repr=False)
    knots: tuple[np.ndarray, np.ndarray, np.ndarray] = field(repr=False)
    coefficients: np.ndarray = field(repr=False)
    error_estimate: float = math.nan
    build_seconds: float = math.nan

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Node coordinates per axis, ``(nx,)``, ``(ny,)``, ``(nz,)`` [m] (shape frame)."""
        return tuple(self.origin[k] + self.spacing * np.arange(self.shape[k])
                     for k in range(3))  # type: ignore[return-value]

    @property
    def upper(self) -> np.ndarray:
        """``(3,)`` [m] last grid node (shape frame)."""
        return self.origin + self.spacing * (np.asarray(self.shape) - 1)

    def local_function(self) -> ca.Function:
        """The spline alone: ``3x1`` shape-frame point inside the grid box -> value [m]
        (an MX B-spline; extrapolates polynomially outside, so clamp first)."""
        return ca.Function.bspline(
            f"spline_{identifier(self.name)}", [k.tolist() for k in self.knots],
            self.coefficients.ravel(order="F").tolist(), [3, 3, 3], 1, {})

    def function(self, name: str | None = None) -> ca.Function:
        """``casadi.Function`` ``name`` (default ``sdf_<mesh name>``): ``3x1`` world
        point [m] -> ``1x1`` signed distance [m], negative inside. Differentiable twice;
        callable with DM, MX or SX (an SX call embeds a call node)."""
        spline = self.local_function()
        T = pose_matrix(self.pose)
        x = ca.MX.sym("p_world", 3)
        p = ca.mtimes(ca.DM(T[:3, :3].T), x - ca.DM(T[:3, 3]))
        q = ca.fmin(ca.fmax(p, ca.DM(self.origin)), ca.DM(self.upper))
        sq = ca.sumsqr(p - q)
        inner = spline(q)
        m = float(np.min(self.margin))
        delta = 1e-6 * self.spacing
        s_smooth = ca.sqrt(sq + delta**2) - delta  # <= s, smooth at 0
        outer = ca.sqrt(ca.fmax(inner, 0.0) ** 2 + sq + 2.0 * m * s_smooth + 1e-30)
        d = ca.if_else(sq > 0.0, outer, inner)
        return ca.Function(name or f"sdf_{identifier(self.name)}", [x], [d], ["p"], ["d"],
                           {"never_inline": True})


def identifier(name: str) -> str:
    """``name`` as a CasADi Function name (a C identifier): other characters become ``_``
    (obstacle names such as ``rock-1`` are valid in scenes)."""
    out = re.sub(r"[^0-9A-Za-z_]", "_", name)
    return out if out[:1].isalpha() else f"m_{out}"


def mesh_distance_function(mesh: Mesh, *, spacing: float | None = None,
                           margin: float | None = None) -> ca.Function:
    """Smooth signed distance of ``mesh`` as a ``casadi.Function`` ``sdf_<name>``.

    Args:
        mesh: a closed mesh; its pose is applied inside. spacing: grid step [m]
            (default: largest extent / 40, grown to keep <= 80^3 nodes). margin: grid
            box beyond the bounding box [m] (default ``max(4 h, 0.04)``).

    Returns:
        ``3x1`` world point [m] -> ``1x1`` signed distance [m] (negative inside), with
        exact first and second derivatives; see the module docstring for accuracy.
    """
    return build_mesh_field(mesh, spacing=spacing, margin=margin).function()


def build_mesh_field(mesh: Mesh, *, spacing: float | None = None,
                     margin: float | None = None, seed: int = 0) -> MeshField:
    """Sample and fit the field of ``mesh`` (see :func:`mesh_distance_function`).

    ``seed`` drives the random points of the build-time error check only.

    Raises:
        ValueError: for a non-positive spacing or negative margin, or an explicit spacing
            that needs more than :data:`MAX_GRID_POINTS` nodes.
    """
    t0 = time.perf_counter()
    tri = np.asarray(mesh.vertices, float)[np.asarray(mesh.faces)]
    lo_b, hi_b = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    extent = hi_b - lo_b
    origin, h, shape = _grid(extent, lo_b, spacing, margin)
    axes = [origin[k] + h * np.arange(shape[k]) for k in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    index = np.stack(np.meshgrid(*(np.arange(n) for n in shape), indexing="ij"),
                     axis=-1).reshape(-1, 3)
    dist = _unsigned_distance(tri, nodes, index)
    closed = _is_closed(np.asarray(mesh.faces))
    if closed:
        sign = _grid_signs(tri, dist.reshape(shape), origin, h)
    else:
        logger.warning("mesh %r is not closed: winding number at every one of %d nodes",
                       mesh.name, nodes.shape[0])
        sign = np.where(np.abs(winding_numbers(tri, nodes)) > 0.5, -1.0, 1.0).reshape(shape)
    values = sign * dist.reshape(shape)
    coef, knots = values, []
    for ax in range(3):
        # The interpolation is linear: fit the identity once per axis (the inverse of the
        # small collocation matrix) and apply it to all the grid lines at once.
        spl = make_interp_spline(axes[ax], np.eye(shape[ax]), k=3)
        coef = np.moveaxis(np.tensordot(spl.c, coef, axes=(1, ax)), 0, ax)
        knots.append(np.asarray(spl.t, float))
    upper = origin + h * (np.asarray(shape) - 1)
    margin_axes = np.minimum(lo_b - origin, upper - hi_b)
    for a in (origin, margin_axes, values, coef, *knots):
        a.flags.writeable = False
    fld = MeshField(mesh.name, mesh.pose, origin, h, shape, margin_axes, values,
                    tuple(knots), np.ascontiguousarray(coef))  # type: ignore[arg-type]
    err = _error_check(fld, tri, seed)
    out = MeshField(**{**fld.__dict__, "error_estimate": err,
                       "build_seconds": time.perf_counter() - t0})
    logger.info("field of mesh %r: %s nodes, h = %.4g m, error estimate %.3g m, %.2f s",
                mesh.name, "x".join(map(str, shape)), h, err, out.build_seconds)
    return out


# ---- grid, sampling and signs ----

def _grid(extent: np.ndarray, lo_b: np.ndarray, spacing: float | None,
          margin: float | None) -> tuple[np.ndarray, float, tuple[int, int, int]]:
    """``(origin (3,), h, shape)`` of a grid covering the box ``[lo_b, lo_b + extent]``
    plus the margin, centred on it, with at least 4 nodes per axis."""
    if spacing is not None and not spacing > 0.0:
        raise ValueError(f"spacing must be positive, got {spacing}")
    if margin is not None and not margin >= 0.0:
        raise ValueError(f"margin must be non-negative, got {margin}")
    h = spacing if spacing is not None else max(float(extent.max()), 1e-6) / CELLS_PER_EXTENT
    while True:
        m = margin if margin is not None else max(MARGIN_CELLS * h, MIN_MARGIN)
        shape = tuple(max(4, math.ceil((float(e) + 2 * m) / h - 1e-9) + 1) for e in extent)
        n = math.prod(shape)
        if n <= MAX_GRID_POINTS:
            break
        if spacing is not None:
            raise ValueError(f"spacing {spacing} m needs {n} grid nodes, more than "
                             f"{MAX_GRID_POINTS}: use a coarser one")
        h *= 1.02 * (n / MAX_GRID_POINTS) ** (1 / 3)
    span = h * (np.asarray(shape, float) - 1)
    origin = lo_b + 0.5 * extent - 0.5 * span
    return origin, float(h), shape  # type: ignore[return-value]


class _Triangles:
    """Point-triangle distances for pairs, vectorised. Each face gets an orthonormal frame
    (origin ``a``, ``u`` along ``ab``, ``w`` along the normal) in which it is the 2D triangle
    ``(0, 0), (bx, 0), (cx, cy)``, ``cy > 0``: the squared distance is ``z^2`` plus the
    squared 2D distance to that triangle (zero inside, else to the nearest edge). Faces
    that are degenerate or too thin for an accurate normal (sine of the angle at ``a``
    below 1e-3) use ``trimesh.triangles.closest_point`` instead (as
    :func:`planner.geometry.sdf.closest_points_on_triangles`)."""

    def __init__(self, tri: np.ndarray) -> None:
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        ab, ac = b - a, c - a
        n = np.cross(ab, ac)
        ab_sq, ac_sq = np.einsum("ij,ij->i", ab, ab), np.einsum("ij,ij->i", ac, ac)
        n_sq = np.einsum("ij,ij->i", n, n)
        self.thin = ~(n_sq > 1e-6 * ab_sq * ac_sq)
        ok = ~self.thin
        bx = np.sqrt(ab_sq)
        u = np.divide(ab, bx[:, None], out=np.zeros_like(ab), where=ok[:, None])
        w = np.divide(n, np.sqrt(n_sq)[:, None], out=np.zeros_like(n), where=ok[:, None])
        v = np.cross(w, u)
        cx, cy = np.einsum("ij,ij->i", ac, u), np.einsum("ij,ij->i", ac, v)
        e1x, e1y = cx - bx, cy
        inv = [np.divide(1.0, s, out=np.zeros_like(s), where=ok)
               for s in (bx * bx, e1x * e1x + e1y * e1y, cx * cx + cy * cy)]
        # Rows (gathered per pair): origin, frame, 2D vertices, inverse squared edges.
        self.rows = np.vstack([a.T, u.T, v.T, w.T, bx, cx, cy, *inv])
        self.tri = tri
        self.size = tri.shape[0]

    def distance(self, points: np.ndarray, index: np.ndarray,
                 faces: np.ndarray) -> np.ndarray:
        """Exact distance ``(K,)`` [m] from ``points[index[k]]`` (``points`` ``(N, 3)``)
        to face ``faces[k]``, chunked."""
        out = np.empty(index.shape[0])
        rows = np.ascontiguousarray(points.T)
        for i in range(0, index.shape[0], _CHUNK_PAIRS):
            out[i:i + _CHUNK_PAIRS] = self._distance_sq(
                np.take(rows, index[i:i + _CHUNK_PAIRS], axis=1), faces[i:i + _CHUNK_PAIRS])
        k = np.flatnonzero(self.thin[faces]) if self.thin.any() else np.empty(0, int)
        if k.size:  # the robust general routine for these few
            p = points[index[k]]
            out[k] = np.sum((trimesh.triangles.closest_point(self.tri[faces[k]], p) - p) ** 2,
                            axis=1)
        return np.sqrt(out, out=out)

    def _distance_sq(self, p: np.ndarray, f: np.ndarray) -> np.ndarray:
        (ax, ay, az, ux, uy, uz, vx, vy, vz, wx, wy, wz,
         bx, cx, cy, inv0, inv1, inv2) = np.take(self.rows, f, axis=1)
        dx, dy, dz = p[0] - ax, p[1] - ay, p[2] - az
        x = dx * ux + dy * uy + dz * uz
        y = dx * vx + dy * vy + dz * vz
        z = dx * wx + dy * wy + dz * wz
        # Edge a -> b along the x axis.
        t = np.clip(x * bx * inv0, 0.0, 1.0)
        r = x - t * bx
        best = r * r + y * y
        # Edge b -> c.
        ex, ey, qx = cx - bx, cy, x - bx
        cross1 = ex * y - ey * qx
        t = np.clip((qx * ex + y * ey) * inv1, 0.0, 1.0)
        rx, ry = qx - t * ex, y - t * ey
        np.minimum(best, rx * rx + ry * ry, out=best)
        # Edge c -> a.
        qx, qy = x - cx, y - cy
        cross2 = cy * qx - cx * qy
        t = np.clip(-(qx * cx + qy * cy) * inv2, 0.0, 1.0)
        rx, ry = qx + t * cx, qy + t * cy
        np.minimum(best, rx * rx + ry * ry, out=best)
        best[(y >= 0.0) & (cross1 >= 0.0) & (cross2 >= 0.0)] = 0.0
        return best + z * z


def _unsigned_distance(tri: np.ndarray, points: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Exact distance ``(N,)`` [m] from points ``(N, 3)`` to the triangles ``(F, 3, 3)``.

    ``cells`` ``(N, 3)`` are non-negative integer cell coordinates of the points (grid
    indices of nodes, or of the cells holding them). Pruned coarse to fine over blocks of
    ``2^l`` cells a side (``l`` = :data:`_TOP_LEVEL` ... 1), then the points themselves
    (radius 0). For a block with centre ``c`` and radius ``r`` (of its points' bounding
    box) only the faces ``f`` with ``d(c, f) <= min_g d(c, g) + 2 r`` can hold a point's
    nearest one (``d(p, f) >= d(c, f) - r`` and ``d(p) <= d(c) + r``), so a block keeps
    only those. A block tests only its parent's candidates, and before computing
    ``d(c, f)`` it drops those with ``d(c', f) - |c - c'| - r > d(c, f') + r`` (parent
    centre ``c'``, parent's nearest face ``f'``: the left side bounds ``d(p, f)``, the
    right one ``d(p)``, for every point ``p`` of the block). The minimum over the final
    candidates of a point equals the minimum over all faces."""
    faces = _Triangles(tri)
    cells = np.asarray(cells, np.int64)
    span = int(cells.max(initial=0)) + 2
    block, first, centre, radius = _blocks(points, cells, _TOP_LEVEL, span)
    pair_block = np.repeat(np.arange(centre.shape[0]), faces.size)  # coarsest: every face
    pair_face = np.tile(np.arange(faces.size), centre.shape[0])
    d = faces.distance(centre, pair_block, pair_face)
    for level in [*range(_TOP_LEVEL - 1, 0, -1), 0]:
        # Candidates of the current blocks, in CSR form, and each block's nearest face.
        pair_start = np.r_[0, np.flatnonzero(np.diff(pair_block)) + 1]
        d_min = np.minimum.reduceat(d, pair_start)
        at_min = np.flatnonzero(d == d_min[pair_block])
        best_face = pair_face[at_min[np.r_[True, np.diff(pair_block[at_min]) != 0]]]
        keep = d <= (d_min + 2.0 * radius)[pair_block] * (1 + 1e-9) + 1e-12
        cand_face, cand_d = pair_face[keep], d[keep]
        cand_count = np.bincount(pair_block[keep], minlength=centre.shape[0])
        cand_start = np.r_[0, np.cumsum(cand_count)[:-1]]
        parent_of_point, parent_centre = block, centre
        if level:
            block, first, centre, radius = _blocks(points, cells, level, span)
        else:  # the points themselves
            block = first = np.arange(points.shape[0])
            centre, radius = points, np.zeros(points.shape[0])
        parent = parent_of_point[first]
        upper = faces.distance(centre, np.arange(centre.shape[0]),
                               best_face[parent]) + radius  # >= d(p)
        pair_block, j = _expand(parent, cand_start, cand_count)
        shift = np.linalg.norm(centre - parent_centre[parent], axis=1) + radius
        lower = cand_d[j] - shift[pair_block]  # <= d(p, f)
        pre = lower <= upper[pair_block] * (1 + 1e-9) + 1e-12
        pair_block, pair_face = pair_block[pre], cand_face[j[pre]]
        d = faces.distance(centre, pair_block, pair_face)
    return np.minimum.reduceat(d, np.r_[0, np.flatnonzero(np.diff(pair_block)) + 1])


def _blocks(points: np.ndarray, cells: np.ndarray, level: int,
            span: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Blocks of ``2^level`` cells a side holding the points: ``(block of each point (N,),
    one point of each block (B,), centre (B, 3), radius (B,))`` of the points' bounding
    box per block."""
    k = cells >> level
    _, block = np.unique((k[:, 0] * span + k[:, 1]) * span + k[:, 2], return_inverse=True)
    block = block.ravel()
    order = np.argsort(block, kind="stable")
    starts = np.r_[0, np.flatnonzero(np.diff(block[order])) + 1]
    lo = np.minimum.reduceat(points[order], starts, axis=0)
    hi = np.maximum.reduceat(points[order], starts, axis=0)
    return block, order[starts], 0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo, axis=1)


def _expand(owner: np.ndarray, start: np.ndarray,
            count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(i, j)`` for every ``i`` and every ``j`` of the CSR range
    ``start[owner[i]] + range(count[owner[i]])``, sorted by ``i``."""
    n = count[owner]
    i = np.repeat(np.arange(owner.size), n)
    offset = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    return i, np.repeat(start[owner], n) + offset


def _is_closed(faces: np.ndarray) -> bool:
    """Every undirected edge is shared by exactly two faces."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def _grid_signs(tri: np.ndarray, dist: np.ndarray, origin: np.ndarray,
                h: float) -> np.ndarray:
    """``(nx, ny, nz)`` of +-1 for the grid nodes ``origin + h (i, j, k)`` with unsigned
    distances ``dist``: nodes joined along an axis when their distances add up to more than
    ``h`` (the segment between them cannot cross the surface: a crossing point ``x`` gives
    ``d_a + d_b <= |a - x| + |x - b| = h``) share the side of their region;
    one winding number per region, at its node farthest from the surface."""
    shape = dist.shape
    flat = dist.ravel()
    idx = np.arange(flat.size).reshape(shape)
    rows, cols = [], []
    for ax in range(3):
        a = np.take(idx, np.arange(shape[ax] - 1), axis=ax).ravel()
        b = np.take(idx, np.arange(1, shape[ax]), axis=ax).ravel()
        link = flat[a] + flat[b] > h * (1 + 1e-9)
        rows.append(a[link])
        cols.append(b[link])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(r.size, bool), (r, c)), shape=(flat.size, flat.size))
    _, labels = connected_components(graph, directed=False)
    order = np.lexsort((-flat, labels))
    reps = order[np.flatnonzero(np.r_[True, np.diff(labels[order]) != 0])]
    pts = origin + h * np.stack(np.unravel_index(reps, shape), axis=-1)
    inside = np.abs(winding_numbers(tri, pts)) > 0.5
    sign_of_label = np.empty(reps.size)
    sign_of_label[labels[reps]] = np.where(inside, -1.0, 1.0)
    return sign_of_label[labels].reshape(shape)


def _error_check(fld: MeshField, tri: np.ndarray, seed: int) -> float:
    """Max ``|spline - exact|`` [m] on random shape-frame points: uniform in the grid box
    and uniform in cells with a corner within ``2 h`` of the surface. The exact sign comes
    from a cell corner farther from the surface than from the point (else the winding
    number)."""
    rng = np.random.default_rng(seed)
    h, shape = fld.spacing, np.asarray(fld.shape)
    near = np.argwhere(np.abs(fld.values[:-1, :-1, :-1]) < 2 * h)
    cells = np.vstack([rng.integers(0, shape - 1, size=(_CHECK_POINTS, 3)),
                       near[rng.integers(0, max(len(near), 1), size=_CHECK_POINTS)]
                       if len(near) else np.empty((0, 3), int)])
    frac = rng.random(cells.shape)
    pts = fld.origin + h * (cells + frac)
    dist = _unsigned_distance(tri, pts, cells)
    sign = np.zeros(len(pts))
    for corner in np.ndindex(2, 2, 2):
        ijk = cells + np.asarray(corner)
        dc = fld.values[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
        far = (sign == 0) & (np.abs(dc) > np.linalg.norm(frac - corner, axis=1) * h * (1 + 1e-9))
        sign[far] = np.sign(dc[far])
    rest = np.flatnonzero(sign == 0)
    if rest.size:
        sign[rest] = np.where(np.abs(winding_numbers(tri, pts[rest])) > 0.5, -1.0, 1.0)
    spline = fld.local_function().map(len(pts))
    approx = np.asarray(spline(pts.T)).ravel()
    return float(np.max(np.abs(approx - sign * dist)))
