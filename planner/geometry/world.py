"""The collision world: FCL objects built from immutable obstacle descriptions.

:class:`CollisionWorld` is a per-process workspace made from :mod:`planner.geometry.shapes`
shapes (never stored in them): one FCL object per obstacle, posed by its ``pose``. The
broad phase is NumPy, over every (capsule, obstacle) pair at once: a capsule's distance to
the obstacle's posed bounding box bounds the pair's distance from below, and FCL's narrow
phase runs only on the pairs these bounds cannot rule out, nearest bound first. (FCL's own
AABB tree, one Python callback per pair, visited ~21 pairs per section query on
cluttered-reach: its straight-line check made 961 distance and 487 collision calls, now 76
and 0.) The arm is the capsule chain of
:mod:`planner.geometry.capsules` (it contains the true tube; distances to it are at most
``distance_slack = 2 * max_inflation`` smaller than the tube's, never larger).

Measured with python-fcl 0.7 (each is a test in ``tests/planner/test_collision.py``):

- Unsigned ``fcl.distance`` of overlapping shapes returns ``-1`` (a placeholder), except
  capsule-capsule; ``DistanceRequest(enable_signed_distance=True)`` gives minus the
  penetration depth for primitive pairs (EPA, ~1e-6 m), but still ``-1`` for a mesh.
- A mesh (``BVHModel``) is a surface without inside: a capsule wholly inside a closed mesh
  reports no collision and a positive distance. Containment is caught here by the
  generalised winding number of one axis point of every capsule whose box meets the mesh's
  box: a capsule that crosses no triangle is either wholly inside or wholly outside.
- Shape-mesh ``nearest_points`` come in the order (mesh, shape) whatever the argument
  order (sphere-mesh even in local frames); witness points are therefore assigned by
  geometry (the arm's is the one on the capsule's surface), never by position in the list.
- Capsule-box and capsule-cylinder distances (GJK) overestimate by up to ~3.5e-4 m
  (largest seen over 3000 random cases with r = 0.02 m; capsule-mesh ~1e-5 m), which is
  not conservative. With ``refine=True`` (default) every pair within
  ``max(1e-3, 1 %)`` of the best is re-evaluated exactly in NumPy
  (:func:`planner.geometry.sdf.segment_distance`); sphere and capsule pairs are exact in FCL.
- Continuous collision (``fcl.continuousCollide``) only models pure translation, so it is
  not used: arcs sweep non-linearly.

Penetration: for primitives, minus FCL's signed distance (the translational penetration
depth). For meshes, NumPy: the deepest point of the capsule,
``max over axis points p of (depth(p) + r)``, found by sampling the axis at spacing ``<=
mesh_depth_spacing`` and polishing the best sample by golden-section search within its
bracket (a local search: exact when the deepest point's basin is wider than the spacing,
else within half the spacing); it is a lower bound on the translational depth, exact for a
ball in a convex mesh.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import singledispatch

import fcl
import numpy as np
import trimesh

from kinematics.robot import Robot
from planner.geometry.capsules import DEFAULT_TOLERANCE, ArmCapsules, arm_capsules
from planner.geometry.sdf import (
    closest_points_on_triangles,
    closest_surface_points,
    golden_min,
    inside_mesh,
    segment_distance,
    signed_distance,
    to_local,
)
from planner.geometry.shapes import Box, Capsule, Cylinder, Mesh, Pose, Shape, Sphere, pose_matrix

logger = logging.getLogger(__name__)

__all__ = [
    "AXIS_SAMPLE_SPACING",
    "ArmObjects",
    "Clearance",
    "CollisionCheck",
    "CollisionWorld",
    "LazyClearance",
    "Overlap",
    "OverlapKind",
    "fcl_geometry",
    "fcl_transform",
    "refine_window",
]


def _outward_normal(shape: Shape, p: np.ndarray, axis: np.ndarray, h: float = 1e-7
                    ) -> np.ndarray:
    """Unit gradient of the signed distance of ``shape`` at world point ``p`` (3,) by
    central differences. Where it vanishes (a sphere's centre, a medial point) any
    direction normal to the capsule ``axis`` (3,) separates as well as any other: use one."""
    steps = h * np.eye(3)
    grad = (signed_distance(shape, p + steps) - signed_distance(shape, p - steps)) / (2 * h)
    norm = float(np.linalg.norm(grad))
    if norm > 0.5:
        return grad / norm
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    ortho = np.cross(axis, helper)
    return ortho / np.linalg.norm(ortho)


# ---- results ----

class OverlapKind(enum.StrEnum):
    """How a capsule meets an obstacle: crossing its surface, or wholly inside a mesh."""

    SURFACE = "surface"
    CONTAINED = "contained"


@dataclass(frozen=True)
class Overlap:
    """Capsule ``capsule`` of section ``section`` (0-based) overlaps obstacle ``obstacle``."""

    obstacle: str
    section: int
    capsule: int
    kind: OverlapKind


@dataclass(frozen=True)
class CollisionCheck:
    """Every overlapping (capsule, obstacle) pair; true when there is any.

    ``max_inflation`` [m] is the capsule chain's radius inflation (its conservatism).
    """

    overlaps: tuple[Overlap, ...]
    max_inflation: float

    def __bool__(self) -> bool:
        return bool(self.overlaps)

    @property
    def colliding(self) -> bool:
        return bool(self.overlaps)

    @property
    def obstacles(self) -> tuple[str, ...]:
        """Names of the obstacles hit, sorted."""
        return tuple(sorted({o.obstacle for o in self.overlaps}))

    @property
    def sections(self) -> tuple[int, ...]:
        """0-based indices of the sections that hit something, sorted."""
        return tuple(sorted({o.section for o in self.overlaps}))


@dataclass(frozen=True)
class Clearance:
    """Smallest signed distance between the arm's capsules and the world.

    Attributes:
        distance: [m]; negative when overlapping (minus the penetration depth), ``inf``
            for an empty world.
        obstacle, section, capsule: the nearest (or deepest) pair; None for an empty world.
        point_arm, point_obstacle: ``(3,)`` world witness points [m]:
            ``|point_arm - point_obstacle| = |distance|``; when overlapping, translating the
            arm by ``point_obstacle - point_arm`` separates the pair.
        max_inflation: the chain's radius inflation [m]; the distance to the true tube lies
            in ``[distance, distance + 2 max_inflation]`` (for separated shapes).
    """

    distance: float
    obstacle: str | None
    section: int | None
    capsule: int | None
    point_arm: np.ndarray = field(compare=False)
    point_obstacle: np.ndarray = field(compare=False)
    max_inflation: float = 0.0

    @property
    def in_collision(self) -> bool:
        return self.distance < 0.0

    @property
    def penetration_depth(self) -> float:
        """``max(0, -distance)`` [m]."""
        return max(0.0, -self.distance)

    @property
    def distance_slack(self) -> float:
        """``2 * max_inflation`` [m]: the most the capsules can underestimate the distance."""
        return 2.0 * self.max_inflation


def _clearance(d: float, obstacle: str | None, section: int | None, capsule: int | None,
               p_arm: np.ndarray, p_obs: np.ndarray, inflation: float) -> Clearance:
    p_arm, p_obs = np.array(p_arm, float), np.array(p_obs, float)
    p_arm.flags.writeable = p_obs.flags.writeable = False
    return Clearance(float(d), obstacle, section, capsule, p_arm, p_obs, inflation)


# ---- FCL objects ----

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


#: A pair's result: (signed distance [m], capsule, obstacle, arm witness, obstacle witness).
_Pair = tuple[float, int, int, np.ndarray, np.ndarray]


class _Arm:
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
        self._arms: dict[int, _Arm] = {}

    def load(self, caps: ArmCapsules) -> _Arm:
        arm = self._arms.get(caps.n_capsules)
        if arm is None:
            arm = self._arms[caps.n_capsules] = _Arm(caps)
        else:
            arm.load(caps)
        return arm


def _axis_distance(caps: ArmCapsules, i: int, p: np.ndarray) -> float:
    """Distance [m] from point ``p`` to capsule ``i``'s axis segment."""
    a, b = caps.starts[i], caps.ends[i]
    d = b - a
    dd = float(d @ d)
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((p - a) @ d) / dd))
    return float(np.linalg.norm(p - (a + t * d)))


def _pair_order(pair: _Pair) -> tuple[float, int, int]:
    """Sort key of pair results: distance, then (capsule, obstacle), so that the nearest
    pair does not depend on the order in which the pairs were visited."""
    return pair[0], pair[1], pair[2]


#: FCL is exact for these obstacle types (capsule pairs): never re-evaluated.
_EXACT_IN_FCL = (Sphere, Capsule)


def refine_window(d: float) -> float:
    """``max(1e-3, 1 % |d|)`` [m]: the pairs within this of FCL's best distance ``d`` are
    re-evaluated exactly; it also bounds how far the refined answer is from ``d``."""
    return max(1e-3, 0.01 * abs(d))


#: Axis sample spacing [m] of the lower bound of a cylinder pair
#: (:meth:`CollisionWorld.lazy_clearance`); the bound is within half of it of the exact
#: distance, usually far closer.
AXIS_SAMPLE_SPACING = 2e-4
#: Most samples along one capsule axis for that bound.
_MAX_AXIS_SAMPLES = 4097


class LazyClearance:
    """A clearance whose exact refinement is deferred (:meth:`CollisionWorld.lazy_clearance`).

    ``lower`` [m] is a lower bound on the refined distance; :meth:`exact` computes (once)
    and returns the refined :class:`Clearance`, the same as ``capsule_clearance``.
    """

    __slots__ = ("_compute", "_exact", "lower")

    def __init__(self, lower: float, compute) -> None:
        self.lower = float(lower)
        self._compute, self._exact = compute, None

    @classmethod
    def final(cls, clearance: Clearance) -> LazyClearance:
        lazy = cls(clearance.distance, None)
        lazy._exact = clearance
        return lazy

    @property
    def resolved(self) -> bool:
        return self._exact is not None

    def exact(self) -> Clearance:
        if self._exact is None:
            self._exact = self._compute()
            self._compute = None
            self.lower = self._exact.distance
        return self._exact


def _sampled_lower_bound(shape: Shape, a: np.ndarray, b: np.ndarray, r: np.ndarray) -> float:
    """Lower bound [m] on ``min_k (min_t f_k(t) - r_k)``, ``f_k(t) = sd(a_k + t (b_k - a_k))``
    for a box or cylinder ``shape`` (``sd``: :func:`planner.geometry.sdf.signed_distance`).

    ``f_k`` is sampled at spacing ``h <= AXIS_SAMPLE_SPACING``. Between two samples it lies
    above four lines: the Lipschitz cones of both samples (``sd`` is 1-Lipschitz, so
    ``|f_k'| <= |b_k - a_k|``) and, ``sd`` of a convex solid being convex, the extensions of
    the neighbouring secants. The smallest value of their upper envelope on the interval
    (at an end or where two lines cross) bounds ``f_k`` there from below, so the result is
    rigorous, and at most ``h / 2`` below the exact value (the cones alone give that).
    """
    length = np.linalg.norm(b - a, axis=1)
    m = int(min(_MAX_AXIS_SAMPLES,
                max(3, math.ceil(float(length.max()) / AXIS_SAMPLE_SPACING) + 1)))
    t = np.linspace(0.0, 1.0, m)
    pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
    f = signed_distance(shape, pts.reshape(-1, 3)).reshape(a.shape[0], m)
    h = t[1]  # in t: every interval [t_k, t_k + h], local coordinate u in [0, h]
    # f_k is convex: its minimum lies within one spacing of its smallest sample. Bound the
    # intervals around that sample (one more on each side, against rounding in the argmin).
    k = np.clip(f.argmin(axis=1)[:, None] + np.arange(-2, 2)[None], 0, m - 2)  # (K, 4)

    rows = np.arange(f.shape[0])[:, None]

    def at(j: np.ndarray) -> np.ndarray:
        return f[rows, np.clip(j, 0, m - 1)]

    f0, f1 = at(k), at(k + 1)
    lip = np.broadcast_to(length[:, None], k.shape)
    # Lines as (value at u = 0, slope): the cones of both samples, the secant of the
    # interval before extended forward and of the interval after extended backward (a
    # cone where there is no such interval).
    s_left = np.where(k >= 1, (f0 - at(k - 1)) / h, -lip)
    s_right = np.where(k + 2 <= m - 1, (at(k + 2) - f1) / h, lip)
    c = np.stack([f0, f1 - lip * h, f0, f1 - s_right * h])  # (4, K, 4)
    g = np.stack([-lip, lip, s_left, s_right])
    i, j = np.triu_indices(4, 1)
    ds = g[i] - g[j]
    cross = np.divide(c[j] - c[i], ds, out=np.zeros(ds.shape), where=ds != 0.0)
    u = np.concatenate([np.zeros((1, *k.shape)), np.full((1, *k.shape), h),
                        np.clip(cross, 0.0, h)])  # (8, K, 4): ends and crossings
    envelope = (c[None] + g[None] * u[:, None]).max(axis=1)  # (8, K, 4)
    low = envelope.min(axis=(0, 2)) - r
    return float(low.min()) - 1e-12 * (1.0 + float(np.abs(f).max()))  # rounding guard


# ---- the world ----

@singledispatch
def _bounding_box(shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """A box holding ``shape``, in the shape's local frame: ``(centre (3,), half sizes
    (3,))`` [m] (the broad phase's bound)."""
    raise TypeError(f"no bounding box for {type(shape).__name__}")


@_bounding_box.register
def _(shape: Box) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), 0.5 * np.asarray(shape.size, float)


@_bounding_box.register
def _(shape: Sphere) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), np.full(3, float(shape.radius))


@_bounding_box.register
def _(shape: Cylinder) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(3), np.array([shape.radius, shape.radius, 0.5 * shape.length], float)


@_bounding_box.register
def _(shape: Capsule) -> tuple[np.ndarray, np.ndarray]:
    r = float(shape.radius)
    return np.zeros(3), np.array([r, r, 0.5 * shape.length + r])


@_bounding_box.register
def _(shape: Mesh) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = shape.vertices.min(axis=0), shape.vertices.max(axis=0)
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


#: Subtracted from the broad phase's bounds against rounding [m].
_BOUND_GUARD = 1e-9
#: Points per capsule axis of the broad phase's bound (:meth:`CollisionWorld._bounds`).
_BOUND_POINTS = 4


class CollisionWorld:
    """FCL objects of a scene's obstacles and the arm-vs-world queries.

    Build with :meth:`from_shapes`. Holds FCL state: make one per process, do not pickle.
    """

    def __init__(self, shapes: Iterable[Shape]) -> None:
        self.shapes: tuple[Shape, ...] = tuple(shapes)
        names = [s.name for s in self.shapes]
        if len(set(names)) != len(names):
            raise ValueError(f"obstacle names must be unique, got {names}")
        self._geoms = [fcl_geometry(s) for s in self.shapes]
        self._objects = [fcl.CollisionObject(g, fcl_transform(s.pose))
                         for g, s in zip(self._geoms, self.shapes, strict=True)]
        self._by_name = {s.name: j for j, s in enumerate(self.shapes)}
        # The broad phase: every obstacle inside a posed box (world rotation, centre, half
        # sizes), so that a capsule's distance to the box bounds its distance to the
        # obstacle from below.
        rot, centre, half = [np.zeros((0, 3, 3))], [np.zeros((0, 3))], [np.zeros((0, 3))]
        for shape in self.shapes:
            T = pose_matrix(shape.pose)
            c, h = _bounding_box(shape)
            rot.append(T[None, :3, :3])
            centre.append((T[:3, :3] @ c + T[:3, 3])[None])
            half.append(h[None])
        self._box_rot, self._box_centre, self._box_half = (
            np.concatenate(rot), np.concatenate(centre), np.concatenate(half))
        # Per mesh: local triangles (F, 3, 3) and the world AABB of its vertices.
        self._meshes: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        for j, s in enumerate(self.shapes):
            if isinstance(s, Mesh):
                if not trimesh.Trimesh(s.vertices, s.faces, process=False).is_watertight:
                    logger.warning("mesh %r is not closed: its inside (containment, "
                                   "penetration depth) is unreliable", s.name)
                T = pose_matrix(s.pose)
                v = s.vertices @ T[:3, :3].T + T[:3, 3]
                self._meshes[j] = (s.vertices[s.faces], v.min(axis=0), v.max(axis=0))

    @classmethod
    def from_shapes(cls, shapes: Iterable[Shape]) -> CollisionWorld:
        """The world of ``shapes`` (Box, Sphere, Cylinder, Capsule, Mesh; unique names)."""
        return cls(shapes)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.shapes)

    def __len__(self) -> int:
        return len(self.shapes)

    # ---- configuration-level queries ----
    def in_collision(self, robot: Robot, q: np.ndarray, *,
                     tolerance: float = DEFAULT_TOLERANCE) -> CollisionCheck:
        """Which obstacles and sections the arm at ``q`` ``(n_sections, 3)`` overlaps.

        ``tolerance`` [m] bounds the capsule chain's radius inflation ``sigma`` (see
        :mod:`planner.geometry.capsules`): the check is conservative, it may report an overlap
        while the true tube is up to ``2 sigma`` away, never miss one.
        """
        return self.capsule_collisions(arm_capsules(robot, q, tolerance))

    def min_distance(self, robot: Robot, q: np.ndarray, *,
                     tolerance: float = DEFAULT_TOLERANCE, refine: bool = True) -> Clearance:
        """Smallest signed distance [m] between the arm at ``q`` and any obstacle."""
        return self.capsule_clearance(arm_capsules(robot, q, tolerance), refine=refine)

    # ---- capsule-level queries ----
    def capsule_collisions(self, caps: ArmCapsules) -> CollisionCheck:
        """Every overlapping (capsule, obstacle) pair: FCL's narrow phase, plus the
        winding-number containment test for meshes."""
        return self._collisions(caps, _Arm(caps), self._bounds(caps))

    def _bounds(self, caps: ArmCapsules) -> np.ndarray:
        """``(n_capsules, n_obstacles)`` lower bounds [m] on each pair's distance, from
        the obstacle's bounding box: a capsule's axis ``a + t (b - a)`` lies within
        ``|b - a| / (2 m)`` of one of the ``m`` points ``t = (2 k + 1) / (2 m)``, so its
        distance to the box is at least theirs minus that (minus the capsule's radius)."""
        n_caps, n_obs = caps.n_capsules, len(self.shapes)
        if n_caps == 0 or n_obs == 0:
            return np.zeros((n_caps, n_obs))
        m = _BOUND_POINTS
        t = (2.0 * np.arange(m) + 1.0) / (2.0 * m)
        d = caps.ends - caps.starts
        pts = caps.starts[:, None, :] + t[None, :, None] * d[:, None, :]  # (I, m, 3)
        rel = pts.reshape(1, -1, 3) - self._box_centre[:, None, :]
        local = np.einsum("jkl,jik->jil", self._box_rot, rel)  # (J, I m, 3)
        outside = np.maximum(np.abs(local) - self._box_half[:, None, :], 0.0)
        to_box = np.sqrt((outside * outside).sum(axis=-1)).reshape(n_obs, n_caps, m).min(axis=2)
        slack = np.sqrt((d * d).sum(axis=1)) / (2.0 * m) + caps.radii + _BOUND_GUARD
        return to_box.T - slack[:, None]

    def _collisions(self, caps: ArmCapsules, arm: _Arm, bounds: np.ndarray,
                    asked: np.ndarray | None = None) -> CollisionCheck:
        """Overlaps of the capsules (only those ``asked``, a mask, when given)."""
        pairs = self._surface_pairs(arm, bounds)
        overlaps = [(i, j, OverlapKind.SURFACE) for i, j in sorted(pairs)]
        overlaps += [(i, j, OverlapKind.CONTAINED)
                     for i, j in self._contained(caps, pairs, asked)]
        overlaps.sort(key=lambda o: (o[0], o[1]))
        return CollisionCheck(tuple(Overlap(self.shapes[j].name, int(caps.sections[i]), i, kind)
                                    for i, j, kind in overlaps), caps.max_inflation)

    def capsule_clearance(self, caps: ArmCapsules, *, refine: bool = True,
                          mesh_depth_spacing: float | None = None,
                          arm: ArmObjects | None = None, depth: bool = True) -> Clearance:
        """Smallest signed distance between the capsules and the world.

        Args:
            caps: the arm's capsule chain.
            refine: re-evaluate near-minimal separated pairs exactly (see module notes).
            mesh_depth_spacing: axis sample spacing [m] for mesh penetration depth;
                default ``caps.tolerance``.
            arm: reusable FCL objects for the chain (same answer, no rebuild per call).
            depth: measure the penetration depth of an overlap (~20 ms for a box); False
                (with ``refine=False`` only) reports an overlap as distance ``-inf`` at
                its first overlapping pair, for a caller that only needs to know.

        Raises:
            ValueError: ``depth=False`` with ``refine=True``.
        """
        if refine and not depth:
            raise ValueError("depth=False needs refine=False")
        if not refine:
            if not self.shapes or caps.n_capsules == 0:
                return self._empty(caps)
            fcl_arm = _Arm(caps) if arm is None else arm.load(caps)
            bounds = self._bounds(caps)
            check = self._collisions(caps, fcl_arm, bounds)
            if check and not depth:
                hit = check.overlaps[0]
                nan = np.full(3, np.nan)
                return _clearance(-math.inf, hit.obstacle, hit.section, hit.capsule, nan, nan,
                                  caps.max_inflation)
            if check:
                return self._deepest(caps, fcl_arm, check.overlaps, mesh_depth_spacing)
            return self._as_clearance(caps, self._separation(caps, fcl_arm, bounds, False))
        return self.lazy_clearance(caps, mesh_depth_spacing=mesh_depth_spacing,
                                   arm=arm).exact()

    def lazy_clearance(self, caps: ArmCapsules, *, mesh_depth_spacing: float | None = None,
                       arm: ArmObjects | None = None) -> LazyClearance:
        """:meth:`capsule_clearance` (refined) with the exact re-evaluation deferred.

        Runs the broad phase (:meth:`_bounds`) and FCL's narrow phase now; overlaps
        (penetration depth) and worlds whose near pairs are all exact in FCL are final at
        once. Otherwise the refined
        answer is computed on the first :meth:`LazyClearance.exact` (it equals
        ``capsule_clearance(caps)``) and ``lower`` bounds it from below: FCL's distances of
        sphere and capsule pairs (exact), near box pairs exactly (closed form), for each near
        cylinder pair the smallest the sampled bound of :func:`_sampled_lower_bound`
        (rigorous: the signed distance is convex and 1-Lipschitz), and for near mesh pairs
        FCL's distance minus :func:`refine_window` (FCL's capsule-mesh error, ~1e-5 m, is far
        inside it). So ``lower`` is within ``AXIS_SAMPLE_SPACING / 2`` of the exact value
        when no mesh is near, and exact when only boxes, spheres and capsules are.
        """
        everything = np.arange(caps.n_capsules)
        return self._lazy(caps, [everything], mesh_depth_spacing, arm)[0]

    def section_clearances(self, caps: ArmCapsules, sections: Iterable[int], *,
                           mesh_depth_spacing: float | None = None,
                           arm: ArmObjects | None = None) -> tuple[LazyClearance, ...]:
        """:meth:`lazy_clearance` of each of the 0-based ``sections`` on its own, in one
        query: one broad phase and one collision test for the chain, the chain's FCL
        objects posed once, FCL's distances per section, the exact box distances of every
        section's near pairs in one call per box.

        Each answer is ``lazy_clearance(caps.section(k))``'s (the same lower bound, and the
        same exact clearance) except that its capsule index counts in ``caps``. With it,
        :func:`planner.verification.judge.verify` of cluttered-reach's straight-line plan (15
        samples of 3 sections) took 20-22 ms against 26-29 ms with a query per section
        (interleaved runs).
        """
        groups = [np.flatnonzero(caps.sections == k) for k in sections]
        return self._lazy(caps, groups, mesh_depth_spacing, arm)

    def _lazy(self, caps: ArmCapsules, groups: list[np.ndarray],
              mesh_depth_spacing: float | None, arm: ArmObjects | None
              ) -> tuple[LazyClearance, ...]:
        """The lazy clearance of each group of capsule indices ``groups`` (increasing)."""
        if not self.shapes or caps.n_capsules == 0:
            return tuple(LazyClearance.final(self._empty(caps)) for _ in groups)
        fcl_arm = _Arm(caps) if arm is None else arm.load(caps)
        bounds = self._bounds(caps)
        asked = np.zeros(caps.n_capsules, bool)
        for g in groups:
            asked[g] = True
        bounds[~asked] = math.inf  # capsules no group asks about never reach FCL
        check = self._collisions(caps, fcl_arm, bounds, asked)
        out: list[LazyClearance | None] = [None] * len(groups)
        pending: list[tuple[int, list[_Pair], list[tuple[int, int]]]] = []
        for n, g in enumerate(groups):
            members = set(g.tolist())
            hits = [o for o in check.overlaps if o.capsule in members]
            if g.size == 0:
                out[n] = LazyClearance.final(self._empty(caps))
            elif hits:
                out[n] = LazyClearance.final(self._deepest(caps, fcl_arm, hits,
                                                           mesh_depth_spacing))
            else:
                records = self._distance_records(fcl_arm, bounds[g], True, g)
                near = self._near_pairs(records)
                if near:
                    pending.append((n, records, near))
                else:  # the refinement would keep FCL's (exact) best
                    out[n] = LazyClearance.final(self._as_clearance(
                        caps, self._refine(caps, records)))
        boxes = self._box_distances(caps, [near for _, _, near in pending])
        for n, records, near in pending:
            out[n] = LazyClearance(
                self._lower_bound(caps, records, near, boxes),
                lambda records=records: self._as_clearance(
                    caps, self._refine(caps, records, boxes)))
        return tuple(out)

    def _box_distances(self, caps: ArmCapsules, nears: list[list[tuple[int, int]]]
                       ) -> dict[tuple[int, int], tuple[float, float]]:
        """``(distance [m], segment fraction of the nearest point)`` of every (capsule,
        box) pair in ``nears``, exactly (:func:`planner.geometry.sdf.segment_distance`, one call per
        box): the lower bound's and, when refined, :meth:`_exact`'s."""
        by_box: dict[int, list[int]] = {}
        for i, j in sorted({pair for near in nears for pair in near}):
            if isinstance(self.shapes[j], Box):
                by_box.setdefault(j, []).append(i)
        out: dict[tuple[int, int], tuple[float, float]] = {}
        for j, idx in by_box.items():
            ix = np.array(idx)
            d, t = segment_distance(self.shapes[j], caps.starts[ix], caps.ends[ix])
            pairs = zip((d - caps.radii[ix]).tolist(), t.tolist(), strict=True)
            out.update(zip(((i, j) for i in idx), pairs, strict=True))
        return out

    def _lower_bound(self, caps: ArmCapsules, records: list[_Pair],
                     near: list[tuple[int, int]],
                     boxes: dict[tuple[int, int], tuple[float, float]]) -> float:
        """Lower bound on what :meth:`_refine` returns: FCL's exact pairs as they are,
        boxes exactly (``boxes``, from :meth:`_box_distances`), sampled bounds for
        cylinders, FCL's mesh distances minus the window."""
        lows = [r[0] for r in records if isinstance(self.shapes[r[2]], _EXACT_IN_FCL)]
        best = min(r[0] for r in records)
        fcl_d = {(i, j): d for d, i, j, _, _ in records}
        by_shape: dict[int, list[int]] = {}
        for i, j in near:
            by_shape.setdefault(j, []).append(i)
        for j, idx in by_shape.items():
            shape = self.shapes[j]
            if isinstance(shape, Box):  # exact, in closed form: as cheap as a bound
                lows.append(min(boxes[i, j][0] for i in idx))
            elif isinstance(shape, Cylinder):
                ix = np.array(idx)
                lows.append(_sampled_lower_bound(shape, caps.starts[ix], caps.ends[ix],
                                                 caps.radii[ix]))
            else:  # meshes: FCL's error (~1e-5 m) is far inside the window
                lows.append(min(fcl_d[i, j] for i in idx) - refine_window(best))
        return min(lows)

    def _empty(self, caps: ArmCapsules) -> Clearance:
        nan = np.full(3, np.nan)
        return _clearance(math.inf, None, None, None, nan, nan, caps.max_inflation)

    def _as_clearance(self, caps: ArmCapsules, best: _Pair) -> Clearance:
        d, i, j, p_arm, p_obs = best
        return _clearance(d, self.shapes[j].name, int(caps.sections[i]), i, p_arm, p_obs,
                          caps.max_inflation)

    def _deepest(self, caps: ArmCapsules, arm: _Arm, overlaps: Iterable[Overlap],
                 mesh_depth_spacing: float | None) -> Clearance:
        spacing = caps.tolerance if mesh_depth_spacing is None else mesh_depth_spacing
        best = min((self._penetration(caps, arm, o.capsule, self._by_name[o.obstacle],
                                      spacing) for o in overlaps),
                   key=lambda r: r[0])
        return self._as_clearance(caps, best)

    # ---- internals ----
    def _surface_pairs(self, arm: _Arm, bounds: np.ndarray) -> set[tuple[int, int]]:
        """(capsule, obstacle) pairs whose solids or mesh surfaces intersect: FCL's narrow
        phase on every pair whose bounding box the capsule meets."""
        request = fcl.CollisionRequest(num_max_contacts=1, enable_contact=True)
        pairs: set[tuple[int, int]] = set()
        for i, j in zip(*np.nonzero(bounds <= 0.0), strict=True):
            result = fcl.CollisionResult()
            if fcl.collide(self._objects[j], arm.object(int(i)), request, result) \
                    and result.contacts:
                pairs.add((int(i), int(j)))
        return pairs

    def _contained(self, caps: ArmCapsules, surface: set[tuple[int, int]],
                   asked: np.ndarray | None = None) -> list[tuple[int, int]]:
        """(capsule, mesh) pairs where the capsule (one of those ``asked``, a mask, when
        given) lies wholly inside the mesh: no surface crossing and one axis point inside
        (winding number)."""
        out = []
        lo, hi = caps.aabbs()
        for j, (tri, m_lo, m_hi) in self._meshes.items():
            near = np.all((lo <= m_hi) & (hi >= m_lo), axis=1)
            if asked is not None:
                near &= asked
            cand = [i for i in np.flatnonzero(near) if (i, j) not in surface]
            if cand:
                inside = inside_mesh(tri, to_local(self.shapes[j], caps.starts[cand]))
                out += [(int(i), j) for i in np.asarray(cand)[inside]]
        return out

    def _penetration(self, caps: ArmCapsules, arm: _Arm, i: int, j: int,
                     spacing: float) -> _Pair:
        """Signed distance (<= 0) and witnesses of an overlapping pair."""
        shape = self.shapes[j]
        if isinstance(shape, Mesh):
            return self._mesh_penetration(caps, i, j, spacing)
        # NumPy, not FCL's signed distance: its EPA never returns for a capsule whose axis
        # passes through a sphere's centre (measured with python-fcl 0.7). For a convex
        # primitive, the capsule's depth is ``r - min_t sd(a + t (b - a))`` (the signed
        # distance along the axis is convex), pushed out along the obstacle's normal.
        a, b, r = caps.starts[i], caps.ends[i], float(caps.radii[i])
        d, t = segment_distance(shape, a[None], b[None])
        p = a + t[0] * (b - a)
        normal = _outward_normal(shape, p, b - a)
        depth_point = p - r * normal
        surface = p - float(d[0]) * normal
        return min(float(d[0]) - r, 0.0), i, j, depth_point, surface

    def _mesh_penetration(self, caps: ArmCapsules, i: int, j: int, spacing: float
                          ) -> _Pair:
        shape = self.shapes[j]
        tri = self._meshes[j][0]
        a, b, r = caps.starts[i], caps.ends[i], float(caps.radii[i])
        n = max(2, math.ceil(float(np.linalg.norm(b - a)) / spacing) + 1)
        t = np.linspace(0.0, 1.0, n)
        a_loc, b_loc = to_local(shape, np.stack([a, b]))

        def sdf(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            p = a_loc + t[:, None] * (b_loc - a_loc)
            dist, near = closest_points_on_triangles(tri, p)
            return np.where(inside_mesh(tri, p), -dist, dist), p, near

        k = int(sdf(t)[0].argmin())
        # Polish inside the best sample's bracket (a local minimum of the signed distance).
        lo, hi = t[max(k - 1, 0)], t[min(k + 1, n - 1)]
        t_best, _ = golden_min(lambda x: sdf(lo + x * (hi - lo))[0], 1, iterations=40)
        sd, p, near = sdf(lo + t_best * (hi - lo))
        u = near[0] - p[0]
        nu = float(np.linalg.norm(u))
        u = u / nu if nu > 0.0 else np.array([1.0, 0.0, 0.0])
        into = -u if sd[0] < 0.0 else u  # from the axis point toward the deepest arm point
        T = pose_matrix(shape.pose)
        p_arm = T[:3, :3] @ (p[0] + r * into) + T[:3, 3]
        p_obs = T[:3, :3] @ near[0] + T[:3, 3]
        return min(float(sd[0]) - r, 0.0), i, j, p_arm, p_obs

    def _assign(self, caps: ArmCapsules, i: int, p: np.ndarray,
                q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Order FCL's two nearest points as (arm, obstacle): the arm's lies on capsule
        ``i``'s surface (FCL's order depends on the pair's types)."""
        r = float(caps.radii[i])
        if abs(_axis_distance(caps, i, p) - r) <= abs(_axis_distance(caps, i, q) - r):
            return np.asarray(p, float), np.asarray(q, float)
        return np.asarray(q, float), np.asarray(p, float)

    def _separation(self, caps: ArmCapsules, arm: _Arm, bounds: np.ndarray, refine: bool
                    ) -> _Pair:
        """Nearest separated pair: the broad phase + FCL's distances, optionally refined."""
        records = self._distance_records(arm, bounds, refine)
        if not refine:
            d, i, j, p, q = min(records, key=_pair_order)
            return (d, i, j, *self._assign(caps, i, p, q))
        return self._refine(caps, records)

    def _distance_records(self, arm: _Arm, bounds: np.ndarray, refine: bool,
                          rows: np.ndarray | None = None) -> list[_Pair]:
        """FCL's distance and witnesses of every pair the broad phase cannot rule out.

        The pairs are visited by increasing lower bound (``bounds``, see :meth:`_bounds`);
        the visit stops at the first bound above the best distance so far (plus the near-
        pair window with ``refine``): every pair left is farther than that, so the best
        pair and every pair within the window of it are among the records. ``rows``: the
        capsule index of each row of ``bounds`` (increasing; default the row itself)."""
        request = fcl.DistanceRequest(enable_nearest_points=True)
        records: list[_Pair] = []
        best = math.inf
        n_obs = bounds.shape[1]
        flat = bounds.ravel()
        for k in np.argsort(flat, kind="stable"):
            limit = best + refine_window(best) if refine else best
            if flat[k] > limit:
                break
            i, j = divmod(int(k), n_obs)
            i = i if rows is None else int(rows[i])
            result = fcl.DistanceResult()
            d = float(fcl.distance(self._objects[j], arm.object(i), request, result))
            records.append((d, i, j, *result.nearest_points))
            best = min(best, d)
        return records

    def _near_pairs(self, records: list[_Pair]) -> list[tuple[int, int]]:
        """Pairs to re-evaluate exactly: within the window of the best, not exact in FCL."""
        best = min(r[0] for r in records)
        limit = best + refine_window(best)
        return sorted({(i, j) for d, i, j, _, _ in records if d <= limit
                       and not isinstance(self.shapes[j], _EXACT_IN_FCL)})

    def _refine(self, caps: ArmCapsules, records: list[_Pair],
                boxes: dict[tuple[int, int], tuple[float, float]] | None = None) -> _Pair:
        """The nearest pair after re-evaluating the near ones exactly (``boxes``: box
        pairs already evaluated, see :meth:`_box_distances`)."""
        near = self._near_pairs(records)
        fcl_best = min((r for r in records if isinstance(self.shapes[r[2]], _EXACT_IN_FCL)),
                       key=lambda r: r[0], default=None)
        by_shape: dict[int, list[int]] = {}
        for i, j in near:
            by_shape.setdefault(j, []).append(i)
        candidates = [self._exact(caps, np.array(idx), j, boxes or {})
                      for j, idx in by_shape.items()]
        if fcl_best is not None:
            d, i, j, p, q = fcl_best
            candidates.append((d, i, j, *self._assign(caps, i, p, q)))
        return min(candidates, key=_pair_order)

    def _exact(self, caps: ArmCapsules, idx: np.ndarray, j: int,
               known: dict[tuple[int, int], tuple[float, float]]) -> _Pair:
        """Nearest of capsules ``idx`` to obstacle ``j``, exactly (NumPy, see sdf): one
        vectorised segment query for all of them, unless ``known`` holds every pair's
        ``(distance, fraction)`` already."""
        shape = self.shapes[j]
        a, b = caps.starts[idx], caps.ends[idx]
        if all((int(i), j) in known for i in idx):
            d, t = np.array([known[int(i), j] for i in idx]).T
        else:
            d, t = segment_distance(shape, a, b)
            d = d - caps.radii[idx]
        best = int(np.argmin(d))
        i, r = int(idx[best]), float(caps.radii[idx[best]])
        p = a[best] + t[best] * (b[best] - a[best])
        q = closest_surface_points(shape, p[None])[0]
        u = q - p
        nu = float(np.linalg.norm(u))
        p_arm = p + (r / nu) * u if nu > 0.0 else p
        return float(d[best]), i, j, p_arm, q
