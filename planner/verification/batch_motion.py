"""Collision-free motion along a path, proven with batched samples.

The bound is :mod:`planner.verification.motion`'s: between two samples every point of
sections ``1..k`` moves at most ``Delta_k`` (the per-section displacement bounds added up
along the path), so if section ``k``'s capsules keep margins ``M_1`` and ``M_2`` (distance
minus what is required of it) at the samples, its body keeps at least
``(M_1 + M_2 - Delta_k) / 2`` in between. What differs is where the samples go and how they
are measured:

- The samples are measured many at once: the capsule chains of every configuration of a
  round in one vectorised pass (:func:`planner.geometry.batch.capsule_batch`), the
  distances of all of them to the primitive obstacles in one NumPy call per world
  (:func:`planner.geometry.batch.group_minima`, exact for boxes, spheres and capsules, a
  search's value with a rigorous lower bound within ~1e-11 m for cylinders; the decisions
  are taken on that bound). Meshes start from a lower bound, the distance to their
  bounding boxes (all samples at once); where a decision needs more, a sample is measured
  with FCL (:meth:`planner.geometry.world.CollisionWorld.section_clearances`), whose
  distance less :func:`planner.geometry.separation.refine_window` is a second, tighter
  lower bound, and only where that does not settle it either (or a statistic needs it) is
  the exact value computed. Only an entry whose smallest value rests on a mesh's bound is
  measured closer: where a primitive's exact value is the smallest, a closer mesh value
  (which only rises) changes nothing. As in the FCL engine, a decision a bound settles is
  the one the exact value takes.
- The first round samples the waypoints; every later round splits, all at once, the
  intervals the bound does not prove yet (and whose ends have no violation of their own).
  An interval is cut into as many equal pieces as its least margin suggests
  (``Delta_k / (step_factor * M_k)`` over the sections not proven, 2 to
  :data:`MAX_PIECES`), so a long stretch near an obstacle takes few rounds. An interval
  whose whole-arm travel is at most ``spacing / 2**max_bisections`` (the finest interval
  the FCL engine's bisection reaches) and still is not proven is reported as not provable.

The verdict rests on the same bound with the same requirements, so the two engines accept
the same paths but where a margin is within rounding of zero or the finest resolution
decides. The violations are reported as the FCL engine reports them (collision or
clearance at a sample, or a clearance that cannot be proven between two), though at other
samples; ``first_violation`` stops at the earliest violation of the round that finds one
(measuring that round's samples exactly in path order, up to it), and the statistics then
cover the samples up to it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from kinematics import Robot
from planner.geometry.batch import CapsuleBatch, capsule_batch, group_minima
from planner.geometry.broadphase import ObstacleBoxes
from planner.geometry.capsules import ArmCapsules
from planner.geometry.primitives import Primitives
from planner.geometry.results import Clearance, LazyClearance
from planner.geometry.world import ArmObjects, CollisionWorld
from planner.scene.model import Scene, WrapGoal
from planner.verification.motion import MotionResult
from planner.verification.result import KeyedViolation, VerifyOptions, Violation, ViolationKind
from planner.verification.worlds import BatchWorld, Worlds

__all__ = ["CHUNK", "MAX_PIECES", "BatchProof", "BatchQueries", "prove_motion_batched"]

#: Most pieces one interval is cut into in one round.
MAX_PIECES = 64
#: Most configurations measured in one vectorised pass.
CHUNK = 1024
#: Violation sort key's kind order of a collision or clearance violation (as motion.py).
_COLLISION_ORDER = 2
#: Violation sort key's kind order of the deadline's violation.
_DEADLINE_ORDER = 3


@dataclass(frozen=True, eq=False)
class _Part:
    """One clearance query of every sample: a world's primitives (``prims``) or meshes
    (``meshes``), the sections it measures (``(n,)`` bool), whether each section's value
    counts toward the reported distance and what is subtracted for the margin [m]."""

    prims: Primitives | None
    meshes: CollisionWorld | None
    sections: np.ndarray
    counts: np.ndarray
    offset: np.ndarray
    arm_key: str = ""
    boxes: ObstacleBoxes | None = None


class BatchQueries:
    """The clearance queries of a scene's samples, over its worlds
    (:meth:`planner.verification.worlds.Worlds.batched`).

    ``required`` [m]: the distance the motion must keep; for a wrap goal the wrapping
    sections may touch the wrapped object (margin ``distance - 0``, not counted in the
    reported distance), the others keep ``required`` from it too; ``mesh_depth_spacing``
    [m]: see :attr:`planner.verification.result.VerifyOptions.mesh_depth_spacing`.
    """

    def __init__(self, scene: Scene, required: float, worlds: Worlds,
                 mesh_depth_spacing: float | None = None) -> None:
        goal = scene.goal
        self.mesh_depth_spacing = mesh_depth_spacing
        n = self.n_sections = scene.robot.n_sections
        self.required = required
        self._arms = worlds.arms
        wrapping = np.zeros(n, bool)
        if isinstance(goal, WrapGoal):
            wrapping[[k - 1 for k in goal.sections]] = True
        main, wrapped = worlds.batched()
        every = np.ones(n, bool)
        self.parts: list[_Part] = []
        self._add(main, every, every, np.full(n, required), "batch-main")
        if wrapped is not None:
            self._add(wrapped, every, ~wrapping, np.where(wrapping, 0.0, required),
                      "batch-wrapped")

    def _add(self, world: BatchWorld, sections: np.ndarray, counts: np.ndarray,
             offset: np.ndarray, key: str) -> None:
        if len(world.primitives):
            self.parts.append(_Part(world.primitives, None, sections, counts, offset))
        mesh = world.mesh_world()
        if mesh is not None:
            self.parts.append(_Part(None, mesh, sections, counts, offset, key,
                                    ObstacleBoxes.of(mesh.shapes)))

    @property
    def has_meshes(self) -> bool:
        """Whether a part measures meshes (whose values start as lower bounds)."""
        return any(p.meshes is not None for p in self.parts)

    def measure(self, robot: Robot, qs: np.ndarray, tolerance: float) -> _Measured:
        """Every part's per-section value ``(S, n)`` [m] at configurations ``qs``
        ``(S, n, 3)``: exact for primitives, lower bounds (with their lazies) for meshes;
        at most :data:`CHUNK` configurations per vectorised pass (memory)."""
        if qs.shape[0] <= CHUNK:
            return self._measure(robot, qs, tolerance)
        parts = [self._measure(robot, qs[i:i + CHUNK], tolerance)
                 for i in range(0, qs.shape[0], CHUNK)]
        return _Measured(*[[np.concatenate([getattr(m, f)[p] for m in parts])
                            if getattr(parts[0], f)[p] is not None else None
                            for p in range(len(self.parts))]
                           for f in ("values", "names", "lazies")])

    def _measure(self, robot: Robot, qs: np.ndarray, tolerance: float) -> _Measured:
        caps = capsule_batch(robot, qs, tolerance)
        n_s, n = qs.shape[0], self.n_sections
        values, names, lazies = [], [], []
        for part in self.parts:
            if part.prims is not None:
                active = part.sections[caps.section]
                found = group_minima(part.prims, caps.starts, caps.ends, caps.radii,
                                     caps.group, n_s * n, active)
                # decisions on the rigorous lower bound (the value for all but cylinders)
                v = np.where(part.sections[None], found.lower.reshape(n_s, n), math.inf)
                nm = np.array(["", *part.prims.names], object)[found.obstacle + 1]
                values.append(v)
                names.append(nm.reshape(n_s, n))
                lazies.append(None)
            else:
                v, nm, lz = self._mesh_part(part, caps, n_s, tolerance)
                values.append(v)
                names.append(nm)
                lazies.append(lz)
        return _Measured(values, names, lazies)

    def _mesh_part(self, part: _Part, caps: CapsuleBatch, n_s: int, tolerance: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A mesh part, per sample and section: a lower bound from the meshes' bounding
        boxes (:class:`planner.geometry.broadphase.ObstacleBoxes`, every sample at once;
        at most ``0`` where a capsule meets a box, which has every such sample measured at
        once) and a :class:`_MeshSample` that measures the sample with FCL on demand."""
        n = self.n_sections
        every = ArmCapsules(caps.starts, caps.ends, caps.radii, caps.section,
                            np.zeros(n), chords=(), tolerance=tolerance)
        low = np.full(n_s * n, math.inf)
        if caps.radii.size:
            np.minimum.at(low, caps.group, part.boxes.bounds(every).min(axis=1))
        v = np.where(part.sections[None], low.reshape(n_s, n), math.inf)
        names = np.full((n_s, n), "", object)
        lazies = np.full((n_s, n), None, object)
        arm = self._arms.setdefault(part.arm_key, ArmObjects())
        sections = tuple(int(k) for k in np.flatnonzero(part.sections))
        bounds = np.concatenate([[0], np.cumsum(caps.chords.sum(axis=1))])
        for s in range(n_s):
            rows = slice(int(bounds[s]), int(bounds[s + 1]))
            chain = ArmCapsules(caps.starts[rows], caps.ends[rows], caps.radii[rows],
                                caps.section[rows], caps.sagittas[s],
                                chords=tuple(int(c) for c in caps.chords[s]),
                                tolerance=tolerance)
            sample = _MeshSample(part.meshes, chain, sections, arm, self.mesh_depth_spacing)
            for k in sections:
                lazies[s, k] = sample
        return v, names, lazies


class _MeshSample:
    """One sample's distances to a mesh world, per section, measured with FCL (one
    :meth:`~planner.geometry.world.CollisionWorld.section_clearances` query for all its
    sections) the first time one is asked for."""

    __slots__ = ("_found", "arm", "chain", "sections", "spacing", "world")

    def __init__(self, world: CollisionWorld, chain: ArmCapsules, sections: tuple[int, ...],
                 arm: ArmObjects, spacing: float | None = None) -> None:
        self.world, self.chain, self.sections, self.arm = world, chain, sections, arm
        self.spacing = spacing
        self._found: dict[int, LazyClearance] | None = None

    def _lazy(self, k: int) -> LazyClearance:
        if self._found is None:
            found = self.world.section_clearances(self.chain, self.sections, arm=self.arm,
                                                  mesh_depth_spacing=self.spacing)
            self._found = dict(zip(self.sections, found, strict=True))
        return self._found[k]

    def lower(self, k: int) -> tuple[float, Clearance | None]:
        """Section ``k``'s lower bound from FCL's distances
        (:attr:`planner.geometry.results.LazyClearance.lower`, within
        :func:`planner.geometry.separation.refine_window` of the exact value) and its exact
        clearance when that is already known (an overlap, or no pair near enough to
        refine), else None."""
        lazy = self._lazy(k)
        return lazy.lower, (lazy.exact() if lazy.resolved else None)

    def exact(self, k: int) -> Clearance:
        """Section ``k``'s exact clearance (refined, as the FCL engine's)."""
        return self._lazy(k).exact()


@dataclass
class _Measured:
    """What :meth:`BatchQueries.measure` returns: per part ``(S, n)`` values [m], nearest
    names and (mesh parts) lazy clearances."""

    values: list[np.ndarray]
    names: list[np.ndarray]
    lazies: list[np.ndarray | None]


class _Store:
    """The samples taken so far, as growing arrays (row = sample)."""

    def __init__(self, queries: BatchQueries) -> None:
        self.q = queries
        n = queries.n_sections
        n_parts = len(queries.parts)
        self.size = 0
        self.u = np.zeros(0)
        self.seg = np.zeros(0, np.int64)
        self.t = np.zeros(0)
        self.values = [np.zeros((0, n)) for _ in range(n_parts)]
        self.names = [np.zeros((0, n), object) for _ in range(n_parts)]
        self.lazies = [None if p.meshes is None else np.zeros((0, n), object)
                       for p in queries.parts]
        #: ``(n_parts,)``: which parts measure meshes (their values start as bounds)
        self.is_mesh = np.array([p.meshes is not None for p in queries.parts], bool)
        self.d = np.zeros((0, n))
        self.m = np.zeros((0, n))
        self.exact = np.zeros((0, n), bool)
        self.tight = np.zeros((0, n), bool)
        self.which = np.zeros((0, n), np.int64)
        self.counts = np.array([p.counts for p in queries.parts]).reshape(n_parts, n)
        self.offset = np.array([p.offset for p in queries.parts]).reshape(n_parts, n)

    def add(self, u: np.ndarray, seg: np.ndarray, t: np.ndarray, found: _Measured
            ) -> np.ndarray:
        """Append samples at positions ``u`` (segment ``seg``, fraction ``t``); their rows."""
        rows = np.arange(self.size, self.size + u.shape[0])
        self.size += u.shape[0]
        self.u = np.concatenate([self.u, u])
        self.seg = np.concatenate([self.seg, seg])
        self.t = np.concatenate([self.t, t])
        for p in range(len(self.values)):
            self.values[p] = np.concatenate([self.values[p], found.values[p]])
            self.names[p] = np.concatenate([self.names[p], found.names[p]])
            if self.lazies[p] is not None:
                self.lazies[p] = np.concatenate([self.lazies[p], found.lazies[p]])
        n = self.q.n_sections
        self.d = np.concatenate([self.d, np.zeros((rows.size, n))])
        self.m = np.concatenate([self.m, np.zeros((rows.size, n))])
        self.which = np.concatenate([self.which, np.zeros((rows.size, n), np.int64)])
        exact = np.ones((rows.size, n), bool)
        for lz in found.lazies:
            if lz is not None:
                exact &= np.equal(lz, None)
        self.exact = np.concatenate([self.exact, exact])
        self.tight = np.concatenate([self.tight, exact])
        self._combine(rows)
        return rows

    def _combine(self, rows: np.ndarray) -> None:
        """Distances, margins and the part of the smallest margin of ``rows``."""
        if not len(self.values):
            self.d[rows] = self.m[rows] = math.inf
            return
        v = np.stack([x[rows] for x in self.values])  # (parts, R, n)
        counted = np.where(self.counts[:, None, :], v, math.inf)
        self.d[rows] = counted.min(axis=0)
        margins = v - self.offset[:, None, :]
        self.which[rows] = margins.argmin(axis=0)  # the first part among equals
        self.m[rows] = margins.min(axis=0)

    def refine(self, rows: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Make the sections ``mask`` ``(len(rows), n)`` (default all) of ``rows`` exact."""
        rows, r_idx, k_idx = _entries(rows, mask, self.exact)
        if not r_idx.size:
            return
        for p, lz in enumerate(self.lazies):
            if lz is None:
                continue
            for r, k in zip(rows[r_idx].tolist(), k_idx.tolist(), strict=True):
                lazy = lz[r, k]
                if lazy is not None:
                    c = lazy.exact(k)
                    self.values[p][r, k] = c.distance
                    self.names[p][r, k] = c.obstacle or ""
        self.exact[rows[r_idx], k_idx] = self.tight[rows[r_idx], k_idx] = True
        self._combine(np.unique(rows[r_idx]))

    def tighten(self, rows: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Raise the mesh bounds of the sections ``mask`` ``(len(rows), n)`` (default all)
        of ``rows`` from the bounding boxes' to FCL's (:meth:`_MeshSample.lower`): one FCL
        query per sample, where the exact value costs a search over the triangles near
        it. Entries whose FCL answer is already exact become exact."""
        rows, r_idx, k_idx = _entries(rows, mask, self.tight)
        if not r_idx.size:
            return
        r_all, k_all = rows[r_idx], k_idx
        resolved = np.ones(r_all.size, bool)
        for p, lz in enumerate(self.lazies):
            if lz is None:
                continue
            for n, (r, k) in enumerate(zip(r_all.tolist(), k_all.tolist(), strict=True)):
                lazy = lz[r, k]
                if lazy is None:
                    continue
                low, c = lazy.lower(k)
                if c is None:
                    self.values[p][r, k] = max(self.values[p][r, k], low)
                    resolved[n] = False
                else:
                    self.values[p][r, k] = c.distance
                    self.names[p][r, k] = c.obstacle or ""
        self.tight[r_all, k_all] = True
        self.exact[r_all[resolved], k_all[resolved]] = True
        self._combine(np.unique(r_all))

    def bounded(self, rows: np.ndarray) -> np.ndarray:
        """``(len(rows), n)``: whether each entry's smallest margin is a mesh part's value
        that is still a bound (not exact), the only kind that measuring closer can raise."""
        return self.is_mesh[self.which[rows]] & ~self.exact[rows]

    def final(self, rows: np.ndarray) -> np.ndarray:
        """``(len(rows), n)``: whether each entry's distance ``d`` is exact: measured
        exactly, or smaller than every mesh bound of the entry (a bound only rises when
        measured closer, so the minimum stays the primitive's exact value)."""
        low = np.full((rows.size, self.q.n_sections), math.inf)
        for p in np.flatnonzero(self.is_mesh).tolist():
            low = np.minimum(low, np.where(self.counts[p][None], self.values[p][rows],
                                           math.inf))
        return self.exact[rows] | (low > self.d[rows])

    def nearest(self, r: int, k: int) -> str:
        """The obstacle of sample ``r``'s smallest margin of section ``k``."""
        return str(self.names[int(self.which[r, k])][r, k])

    def touching(self, r: int, k: int) -> bool:
        """Whether that margin is a wrapping section's to the wrapped object."""
        return not bool(self.counts[int(self.which[r, k]), k])


def _entries(rows: np.ndarray, mask: np.ndarray | None, done: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``rows`` as an index array and the (position in ``rows``, section) pairs of the
    entries ``mask`` (default all) selects that are not ``done`` yet."""
    rows = np.asarray(rows, np.int64)
    if not rows.size:
        return rows, np.zeros(0, np.int64), np.zeros(0, np.int64)
    todo = ~done[rows] if mask is None else (mask & ~done[rows])
    r_idx, k_idx = np.nonzero(todo)
    return rows, r_idx, k_idx


class _Stop(Exception):
    """Raised at the first violation when asked to stop there, or at the deadline."""


class _Travel:
    """Path positions: ``u`` [m] is how far the arm may have moved so far (the segments'
    whole-arm bounds added up); per section its own bounds added up (piecewise linear)."""

    def __init__(self, section_bounds: np.ndarray) -> None:
        self.per_section = section_bounds  # (K - 1, n)
        self.bounds = section_bounds[:, -1]
        self.ends = np.concatenate([[0.0], np.cumsum(self.bounds)])
        self.section_ends = np.concatenate([np.zeros((1, section_bounds.shape[1])),
                                            np.cumsum(section_bounds, axis=0)])
        self.total = float(self.ends[-1])

    def at(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(segment, t)`` of positions ``u`` ``(M,)`` (``(K - 1, 0)`` at the end)."""
        u = np.asarray(u, float)
        last = len(self.bounds)
        i = np.clip(np.searchsorted(self.ends, u, side="right") - 1, 0, max(last - 1, 0))
        end = u >= self.total
        safe = np.where(end, 1.0, self.bounds[i] if last else 1.0)
        t = np.where(end, 0.0, (u - self.ends[i]) / np.where(safe > 0.0, safe, 1.0))
        return np.where(end, last, i), t

    def sections(self, u: np.ndarray) -> np.ndarray:
        """``(M, n)``: how far each section's points may have moved up to ``u``."""
        i, t = self.at(u)
        end = i == len(self.bounds)
        j = np.minimum(i, max(len(self.bounds) - 1, 0))
        inner = (self.section_ends[j] + t[:, None] * self.per_section[j]
                 if len(self.bounds) else np.zeros((len(u), self.section_ends.shape[1])))
        return np.where(end[:, None], self.section_ends[-1][None], inner)


class BatchProof:
    """One batched proof of a path's motion (see the module docstring)."""

    def __init__(self, queries: BatchQueries, robot: Robot, path: np.ndarray,
                 section_bounds: np.ndarray, options: VerifyOptions,
                 deadline: float | None) -> None:
        self.queries, self.robot, self.path, self.options = queries, robot, path, options
        self.deadline = deadline
        self.travel = _Travel(section_bounds)
        self.store = _Store(queries)
        self.keyed: list[KeyedViolation] = []
        self.leaves: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.failed: list[float] = []
        #: the path position [m] of the sample whose violation stopped the proof
        #: (``first_violation``); the statistics then cover the samples up to it
        self.stop_u: float | None = None

    # ---- measuring ----
    def sample(self, u: np.ndarray) -> np.ndarray:
        """Measure the configurations at positions ``u`` ``(M,)`` and report their
        violations; their rows."""
        i, t = self.travel.at(u)
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.keyed.append(((int(i[0]), float(t[0]), _DEADLINE_ORDER, 0), Violation(
                ViolationKind.INCOMPLETE, f"stopped at the deadline after {self.store.size} "
                "collision samples", int(i[0]), float(t[0]))))
            raise _Stop
        path = self.path
        nxt = np.minimum(i + 1, path.shape[0] - 1)
        qs = path[i] + t[:, None, None] * (path[nxt] - path[i])
        qs[t == 0.0] = path[i[t == 0.0]]
        found = self.queries.measure(self.robot, qs, self.options.capsule_tolerance)
        rows = self.store.add(u, i, t, found)
        self._judge(rows)
        return rows

    def _judge(self, rows: np.ndarray) -> None:
        """Report the violations of the samples ``rows`` whose bounds do not rule one out.

        With ``first_violation`` those samples are made exact one at a time in path order
        up to the first violation (the one the whole round's would be reduced to): a mesh
        sample in collision costs a penetration depth, and the later ones are not needed.
        """
        st = self.store
        maybe = rows[self._doubtful(rows)]
        if not maybe.size:
            return
        if self.options.first_violation:
            for r in maybe[np.lexsort((maybe, st.t[maybe], st.seg[maybe]))].tolist():
                one = np.array([r])
                st.tighten(one, self._open(one))
                if not self._doubtful(one)[0]:
                    continue
                st.refine(one, self._open(one))
                if self._report(r):
                    self.stop_u = float(st.u[r])
                    raise _Stop
            return
        st.tighten(maybe, self._open(maybe))
        maybe = maybe[self._doubtful(maybe)]
        st.refine(maybe, self._open(maybe))
        for r in maybe.tolist():
            self._report(r)

    def _doubtful(self, rows: np.ndarray) -> np.ndarray:
        """Which of ``rows`` their bounds do not clear of a violation."""
        st = self.store
        return (st.d[rows].min(axis=1) < 0.0) | (st.m[rows].min(axis=1) < 0.0)

    def _open(self, rows: np.ndarray) -> np.ndarray:
        """``(len(rows), n)``: the entries of ``rows`` whose distance or margin is below
        zero and still rests on a mesh's bound (the only ones that measuring closer can
        change: a violation an exact value shows stands, and is reported as it is)."""
        st = self.store
        return (((st.d[rows] < 0.0) & ~st.final(rows))
                | ((st.m[rows] < 0.0) & st.bounded(rows)))

    def _report(self, r: int) -> bool:
        """Report the violation of the exact sample ``r``, if it has one; whether it has."""
        st = self.store
        i, t = int(st.seg[r]), float(st.t[r])
        distance = float(st.d[r].min())
        k = int(np.argmin(st.m[r]))
        margin, nearest = float(st.m[r, k]), st.nearest(r, k)
        key = (i, t, _COLLISION_ORDER, r)
        if distance < 0.0:
            self.keyed.append((key, Violation(
                ViolationKind.COLLISION, f"overlaps {nearest} by {-distance:.4g} m", i, t)))
        elif margin < 0.0 and st.touching(r, k):
            self.keyed.append((key, Violation(
                ViolationKind.COLLISION, f"wrapping section {k + 1} enters {nearest} by "
                f"{-margin:.4g} m", i, t)))
        elif margin < 0.0:
            self.keyed.append((key, Violation(
                ViolationKind.CLEARANCE, f"{distance:.4g} m from {nearest}, below the "
                f"required {self.queries.required:.4g} m", i, t)))
        else:
            return False
        return True

    def _maybe_stop(self) -> None:
        if self.keyed and self.options.first_violation:
            raise _Stop

    # ---- the proof ----
    def run(self, spacing: float) -> MotionResult:
        """Prove the whole path, round by round (module docstring); stops after the round
        of the first violation (``first_violation``) or at the deadline."""
        travel, options, st = self.travel, self.options, self.store
        finest = spacing / 2.0 ** options.max_bisections
        complete = True
        try:
            rows = self.sample(np.unique(travel.ends))
            a, b = rows[:-1], rows[1:]
            while a.size:
                a, b = self._round(a, b, finest)
        except _Stop:
            complete = False
        if not complete and options.first_violation and self.keyed:
            self.keyed = [min(self.keyed, key=lambda kv: kv[0])]
        return MotionResult(tuple(self.keyed), st.size, self._min_distance(),
                            min([self._min_proven(), *self.failed]), complete)

    def _round(self, a: np.ndarray, b: np.ndarray, finest: float
               ) -> tuple[np.ndarray, np.ndarray]:
        """Decide the intervals between samples ``a`` and ``b`` (rows): proven, reported,
        or split (measured); the intervals of the next round."""
        st, travel = self.store, self.travel
        delta = travel.sections(st.u[b]) - travel.sections(st.u[a])  # (I, n)
        lower = st.m[a] + st.m[b] - delta
        unsettled = lower < 0.0
        for make in (st.tighten, st.refine) if st.q.has_meshes else ():
            # only an end whose smallest margin is a mesh's bound can rise: a primitive's
            # margin is exact, and raising another part's bound leaves the minimum
            open_a, open_b = unsettled & st.bounded(a), unsettled & st.bounded(b)
            if not (open_a.any() or open_b.any()):
                break
            for ends, open_ in ((a, open_a), (b, open_b)):
                pick = open_.any(axis=1)
                make(ends[pick], open_[pick])
            lower = st.m[a] + st.m[b] - delta
            unsettled = lower < 0.0
        proven = ~unsettled.any(axis=1)
        if proven.any():
            self.leaves.append((a[proven], b[proven], delta[proven]))
        at_ends = (st.m[a].min(axis=1) < 0.0) | (st.m[b].min(axis=1) < 0.0)
        todo = ~proven & ~at_ends  # (violations at an end are reported there)
        length = st.u[b] - st.u[a]
        fail = todo & (length <= finest)
        for n in np.flatnonzero(fail).tolist():
            self._cannot_prove(int(a[n]), int(b[n]), delta[n])
        self._maybe_stop()
        split = np.flatnonzero(todo & ~fail)
        if not split.size:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        margin = np.maximum(np.minimum(st.m[a[split]], st.m[b[split]]), 0.0)
        step = self.options.step_factor * margin
        need = np.where(unsettled[split],
                        np.divide(delta[split], step, out=np.full(step.shape, np.inf),
                                  where=step > 0.0), 0.0).max(axis=1)
        pieces = np.clip(np.ceil(np.minimum(need, MAX_PIECES)), 2, MAX_PIECES).astype(np.int64)
        pieces = np.minimum(pieces, np.maximum(2, np.floor(length[split] / finest))
                            .astype(np.int64))
        owner = np.repeat(np.arange(split.size), pieces - 1)
        j = np.arange(owner.size) - np.repeat(np.cumsum(pieces - 1) - (pieces - 1), pieces - 1)
        ua, ub = st.u[a[split]], st.u[b[split]]
        u_new = ua[owner] + (ub - ua)[owner] * (j + 1) / pieces[owner]
        rows = self.sample(u_new)
        # each interval's chain a, its new samples, b: pieces[n] + 1 rows per interval
        chain = np.empty(int(pieces.sum() + split.size), np.int64)
        start = np.cumsum(pieces + 1) - (pieces + 1)
        inner = np.ones(chain.size, bool)
        inner[start] = inner[start + pieces] = False
        chain[start], chain[start + pieces] = a[split], b[split]
        chain[inner] = rows
        left = np.ones(chain.size, bool)
        left[start + pieces] = False  # every row but an interval's last starts a piece
        right = np.ones(chain.size, bool)
        right[start] = False
        return chain[left], chain[right]

    def _cannot_prove(self, ra: int, rb: int, delta: np.ndarray) -> None:
        """Report the interval between samples ``ra`` and ``rb``, not proven at the finest
        resolution."""
        st = self.store
        st.refine(np.array([ra, rb]))
        lower = (st.m[ra] + st.m[rb] - delta) / 2.0
        k = int(np.argmin(lower))
        self.failed.append(float(np.min((st.d[ra] + st.d[rb] - delta) / 2.0)))
        (i,), (t,) = self.travel.at(np.array([(st.u[ra] + st.u[rb]) / 2.0]))
        near = st.nearest(ra, k) or st.nearest(rb, k)
        self.keyed.append(((int(i), float(t), _COLLISION_ORDER, st.size + len(self.keyed)),
                           Violation(ViolationKind.CLEARANCE,
                                     f"cannot prove the clearance of section {k + 1} near "
                                     f"{near}: lower bound {lower[k]:.4g} m short",
                                     int(i), float(t))))

    # ---- statistics ----
    def _checked(self, rows: np.ndarray) -> np.ndarray:
        """Which of ``rows`` the statistics cover: all, or those up to the sample that
        stopped the proof."""
        if self.stop_u is None:
            return np.ones(rows.shape, bool)
        return self.store.u[rows] <= self.stop_u

    def _min_distance(self) -> float:
        """Smallest exact distance over the samples' sections."""
        st = self.store
        rows = np.flatnonzero(self._checked(np.arange(st.size)))
        if not rows.size:
            return math.inf
        return _refined_min(st.d[rows], st.final(rows), lambda n, k: st.refine(
            rows[n:n + 1], _one(st.q.n_sections, k)), lambda: st.d[rows])

    def _min_proven(self) -> float:
        """Smallest exact ``(D_a + D_b - Delta) / 2`` over the proven intervals."""
        if not self.leaves:
            return math.inf
        st = self.store
        b = np.concatenate([x[1] for x in self.leaves])
        keep = self._checked(b)
        if not keep.any():
            return math.inf
        b = b[keep]
        a = np.concatenate([x[0] for x in self.leaves])[keep]
        delta = np.concatenate([x[2] for x in self.leaves])[keep]

        def values() -> np.ndarray:
            return (st.d[a] + st.d[b] - delta) / 2.0

        def refine(n: int, k: int) -> None:
            mask = _one(st.q.n_sections, k)
            st.refine(a[n:n + 1], mask)
            st.refine(b[n:n + 1], mask)

        return _refined_min(values(), st.final(a) & st.final(b), refine, values)


def _one(n: int, k: int) -> np.ndarray:
    """A ``(1, n)`` mask of section ``k``."""
    mask = np.zeros((1, n), bool)
    mask[0, k] = True
    return mask


def _refined_min(lows: np.ndarray, exact: np.ndarray, refine: Callable[[int, int], None],
                 current: Callable[[], np.ndarray]) -> float:
    """The smallest exact value of ``lows`` ``(S, n)`` (lower bounds, exact where
    ``exact``), refining (``refine(r, k)``) only the entries that can hold it; ``current()``
    returns the refreshed values."""
    if exact.all():
        return float(lows.min())
    best = math.inf
    order = np.argsort(lows, axis=None, kind="stable")
    snapshot = lows.copy()
    for flat in order.tolist():
        r, k = divmod(flat, lows.shape[1])
        if snapshot[r, k] > best:
            break
        refine(r, k)
        best = min(best, float(current()[r, k]))
    return best


def prove_motion_batched(queries: BatchQueries, robot: Robot, path: np.ndarray,
                         section_bounds: np.ndarray, spacing: float, options: VerifyOptions,
                         deadline: float | None) -> MotionResult:
    """Prove the motion along ``path`` ``(K, n_sections, 3)`` collision free with batched
    samples, given the ``(K - 1, n_sections)`` displacement bounds of its segments and the
    shortest step ``spacing`` [m] (it sets the finest interval,
    ``spacing / 2**max_bisections``)."""
    proof = BatchProof(queries, robot, path, section_bounds, options, deadline)
    return proof.run(spacing)
