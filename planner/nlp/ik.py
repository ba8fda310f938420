"""Goal-only inverse kinematics: configurations that satisfy a scene's goal.

One configuration ``q`` ``(n_sections, 3)`` and its efforts, inside the material and
actuator-length limits, held by statics, clear of the obstacles, and at the goal (the IK
problem of :func:`planner.nlp.problems.build_ik`), solved from several starts. The least squares
of a reach goal without a tip direction is solved first by a Gauss-Newton SQP
(``sqpmethod`` + ``daqp``, convex QPs), and by IPOPT from the same start when that fails or
verify rejects its goal (``solve_ik`` medians on a loaded machine: octarm 12 vs 24 ms with
IPOPT alone, cluttered-reach 32 vs 58 ms). With a tip direction the SQP ran out of
iterations on every start (air-octor, reach-through-gap), so IPOPT alone solves those.

Starts, in order (all deterministic given the ``numpy.random.Generator``):

* reach: the scene's start, then geometric seeds -- every section bent in the one plane
  through the arm's axis and the goal, with the single circular arc from the base to the
  goal (and, with a tip direction, arcs that also turn the tip towards it) -- then random
  starts whose bending planes scatter around that plane;
* wrap: the wrapping sections curled about the object's axis at the contact radius, the
  proximal sections bent (a small 2-D search) so that the curl is centred on the axis,
  both winding senses, the one whose curl the actuators come nearer to holding first
  (least :meth:`kinematics.Statics.shortfall`: on the example wrap one sense needs 78 N
  of 60 N cables, the other pushes by 3 N); then jittered copies of those and random
  curls.

Every start is solved in stages: first without the obstacles to get to the goal -- by the
SQP without the clearance rows where there is one, else by IPOPT with those rows disabled
(the clearance parameter set to :data:`FREE_CLEARANCE`, so ``d - need >= clearance`` always
holds). An SQP solution that keeps every clearance row anyway solves the full problem and
goes straight to the judge (cluttered-reach's suite problems: ``solve_ik`` 13.4 -> 4.2 ms
median). Otherwise the full problem follows from that solution, once per sample-margin
scale of :data:`planner.nlp.problems.MARGIN_LADDER` (each from the previous solution) until the
judge accepts. The scene's start (reach goals) gets the SQP without the obstacles, and
then, unless the judge accepted its solution, the full problem directly. Each
candidate is checked independently with :func:`planner.verification.judge.verify` as a
one-waypoint path (only its start-mismatch violation ignored), so a returned goal is one
the judge accepts (unless the caller asks for no judge, ``judge=False``, and judges what
it builds of the goals itself); the
search stops at ``max_solutions`` accepted goals.

Unreachable goals are reported before any solve when the goal lies farther from the base
than the fully extended arm (plus tolerance), or after every start failed.
"""

from __future__ import annotations

import enum
import logging
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from kinematics import Statics
from kinematics.robot import Section
from planner.geometry.sdf import signed_distance
from planner.geometry.wrap import winding_angle
from planner.nlp.problems import (
    MARGIN_LADDER,
    PlannerWorkspace,
    clearance_holds,
    initial_efforts,
    parameters,
    solve,
)
from planner.scene.model import ReachGoal, Scene, WrapGoal
from planner.verification.judge import ViolationKind, Worlds, goal_violations, verify

logger = logging.getLogger(__name__)

#: Clearance parameter [m] of the first stage: every clearance row ``d - need >=
#: clearance`` holds for any configuration near the scene (obstacle rows disabled).
FREE_CLEARANCE = -1.0
#: Largest normalised bend ``|kappa| d / 2`` used by the seeds (inside the material limit).
SEED_BEND = 0.85


class IKStatus(enum.Enum):
    """Outcome of :func:`solve_ik`, with a human message."""

    FOUND = "found goal configurations"
    OUT_OF_REACH = "the goal is farther from the base than the fully extended arm"
    ALL_STARTS_FAILED = "no start led to a goal configuration"
    TIME_LIMIT = "the time limit ran out before a goal configuration was found"


@dataclass(frozen=True)
class IKResult:
    """``solutions``: goal configurations ``(n_sections, 3)`` [m, 1/m], best (lowest cost)
    first; ``margin_scales``: the sample-margin scale each was found with (the trajectory
    NLP needs no more margin than that, or its goal is out of its reach);
    ``iterations`` and ``seconds`` summed over all starts, ``check_seconds`` of those spent
    judging candidates with :func:`verify`; ``solves`` SQP and IPOPT runs;
    ``closest``: when none was found, why the judge rejected the best (lowest cost)
    candidate the solves converged to (None when no solve converged)."""

    status: IKStatus
    solutions: tuple[np.ndarray, ...] = ()
    costs: tuple[float, ...] = ()
    margin_scales: tuple[float, ...] = ()
    iterations: int = 0
    solves: int = 0
    seconds: float = 0.0
    returns: tuple[str, ...] = field(default=(), repr=False)
    closest: str | None = None
    check_seconds: float = 0.0

    @property
    def found(self) -> bool:
        return self.status is IKStatus.FOUND


def out_of_reach(scene: Scene) -> bool:
    """True when no configuration can possibly meet the goal: the goal point (reach) or the
    wrapped object's surface (wrap) is farther from the base than the longest arm."""
    robot = scene.robot
    base = robot.T_world_base[:3, 3]
    longest = robot.max_length
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        return float(np.linalg.norm(goal.position - base)) > longest + goal.tolerance
    distance = float(signed_distance(scene.obstacle(goal.object), base[None])[0])
    return distance > longest


def goal_problems(scene: Scene, q: np.ndarray, statics: Statics | None = None,
                  worlds: Worlds | None = None) -> str | None:
    """Why :func:`verify` rejects ``q`` as a one-waypoint path (the start aside), or None
    when it accepts it. ``statics``, ``worlds``: the scene's, to reuse (see
    :func:`verify`)."""
    v = verify(scene, np.asarray(q)[None], statics=statics, worlds=worlds)
    problems = [f"{x.kind.name.lower()}: {x.detail}" for x in v.violations
                if x.kind is not ViolationKind.START]
    return "; ".join(problems) or None


def goal_miss(scene: Scene, q: np.ndarray) -> str | None:
    """Why ``q`` ``(n_sections, 3)`` misses the goal itself (:func:`verify`'s goal check
    alone: tip position and direction, or winding and band), or None when it meets it."""
    violations, _ = goal_violations(scene, np.asarray(q, float), 1)
    return "; ".join(f"goal: {x.detail}" for x in violations) or None


# ---- starts ----
class _FreeSolve(NamedTuple):
    """A solve without the obstacles (see ``run_free`` in :func:`solve_ik`): ``z``, ``e``,
    whether it converged, its cost, and whether its solution ``kept`` every clearance row
    (it then solves the full problem)."""

    z: np.ndarray
    e: np.ndarray
    converged: bool
    cost: float
    kept: bool


@dataclass(frozen=True)
class _Start:
    label: str
    q: np.ndarray  # (n_sections, 3) [m, 1/m]
    sign: float = 1.0  # wrap: winding sense of the goal rows


def _seed_lengths(sec: Section) -> tuple[float, float]:
    """Length range [m] of a section's seeds: its material range, and for a section of
    pulling cables without a pressure chamber no longer than its rest length (statics:
    cables only compress it)."""
    lo, hi = sec.length
    if (sec.stiffness is not None and sec.chamber is None
            and sec.actuation.kind.value == "cables"):
        hi = max(lo + 0.1 * (hi - lo), min(hi, 0.97 * sec.stiffness.rest_length))
    return lo, hi


def _clip_q(scene: Scene, q: np.ndarray) -> np.ndarray:
    """``q`` with lengths inside their seed ranges (:func:`_seed_lengths`) and every bend
    below :data:`SEED_BEND` of the material limit (``|kappa| d / 2 < 1 - s_min / s``)."""
    q = np.array(q, float)
    for k, sec in enumerate(scene.robot.sections):
        lo, hi = _seed_lengths(sec)
        q[k, 0] = float(np.clip(q[k, 0], lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo)))
        limit = SEED_BEND * (1.0 - lo / q[k, 0]) * 2.0 / sec.diameter
        norm = float(np.hypot(q[k, 1], q[k, 2]))
        if norm > limit:
            q[k, 1:] *= limit / norm
    return q


def _base_frame(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    T = scene.robot.T_world_base
    return T[:3, :3], T[:3, 3]


def _planar(scene: Scene, target: np.ndarray) -> tuple[float, float, float]:
    """The target in the base frame as ``(azimuth of its bending plane, r, h)``: its
    horizontal distance from the arm's axis and its height along it."""
    R, o = _base_frame(scene)
    local = R.T @ (np.asarray(target, float) - o)
    return math.atan2(local[1], local[0]), float(np.hypot(local[0], local[1])), float(local[2])


def _in_plane(scene: Scene, lengths: np.ndarray, kappas: np.ndarray, phi: float
              ) -> np.ndarray:
    """Every section bent with signed curvature ``kappas[k]`` in the plane at azimuth
    ``phi`` of the base frame (constant-curvature sections keep that plane)."""
    q = np.column_stack([lengths, kappas * math.cos(phi), kappas * math.sin(phi)])
    return _clip_q(scene, q)


def _arc_points(lengths: np.ndarray, kappas: np.ndarray) -> tuple[np.ndarray, float]:
    """Planar chain of arcs from the origin, tangent +h: tip ``(r, h)`` and heading
    (angle of the tangent from +h towards +r)."""
    x = np.zeros(2)
    heading = 0.0
    for s, k in zip(lengths, kappas, strict=True):
        t = np.array([math.sin(heading), math.cos(heading)])
        nrm = np.array([math.cos(heading), -math.sin(heading)])
        th = k * s
        if abs(th) < 1e-9:
            x = x + s * t
        else:
            x = x + (math.sin(th) / k) * t + ((1.0 - math.cos(th)) / k) * nrm
        heading += th
    return x, heading


def _reach_seeds(scene: Scene) -> list[_Start]:
    """Geometric reach starts: every section in the plane of the goal, one arc to it (a
    small search over the split between a shared curvature and the section lengths;
    with a tip direction, also matching the heading in that plane)."""
    goal = scene.goal
    assert isinstance(goal, ReachGoal)
    robot = scene.robot
    phi, r, h = _planar(scene, goal.position)
    lo = np.array([_seed_lengths(sec)[0] for sec in robot.sections])
    hi = np.array([_seed_lengths(sec)[1] for sec in robot.sections])
    kmax = np.array([SEED_BEND * 2.0 / sec.diameter for sec in robot.sections])
    want_heading = None
    if goal.direction is not None:
        R, _ = _base_frame(scene)
        d = R.T @ goal.direction
        u = np.array([math.cos(phi), math.sin(phi), 0.0])
        want_heading = math.atan2(float(d @ u), float(d[2]))
    n = robot.n_sections
    best: list[tuple[float, np.ndarray, np.ndarray]] = []
    grid = np.linspace(0.05, 0.95, 7)
    # candidate curvature profiles: uniform, and proximal / distal heavier
    profiles = [np.ones(n), np.linspace(1.5, 0.5, n), np.linspace(0.5, 1.5, n)]
    if n > 1:
        profiles.append(np.r_[np.full(n - 1, -0.4), 2.0])
    for prof in profiles:
        for frac in grid:
            lengths = lo + frac * (hi - lo)
            # shared curvature scale: bisection-free scan, keep the closest tips
            for scale in np.linspace(-1.0, 1.0, 41):
                kap = np.clip(scale * prof * kmax.min() * 0.6, -kmax, kmax)
                kap = np.array([kk * min(1.0, (1 - lo[i] / lengths[i]) / SEED_BEND)
                                for i, kk in enumerate(kap)])
                tip, heading = _arc_points(lengths, kap)
                err = float(np.hypot(tip[0] - r, tip[1] - h))
                if want_heading is not None:
                    err += 0.05 * abs(math.remainder(heading - want_heading, 2 * math.pi))
                best.append((err, lengths, kap))
    best.sort(key=lambda c: c[0])
    seeds, kept = [], []
    for _, lengths, kap in best:
        v = np.r_[lengths, kap]
        if any(np.linalg.norm(v - w) < 0.5 for w in kept):
            continue
        kept.append(v)
        seeds.append(_Start("arc", _in_plane(scene, lengths, kap, phi)))
        if len(seeds) == 3:
            break
    return seeds


def _random_reach(scene: Scene, rng: np.random.Generator) -> _Start:
    """Random lengths and curvatures whose bending planes scatter about the goal's plane."""
    goal = scene.goal
    assert isinstance(goal, ReachGoal)
    phi0, _, _ = _planar(scene, goal.position)
    q = np.zeros((scene.robot.n_sections, 3))
    for k, sec in enumerate(scene.robot.sections):
        lo, hi = _seed_lengths(sec)
        s = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.1 * (hi - lo))
        kap = rng.uniform(-0.6, 0.9) * (1.0 - lo / s) * 2.0 / sec.diameter
        phi = phi0 + rng.normal(0.0, 0.6)
        q[k] = [s, kap * math.cos(phi), kap * math.sin(phi)]
    return _Start("random", _clip_q(scene, q))


def _wrap_plane(scene: Scene) -> tuple[float, np.ndarray, np.ndarray] | None:
    """For a wrap goal: the azimuth ``phi`` of the base-frame plane normal to the object's
    axis (None when the axis is nearly along the arm), the axis point in that plane's
    ``(r, h)`` coordinates and the axis direction in the base frame."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    R, o = _base_frame(scene)
    a = R.T @ goal.axis_direction
    a = a / np.linalg.norm(a)
    u = np.cross(a, [0.0, 0.0, 1.0])
    if np.linalg.norm(u) < 0.3:
        return None
    u /= np.linalg.norm(u)
    c = R.T @ (goal.axis_point - o)
    c = c - (c @ a) * a
    phi = math.atan2(u[1], u[0])
    return phi, np.array([float(c @ u), float(c[2])]), a


def _wrap_seeds(scene: Scene, rng: np.random.Generator, jitter: float = 0.0
                ) -> list[_Start]:
    """Wrap starts, one per winding sense: the wrapping sections on the circle of contact
    radius about the axis, the sections before them bent (a grid search over a shared
    curvature and length fraction) so that the circle's centre falls on the axis."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    robot = scene.robot
    plane = _wrap_plane(scene)
    obj = scene.obstacle(goal.object)
    radius = float(getattr(obj, "radius", 0.05))
    wrap_idx = [k - 1 for k in goal.sections]
    first = min(wrap_idx)
    prox = list(range(first))
    seeds = []
    if plane is None:
        return seeds
    phi, c, _ = plane
    lo = np.array([_seed_lengths(sec)[0] for sec in robot.sections])
    hi = np.array([_seed_lengths(sec)[1] for sec in robot.sections])
    R_c = np.array([radius + sec.diameter / 2.0 + goal.gap / 2.0 for sec in robot.sections])
    turn = goal.angle + math.radians(8.0)
    for side in (1.0, -1.0):
        best = None
        kmax = min([SEED_BEND * (1 - lo[k] / hi[k]) * 2.0 / robot.sections[k].diameter
                    for k in prox] or [0.0])
        for frac in np.linspace(0.0, 1.0, 21):
            for kap in np.linspace(-kmax, kmax, 41):
                lengths = lo[prox] + frac * (hi[prox] - lo[prox])
                tip, heading = _arc_points(lengths, np.full(len(prox), kap))
                nrm = side * np.array([math.cos(heading), -math.sin(heading)])
                centre = tip + R_c[first] * nrm
                err = float(np.linalg.norm(centre - c))
                if best is None or err < best[0]:
                    best = (err, lengths, kap)
        assert best is not None
        _, lengths, kap = best
        q_len = 0.5 * (lo + hi)
        kappas = np.zeros(robot.n_sections)
        q_len[prox] = lengths
        kappas[prox] = kap
        # wrapping sections share the turn in proportion to their reach
        arc = np.array([R_c[k] for k in wrap_idx])
        share = (hi[wrap_idx] - lo[wrap_idx])
        s_w = np.clip(turn * arc * share / share.sum(), lo[wrap_idx], hi[wrap_idx])
        q_len[wrap_idx] = s_w
        kappas[wrap_idx] = side / arc
        if jitter:
            q_len = q_len * (1.0 + jitter * rng.normal(0.0, 1.0, robot.n_sections))
            kappas = kappas * (1.0 + jitter * rng.normal(0.0, 1.0, robot.n_sections))
        q = _in_plane(scene, q_len, kappas, phi)
        if jitter:
            q[:, 1:] += jitter * rng.normal(0.0, 1.0, (robot.n_sections, 2)) * np.abs(
                q[:, 1:]).max()
            q = _clip_q(scene, q)
        seeds.append(_Start("curl" if not jitter else "curl-jitter", q,
                            _winding_sign(scene, q, side)))
    return seeds


def _winding_sign(scene: Scene, q: np.ndarray, fallback: float) -> float:
    """The sense (+1 / -1) in which ``q``'s wrapping sections wind about the axis."""
    goal = scene.goal
    assert isinstance(goal, WrapGoal)
    pts = np.asarray(scene.robot.backbone(q, 16)[0])
    ordered = np.concatenate([pts[k - 1] for k in goal.sections])
    w = float(winding_angle(ordered, goal.axis_point, goal.axis_direction))
    return math.copysign(1.0, w) if abs(w) > 1e-6 else fallback


def _starts(scene: Scene, rng: np.random.Generator, statics: Statics | None
            ) -> Iterator[_Start]:
    """Every start, in the order tried (an endless stream; the caller stops)."""
    if isinstance(scene.goal, WrapGoal):
        def nearest_held(seeds: list[_Start]) -> list[_Start]:
            if statics is None:
                return seeds
            return sorted(seeds, key=lambda start: statics.shortfall(start.q))

        yield from nearest_held(_wrap_seeds(scene, rng))
        while True:
            yield from nearest_held(_wrap_seeds(scene, rng, jitter=0.15))
    yield _Start("scene start", np.array(scene.start, float))
    yield from _reach_seeds(scene)
    while True:
        yield _random_reach(scene, rng)


# ---- solving ----
def solve_ik(scene: Scene, workspace: PlannerWorkspace, rng: np.random.Generator, *,
             starts: int = 8, max_solutions: int = 1, deadline: float = math.inf,
             worlds: Worlds | None = None, sqp_only: bool = False, judge: bool = True
             ) -> IKResult:
    """Goal configurations of ``scene`` (see the module docstring).

    Args:
        scene: the problem; its goal and obstacles.
        workspace: holds the built IK solver (built on first use).
        rng: source of the random starts.
        starts: at most this many starts (each a few SQP and IPOPT solves).
        max_solutions: stop after this many verified goal configurations.
        deadline: ``time.perf_counter()`` value [s] after which no new solve starts.
        worlds: :meth:`Worlds.of` this scene, to judge the candidates in (built when None).
        sqp_only: where the Gauss-Newton SQP solves the problem (a reach goal without a tip
            direction), no IPOPT after it fails: quick failures, for callers with a fallback
            of their own (:mod:`planner.guesses.pushed`).
        judge: check each candidate with :func:`verify` (:func:`goal_problems`); False:
            accept a converged solve whose rows all hold when it meets the goal itself
            (:func:`goal_miss`), for callers that judge what they build of the
            goals anyway (:mod:`planner.guesses.pushed`: its whole path).
    """
    t0 = time.perf_counter()
    if out_of_reach(scene):
        return IKResult(IKStatus.OUT_OF_REACH, seconds=time.perf_counter() - t0)
    built = workspace.ik(scene)
    statics = workspace.statics(scene)
    ctx = built.extra["ctx"]
    n = scene.robot.n_sections
    found: list[tuple[float, np.ndarray, float]] = []
    rejected: list[tuple[float, str]] = []  # (cost, why) of the judged candidates
    iterations, solves, returns, checking = 0, 0, [], 0.0
    timed_out = False

    fast = "gauss_newton" in built.extra
    ipopt = not (fast and sqp_only)  # IPOPT after (or instead of) the SQP
    worlds = worlds or Worlds.of(scene, workspace.judging)  # for every candidate

    def run_once(z0: np.ndarray, e0: np.ndarray, p: np.ndarray, gauss_newton: bool,
                 clearance: bool = True) -> tuple[np.ndarray, np.ndarray, bool, float]:
        nonlocal iterations, solves
        x, stats, cost = solve(built, p, np.concatenate([z0.ravel(), e0]), deadline,
                               gauss_newton, clearance)
        solves += 1
        iterations += int(stats.get("iter_count", 0))
        label = ("gn:" if gauss_newton else "") + ("" if clearance else "free:")
        returns.append(label + str(stats.get("return_status", "")))
        return x[:3 * n].reshape(n, 3), x[3 * n:], bool(stats.get("success")), cost

    def efforts(z0: np.ndarray) -> np.ndarray:
        return initial_efforts(statics, ctx, built.scaling.to_q(z0)[None])[0]

    def run(z0: np.ndarray, e0: np.ndarray | None, p: np.ndarray,
            judge: tuple[str, float] | None = None
            ) -> tuple[np.ndarray, np.ndarray, bool, float, bool]:
        """Solve from ``(z0, e0)``: the Gauss-Newton SQP first, IPOPT when it fails (or,
        ``judge = (label, mu)``, when verify rejects its goal). ``(z, e, converged, cost,
        accepted)``; ``accepted`` is False without ``judge``."""
        e0 = efforts(z0) if e0 is None else e0
        if fast:
            z, e, ok, cost = run_once(z0, e0, p, True)
            if ok and (judge is None or consider(z, cost, *judge)):
                return z, e, True, cost, judge is not None
            if not ipopt:  # converged or not, as the SQP says (the ladder reads it)
                return z, e, ok, cost, False
        z, e, ok, cost = run_once(z0, e0, p, False)
        return z, e, ok, cost, judge is not None and consider(z, cost, *judge)

    def run_free(z0: np.ndarray, p: np.ndarray, fallback: bool = True, sqp: bool = True
                 ) -> _FreeSolve:
        """Solve from ``z0`` without the obstacles: the Gauss-Newton SQP without the
        clearance rows (``sqp``), else (``fallback``) IPOPT with them disabled; ``kept``
        only for an SQP solution (checked against the clearance rows of ``p``)."""
        e0 = efforts(z0)
        z, e, ok, cost = z0, e0, False, math.inf
        if fast and sqp:
            z, e, ok, cost = run_once(z0, e0, p, True, clearance=False)
            if ok:
                x = np.concatenate([z.ravel(), e])
                return _FreeSolve(z, e, True, cost, clearance_holds(built, p, x))
        if fallback and ipopt:
            p_off = p.copy()
            p_off[3 * n] = FREE_CLEARANCE  # the clearance follows start_z in the parameters
            z, e, ok, cost = run_once(z0, e0, p_off, False)
        return _FreeSolve(z, e, ok, cost, False)

    def consider(z: np.ndarray, cost: float, label: str, mu: float) -> bool:
        nonlocal checking
        q = built.scaling.to_q(z)
        t_check = time.perf_counter()
        problems = (goal_problems(scene, q, statics, worlds) if judge
                    else goal_miss(scene, q))
        checking += time.perf_counter() - t_check
        if problems is None:
            found.append((cost, q, mu))
            logger.debug("IK start %s: accepted", label)
            return True
        logger.debug("IK start %s: rejected (%s)", label, problems)
        rejected.append((cost, problems))
        return False

    lo = np.tile([0.0, -0.99, -0.99], (n, 1))
    stream = _starts(scene, rng, statics)
    for attempt in range(starts):
        if time.perf_counter() > deadline:
            timed_out = True
            break
        start = next(stream)
        z0 = np.clip(built.scaling.to_z(start.q), lo, 1.0 - 1e-3)
        p_full = parameters(scene, built, None, wrap_sign=start.sign)  # the IK has no slots
        accepted = False
        free = None  # stage 1's solution, when already computed
        if attempt == 0 and not isinstance(scene.goal, WrapGoal):
            # The scene's start: the full problem directly (goals near the start), after
            # its SQP without the obstacles when their rows stay inactive at its solution
            # (cluttered-reach: ~3x faster).
            free = run_free(z0, p_full, fallback=False) if fast else None
            accepted = free is not None and free.kept and consider(free.z, free.cost,
                                                                    start.label, 1.0)
            if not accepted:
                accepted = run(z0, None, p_full, (start.label, 1.0))[4]
            if not accepted and (free is None or not free.converged) and \
                    time.perf_counter() <= deadline:
                free = run_free(z0, p_full, sqp=False)  # no SQP solution: IPOPT instead
        if not accepted and time.perf_counter() <= deadline:
            # stage 1: no obstacles; stage 2: everything, from stage 1's solution, then
            # down the sample-margin ladder from the last solution. The judge, not IPOPT's
            # status, decides: the NLP's margins (smooth distances, effort margins) are
            # stricter than verify, so a solve that IPOPT calls infeasible can still end at
            # an accepted goal.
            # A smaller margin is tried only after a solve that converged (to a goal the
            # judge rejected): one that ran out of iterations or was found infeasible says
            # nothing about the margin, and the next start is the better bet (wrap-pole:
            # 4.8 s -> 2.4 s of IK on a loaded machine).
            # Where stage 1's solution already keeps the clearance rows, it solves the full
            # problem too: the judge's verdict on it is final for this start (smaller
            # margins leave it where it is; the old IPOPT retry from a rejected SQP goal is
            # not made either, as IPOPT would stop at the same point).
            judged = free is not None  # the scene's start: stage 1 done, a kept goal judged
            z, e, reached, cost, kept = free if judged else run_free(z0, p_full)
            if kept and not judged:
                accepted = consider(z, cost, f"{start.label} (margin scale 1)", 1.0)
            # sqp_only: no stage 1 solution, no stage 2 (it would repeat the full SQP from
            # this start)
            ladder = () if kept or not (ipopt or reached) else MARGIN_LADDER
            for mu in ladder:
                if accepted or time.perf_counter() > deadline:
                    break
                p_mu = p_full.copy()
                p_mu[-1] = mu
                z, e, converged, _, accepted = run(
                    z, e, p_mu, (f"{start.label} (margin scale {mu:g})", mu))
                if not converged:
                    break
        if accepted and len(found) >= max_solutions:
            break
    found.sort(key=lambda c: c[0])
    seconds = time.perf_counter() - t0
    if found:
        status = IKStatus.FOUND
    else:
        status = IKStatus.TIME_LIMIT if timed_out else IKStatus.ALL_STARTS_FAILED
    closest = None if found or not rejected else min(rejected, key=lambda r: r[0])[1]
    return IKResult(status, tuple(q for _, q, _ in found), tuple(c for c, _, _ in found),
                    tuple(mu for _, _, mu in found), iterations, solves, seconds,
                    tuple(returns), closest, checking)
