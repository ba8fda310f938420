"""The broad phase: lower bounds on every (capsule, obstacle) distance at once, in NumPy.

Every obstacle sits inside a posed box (:func:`bounding_box` in its local frame, posed by
the shape's ``pose``); a capsule's distance to that box bounds its distance to the
obstacle from below, so FCL's narrow phase runs only on the pairs these bounds cannot rule
out, nearest bound first. (FCL's own AABB tree costs one Python callback per pair visited.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import singledispatch

import numpy as np

from planner.geometry.capsules import ArmCapsules
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Shape, Sphere, pose_matrix

__all__ = ["ObstacleBoxes", "bounding_box"]

#: Subtracted from the broad phase's bounds against rounding [m].
_BOUND_GUARD = 1e-9
#: Points per capsule axis of the broad phase's bound (:meth:`ObstacleBoxes.bounds`).
_BOUND_POINTS = 4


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


@dataclass(frozen=True, eq=False)
class ObstacleBoxes:
    """The obstacles' posed bounding boxes: world rotations ``rot`` ``(J, 3, 3)``, centres
    ``centre`` ``(J, 3)`` [m] and half sizes ``half`` ``(J, 3)`` [m]."""

    rot: np.ndarray
    centre: np.ndarray
    half: np.ndarray

    @classmethod
    def of(cls, shapes: Sequence[Shape]) -> ObstacleBoxes:
        """The posed bounding box of each of ``shapes``, in order."""
        rot, centre, half = [np.zeros((0, 3, 3))], [np.zeros((0, 3))], [np.zeros((0, 3))]
        for shape in shapes:
            T = pose_matrix(shape.pose)
            c, h = bounding_box(shape)
            rot.append(T[None, :3, :3])
            centre.append((T[:3, :3] @ c + T[:3, 3])[None])
            half.append(h[None])
        return cls(np.concatenate(rot), np.concatenate(centre), np.concatenate(half))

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
        return to_box.T - slack[:, None]
