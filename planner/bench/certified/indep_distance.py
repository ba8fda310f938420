"""Signed distances [m] from points to the scene's primitives, analytic, for the check.

Negative inside. Every shape is posed by ``(R, p)``: a world point ``x`` is
``R^T (x - p)`` in the shape's frame. In that frame: a sphere of radius ``r`` is
``|x| - r``; a box of half extents ``h`` is ``|max(q, 0)| + min(max_i q_i, 0)`` with
``q = |x| - h``; a cylinder (radius ``r``, length ``L`` along z, flat ends) is the same
box-like combination of ``(rho - r, |z| - L/2)``; a capsule is the distance to its
segment ``z in [-L/2, L/2]`` minus ``r``. A mesh (closed) is measured in its frame by
:mod:`planner.bench.certified.indep_mesh`: FCL's exact distance to its triangles, negative
where the winding number says inside; along a backbone, :func:`chain_signed_distance`
computes the winding number only where the side can change.
"""

from __future__ import annotations

import numpy as np

from planner.bench.certified.indep_mesh import MeshData, mesh_chain_distance, mesh_distance
from planner.bench.certified.indep_scene import Obstacle


def _local(o: Obstacle, points: np.ndarray) -> np.ndarray:
    """``points`` ``(..., 3)`` in ``o``'s frame."""
    return (np.asarray(points, float) - o.p) @ o.R


def _box_like(q: np.ndarray) -> np.ndarray:
    """``|max(q, 0)| + min(max_i q_i, 0)`` over the last axis of ``q``."""
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def signed_distance(o: Obstacle, points: np.ndarray) -> np.ndarray:
    """Signed distance [m] of ``points`` ``(..., 3)`` [m] to ``o``: ``(...)``, < 0 inside.

    Raises:
        ValueError: an unknown kind.
    """
    x = _local(o, points)
    if o.kind == "sphere":
        return np.linalg.norm(x, axis=-1) - o.radius
    if o.kind == "box":
        return _box_like(np.abs(x) - o.size / 2.0)
    if o.kind == "cylinder":
        rho = np.hypot(x[..., 0], x[..., 1])
        q = np.stack([rho - o.radius, np.abs(x[..., 2]) - o.length / 2.0], axis=-1)
        return _box_like(q)
    if o.kind == "capsule":
        z = np.clip(x[..., 2], -o.length / 2.0, o.length / 2.0)
        return np.sqrt(x[..., 0] ** 2 + x[..., 1] ** 2 + (x[..., 2] - z) ** 2) - o.radius
    if o.kind == "mesh":
        return mesh_distance(_mesh(o), x)
    raise ValueError(f"obstacle {o.name!r}: no distance for kind {o.kind!r}")


def _mesh(o: Obstacle) -> MeshData:
    if o.mesh is None:
        raise ValueError(f"mesh obstacle {o.name!r} was read without its file")
    return o.mesh


def chain_signed_distance(o: Obstacle, chains: np.ndarray, reach: np.ndarray | float
                          ) -> np.ndarray:
    """Signed distances [m] from the points of chains ``(N, M, 3)`` [m] (backbones, base
    first: consecutive points are neighbours) to the mesh obstacle ``o``, ``(N, M)``: exact
    where a point comes within ``reach`` [m] (broadcast to ``(N, M)``, positive) of ``o``'s
    bounding ball (:func:`bounding_radius`), elsewhere its distance from that ball (a lower
    bound, at least ``reach``). See
    :func:`planner.bench.certified.indep_mesh.mesh_chain_distance`."""
    chains = np.asarray(chains, float)
    centre, radius = bounding_radius(o)
    ball = np.linalg.norm(chains - centre, axis=-1) - radius
    evaluate = ball < reach
    rows = np.flatnonzero(evaluate.any(axis=1))
    if rows.size:  # only the chains that come near
        ball[rows] = mesh_chain_distance(_mesh(o), chains[rows], ball[rows], evaluate[rows],
                                         lambda x: _local(o, x))
    return ball


def bounding_radius(o: Obstacle) -> tuple[np.ndarray, float]:
    """``(centre (3,), radius)`` [m] of a ball that holds ``o``: a broad phase (a point
    farther than ``radius + c`` from the centre is farther than ``c`` from ``o``)."""
    if o.kind == "sphere":
        return o.p, o.radius
    if o.kind == "box":
        return o.p, float(np.linalg.norm(o.size) / 2.0)
    if o.kind == "cylinder":
        return o.p, float(np.hypot(o.radius, o.length / 2.0))
    if o.kind == "capsule":
        return o.p, o.radius + o.length / 2.0
    if o.kind == "mesh":
        centre, radius = _mesh(o).ball
        return o.p + o.R @ centre, radius
    raise ValueError(f"obstacle {o.name!r}: no bounding ball for kind {o.kind!r}")
