"""Smooth signed-distance fields of mesh obstacles for the optimiser (CasADi + IPOPT).

A :class:`MeshField` samples the exact signed distance of a closed
:class:`~planner.geometry.Mesh` (:mod:`planner.sdf`: exact triangle distance, sign from the
generalised winding number) on a regular grid over the mesh's bounding box plus a margin,
in the mesh's own frame, and fits a tensor-product cubic B-spline through the samples
(not-a-knot, interpolating: ``C2`` inside the grid box). :func:`mesh_distance_function`
wraps it as a ``casadi.Function`` of a world point with exact first and second derivatives.

Defaults: spacing ``h`` = largest extent / :data:`CELLS_PER_EXTENT` (40), margin
``max(MARGIN_CELLS h, MIN_MARGIN)`` = ``max(4 h, 4 cm)`` so that the planner's clearance
band (arm radius + clearance, about 2.5 cm) lies inside the grid; at most
:data:`MAX_GRID_POINTS` (80^3) nodes, the spacing grows to fit.

Accuracy (measured, not proven): max ``|interpolated - exact|`` on 6000 random points with
``|d| < 3 cm`` around the meshes of ``scenes/mesh-obstacles.yaml`` at the defaults was
0.35 h (ring, h = 4.4 mm: 1.5 mm, reached inside the 18 mm-radius tube near its medial
axis, where the exact SDF has a kink), 0.23 h (rock, h = 2.5 mm: 0.56 mm) and 0.31 h (pipe,
h = 4 mm: 1.2 mm); outside the mesh (``d > 0``) at most 0.18 h (0.07 h for ring and pipe,
0.3 mm; the lumpy rock has concave parts, hence a medial axis outside). Documented bound:
**0.4 h in the band, 0.25 h outside** (the tests check it). Gradients off the medial axis
agree with those of the exact SDF to a few per cent (median). Build times at the defaults,
on a loaded 2-core machine: ring (768 faces, 60x60x28 nodes) 7-13 s, rock (320 faces,
74x69x62) 13-18 s, pipe (256 faces, 46x46x61) 6-11 s; the B-spline fit itself is < 0.3 s.
:attr:`MeshField.error_estimate` records a similar measurement made at build time.

Sampling is exact but pruned: per block of 4^3 nodes (centre ``c``, radius ``r``) only the
triangles with ``dist(c, f) <= dist(c, mesh) + 2 r`` can hold a node's nearest point and
are tested (the node values equal :func:`planner.sdf.signed_distance` to ~1e-16 m),
and the sign is propagated between neighbouring nodes that cannot be separated by the
surface (``max |d| > h``), so the winding number is evaluated once per connected region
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
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import trimesh
from scipy.interpolate import make_interp_spline
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from planner.geometry import Mesh, Pose, pose_matrix
from planner.sdf import closest_points_on_triangles, winding_numbers

logger = logging.getLogger(__name__)

#: Default spacing = largest bounding-box extent / this.
CELLS_PER_EXTENT = 40
#: Default margin in cells beyond the bounding box (at least :data:`MIN_MARGIN`).
MARGIN_CELLS = 4
#: Smallest default margin [m]: covers arm radius (<= 2 cm) + clearance (0.5 cm).
MIN_MARGIN = 0.04
#: Most grid nodes (80^3); the default spacing grows to respect it.
MAX_GRID_POINTS = 80**3
#: Nodes per block edge in the pruned distance sampling.
_BLOCK = 4
#: Point-triangle pairs per batch in the block-centre pass (bounds memory).
_CHUNK_PAIRS = 1 << 20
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
            f"spline_{self.name}", [k.tolist() for k in self.knots],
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
        return ca.Function(name or f"sdf_{self.name}", [x], [d], ["p"], ["d"],
                           {"never_inline": True})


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
    dist = _unsigned_distance(tri, nodes, block_size=_BLOCK * h)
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
        spl = make_interp_spline(axes[ax], coef, k=3, axis=ax)
        coef = np.moveaxis(spl.c, 0, ax)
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


def _unsigned_distance(tri: np.ndarray, points: np.ndarray,
                       block_size: float) -> np.ndarray:
    """Exact distance ``(N,)`` [m] from points ``(N, 3)`` to the triangles ``(F, 3, 3)``,
    pruned per cubic block of side ``block_size`` with centre ``c`` and radius ``r``: only
    triangles with ``dist(c, f) <= dist(c, mesh) + 2 r`` can hold a point's nearest one, so
    the minimum over them equals the minimum over all."""
    key = np.floor((points - points.min(axis=0)) / block_size).astype(np.int64)
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(inverse, kind="stable")
    groups = np.split(order, np.flatnonzero(np.diff(inverse[order])) + 1)
    lo = np.array([points[g].min(axis=0) for g in groups])
    hi = np.array([points[g].max(axis=0) for g in groups])
    centres = 0.5 * (lo + hi)
    radii = np.array([np.linalg.norm(points[g] - c, axis=1).max()
                      for g, c in zip(groups, centres, strict=True)])
    n_f = tri.shape[0]
    step = max(1, _CHUNK_PAIRS // n_f)
    out = np.full(points.shape[0], np.inf)
    pending: list[tuple[np.ndarray, np.ndarray]] = []
    n_pending = 0

    def flush() -> None:
        p_idx = np.concatenate([p for p, _ in pending])
        f_idx = np.concatenate([f for _, f in pending])
        cp = trimesh.triangles.closest_point(tri[f_idx], points[p_idx])
        np.minimum.at(out, p_idx, np.linalg.norm(cp - points[p_idx], axis=1))
        pending.clear()

    for i in range(0, len(groups), step):
        c = centres[i:i + step]
        cp = trimesh.triangles.closest_point(
            np.broadcast_to(tri, (c.shape[0], *tri.shape)).reshape(-1, 3, 3),
            np.repeat(c, n_f, axis=0)).reshape(c.shape[0], n_f, 3)
        dcf = np.linalg.norm(cp - c[:, None, :], axis=-1)  # (blocks, F)
        limit = dcf.min(axis=1) + 2.0 * radii[i:i + step]
        for j, g in enumerate(groups[i:i + step]):
            keep = np.flatnonzero(dcf[j] <= limit[j] * (1 + 1e-9) + 1e-12)
            if g.size * keep.size > _CHUNK_PAIRS:  # one big block: chunked by sdf
                out[g] = closest_points_on_triangles(tri[keep], points[g])[0]
                continue
            pending.append((np.repeat(g, keep.size), np.tile(keep, g.size)))
            n_pending += g.size * keep.size
            if n_pending >= _CHUNK_PAIRS:
                flush()
                n_pending = 0
    if pending:
        flush()
    return out


def _is_closed(faces: np.ndarray) -> bool:
    """Every undirected edge is shared by exactly two faces."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts == 2))


def _grid_signs(tri: np.ndarray, dist: np.ndarray, origin: np.ndarray,
                h: float) -> np.ndarray:
    """``(nx, ny, nz)`` of +-1 for the grid nodes ``origin + h (i, j, k)`` with unsigned
    distances ``dist``: nodes joined along an axis when either is farther than ``h`` from
    the surface (the segment between them cannot cross it) share the side of their region;
    one winding number per region, at its node farthest from the surface."""
    shape = dist.shape
    flat = dist.ravel()
    idx = np.arange(flat.size).reshape(shape)
    rows, cols = [], []
    for ax in range(3):
        a = np.take(idx, np.arange(shape[ax] - 1), axis=ax).ravel()
        b = np.take(idx, np.arange(1, shape[ax]), axis=ax).ravel()
        link = np.maximum(flat[a], flat[b]) > h * (1 + 1e-9)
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
    dist = _unsigned_distance(tri, pts, block_size=_BLOCK * h)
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
