"""The broad phase: lower bounds on every (capsule, obstacle) distance at once, in NumPy.

Every obstacle sits inside a posed box (:func:`bounding_box` in its local frame, posed by
the shape's ``pose``); a capsule's distance to that box bounds its distance to the
obstacle from below, so FCL's narrow phase runs only on the pairs these bounds cannot rule
out, nearest bound first. (FCL's own AABB tree costs one Python callback per pair visited.)
A mesh also lies inside its vertices' convex hull, whose facet planes give a second bound
(:func:`hull_planes`): far tighter than a box for a rounded mesh, so that fewer capsule-mesh
pairs, FCL's dearest, reach the narrow phase.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache, singledispatch

import numpy as np

from planner.geometry.capsules import ArmCapsules
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Shape, Sphere, pose_matrix

__all__ = ["ObstacleBoxes", "bounding_box"]

#: Subtracted from the broad phase's bounds against rounding [m].
_BOUND_GUARD = 1e-9
#: Points per capsule axis of the broad phase's bound (:meth:`ObstacleBoxes.bounds`).
_BOUND_POINTS = 4
#: A mesh's hull bound is computed for the capsules whose box bound is below this [m]:
#: most pairs are farther, and seldom decide a clearance (the box's bound stays theirs).
_HULL_REACH = 0.03


@singledispatch
def bounding_box(shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """A box holding ``shape``, in the shape's local frame: ``(centre (3,), half sizes
    (3,))`` [m] (the broad phase's bound)."""
    raise TypeError(f"no bounding box for {type(shape).__name__}")


@bounding_box.register
def _(shape: Box) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), 0.5 * np.asarray(shape.size, float)


@bounding_box.register
def _(shape: Sphere) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), np.full(3, float(shape.radius))


@bounding_box.register
def _(shape: Cylinder) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), np.array([shape.radius, shape.radius, 0.5 * shape.length], float)


@bounding_box.register
def _(shape: Capsule) -> tuple[np.ndarray, np.ndarray]:
    r = float(shape.radius)
    return np.zeros(3), np.array([r, r, 0.5 * shape.length + r])


@bounding_box.register
def _(shape: Mesh) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


@lru_cache(maxsize=1024)
def hull_planes(mesh: Mesh) -> np.ndarray | None:
    """``(K, 4)`` (read-only): the facet planes ``(n, c)`` of the convex hull of ``mesh``'s
    vertices, in its local frame, with unit outward normals ``n`` and ``n . x + c <= 0``
    inside (coplanar facets' planes once); None where the vertices span no volume. Kept
    per mesh: every judge of a path builds its bounds again."""
    # lazy: scipy.spatial takes ~0.15 s to import, and only meshes need it (trimesh, which
    # loads them, imports it too)
    from scipy.spatial import ConvexHull, QhullError

    try:
        eq = ConvexHull(np.asarray(mesh.vertices, float)).equations
    except (QhullError, ValueError):
        return None
    planes = np.unique(np.round(eq, 12), axis=0)
    planes.flags.writeable = False
    return planes


@dataclass(frozen=True, eq=False)
class ObstacleBoxes:
    """The obstacles' posed bounding boxes: world rotations ``rot`` ``(J, 3, 3)``, centres
    ``centre`` ``(J, 3)`` [m] and half sizes ``half`` ``(J, 3)`` [m]; ``hulls``: of each
    mesh, its index among the obstacles and its hull's planes in world coordinates
    (:func:`hull_planes` posed)."""

    rot: np.ndarray
    centre: np.ndarray
    half: np.ndarray
    hulls: tuple[tuple[int, np.ndarray], ...] = ()

    @classmethod
    def of(cls, shapes: Sequence[Shape]) -> ObstacleBoxes:
        """The posed bounding box of each of ``shapes``, in order, and the posed hull planes
        of its meshes."""
        rot, centre, half = [np.zeros((0, 3, 3))], [np.zeros((0, 3))], [np.zeros((0, 3))]
        hulls = []
        for j, shape in enumerate(shapes):
            T = pose_matrix(shape.pose)
            c, h = bounding_box(shape)
            rot.append(T[None, :3, :3])
            centre.append((T[:3, :3] @ c + T[:3, 3])[None])
            half.append(h[None])
            planes = hull_planes(shape) if isinstance(shape, Mesh) else None
            if planes is not None:
                n = planes[:, :3] @ T[:3, :3].T  # the normals, rotated
                hulls.append((j, np.column_stack([n, planes[:, 3] - n @ T[:3, 3]])))
        return cls(np.concatenate(rot), np.concatenate(centre), np.concatenate(half),
                   tuple(hulls))

    def bounds(self, caps: ArmCapsules) -> np.ndarray:
        """``(n_capsules, n_obstacles)`` lower bounds [m] on each pair's distance, from
        the obstacle's bounding box: a capsule's axis ``a + t (b - a)`` lies within
        ``|b - a| / (2 m)`` of one of the ``m`` points ``t = (2 k + 1) / (2 m)``, so its
        distance to the box is at least theirs minus that (minus the capsule's radius)."""
        n_caps, n_obs = caps.n_capsules, self.rot.shape[0]
        if n_caps == 0 or n_obs == 0:
            return np.zeros((n_caps, n_obs))
        m = _BOUND_POINTS
        t = (2.0 * np.arange(m) + 1.0) / (2.0 * m)
        d = caps.ends - caps.starts
        pts = caps.starts[:, None, :] + t[None, :, None] * d[:, None, :]  # (I, m, 3)
        rel = pts.reshape(1, -1, 3) - self.centre[:, None, :]
        local = np.einsum("jkl,jik->jil", self.rot, rel)  # (J, I m, 3)
        outside = np.maximum(np.abs(local) - self.half[:, None, :], 0.0)
        to_box = np.sqrt((outside * outside).sum(axis=-1)).reshape(n_obs, n_caps, m).min(axis=2)
        slack = np.sqrt((d * d).sum(axis=1)) / (2.0 * m) + caps.radii + _BOUND_GUARD
        out = to_box.T - slack[:, None]
        for j, planes in self.hulls:
            near = out[:, j] < _HULL_REACH
            if near.any():
                out[near, j] = np.maximum(out[near, j], _hull_bound(
                    planes, caps.starts[near], caps.ends[near], caps.radii[near]))
        return out


def _hull_bound(planes: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                radii: np.ndarray) -> np.ndarray:
    """``(I,)`` lower bounds [m] on the distance of each capsule (axis ``starts`` to
    ``ends`` ``(I, 3)`` [m], ``radii`` ``(I,)`` [m]) to a set inside the convex polytope
    ``{x : n . x + c <= 0}`` of ``planes`` ``(K, 4)`` (unit ``n``). A point's distance to
    the polytope is at least its height ``n . x + c`` above any facet plane; along the
    capsule's axis that height is linear, so at least the lower of its two ends'. The
    bound: the largest such height over the planes, less the radius."""
    n, c = planes[:, :3], planes[:, 3]
    height = np.minimum(starts @ n.T, ends @ n.T) + c  # (I, K)
    return height.max(axis=1) - radii - _BOUND_GUARD
