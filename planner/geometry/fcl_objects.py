"""FCL objects built from immutable shapes: obstacles in their poses, and the arm's capsules.

:func:`fcl_geometry` makes an obstacle's FCL geometry in its local frame and
:func:`fcl_transform` its pose; :class:`ArmObjects` keeps the FCL capsules of the arm's
chain between queries (:class:`ChainObjects`, one set per capsule count), sized and posed
only when a query hands a capsule to FCL.
"""

from __future__ import annotations

from functools import singledispatch

import fcl
import numpy as np

from planner.geometry.capsules import ArmCapsules
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Pose, Shape, Sphere, pose_matrix

__all__ = ["ArmObjects", "ChainObjects", "fcl_geometry", "fcl_transform"]


def fcl_transform(pose: Pose) -> fcl.Transform:
    """``fcl.Transform`` of a flat 16-tuple pose; raises ValueError unless rigid."""
    T = pose_matrix(pose)
    R = T[:3, :3]
    if (not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0.0
            or not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0])):
        raise ValueError("pose must be a rigid transform (orthonormal, right-handed)")
    return fcl.Transform(R, T[:3, 3].copy())


@singledispatch
def fcl_geometry(shape: Shape) -> fcl.CollisionGeometry:
    """A new FCL geometry for ``shape``, in its local frame (meshes: ``fcl.BVHModel``)."""
    raise TypeError(f"no FCL geometry for {type(shape).__name__}")


@fcl_geometry.register
def _(shape: Box) -> fcl.CollisionGeometry:
    return fcl.Box(*map(float, shape.size))


@fcl_geometry.register
def _(shape: Sphere) -> fcl.CollisionGeometry:
    return fcl.Sphere(float(shape.radius))


@fcl_geometry.register
def _(shape: Cylinder) -> fcl.CollisionGeometry:
    return fcl.Cylinder(float(shape.radius), float(shape.length))


@fcl_geometry.register
def _(shape: Capsule) -> fcl.CollisionGeometry:
    return fcl.Capsule(float(shape.radius), float(shape.length))


@fcl_geometry.register
def _(shape: Mesh) -> fcl.CollisionGeometry:
    g = fcl.BVHModel()
    g.beginModel(len(shape.vertices), len(shape.faces))
    g.addSubModel(np.ascontiguousarray(shape.vertices), np.ascontiguousarray(shape.faces))
    g.endModel()
    return g


class ChainObjects:
    """FCL capsules of one chain, posed on demand: :meth:`load` takes a chain of as many
    capsules, :meth:`object` sizes and poses a capsule the first time a query needs it."""

    def __init__(self, caps: ArmCapsules) -> None:
        self.geoms = [fcl.Capsule(1.0, 1.0) for _ in range(caps.n_capsules)]
        self.objects = [fcl.CollisionObject(g, fcl.Transform()) for g in self.geoms]
        self.load(caps)

    def load(self, caps: ArmCapsules) -> None:
        """Take ``caps`` (the same number of capsules); no FCL object is touched yet."""
        self._caps = caps
        self._posed = np.zeros(caps.n_capsules, bool)

    def object(self, i: int) -> fcl.CollisionObject:
        """Capsule ``i``'s FCL object, sized and posed to the loaded chain."""
        if not self._posed[i]:
            caps, g = self._caps, self.geoms[i]
            g.radius = float(caps.radii[i])
            g.lz = float(caps.lengths[i])
            g.computeLocalAABB()
            self.objects[i].setTransform(fcl.Transform(caps.rotations[i], caps.centers[i]))
            self._posed[i] = True
        return self.objects[i]


class ArmObjects:
    """Reusable FCL objects of the arm's capsule chain, for many queries in a row.

    :meth:`load` hands the chain to the objects built for that many capsules before, and
    builds them otherwise (kept for the next chain of that size: the chords of a section
    vary with its bend); a query sizes and poses only the capsules it hands to FCL. Every
    query answers exactly as with freshly built objects. Holds FCL state: one per process,
    not thread-safe.
    """

    def __init__(self) -> None:
        self._arms: dict[int, ChainObjects] = {}

    def load(self, caps: ArmCapsules) -> ChainObjects:
        arm = self._arms.get(caps.n_capsules)
        if arm is None:
            arm = self._arms[caps.n_capsules] = ChainObjects(caps)
        else:
            arm.load(caps)
        return arm


def chain_objects(caps: ArmCapsules, arm: ArmObjects | None) -> ChainObjects:
    """The chain's FCL capsules: from ``arm`` when given, else built for this query."""
    return ChainObjects(caps) if arm is None else arm.load(caps)
