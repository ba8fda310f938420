"""Immutable obstacle descriptions: what a scene's ``obstacles:`` list says, in SI units.

Every shape has a ``name`` and a pose ``T_world_shape`` (flat row-major tuple of 16; use
:func:`pose_matrix`). Local frames follow FCL: boxes, spheres and meshes are centred on
their frame origin; cylinders and capsules are centred with their axis along local z.
Collision objects and distance fields are built from these elsewhere
(:mod:`planner.geometry.fcl_objects`, :mod:`planner.nlp.mesh_field`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

Pose = tuple[float, ...]
IDENTITY: Pose = tuple(float(v) for v in np.eye(4).ravel())


def pose_matrix(pose: Pose) -> np.ndarray:
    """``(4, 4)`` transform from a flat 16-tuple."""
    return np.array(pose, dtype=float).reshape(4, 4)


def pose_tuple(T: np.ndarray) -> Pose:
    """Flat 16-tuple from a ``(4, 4)`` transform."""
    return tuple(float(v) for v in np.asarray(T, dtype=float).ravel())


@dataclass(frozen=True)
class Box:
    """Axis-aligned in its frame; ``size`` = full extents ``(x, y, z)`` [m]."""

    name: str
    size: tuple[float, float, float]
    pose: Pose = IDENTITY


@dataclass(frozen=True)
class Sphere:
    name: str
    radius: float
    pose: Pose = IDENTITY


@dataclass(frozen=True)
class Cylinder:
    """``length`` [m] along local z, centred; flat ends."""

    name: str
    radius: float
    length: float
    pose: Pose = IDENTITY


@dataclass(frozen=True)
class Capsule:
    """Straight part of ``length`` [m] along local z, centred; hemispherical caps of
    ``radius`` beyond each end (as FCL)."""

    name: str
    radius: float
    length: float
    pose: Pose = IDENTITY


@dataclass(frozen=True)
class Mesh:
    """A closed triangle mesh in the shape's frame: ``vertices`` ``(V, 3)`` float [m]
    (already scaled) and ``faces`` ``(F, 3)`` int, both read-only; ``source`` is the file it
    came from. Equality and hashing use ``digest`` (SHA-1 of the arrays as float64 and
    int64, computed at construction, also by ``dataclasses.replace``), not the arrays."""

    name: str
    vertices: np.ndarray = field(compare=False, repr=False)
    faces: np.ndarray = field(compare=False, repr=False)
    pose: Pose = IDENTITY
    source: str = ""
    digest: str = field(init=False, default="")

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=float)
        f = np.ascontiguousarray(self.faces, dtype=np.int64)
        object.__setattr__(self, "digest", hashlib.sha1(v.tobytes() + f.tobytes()).hexdigest())

    @classmethod
    def from_arrays(cls, name: str, vertices: np.ndarray, faces: np.ndarray,
                    pose: Pose = IDENTITY, source: str = "") -> Mesh:
        """Copy the arrays, make them read-only (and compute the digest)."""
        v = np.array(vertices, dtype=float).reshape(-1, 3)
        f = np.array(faces, dtype=np.int64).reshape(-1, 3)
        v.flags.writeable = False
        f.flags.writeable = False
        return cls(name, v, f, pose, source)


Shape = Box | Sphere | Cylinder | Capsule | Mesh
