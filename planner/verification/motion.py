"""Collision-free motion along a path, proven section by section between samples: the FCL
engine (``VerifyOptions(engine="fcl")``), one sample at a time; the default engine,
:mod:`planner.verification.batch_motion`, proves the same bound with batched samples.

Between two samples ``t_1 < t_2`` of a segment every point of sections ``1..k`` moves at
most ``Delta_k = bound_k (t_2 - t_1)``
(:func:`planner.geometry.motion.section_displacement_bounds`; the base section's bound is a
fraction of the tip's), so if the capsules of section ``k`` (which contain its body,
:mod:`planner.geometry.capsules`) keep distance ``D_1`` and ``D_2`` at the samples, its body
keeps at least ``(D_1 + D_2 - Delta_k) / 2`` throughout; across waypoints the bounds of the
pieces add up (:class:`_Travel`). Each sample measures every section on its own (one
batched query of the chain per world and kind of query, :class:`SectionQueries`).

The samples step along the whole path (across waypoints) as far as every section's margin
(distance minus what is required of it) at the last sample, times
:attr:`planner.verification.result.VerifyOptions.step_factor`, lets it move, and at least
``spacing`` (the clearance) of the whole arm's travel: far from every obstacle the step is
long, and a section that stays near one without moving much (the base by a table) does not
hold the others back. Where the lower bound falls short of the required distance for some
section the interval is bisected, up to ``max_bisections`` times. So nothing can slip
between samples at all -- a fortiori nothing thicker than the clearance -- and a path is
accepted only when the bound proves ``clearance * (1 - clearance_slack)`` along the whole
motion (zero penetration of a wrapped object by its wrapping sections). A step of ``f m_a``
is proven at once when the margin at its end is at least ``(f - 1) m_a``: a factor of 1
needs a bisection only where the shortest step is longer than the margin, 1.5 also where
the margin halves within a step; larger factors take fewer samples where the margins change
slowly and more where they do not.

Evaluation (the same verdict, violations, samples and clearances as evaluating everything
exactly at every sample, only cheaper):

- One set of FCL arm objects per kind of query is reused (resized and moved in place, see
  :class:`planner.geometry.world.ArmObjects`).
- The exact re-evaluation of FCL's near box/cylinder/mesh pairs is deferred
  (:meth:`planner.geometry.world.CollisionWorld.lazy_clearance`): each sample first carries
  a rigorous lower bound on its refined distance. Every decision (a violation at the
  sample, an interval proven or bisected) is taken on the bound when the bound already
  settles it -- then the exact value settles it the same way -- and on the exact value
  otherwise; the smallest distance and proven distance refine only the samples whose bound
  does not rule them out of the minimum.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from kinematics import Robot
from planner.geometry.capsules import ArmCapsules, arm_capsules
from planner.geometry.world import ArmObjects, CollisionWorld, LazyClearance
from planner.scene.model import Scene, WrapGoal
from planner.verification.result import KeyedViolation, VerifyOptions, Violation, ViolationKind
from planner.verification.worlds import Worlds

__all__ = ["NOT_SAMPLED", "MotionProof", "MotionResult", "SectionQueries", "prove_motion"]


class SectionQueries:
    """The clearance queries of one collision sample, over a scene's worlds.

    ``required`` [m]: the distance the motion must keep
    (:meth:`planner.verification.result.VerifyOptions.required`); ``wrap_sections``: the
    0-based wrapping sections of a wrap goal (which may touch the wrapped object, not
    penetrate it), ``others`` the rest; ``mesh_depth_spacing`` [m]: see
    :attr:`planner.verification.result.VerifyOptions.mesh_depth_spacing`.
    """

    def __init__(self, scene: Scene, required: float, worlds: Worlds,
                 mesh_depth_spacing: float | None = None) -> None:
        goal = scene.goal
        self.mesh_depth_spacing = mesh_depth_spacing
        self.n_sections = scene.robot.n_sections
        self.required = required
        self.main, self.wrapped = worlds.main, worlds.wrapped
        self._arms = worlds.arms
        self.wrap_sections = (tuple(k - 1 for k in goal.sections)
                              if isinstance(goal, WrapGoal) else ())
        self.others = tuple(k for k in range(self.n_sections) if k not in self.wrap_sections)

    def parts(self, caps: ArmCapsules) -> list[_Part]:
        """The clearance queries of one sample, one per section, in the order
        :class:`_Sample` combines them: the main world, then (wrap goals) the wrapped
        object against the other sections and against the wrapping sections. One batched
        query per world and kind
        (:meth:`planner.geometry.world.CollisionWorld.section_clearances`)."""
        req = self.required
        out = self._query(self.main, "main", caps, range(self.n_sections), True, req)
        if self.wrapped is not None:
            out += self._query(self.wrapped, "others", caps, self.others, True, req)
            out += self._query(self.wrapped, "wrapping", caps, self.wrap_sections, False, 0.0)
        return out

    def _query(self, world: CollisionWorld, query: str, caps: ArmCapsules,
               sections: Sequence[int], counts: bool, offset: float) -> list[_Part]:
        if not sections:
            return []
        arm = self._arms.setdefault(query, ArmObjects())
        found = world.section_clearances(caps, sections, arm=arm,
                                         mesh_depth_spacing=self.mesh_depth_spacing)
        return [_Part(c, k, counts, offset) for c, k in zip(found, sections, strict=True)]


@dataclass(frozen=True)
class _Part:
    """One clearance query of a sample: the 0-based section it measures, whether it counts
    toward the reported distance and what is subtracted from it for the margin."""

    clearance: LazyClearance
    section: int
    counts: bool
    offset: float


class _Stop(Exception):
    """Raised inside the proof at the first violation when asked to stop there, or at the
    deadline."""


class _Sample:
    """One checked configuration: per-section collision margins, lazily refined.

    ``d_lo`` / ``m_lo`` ``(n_sections,)`` bound each section's exact distance and margin
    from below (from each part's :attr:`LazyClearance.lower`); :meth:`refine` makes a
    section's exact (it refines only that section's parts). ``m_step`` keeps the margins'
    first lower bounds: the next sample's step is taken from them (so the samples do not
    depend on which distances were refined).
    """

    __slots__ = ("by_section", "d_lo", "i", "m_lo", "m_step", "nearest", "q", "refined",
                 "seq", "t", "touching")

    def __init__(self, seq: int, i: int, t: float, q: np.ndarray, parts: list[_Part],
                 n: int) -> None:
        self.seq, self.i, self.t, self.q = seq, i, t, q
        self.by_section: list[list[_Part]] = [[] for _ in range(n)]
        for p in parts:
            self.by_section[p.section].append(p)
        self.d_lo, self.m_lo = np.full(n, math.inf), np.full(n, math.inf)
        self.nearest = [""] * n
        #: whether a section's smallest margin is a wrapping section's to the wrapped object
        self.touching = np.zeros(n, bool)
        self.refined = np.zeros(n, bool)
        for k, group in enumerate(self.by_section):
            self._combine(k, [p.clearance.lower for p in group])
            if all(p.clearance.resolved for p in group):
                self.refine(k)
        self.m_step = self.m_lo.copy()

    def _combine(self, k: int, distances: list[float]) -> None:
        """Section ``k``'s distance and margin from its parts' ``distances`` (the first
        part's obstacle named unless a later one's margin is strictly smaller)."""
        d = m = math.inf
        for part, value in zip(self.by_section[k], distances, strict=True):
            if part.counts:
                d = min(d, value)
            m = min(m, value - part.offset)
        self.d_lo[k], self.m_lo[k] = d, m

    def refine(self, k: int) -> None:
        """Make section ``k``'s distance and margin exact (once)."""
        if self.refined[k]:
            return
        exact = [p.clearance.exact() for p in self.by_section[k]]
        self._combine(k, [c.distance for c in exact])
        margin = math.inf
        for part, c in zip(self.by_section[k], exact, strict=True):
            if c.distance - part.offset < margin:
                margin, self.nearest[k] = c.distance - part.offset, c.obstacle or ""
                self.touching[k] = not part.counts
        self.refined[k] = True

    def exact(self, sections: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Per section ``(distances, margins, nearest obstacle)``, the ``sections`` (indices
        or a mask; default all) refined, the others still lower bounds."""
        for k in np.arange(self.d_lo.shape[0])[slice(None) if sections is None else sections]:
            self.refine(int(k))
        return self.d_lo, self.m_lo, self.nearest

    def summary(self) -> tuple[float, float, str, int]:
        """``(distance, margin, nearest, k)`` of the whole arm, refined: the smallest
        distance and margin over the sections, ``k`` the 0-based section of the smallest
        margin and ``nearest`` its obstacle."""
        distance, margin, nearest = self.exact()
        k = int(np.argmin(margin))
        return float(distance.min()), float(margin[k]), nearest[k], k


class _Travel:
    """Where the collision samples go: path position ``u`` [m] is how far the arm may
    have moved so far (the segments' whole-arm bounds added up), so a step may cross
    waypoints; :meth:`sections` gives, per section, how far its points may have moved by
    then (its own bounds added up, piecewise linear in ``u``).

    ``section_bounds``: ``(K - 1, n_sections)``
    :func:`~planner.geometry.motion.section_displacement_bounds` of the path's segments.
    """

    def __init__(self, section_bounds: np.ndarray) -> None:
        self.per_section = section_bounds
        self.bounds = section_bounds[:, -1]  # the whole arm's
        self.ends = np.concatenate([[0.0], np.cumsum(self.bounds)])  # (K,) u of waypoints
        self.section_ends = np.concatenate([np.zeros((1, section_bounds.shape[1])),
                                            np.cumsum(section_bounds, axis=0)])  # (K, n)
        self.total = float(self.ends[-1])

    def at(self, u: float) -> tuple[int, float]:
        """``(segment, t)`` of path position ``u`` (``(K - 1, 0)`` at the end)."""
        if u >= self.total:
            return len(self.bounds), 0.0
        i = int(np.searchsorted(self.ends, u, side="right")) - 1  # the segment holding u
        return i, float((u - self.ends[i]) / self.bounds[i])

    def sections(self, u: float) -> np.ndarray:
        """``(n_sections,)``: how far each section's points may have moved up to ``u``."""
        i, t = self.at(u)
        if i == len(self.bounds):
            return self.section_ends[-1]
        return self.section_ends[i] + t * self.per_section[i]

    def advance(self, u: float, margins: np.ndarray) -> float:
        """The farthest position from ``u`` to which no section ``k`` moves by more than
        ``max(margins[k], 0)`` [m]."""
        target = self.sections(u) + np.maximum(margins, 0.0)
        v = self.total
        for k, goal in enumerate(target):
            column = self.section_ends[:, k]
            if goal >= column[-1]:
                continue
            j = int(np.searchsorted(column, goal, side="right")) - 1  # segment reaching it
            v = min(v, self.ends[j] + (goal - column[j]) / self.per_section[j, k]
                    * self.bounds[j])
        return float(v)


def _min_distance(samples: list[_Sample]) -> float:
    """Smallest exact distance over the samples' sections, refining only those that can
    hold it."""
    best = math.inf
    keyed = sorted((float(lo), n, k) for n, s in enumerate(samples)
                   for k, lo in enumerate(s.d_lo))
    for lo, n, k in keyed:
        if lo > best:
            break
        samples[n].refine(k)
        best = min(best, float(samples[n].d_lo[k]))
    return best


def _min_proven(leaves: list[tuple[_Sample, _Sample, np.ndarray]]) -> float:
    """Smallest exact lower bound of the distance over the proven intervals and sections
    (refining only those that can hold it): ``(D_a,k + D_b,k - Delta_k) / 2``."""
    best = math.inf
    keyed = sorted((float(lo), n, k) for n, (a, b, delta) in enumerate(leaves)
                   for k, lo in enumerate((a.d_lo + b.d_lo - delta) / 2.0))
    for lo, n, k in keyed:
        if lo > best:
            break
        a, b, delta = leaves[n]
        a.refine(k)
        b.refine(k)
        best = min(best, float((a.d_lo[k] + b.d_lo[k] - delta[k]) / 2.0))
    return best


@dataclass(frozen=True)
class MotionResult:
    """What the motion proof found: its violations (in the order found, with their sort
    keys), ``samples`` (configurations checked for collision), ``min_distance`` [m] (the
    smallest exact distance at a sample), ``proven`` [m] (the smallest distance proven
    between samples) and whether it covered the whole path (``complete``)."""

    violations: tuple[KeyedViolation, ...]
    samples: int = 0
    min_distance: float = math.inf
    proven: float = math.inf
    complete: bool = True


#: The result of a proof that never ran (no samples, nothing proven).
NOT_SAMPLED = MotionResult((), complete=False)

#: Violation sort key's kind order of a collision or clearance violation.
_COLLISION_ORDER = 2
#: Violation sort key's kind order of the deadline's violation (after any at its point).
_DEADLINE_ORDER = 3


class MotionProof:
    """One proof of a path's motion: the samples taken, the intervals proven and the
    violations found (see the module docstring).

    ``path`` ``(K, n_sections, 3)``; ``travel``: the path's displacement bounds;
    ``deadline``: a ``time.perf_counter()`` value [s] at which the proof stops.
    """

    def __init__(self, queries: SectionQueries, robot: Robot, path: np.ndarray,
                 travel: _Travel, options: VerifyOptions, deadline: float | None) -> None:
        self.queries, self.robot, self.path, self.travel = queries, robot, path, travel
        self.options, self.deadline = options, deadline
        self.events = itertools.count()
        self.samples: list[_Sample] = []
        self.leaves: list[tuple[_Sample, _Sample, np.ndarray]] = []
        self.failed: list[float] = []
        self.keyed: list[KeyedViolation] = []

    def run(self, spacing: float) -> MotionResult:
        """Step along the whole path with the shortest step ``spacing`` [m], proving every
        step; stops at the first violation (``first_violation``) or at the deadline."""
        travel, options = self.travel, self.options
        complete = True
        try:
            u, prev = 0.0, self.sample(0, 0.0)
            while u < travel.total:
                # as far as every section's margin at the last sample (times the step
                # factor) lets it, at least the spacing (of the whole arm's travel)
                v = min(travel.total, max(u + spacing,
                                          travel.advance(u, options.step_factor * prev.m_step)))
                end = self.sample(*travel.at(v))
                self.prove(u, v, prev, end, options.max_bisections)
                u, prev = v, end
        except _Stop:
            complete = False
        return MotionResult(tuple(self.keyed), len(self.samples), _min_distance(self.samples),
                            min([_min_proven(self.leaves), *self.failed]), complete)

    def found(self, key: tuple[int, float, int, int], violation: Violation) -> None:
        """Record ``violation``; stop here when asked to stop at the first."""
        self.keyed.append((key, violation))
        if self.options.first_violation:
            raise _Stop

    def sample(self, i: int, t: float) -> _Sample:
        """Measure the configuration at fraction ``t`` of segment ``i`` and report its
        collision or clearance violation, if any."""
        if self.deadline is not None and time.perf_counter() > self.deadline:
            self.keyed.append(((i, t, _DEADLINE_ORDER, 0), Violation(
                ViolationKind.INCOMPLETE, f"stopped at the deadline after {len(self.samples)} "
                "collision samples", i, t)))
            raise _Stop
        path = self.path
        q = path[i] if t == 0.0 else path[i] + t * (path[i + 1] - path[i])
        caps = arm_capsules(self.robot, q, self.options.capsule_tolerance)
        s = _Sample(next(self.events), i, t, q, self.queries.parts(caps),
                    self.robot.n_sections)
        self.samples.append(s)
        if s.d_lo.min() < 0.0 or s.m_lo.min() < 0.0:  # a violation is possible: decide
            self._judge_sample(s)
        return s

    def _judge_sample(self, s: _Sample) -> None:
        """Report the violation of sample ``s``, whose bounds do not rule one out."""
        i, t, key = s.i, s.t, (s.i, s.t, _COLLISION_ORDER, s.seq)
        distance, margin, nearest, k = s.summary()
        if distance < 0.0:
            self.found(key, Violation(
                ViolationKind.COLLISION, f"overlaps {nearest} by {-distance:.4g} m", i, t))
        elif margin < 0.0 and s.touching[k]:  # it may touch the wrapped object only
            self.found(key, Violation(
                ViolationKind.COLLISION, f"wrapping section {k + 1} enters {nearest} by "
                f"{-margin:.4g} m", i, t))
        elif margin < 0.0:
            self.found(key, Violation(
                ViolationKind.CLEARANCE, f"{distance:.4g} m from {nearest}, below the "
                f"required {self.queries.required:.4g} m", i, t))

    def prove(self, ua: float, ub: float, at_a: _Sample, at_b: _Sample, depth: int) -> None:
        """Prove every section's margin along path positions ``[ua, ub]`` [m], bisecting up
        to ``depth`` times.

        Decided first on the lower bounds of the margins (proven then for the exact ones
        too), else on the exact margins: the same decisions as with exact values only."""
        travel = self.travel
        delta = travel.sections(ub) - travel.sections(ua)  # (n,) per-section motion bounds
        unsettled = at_a.m_lo + at_b.m_lo - delta < 0.0
        if not unsettled.any():
            self.leaves.append((at_a, at_b, delta))
            return
        (_, m_a, near_a), (_, m_b, near_b) = at_a.exact(unsettled), at_b.exact(unsettled)
        lower = (m_a + m_b - delta) / 2.0
        if np.all(lower >= 0.0):
            self.leaves.append((at_a, at_b, delta))
            return
        if m_a.min() < 0.0 or m_b.min() < 0.0:
            return  # already reported at the sample (which refined it)
        if depth == 0:
            k = int(np.argmin(lower))
            (d_a, _, _), (d_b, _, _) = at_a.exact(), at_b.exact()
            self.failed.append(float(np.min((d_a + d_b - delta) / 2.0)))
            i, t = travel.at((ua + ub) / 2.0)
            self.found((i, t, _COLLISION_ORDER, next(self.events)), Violation(
                ViolationKind.CLEARANCE, f"cannot prove the clearance of section {k + 1} "
                f"near {near_a[k] or near_b[k]}: lower bound {lower[k]:.4g} m short", i, t))
            return
        mid = (ua + ub) / 2.0
        at_mid = self.sample(*travel.at(mid))
        self.prove(ua, mid, at_a, at_mid, depth - 1)
        self.prove(mid, ub, at_mid, at_b, depth - 1)


def prove_motion(queries: SectionQueries, robot: Robot, path: np.ndarray,
                 section_bounds: np.ndarray, spacing: float, options: VerifyOptions,
                 deadline: float | None) -> MotionResult:
    """Prove the motion along ``path`` ``(K, n_sections, 3)`` collision free, given the
    ``(K - 1, n_sections)`` displacement bounds of its segments (``section_bounds``) and
    the shortest step ``spacing`` [m]."""
    proof = MotionProof(queries, robot, path, _Travel(section_bounds), options, deadline)
    return proof.run(spacing)
