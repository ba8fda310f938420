"""The collision world: FCL objects built from immutable obstacle descriptions.

:class:`CollisionWorld` is a per-process workspace made from :mod:`planner.geometry.shapes`
shapes (never stored in them): one FCL object per obstacle, posed by its ``pose``
(:mod:`planner.geometry.fcl_objects`). A query runs, over every (capsule, obstacle) pair at
once, the NumPy broad phase (:mod:`planner.geometry.broadphase`), then FCL's narrow phase
on the pairs it cannot rule out: overlaps and their depth
(:mod:`planner.geometry.penetration`), else the nearest separated pair, refined exactly
(:mod:`planner.geometry.separation`), or deferred behind a rigorous lower bound
(:mod:`planner.geometry.lower_bound`). The arm is the capsule chain of
:mod:`planner.geometry.capsules` (it contains the true tube; distances to it are at most
``distance_slack = 2 * max_inflation`` smaller than the tube's, never larger).

Continuous collision (``fcl.continuousCollide``) models pure translation only, so it is
not used: arcs sweep non-linearly (:mod:`planner.geometry.motion` bounds the sweep instead).

This module is the world's public interface: the results and FCL builders it hands out are
importable from here as well as from their own modules.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Sequence

import fcl
import numpy as np

from kinematics.robot import Robot
from planner.geometry.broadphase import ObstacleBoxes
from planner.geometry.capsules import DEFAULT_TOLERANCE, ArmCapsules, arm_capsules
from planner.geometry.fcl_objects import (
    ArmObjects,
    ChainObjects,
    chain_objects,
    fcl_geometry,
    fcl_transform,
)
from planner.geometry.lower_bound import AXIS_SAMPLE_SPACING, lower_bound
from planner.geometry.penetration import MeshData, collisions, deepest
from planner.geometry.results import (
    Clearance,
    CollisionCheck,
    LazyClearance,
    Overlap,
    OverlapKind,
    Pair,
    empty_clearance,
    make_clearance,
)
from planner.geometry.separation import (
    box_distances,
    distance_records,
    near_pairs,
    refine,
    refine_window,
    separation,
)
from planner.geometry.shapes import Mesh, Shape, pose_matrix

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


def _mesh_data(shapes: tuple[Shape, ...]) -> MeshData:
    """Per mesh (by obstacle index): local triangles ``(F, 3, 3)`` and the world AABB of its
    vertices; logs a warning for a mesh that is not closed."""
    meshes: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for j, s in enumerate(shapes):
        if isinstance(s, Mesh):
            import trimesh  # deferred: a slow import, and most scenes have no mesh

            if not trimesh.Trimesh(s.vertices, s.faces, process=False).is_watertight:
                logger.warning("mesh %r is not closed: its inside (containment, "
                               "penetration depth) is unreliable", s.name)
            T = pose_matrix(s.pose)
            v = s.vertices @ T[:3, :3].T + T[:3, 3]
            meshes[j] = (s.vertices[s.faces], v.min(axis=0), v.max(axis=0))
    return meshes


class CollisionWorld:
    """FCL objects of a scene's obstacles and the arm-vs-world queries.

    Build with :meth:`from_shapes`. Holds FCL state: make one per process, do not pickle.
    """

    def __init__(self, shapes: Iterable[Shape],
                 geometry: Sequence[fcl.CollisionGeometry] | None = None,
                 meshes: MeshData | None = None) -> None:
        """The world of ``shapes``; ``geometry`` (one per shape) and ``meshes`` (by index
        into ``shapes``): their FCL geometry and mesh data where already built
        (:meth:`restricted`), else built here."""
        self.shapes: tuple[Shape, ...] = tuple(shapes)
        names = [s.name for s in self.shapes]
        if len(set(names)) != len(names):
            raise ValueError(f"obstacle names must be unique, got {names}")
        self._geoms = ([fcl_geometry(s) for s in self.shapes] if geometry is None
                       else list(geometry))
        self._objects = [fcl.CollisionObject(g, fcl_transform(s.pose))
                         for g, s in zip(self._geoms, self.shapes, strict=True)]
        self._by_name = {s.name: j for j, s in enumerate(self.shapes)}
        self._boxes = ObstacleBoxes.of(self.shapes)
        self._meshes = _mesh_data(self.shapes) if meshes is None else meshes

    @classmethod
    def from_shapes(cls, shapes: Iterable[Shape]) -> CollisionWorld:
        """The world of ``shapes`` (Box, Sphere, Cylinder, Capsule, Mesh; unique names)."""
        return cls(shapes)

    def restricted(self, shapes: Iterable[Shape]) -> CollisionWorld:
        """The world of ``shapes``, some of this world's (in any order), answering every
        query as ``from_shapes(shapes)`` would: it shares their FCL geometry (queries never
        change it) and their triangles, so a mesh's BVH is not built again.

        Raises:
            ValueError: a shape this world does not hold."""
        shapes = tuple(shapes)
        idx = [self._by_name.get(s.name) for s in shapes]
        if any(j is None or self.shapes[j] != s for j, s in zip(idx, shapes, strict=True)):
            raise ValueError("a restricted world takes only shapes of its world")
        return CollisionWorld(shapes, [self._geoms[j] for j in idx],
                              {k: self._meshes[j] for k, j in enumerate(idx)
                               if j in self._meshes})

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
        return self._collisions(caps, ChainObjects(caps), self._bounds(caps))

    def capsule_clearance(self, caps: ArmCapsules, *, refine: bool = True,
                          mesh_depth_spacing: float | None = None,
                          arm: ArmObjects | None = None, depth: bool = True) -> Clearance:
        """Smallest signed distance between the capsules and the world.

        Args:
            caps: the arm's capsule chain.
            refine: re-evaluate near-minimal separated pairs exactly
                (:mod:`planner.geometry.separation`).
            mesh_depth_spacing: axis sample spacing [m] for mesh penetration depth;
                default ``caps.tolerance``.
            arm: reusable FCL objects for the chain (same answer, no rebuild per call).
            depth: measure the penetration depth of an overlap (the costly part of an
                overlap's answer); False (with ``refine=False`` only) reports an overlap as
                distance ``-inf`` at its first overlapping pair, for a caller that only
                needs to know.

        Raises:
            ValueError: ``depth=False`` with ``refine=True``.
        """
        if refine and not depth:
            raise ValueError("depth=False needs refine=False")
        if refine:
            return self.lazy_clearance(caps, mesh_depth_spacing=mesh_depth_spacing,
                                       arm=arm).exact()
        if not self.shapes or caps.n_capsules == 0:
            return empty_clearance(caps.max_inflation)
        fcl_arm = chain_objects(caps, arm)
        bounds = self._bounds(caps)
        check = self._collisions(caps, fcl_arm, bounds)
        if check and not depth:
            hit = check.overlaps[0]
            nan = np.full(3, np.nan)
            return make_clearance(-math.inf, hit.obstacle, hit.section, hit.capsule, nan, nan,
                                  caps.max_inflation)
        if check:
            return self._deepest(caps, check.overlaps, mesh_depth_spacing)
        return self._as_clearance(caps, separation(self.shapes, self._objects, caps, fcl_arm,
                                                   bounds, False))

    def lazy_clearance(self, caps: ArmCapsules, *, mesh_depth_spacing: float | None = None,
                       arm: ArmObjects | None = None) -> LazyClearance:
        """:meth:`capsule_clearance` (refined) with the exact re-evaluation deferred.

        Runs the broad phase and FCL's narrow phase now; overlaps (penetration depth) and
        worlds whose near pairs are all exact in FCL are final at once. Otherwise the
        refined answer is computed on the first :meth:`LazyClearance.exact` (it equals
        ``capsule_clearance(caps)``) and ``lower`` bounds it from below
        (:func:`planner.geometry.lower_bound.lower_bound`): ``lower`` is within
        ``AXIS_SAMPLE_SPACING / 2`` of the exact value when no mesh is near, and exact when
        only boxes, spheres and capsules are.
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
        same exact clearance) except that its capsule index counts in ``caps``.
        """
        groups = [np.flatnonzero(caps.sections == k) for k in sections]
        return self._lazy(caps, groups, mesh_depth_spacing, arm)

    # ---- internals: the world's data handed to the functional core ----
    def _bounds(self, caps: ArmCapsules) -> np.ndarray:
        """``(n_capsules, n_obstacles)`` broad-phase lower bounds [m] on each pair's
        distance (:meth:`planner.geometry.broadphase.ObstacleBoxes.bounds`)."""
        return self._boxes.bounds(caps)

    def _collisions(self, caps: ArmCapsules, arm: ChainObjects, bounds: np.ndarray,
                    asked: np.ndarray | None = None) -> CollisionCheck:
        """Overlaps of the capsules (only those ``asked``, a mask, when given)."""
        return collisions(self.shapes, self._objects, self._meshes, caps, arm, bounds, asked)

    def _lazy(self, caps: ArmCapsules, groups: list[np.ndarray],
              mesh_depth_spacing: float | None, arm: ArmObjects | None
              ) -> tuple[LazyClearance, ...]:
        """The lazy clearance of each group of capsule indices ``groups`` (increasing)."""
        if not self.shapes or caps.n_capsules == 0:
            return tuple(LazyClearance.final(empty_clearance(caps.max_inflation))
                         for _ in groups)
        fcl_arm = chain_objects(caps, arm)
        bounds = self._bounds(caps)
        asked = np.zeros(caps.n_capsules, bool)
        for g in groups:
            asked[g] = True
        bounds[~asked] = math.inf  # capsules no group asks about never reach FCL
        check = self._collisions(caps, fcl_arm, bounds, asked)
        out: list[LazyClearance | None] = [None] * len(groups)
        pending: list[tuple[int, list[Pair], list[tuple[int, int]]]] = []
        for n, g in enumerate(groups):
            members = set(g.tolist())
            hits = [o for o in check.overlaps if o.capsule in members]
            if g.size == 0:
                out[n] = LazyClearance.final(empty_clearance(caps.max_inflation))
            elif hits:
                out[n] = LazyClearance.final(self._deepest(caps, hits, mesh_depth_spacing))
            else:
                records = distance_records(self._objects, fcl_arm, bounds[g], True, g)
                near = near_pairs(self.shapes, records)
                if near:
                    pending.append((n, records, near))
                else:  # the refinement would keep FCL's (exact) best
                    out[n] = LazyClearance.final(self._as_clearance(
                        caps, refine(self.shapes, caps, records)))
        boxes = box_distances(self.shapes, caps, [near for _, _, near in pending])
        for n, records, near in pending:
            out[n] = LazyClearance(
                lower_bound(self.shapes, caps, records, near, boxes),
                lambda records=records: self._as_clearance(
                    caps, refine(self.shapes, caps, records, boxes)))
        return tuple(out)

    def _as_clearance(self, caps: ArmCapsules, best: Pair) -> Clearance:
        d, i, j, p_arm, p_obs = best
        return make_clearance(d, self.shapes[j].name, int(caps.sections[i]), i, p_arm, p_obs,
                              caps.max_inflation)

    def _deepest(self, caps: ArmCapsules, overlaps: Iterable[Overlap],
                 mesh_depth_spacing: float | None) -> Clearance:
        """The deepest of ``overlaps`` as a clearance; ``mesh_depth_spacing`` [m] defaults
        to ``caps.tolerance``."""
        spacing = caps.tolerance if mesh_depth_spacing is None else mesh_depth_spacing
        pairs = [(o.capsule, self._by_name[o.obstacle]) for o in overlaps]
        return self._as_clearance(caps, deepest(self.shapes, self._meshes, caps, pairs,
                                                spacing))
