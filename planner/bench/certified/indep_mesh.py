"""Mesh obstacles for the independent check: reading, exact distances and inside/outside.

Written without the planner's code (the import contract ``certified-independent``): numpy,
trimesh (reading) and python-fcl (distances) only.

Reading (:func:`load_mesh`): trimesh reads the STL, OBJ or PLY file (merging duplicate
vertices, which an STL needs to be closed); vertices times ``scale`` are metres in the
obstacle's frame. The scene format requires a closed (watertight) surface, and the side
test below needs one, so anything else is refused (``ValueError``).

Distance (:func:`unsigned_distance`): an ``fcl.BVHModel`` of the triangles is queried with
a ball of radius 0 at each point. FCL's sphere-triangle distance is in closed form, so the
value is the distance from the point to the triangle surface to rounding (~1e-15 m,
measured at known offsets from the faces of boxes, icospheres and tori; the tests compare
with an analytic box and bound an icosphere's faceting). FCL reports a contact
-- here only a point on the surface -- with an undefined value (a tiny number or a
rounding-level negative one): every value is clipped at 0, the distance of a point on the
surface.

Side (:func:`inside`, :func:`mesh_chain_distance`). A ``BVHModel`` is a surface without
an inside: a point inside a closed mesh gets its (positive) distance to the surface, and
FCL's signed distance returns ``-1`` for meshes; trimesh's containment test needs rtree
(not installed here) and casts rays, fragile at edges. So the side comes from the
generalised winding number ``w(x) = (1 / 4 pi) sum_t Omega_t(x)`` (each triangle's solid
angle by van Oosterom and Strackee's formula): for a closed surface it is +-1 inside and 0
outside, so ``|w| > 1/2`` decides, robust to rounding and to either orientation. Points
outside the mesh's bounding box are outside without it. It costs ``O(F)`` per point, so
along a backbone (a chain of points, each the previous one's neighbour) it is evaluated
only where the side can change: the segment from a point at distance ``u`` from the
surface to a point closer than ``u`` cannot meet the surface, so both are on the same
side; a point outside the mesh's bounding ball is outside.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import fcl
import numpy as np
import trimesh

__all__ = ["MeshData", "inside", "load_mesh", "mesh_chain_distance", "mesh_distance",
           "unsigned_distance", "winding_numbers"]

#: File formats read (by suffix).
FORMATS = ("stl", "obj", "ply")
#: Point-triangle pairs per chunk of the winding number (bounds memory: ~150 bytes each).
CHUNK_PAIRS = 1 << 18


@dataclass(frozen=True, eq=False)
class MeshData:
    """A closed triangle mesh in its obstacle's frame: ``vertices`` ``(V, 3)`` [m] (scaled)
    and ``faces`` ``(F, 3)``; ``file`` is where it was read. The FCL model, the triangles
    and the bounds are built when first needed."""

    file: str
    vertices: np.ndarray
    faces: np.ndarray

    @cached_property
    def triangles(self) -> np.ndarray:
        """``(F, 3, 3)`` [m]: the corners of every face."""
        return self.vertices[self.faces]

    @cached_property
    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """The axis-aligned bounds ``(low (3,), high (3,))`` [m] of the vertices."""
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @cached_property
    def ball(self) -> tuple[np.ndarray, float]:
        """``(centre (3,), radius)`` [m] of a ball holding every vertex (so the whole
        surface and its inside): the box's centre and the farthest vertex from it."""
        lo, hi = self.box
        centre = 0.5 * (lo + hi)
        return centre, float(np.linalg.norm(self.vertices - centre, axis=1).max())

    @cached_property
    def _fcl(self) -> tuple[fcl.CollisionObject, fcl.CollisionObject]:
        """The mesh's FCL object (identity pose: queries are in its frame) and a query ball
        of radius 0."""
        model = fcl.BVHModel()
        model.beginModel(len(self.vertices), len(self.faces))
        model.addSubModel(np.ascontiguousarray(self.vertices, float),
                          np.ascontiguousarray(self.faces, np.int32))
        model.endModel()
        return (fcl.CollisionObject(model, fcl.Transform()),
                fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform()))


def load_mesh(file: str | Path, scale: float = 1.0) -> MeshData:
    """The closed mesh in ``file`` (STL, OBJ or PLY by suffix), vertices times ``scale``
    [m per file unit].

    Raises:
        ValueError: a missing or unreadable file, an unknown format, no triangles, or a
            surface that is not closed.
    """
    path = Path(file)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"mesh {path}: format {path.suffix!r} is not STL, OBJ or PLY")
    if not path.is_file():
        raise ValueError(f"mesh {path}: no such file")
    try:
        mesh = trimesh.load(str(path), file_type=fmt, force="mesh", process=True)
    except Exception as exc:  # a reader's failure, whatever its type, is bad input here
        raise ValueError(f"mesh {path}: cannot read it: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"mesh {path}: no triangles")
    if not mesh.is_watertight:
        raise ValueError(f"mesh {path}: not a closed surface, its inside is undefined")
    vertices = np.asarray(mesh.vertices, float) * float(scale)
    return MeshData(str(path), vertices, np.asarray(mesh.faces, np.int64))


def unsigned_distance(mesh: MeshData, points: np.ndarray) -> np.ndarray:
    """``(M,)`` [m]: FCL's distance from each of ``points`` ``(M, 3)`` (mesh frame, [m]) to
    the triangle surface (see the module docstring), clipped at 0."""
    points = np.asarray(points, float).reshape(-1, 3)
    target, probe = mesh._fcl
    request = fcl.DistanceRequest()
    out = np.empty(points.shape[0])
    for i, p in enumerate(points):
        probe.setTranslation(p)
        out[i] = fcl.distance(probe, target, request, fcl.DistanceResult())
    return np.maximum(out, 0.0)


def winding_numbers(mesh: MeshData, points: np.ndarray) -> np.ndarray:
    """``(M,)``: the generalised winding number of the surface about each of ``points``
    ``(M, 3)`` (mesh frame): ``sum_t atan2(a . (b x c), |a||b||c| + (a . b)|c| + (a . c)|b|
    + (b . c)|a|) / 2 pi`` over triangles ``t`` with corners ``a, b, c`` relative to the
    point (half of each solid angle ``Omega_t`` over ``2 pi``)."""
    points = np.asarray(points, float).reshape(-1, 3)
    tri = mesh.triangles
    out = np.empty(points.shape[0])
    step = max(1, CHUNK_PAIRS // tri.shape[0])
    for i in range(0, points.shape[0], step):
        rel = tri[None] - points[i:i + step, None, None, :]  # (m, F, 3, 3)
        a, b, c = rel[..., 0, :], rel[..., 1, :], rel[..., 2, :]
        la, lb, lc = (np.linalg.norm(v, axis=-1) for v in (a, b, c))
        det = np.einsum("mfi,mfi->mf", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("mfi,mfi->mf", a, b) * lc
               + np.einsum("mfi,mfi->mf", a, c) * lb + np.einsum("mfi,mfi->mf", b, c) * la)
        out[i:i + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * math.pi)
    return out


def inside(mesh: MeshData, points: np.ndarray) -> np.ndarray:
    """``(M,)`` bool: whether each of ``points`` ``(M, 3)`` (mesh frame) lies inside the
    closed surface (``|w| > 1/2``; outside its bounding box without computing ``w``)."""
    points = np.asarray(points, float).reshape(-1, 3)
    lo, hi = mesh.box
    out = np.zeros(points.shape[0], bool)
    boxed = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
    if boxed.size:
        out[boxed] = np.abs(winding_numbers(mesh, points[boxed])) > 0.5
    return out


def mesh_distance(mesh: MeshData, points: np.ndarray) -> np.ndarray:
    """Signed distance [m] of ``points`` ``(..., 3)`` (mesh frame) to the closed surface,
    ``(...)``: negative inside."""
    points = np.asarray(points, float)
    flat = points.reshape(-1, 3)
    d = unsigned_distance(mesh, flat)
    d[inside(mesh, flat)] *= -1.0
    return d.reshape(points.shape[:-1])


def mesh_chain_distance(mesh: MeshData, chains: np.ndarray, ball: np.ndarray,
                        evaluate: np.ndarray,
                        to_mesh: Callable[[np.ndarray], np.ndarray] | None = None
                        ) -> np.ndarray:
    """Signed distances along chains of points, the side propagated along each chain.

    Args:
        chains: ``(N, M, 3)`` [m]: ``N`` chains of ``M`` points each (a backbone, base
            first), in the frame ``to_mesh`` maps to the mesh's (``(K, 3) -> (K, 3)``, a
            rigid motion; None: already in it).
        ball: ``(N, M)`` [m]: each point's distance from the mesh's bounding ball
            (:attr:`MeshData.ball`; positive outside it), a lower bound on its distance
            from the surface where positive.
        evaluate: ``(N, M)`` bool: the points whose distance is wanted; every other point
            must be outside the ball (``ball > 0``).

    Returns:
        ``(N, M)`` [m]: the signed distance where ``evaluate``, ``ball`` elsewhere.

    A point's side is the previous point's when the previous point is farther from the
    surface (its exact distance, or where not evaluated its ball distance) than the chord
    between them (see the module docstring); a point outside the ball is outside; every
    other point gets its winding number.

    Raises:
        ValueError: a point not evaluated lies in the ball.
    """
    chains = np.asarray(chains, float)
    to_mesh = to_mesh or (lambda x: x)
    N, M = chains.shape[:2]
    outside = ball > 0.0
    if np.any(~evaluate & ~outside):
        raise ValueError("a point left out is not outside the mesh's bounding ball")
    u = np.array(ball, float)
    u[evaluate] = unsigned_distance(mesh, to_mesh(chains[evaluate]))
    carried = np.zeros((N, M), bool)
    chord = np.linalg.norm(np.diff(chains, axis=1), axis=-1)
    carried[:, 1:] = u[:, :-1] > chord * (1.0 + 1e-12) + 1e-12
    ask = ~outside & ~carried
    side = np.ones((N, M))
    side[ask] = np.where(inside(mesh, to_mesh(chains[ask])), -1.0, 1.0)
    anchor = outside | ask  # the first point of every chain is one
    last = np.maximum.accumulate(np.where(anchor, np.arange(M)[None, :], 0), axis=1)
    side = np.take_along_axis(side, last, axis=1)
    return np.where(evaluate, side * u, ball)
