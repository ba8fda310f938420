"""Primitive obstacles as arrays (:class:`Primitives`) and the exact signed distance of
many points to all of them at once (:func:`point_distances`), in NumPy.

Boxes, spheres, cylinders and capsules, posed as :mod:`planner.geometry.shapes` poses them
(flat 16-tuples, :func:`~planner.geometry.shapes.pose_matrix`). The batched judge
(:mod:`planner.geometry.batch`) measures capsules against these arrays; the NLPs' obstacle
slots (:mod:`planner.nlp.slots`) rank the primitives nearest each backbone sample with
:func:`point_distances`. All lengths in metres, points in the world frame.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from planner.geometry.shapes import Box, Capsule, Cylinder, Shape, Sphere, pose_matrix

__all__ = ["BOX", "CAPSULE", "CYLINDER", "SPHERE", "Primitives", "box2_distance",
           "point_distances"]

#: Kind codes of :attr:`Primitives.kind`.
BOX, SPHERE, CYLINDER, CAPSULE = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class Primitives:
    """Primitive obstacles as arrays, in the order given.

    Attributes:
        names: ``(J,)`` obstacle names.
        kind: ``(J,)`` int, :data:`BOX`, :data:`SPHERE`, :data:`CYLINDER` or :data:`CAPSULE`.
        rot: ``(J, 3, 3)`` world rotation of each shape's frame.
        origin: ``(J, 3)`` world position of each shape's frame [m].
        half: ``(J, 3)`` half sizes [m] of a box (others: zero).
        radius: ``(J,)`` radius [m] of a sphere, cylinder or capsule (boxes: zero).
        half_length: ``(J,)`` half the length [m] of a cylinder or capsule along local z.
        source: ``(J,)`` int, each column's place among the shapes given to :meth:`of`.
    """

    names: tuple[str, ...]
    kind: np.ndarray
    rot: np.ndarray
    origin: np.ndarray
    half: np.ndarray
    radius: np.ndarray
    half_length: np.ndarray
    source: np.ndarray

    @classmethod
    def of(cls, shapes: Iterable[Shape]) -> Primitives:
        """The primitives ``shapes`` (Box, Sphere, Cylinder, Capsule), grouped by kind (in
        the order of the kind codes), in the order given within a kind.

        Raises:
            TypeError: a shape is not one of those (a mesh).
        """
        names, kinds, rot, origin, half, radius, half_length = [], [], [], [], [], [], []
        order = {Box: BOX, Sphere: SPHERE, Cylinder: CYLINDER, Capsule: CAPSULE}
        ranked = sorted(enumerate(shapes), key=lambda js: order.get(type(js[1]), -1))
        for _, s in ranked:
            T = pose_matrix(s.pose)
            h, r, hl = np.zeros(3), 0.0, 0.0
            if isinstance(s, Box):
                kind, h = BOX, 0.5 * np.asarray(s.size, float)
            elif isinstance(s, Sphere):
                kind, r = SPHERE, float(s.radius)
            elif isinstance(s, Cylinder):
                kind, r, hl = CYLINDER, float(s.radius), 0.5 * float(s.length)
            elif isinstance(s, Capsule):
                kind, r, hl = CAPSULE, float(s.radius), 0.5 * float(s.length)
            else:
                raise TypeError(f"not a primitive: {type(s).__name__} {s.name!r}")
            names.append(s.name)
            kinds.append(kind)
            rot.append(T[:3, :3])
            origin.append(T[:3, 3])
            half.append(h)
            radius.append(r)
            half_length.append(hl)
        arrays = [np.array(kinds, np.int64), np.array(rot, float).reshape(-1, 3, 3),
                  np.array(origin, float).reshape(-1, 3), np.array(half, float).reshape(-1, 3),
                  np.array(radius, float), np.array(half_length, float),
                  np.array([j for j, _ in ranked], np.int64)]
        for a in arrays:
            a.flags.writeable = False
        return cls(tuple(names), *arrays)

    def __len__(self) -> int:
        return len(self.names)

    def slices(self) -> list[tuple[int, slice]]:
        """``(kind code, columns)`` of every kind present (the kinds are contiguous)."""
        out = []
        for code in (BOX, SPHERE, CYLINDER, CAPSULE):
            cols = np.flatnonzero(self.kind == code)
            if cols.size:
                out.append((code, slice(int(cols[0]), int(cols[-1]) + 1)))
        return out


def box2_distance(x: np.ndarray, y: np.ndarray, hx: np.ndarray, hy: np.ndarray
                  ) -> np.ndarray:
    """Signed distance of 2-D points ``(x, y)`` to the rectangles ``|x| <= hx, |y| <= hy``."""
    dx, dy = np.abs(x) - hx, np.abs(y) - hy
    ox, oy = np.maximum(dx, 0.0), np.maximum(dy, 0.0)
    return np.sqrt(ox * ox + oy * oy) + np.minimum(np.maximum(dx, dy), 0.0)


def point_distances(prims: Primitives, points: np.ndarray) -> np.ndarray:
    """Signed distance [m] of world ``points`` ``(P, 3)`` to every primitive, ``(P, J)``
    (negative inside)."""
    p = np.asarray(points, float).reshape(-1, 3)
    n_j = len(prims)
    # every frame at once: local_j = (p - o_j) R_j = p R_j - o_j R_j, one matrix product
    rot = prims.rot.transpose(1, 0, 2).reshape(3, 3 * n_j)
    shift = np.einsum("jk,jkl->jl", prims.origin, prims.rot).reshape(3 * n_j)
    local = (p @ rot - shift).reshape(-1, n_j, 3)
    out = np.empty((p.shape[0], n_j))
    for code, cols in prims.slices():
        q = local[:, cols]
        if code == BOX:
            d = np.abs(q) - prims.half[cols]
            out[:, cols] = (np.sqrt((np.maximum(d, 0.0) ** 2).sum(axis=-1))
                            + np.minimum(d.max(axis=-1), 0.0))
        elif code == SPHERE:
            out[:, cols] = np.sqrt((q * q).sum(axis=-1)) - prims.radius[cols]
        elif code == CYLINDER:
            rho = np.sqrt(q[..., 0] ** 2 + q[..., 1] ** 2)
            out[:, cols] = box2_distance(rho, q[..., 2], prims.radius[cols],
                                         prims.half_length[cols])
        else:
            hl = prims.half_length[cols]
            z = q[..., 2] - np.clip(q[..., 2], -hl, hl)
            out[:, cols] = (np.sqrt(q[..., 0] ** 2 + q[..., 1] ** 2 + z * z)
                            - prims.radius[cols])
    return out
