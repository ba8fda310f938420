"""The independent judge of a path: collisions, clearance, limits, statics and the goal.

:func:`verify` checks a path ``(K, n_sections, 3)`` against its scene with FCL and the
kinematic model, never with the optimiser's own constraint functions.

Collision-free motion, proven, section by section: between two samples ``t_1 < t_2`` of a
segment every point of sections ``1..k`` moves at most ``Delta_k = bound_k (t_2 - t_1)``
(:func:`planner.geometry.motion.section_displacement_bounds`; the base section's bound is a
fraction of the tip's), so if the capsules of section ``k`` (which contain its body,
:mod:`planner.geometry.capsules`) keep distance ``D_1`` and ``D_2`` at the samples, its body
keeps at least ``(D_1 + D_2 - Delta_k) / 2`` throughout; across waypoints the bounds of the
pieces add up. Each sample measures every section on its own (one batched query of the
chain per world and kind of query,
:meth:`planner.geometry.world.CollisionWorld.section_clearances`).
The collision samples step along the whole path (across waypoints) as far as every
section's margin (distance minus what is required of it) at the last sample, times
:attr:`VerifyOptions.step_factor` (1.5), lets it move, and at least ``spacing`` (the
clearance) of the whole arm's travel: far from every
obstacle the step is long, and a section that stays near one without moving much (the
base by a table) does not hold the others back. Where the lower bound falls short of the
required distance for some section the interval is bisected, up to
:attr:`VerifyOptions.max_bisections` times. So nothing can slip between samples at all -- a
fortiori nothing thicker than the clearance -- and a path is accepted only when the bound
proves ``clearance * (1 - clearance_slack)`` along the whole motion (zero penetration of a
wrapped object by its wrapping sections). On cluttered-reach's straight-line plan (the base
7.5 mm above the table) the sections' own bounds took the samples from 112 to 15, and
the step factor to 12. (A step of ``f m_a`` is proven at once when the margin at its end is
at least ``(f - 1) m_a``: a factor of 1 needs a bisection only where the shortest step is
longer than the margin, 1.5 also where the margin halves within a step. On 40 paths of
the six example scenes, planned and straight, the factors 1, 1.25, 1.5, 1.75 and 2 gave
the same verdicts with 1600, 1380, 1276, 1186 and 1378 samples in all.)

Limits (material eqs. 2-4, actuator lengths) and statics (efforts in range, cables only
pull) are checked on a uniform grid of the same resolution, vectorised: each segment
divided so that no point of the arm moves more than ``spacing`` between grid points.

Evaluation (same verdict, violations, samples and clearances as evaluating everything
exactly at every sample, only cheaper):

- One set of FCL arm objects is reused (resized and moved in place, see
  :class:`planner.geometry.world.ArmObjects`).
- The exact re-evaluation of FCL's near box/cylinder/mesh pairs is deferred
  (:meth:`planner.geometry.world.CollisionWorld.lazy_clearance`): each sample first carries a
  rigorous lower bound on its refined distance. Every decision (a violation at the sample,
  an interval proven or bisected) is taken on the bound when the bound already settles it
  -- then the exact value settles it the same way -- and on the exact value otherwise;
  ``min_clearance`` and ``proven_clearance`` refine only the samples whose bound does not
  rule them out of the minimum.
- Limits are screened vectorised over all samples (with a guard band); the per-sample
  check runs where the screen cannot rule a violation out.
- Statics: when the statics matrix ``A`` is square and well conditioned the efforts are
  unique, ``x = A^-1 b(q)`` (``b`` evaluated for all samples at once), and a sample is held
  iff ``x`` is in range: decided in closed form outside a guard band around the bounds
  (covering the LP's tolerances), by :meth:`kinematics.Statics.min_efforts` inside it.
  Infeasible samples report the violations of that ``x``, which is the LP's closest
  solution. When ``A`` is not square (redundant actuators: four cables, cables and a
  chamber), one LP decides 32 samples at once (:meth:`kinematics.Statics.batch`), and
  only the samples of a block it does not hold get an LP each.
"""

from __future__ import annotations

import enum
import itertools
import logging
import math
import time
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from kinematics import Statics
from planner.geometry.capsules import ArmCapsules, arm_capsules
from planner.geometry.motion import section_displacement_bounds
from planner.geometry.sdf import signed_distance
from planner.geometry.shapes import Shape
from planner.geometry.world import ArmObjects, CollisionWorld, LazyClearance
from planner.geometry.wrap import winding_angle
from planner.scene.model import ReachGoal, Scene, WrapGoal

logger = logging.getLogger(__name__)


class ViolationKind(enum.Enum):
    """What a path violates, with a human message."""

    SHAPE = "the path is not an array of finite configurations of this robot"
    START = "the path does not begin at the scene's start configuration"
    COLLISION = "the arm overlaps an obstacle"
    CLEARANCE = "the arm comes closer to an obstacle than the clearance"
    LIMITS = "a material or actuator-length limit is exceeded"
    STATICS = "no efforts inside their ranges hold the shape"
    GOAL = "the goal is not reached"
    INCOMPLETE = "the check was stopped at its deadline before it covered the path"


@dataclass(frozen=True)
class Violation:
    """One problem: ``waypoint`` is the index of the waypoint, or of the segment's first
    waypoint with ``t`` in (0, 1) the fraction along the segment; None for the whole path."""

    kind: ViolationKind
    detail: str
    waypoint: int | None = None
    t: float = 0.0

    def __str__(self) -> str:
        where = ("" if self.waypoint is None else
                 f"waypoint {self.waypoint}: " if self.t == 0.0 else
                 f"between waypoints {self.waypoint} and {self.waypoint + 1} "
                 f"(t = {self.t:.3f}): ")
        return f"{where}{self.detail}"


@dataclass(frozen=True)
class VerifyOptions:
    """Resolution and tolerances of :func:`verify`.

    Attributes:
        capsule_tolerance: largest radius inflation of the capsule chain [m].
        clearance_slack: fraction of the scene's clearance forgiven along the motion
            (the optimiser enforces the clearance at samples of its own).
        max_bisections: how often a segment's sub-step may be halved to prove clearance.
        step_factor: a collision sample's step lets each section move this many times its
            margin at the last sample (positive; at most 1 bisects a step only where the
            shortest step, ``sample_spacing``, exceeds that; larger factors take fewer
            samples where the margins change slowly).
        limit_tolerance: tolerance on material and actuator-length limits [m].
        sample_spacing: largest displacement bound between the grid points of limits and
            statics, and the shortest step between collision samples [m]; None uses the
            clearance (or 5 mm when the clearance is 0).
        first_violation: stop at the first violation found (the verdict is the same, the
            violations and statistics cover only what was checked until then: the goal,
            then limits and statics on the grid, then the motion in path order). The
            planner judges its candidates so; a rejected path then costs a fraction.
    """

    capsule_tolerance: float = 2e-4
    clearance_slack: float = 0.1
    max_bisections: int = 10
    step_factor: float = 1.5
    limit_tolerance: float = 1e-7
    sample_spacing: float | None = None
    first_violation: bool = False

    def __post_init__(self) -> None:
        if not self.step_factor > 0.0:
            raise ValueError(f"step_factor must be positive, got {self.step_factor}")

    def required(self, clearance: float) -> float:
        """The distance [m] the motion must keep (proven) for a scene's ``clearance`` [m]:
        ``clearance (1 - clearance_slack)``."""
        return clearance * (1.0 - self.clearance_slack)


@dataclass(frozen=True)
class Verification:
    """The verdict. ``accepted`` iff there are no violations.

    ``min_clearance``: smallest capsule-chain distance to any obstacle at any sample [m]
    (the wrapped object excluded for its wrapping sections); ``proven_clearance``: the
    smallest lower bound of that distance proven along the motion between samples [m];
    ``tip_error``: distance of the final tip from a reach goal [m]; ``wrap_angle``: achieved
    winding angle [rad] of a wrap goal; ``samples``: configurations checked for collision;
    ``complete``: whether those statistics cover the whole path (False when the check
    stopped at its first violation, :attr:`VerifyOptions.first_violation`, or at its
    deadline: then they cover only what was checked before, and say little of the path).
    """

    accepted: bool
    violations: tuple[Violation, ...]
    min_clearance: float = math.inf
    proven_clearance: float = math.inf
    tip_error: float | None = None
    direction_error: float | None = None
    wrap_angle: float | None = None
    samples: int = 0
    complete: bool = True

    @property
    def message(self) -> str:
        if self.accepted:
            return "accepted"
        return "rejected: " + "; ".join(f"{v.kind.name.lower()}: {v}" for v in self.violations)


#: Most collision worlds a :class:`JudgePool` keeps (the least recently used goes first).
POOL_WORLDS = 8


@dataclass(eq=False)
class JudgePool:
    """FCL state that judging keeps between calls in one process, for :meth:`Worlds.of`:
    the collision world of each set of obstacles (queries never change a world; the
    :data:`POOL_WORLDS` most recently used are kept) and the arm's reusable FCL objects
    per query (:class:`planner.geometry.world.ArmObjects`, one set per capsule count; they do
    not depend on the world). A :class:`planner.nlp.problems.PlannerWorkspace` holds one: building
    cluttered-reach's 12 obstacles took ~1.5 ms of each plan. Not pickled, not thread-safe.
    """

    worlds: OrderedDict[tuple[Shape, ...], CollisionWorld] = field(
        default_factory=OrderedDict, repr=False)
    arms: dict[str, ArmObjects] = field(default_factory=dict, repr=False)

    def world(self, shapes: Iterable[Shape]) -> CollisionWorld:
        """The collision world of ``shapes`` (equal shapes, equal key), built once; shapes
        that cannot be hashed (a list for a size) get a new world every time."""
        key = tuple(shapes)
        try:
            hash(key)
        except TypeError:
            return CollisionWorld.from_shapes(key)
        world = self.worlds.get(key)
        if world is None:
            world = self.worlds[key] = CollisionWorld.from_shapes(key)
            while len(self.worlds) > POOL_WORLDS:
                self.worlds.popitem(last=False)
        self.worlds.move_to_end(key)
        return world


@dataclass(frozen=True, eq=False)
class Worlds:
    """The FCL worlds :func:`verify` judges a scene's paths in: the obstacles, and (wrap
    goals) the wrapped object apart. Callers that judge many paths of one scene build them
    once (:meth:`of`) and pass them in: the check of one goal configuration, interleaved in
    one run, took 3.7 vs 4.6 ms with and without on cluttered-reach and 2.4 vs 4.6 ms on
    reach-through-gap (its mesh's BVH). They also keep the arm's FCL objects between calls
    (:class:`planner.geometry.world.ArmObjects`). Both may come from a :class:`JudgePool`
    shared by the worlds of several scenes. Holds FCL state: one per process, not pickled."""

    scene: Scene
    main: CollisionWorld
    wrapped: CollisionWorld | None
    #: The arm's reusable FCL objects per query, filled by :func:`verify`.
    arms: dict[str, ArmObjects] = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, scene: Scene, pool: JudgePool | None = None) -> Worlds:
        """The worlds of ``scene``, from ``pool`` (its worlds and arm objects, used and
        filled; a new pool when None)."""
        pool = JudgePool() if pool is None else pool
        goal = scene.goal
        wrap_name = goal.object if isinstance(goal, WrapGoal) else None
        main = pool.world(o for o in scene.obstacles if o.name != wrap_name)
        wrapped = pool.world([scene.obstacle(wrap_name)]) if wrap_name else None
        return cls(scene, main, wrapped, pool.arms)


@dataclass
class _Judge:
    """Per-call workspace: FCL worlds, reusable arm objects and the statics solver."""

    scene: Scene
    options: VerifyOptions
    prebuilt: Statics | None = None
    worlds: Worlds | None = None
    main: CollisionWorld = field(init=False)
    wrapped: CollisionWorld | None = field(init=False)
    wrap_sections: tuple[int, ...] = field(init=False)
    statics: Statics | None = field(init=False)

    def __post_init__(self) -> None:
        goal = self.scene.goal
        worlds = self.worlds or Worlds.of(self.scene)
        self.main, self.wrapped = worlds.main, worlds.wrapped
        self._arms = worlds.arms
        self.wrap_sections = (tuple(k - 1 for k in goal.sections)
                              if isinstance(goal, WrapGoal) else ())
        self.others = tuple(k for k in range(self.scene.robot.n_sections)
                            if k not in self.wrap_sections)
        robot = self.scene.robot
        self.statics = None
        if all(sec.stiffness is not None for sec in robot.sections):
            self.statics = self.prebuilt or Statics(robot, self.scene.gravity,
                                                    self.scene.payload_mass)

    @property
    def required(self) -> float:
        return self.options.required(self.scene.planner.clearance)

    def parts(self, caps: ArmCapsules) -> list[_Part]:
        """The clearance queries of one sample, one per section, in the order
        :class:`_Sample` combines them: the main world, then (wrap goals) the wrapped
        object against the other sections and against the wrapping sections (which may
        touch, not penetrate). One batched query per world and kind
        (:meth:`planner.geometry.world.CollisionWorld.section_clearances`)."""
        req = self.required
        out = self._query(self.main, "main", caps, range(self.scene.robot.n_sections),
                          True, req)
        if self.wrapped is not None:
            out += self._query(self.wrapped, "others", caps, self.others, True, req)
            out += self._query(self.wrapped, "wrapping", caps, self.wrap_sections, False, 0.0)
        return out

    def _query(self, world: CollisionWorld, query: str, caps: ArmCapsules,
               sections: Sequence[int], counts: bool, offset: float) -> list[_Part]:
        if not sections:
            return []
        arm = self._arms.setdefault(query, ArmObjects())
        found = world.section_clearances(caps, sections, arm=arm)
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
    """Raised inside :func:`verify` at the first violation when asked to stop there."""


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


def verify(scene: Scene, path: np.ndarray, options: VerifyOptions | None = None, *,
           statics: Statics | None = None, deadline: float | None = None,
           worlds: Worlds | None = None) -> Verification:
    """Judge ``path`` ``(K, n_sections, 3)`` for ``scene`` (see the module docstring).

    Every violation is reported with its waypoint (or segment and fraction) and reason.
    ``statics``: a :class:`kinematics.Statics` of the scene's robot, gravity and payload to
    reuse (building one costs ~75 ms; built here when None). ``deadline``: a
    ``time.perf_counter()`` value [s]; a check still running then stops and rejects the
    path with an ``INCOMPLETE`` violation (a path is accepted only when checked in full).
    ``worlds``: :meth:`Worlds.of` this very scene, to reuse (built here when None).

    Raises:
        ValueError: ``statics`` was built for another robot, gravity or payload, or
            ``worlds`` for another scene.
    """
    options = options or VerifyOptions()
    if worlds is not None and worlds.scene is not scene:
        raise ValueError("worlds were built for another scene")
    if statics is not None:
        gravity = None if scene.gravity is None else np.asarray(scene.gravity, float)
        same_gravity = (statics.gravity is None) == (gravity is None) and (
            gravity is None or np.array_equal(statics.gravity, gravity))
        if statics.robot != scene.robot or not same_gravity or \
                statics.payload_mass != float(scene.payload_mass):
            raise ValueError("statics was built for another robot, gravity or payload")
    robot = scene.robot
    path = np.asarray(path, dtype=float)
    n = robot.n_sections
    if path.ndim != 3 or path.shape[1:] != (n, 3) or path.shape[0] < 1 or \
            not np.all(np.isfinite(path)):
        v = Violation(ViolationKind.SHAPE, f"expected a finite array (K, {n}, 3), got shape "
                      f"{path.shape}")
        return Verification(False, (v,), complete=False)
    # Violations keyed by (waypoint, t, kind order, event): limits, statics, then collision
    # at the same point, each in the order found.
    keyed: list[tuple[tuple[int, float, int, int], Violation]] = []
    if not np.allclose(path[0], scene.start, rtol=0.0, atol=1e-9):
        keyed.append(((-1, 0.0, 0, 0), Violation(ViolationKind.START, "the first waypoint "
                                                 "differs from the scene's start", 0)))
    goal = goal_violations(scene, path[-1], path.shape[0])
    empty = {"samples": 0, "min_distance": math.inf, "proven": math.inf}
    if options.first_violation and (keyed or goal[0]):
        return _finish([v for _, v in keyed], goal, empty, complete=False)
    judge = _Judge(scene, options, statics, worlds)
    spacing = options.sample_spacing or (scene.planner.clearance or 5e-3)
    travel = _Travel(section_displacement_bounds(robot, path[:-1], path[1:]))
    grid = _grid(path, travel.bounds, spacing)
    keyed += _limits_and_statics(judge, path, grid, options.limit_tolerance)
    if options.first_violation and keyed:
        keyed.sort(key=lambda kv: kv[0])
        return _finish([v for _, v in keyed], goal, empty, complete=False)
    events = itertools.count()
    samples: list[_Sample] = []
    leaves: list[tuple[_Sample, _Sample, np.ndarray]] = []
    failed: list[float] = []

    def found(key: tuple[int, float, int, int], violation: Violation) -> None:
        keyed.append((key, violation))
        if options.first_violation:
            raise _Stop

    def sample(i: int, t: float) -> _Sample:
        if deadline is not None and time.perf_counter() > deadline:
            keyed.append(((i, t, 3, 0), Violation(
                ViolationKind.INCOMPLETE, f"stopped at the deadline after {len(samples)} "
                "collision samples", i, t)))
            raise _Stop
        q = path[i] if t == 0.0 else path[i] + t * (path[i + 1] - path[i])
        s = _Sample(next(events), i, t, q,
                    judge.parts(arm_capsules(robot, q, options.capsule_tolerance)), n)
        samples.append(s)
        if s.d_lo.min() < 0.0 or s.m_lo.min() < 0.0:  # a violation is possible: decide
            distance, margin, nearest, k = s.summary()
            if distance < 0.0:
                found((i, t, 2, s.seq), Violation(
                    ViolationKind.COLLISION, f"overlaps {nearest} by {-distance:.4g} m", i, t))
            elif margin < 0.0 and s.touching[k]:  # it may touch the wrapped object only
                found((i, t, 2, s.seq), Violation(
                    ViolationKind.COLLISION, f"wrapping section {k + 1} enters {nearest} by "
                    f"{-margin:.4g} m", i, t))
            elif margin < 0.0:
                found((i, t, 2, s.seq), Violation(
                    ViolationKind.CLEARANCE, f"{distance:.4g} m from {nearest}, below the "
                    f"required {judge.required:.4g} m", i, t))
        return s

    def prove(ua: float, ub: float, at_a: _Sample, at_b: _Sample, depth: int) -> None:
        """Prove every section's margin along ``[ua, ub]``, bisecting as needed.

        Decided first on the lower bounds of the margins (proven then for the exact ones
        too), else on the exact margins: the same decisions as with exact values only."""
        delta = travel.sections(ub) - travel.sections(ua)  # (n,) per-section motion bounds
        unsettled = at_a.m_lo + at_b.m_lo - delta < 0.0
        if not unsettled.any():
            leaves.append((at_a, at_b, delta))
            return
        (_, m_a, near_a), (_, m_b, near_b) = at_a.exact(unsettled), at_b.exact(unsettled)
        lower = (m_a + m_b - delta) / 2.0
        if np.all(lower >= 0.0):
            leaves.append((at_a, at_b, delta))
            return
        if m_a.min() < 0.0 or m_b.min() < 0.0:
            return  # already reported at the sample (which refined it)
        if depth == 0:
            k = int(np.argmin(lower))
            (d_a, _, _), (d_b, _, _) = at_a.exact(), at_b.exact()
            failed.append(float(np.min((d_a + d_b - delta) / 2.0)))
            i, t = travel.at((ua + ub) / 2.0)
            found((i, t, 2, next(events)), Violation(
                ViolationKind.CLEARANCE, f"cannot prove the clearance of section {k + 1} "
                f"near {near_a[k] or near_b[k]}: lower bound {lower[k]:.4g} m short", i, t))
            return
        mid = (ua + ub) / 2.0
        at_mid = sample(*travel.at(mid))
        prove(ua, mid, at_a, at_mid, depth - 1)
        prove(mid, ub, at_mid, at_b, depth - 1)

    total = travel.total
    stopped = False
    try:
        u, prev = 0.0, sample(0, 0.0)
        while u < total:
            # as far as every section's margin at the last sample (times the step factor)
            # lets it, at least the spacing (of the whole arm's travel)
            v = min(total, max(u + spacing,
                               travel.advance(u, options.step_factor * prev.m_step)))
            end = sample(*travel.at(v))
            prove(u, v, prev, end, options.max_bisections)
            u, prev = v, end
    except _Stop:
        stopped = True
    keyed.sort(key=lambda kv: kv[0])
    stats = {"samples": len(samples), "min_distance": _min_distance(samples),
             "proven": min([_min_proven(leaves), *failed])}
    return _finish([v for _, v in keyed], goal, stats, complete=not stopped)


def _grid(path: np.ndarray, bounds: np.ndarray, spacing: float) -> list[tuple[int, float]]:
    """``[(segment, t)]``: the points of limits and statics, every waypoint and each segment
    divided so that the arm moves at most ``spacing`` [m] between neighbours."""
    out: list[tuple[int, float]] = []
    for i, bound in enumerate(bounds):
        steps = max(1, math.ceil(bound / spacing))
        out += [(i, float(t)) for t in np.linspace(0.0, 1.0, steps + 1)[:-1]]
    out.append((path.shape[0] - 1, 0.0))
    return out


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


def _limits_and_statics(judge: _Judge, path: np.ndarray, grid: list[tuple[int, float]],
                        tol: float) -> list[tuple[tuple[int, float, int, int], Violation]]:
    """Limit and statics violations at the ``grid`` points of ``path``, vectorised; a point
    gets the straightforward per-point check wherever the vectorised one cannot decide."""
    robot = judge.scene.robot
    qs = np.stack([path[i] if t == 0.0 else path[i] + t * (path[i + 1] - path[i])
                   for i, t in grid])
    out: list[tuple[tuple[int, float, int, int], Violation]] = []
    for n in np.flatnonzero(_maybe_outside_limits(robot, qs, tol)):
        i, t = grid[n]
        out += [((i, t, 0, 0), Violation(ViolationKind.LIMITS, problem, i, t))
                for problem in robot.limit_violations(qs[n], tol=tol)]
    if judge.statics is not None:
        for n, detail in _statics_failures(judge.statics, qs):
            i, t = grid[n]
            out.append(((i, t, 1, 0), Violation(ViolationKind.STATICS, detail, i, t)))
    return out


def _maybe_outside_limits(robot, qs: np.ndarray, tol: float) -> np.ndarray:
    """``(N,)`` bool: where :meth:`Robot.limit_violations` reports something, from the same
    :meth:`Robot.limit_excess` evaluated for all samples at once."""
    outer, inner, lengths = robot.limit_excess(qs)
    return (np.any(outer > tol, axis=1) | np.any(inner > tol, axis=1)
            | np.any(lengths > tol, axis=1))


def _statics_failures(statics: Statics, qs: np.ndarray) -> list[tuple[int, str]]:
    """``[(sample index, detail)]`` of every configuration no efforts in range hold
    (:meth:`Statics.unheld`, batched)."""
    return [(n, "; ".join(res.violations)) for n, res in statics.unheld(qs)]


def _finish(violations: list[Violation], goal: tuple[list[Violation], tuple], stats: dict,
            *, complete: bool) -> Verification:
    """The verdict from the motion's violations, the goal's (:func:`goal_violations`) and
    the sampling statistics (``complete``: see :class:`Verification`)."""
    goal_violations, (tip_error, direction_error, wrap) = goal
    violations = violations + goal_violations
    violations.sort(key=lambda v: (v.waypoint is not None, v.waypoint or 0, v.t))
    return Verification(not violations, tuple(violations), stats["min_distance"],
                        stats["proven"], tip_error, direction_error, wrap, stats["samples"],
                        complete)


def goal_violations(scene: Scene, last: np.ndarray, K: int
                     ) -> tuple[list[Violation], tuple[float | None, float | None, float | None]]:
    """The goal's violations at the final configuration ``last`` ``(n_sections, 3)`` and
    ``(tip error [m], direction error [rad], wrap angle [rad])`` (None where n/a)."""
    robot, goal = scene.robot, scene.goal
    violations: list[Violation] = []
    tip_error = direction_error = wrap = None
    if isinstance(goal, ReachGoal):
        T = robot.tip_transform(last)
        tip_error = float(np.linalg.norm(T[:3, 3] - goal.position))
        if tip_error > goal.tolerance:
            got, limit = _apart(tip_error, goal.tolerance)
            violations.append(Violation(ViolationKind.GOAL, f"tip {got} m from the goal, "
                                        f"tolerance {limit} m", K - 1))
        if goal.direction is not None:
            cos = float(np.clip(T[:3, 2] @ goal.direction, -1.0, 1.0))
            direction_error = math.acos(cos)
            if direction_error > goal.direction_tolerance:
                got, limit = _apart(math.degrees(direction_error),
                                    math.degrees(goal.direction_tolerance))
                violations.append(Violation(
                    ViolationKind.GOAL, f"tip direction {got} deg off, tolerance {limit} deg",
                    K - 1))
    else:
        wrap, band = wrap_measures(scene, last)
        if abs(wrap) < goal.angle:
            got, limit = _apart(math.degrees(abs(wrap)), math.degrees(goal.angle))
            violations.append(Violation(ViolationKind.GOAL, f"winds {got} deg, at least "
                                        f"{limit} deg required", K - 1))
        if band > goal.gap + 1e-9:
            got, limit = _apart(band, goal.gap)
            violations.append(Violation(ViolationKind.GOAL, f"a wrapping section is {got} m "
                                        f"from {goal.object}, gap {limit} m", K - 1))
    return violations, (tip_error, direction_error, wrap)


def _apart(value: float, limit: float) -> tuple[str, str]:
    """``value`` and the ``limit`` it breaks, to 4 significant digits or as many more as
    tell them apart (a 20.004 deg error against a 20 deg tolerance reads "20.004")."""
    for digits in range(4, 12):
        a, b = f"{value:.{digits}g}", f"{limit:.{digits}g}"
        if a != b:
            return a, b
    return a, b


def wrap_measures(scene: Scene, q: np.ndarray, points_per_section: int = 64
                  ) -> tuple[float, float]:
    """``(winding angle [rad], largest surface gap [m])`` of the wrapping sections at
    ``q``: the gap is the largest distance from the arm's surface (backbone distance minus
    the radius) to the wrapped object's surface over the backbone samples."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    pts, _ = scene.robot.backbone(q, points_per_section)
    chosen = [k - 1 for k in goal.sections]
    ordered = np.concatenate([pts[k] for k in chosen])
    angle = winding_angle(ordered, goal.axis_point, goal.axis_direction)
    radii = np.concatenate([np.full(points_per_section, scene.robot.sections[k].diameter / 2)
                            for k in chosen])
    gap = signed_distance(scene.obstacle(goal.object), ordered) - radii
    return angle, float(gap.max())
