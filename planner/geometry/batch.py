"""Batched analytic distances between capsules and primitive obstacles, in NumPy.

The judge measures many capsule chains (one per collision sample) against every
obstacle; FCL answers one (capsule, obstacle) pair per Python call. Here all pairs of
many chains are measured at once, in closed form where one exists:

- The signed distance of a capsule (axis ``a + t (b - a)``, radius ``r``) to a convex solid
  with signed distance ``sd`` is ``min_t sd(a + t (b - a)) - r``: negative when they overlap,
  then minus the penetration depth as :func:`planner.geometry.penetration.penetration`
  measures it (``r - min_t sd``), positive otherwise, the distance
  :mod:`planner.geometry.separation` refines. ``t -> sd(a + t (b - a))`` is convex
  (``sd`` of a convex solid is convex) and ``|b - a|``-Lipschitz (``sd`` is 1-Lipschitz).
- Sphere: the distance from its centre to the axis segment, minus both radii (exact).
- Capsule: the distance between the two axis segments, minus both radii (exact, closed
  form: :func:`planner.geometry.sdf.segment_segment_closest`).
- Box: outside it, the squared distance along the segment is piecewise quadratic between
  the (at most six) parameters where the segment crosses a slab's plane; its minimum is at
  a breakpoint or at a piece's stationary point (exact). A segment that meets the box: there
  ``sd = max_i (|p_i| - h_i)``, the largest of six linear functions of ``t``, which bounds
  ``sd`` from below everywhere and equals it inside, so the minimum is that of the upper
  envelope of six lines, at ``t = 0, 1`` or where two lines cross (exact).
- Cylinder: a vectorised bracketing search of the convex ``t -> sd`` (:func:`_cylinder_min`);
  the final bracket ``[lo, hi]`` holds the minimiser, so the smallest sample minus
  ``|b - a| (hi - lo)`` bounds the minimum from below (Lipschitz), rigorously up to a
  rounding guard: :attr:`Minima.lower`. Before it, the capsule that encloses the cylinder
  (same axis and radius) bounds a pair's distance from below in closed form, so only the
  pairs it cannot rule out are searched.

:func:`group_minima` finds, per group of capsules (a section of one sample), the nearest
obstacle and its distance, after a pruning step: the signed distance at a capsule's axis
midpoint, minus ``|b - a| / 2``, bounds the capsule's distance from below and the value at
the midpoint from above, so only pairs whose lower bound reaches the group's smallest upper
bound are measured exactly. :func:`capsule_batch` builds the capsule chains of many
configurations at once, the same as :func:`planner.geometry.capsules.arm_capsules` for
each.

Poses follow :mod:`planner.geometry.shapes` (flat 16-tuples, :func:`pose_matrix`); all
lengths in metres, points in the world frame unless stated.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from kinematics.arc import bend_coefficients
from kinematics.robot import Robot
from planner.geometry.capsules import (
    DEFAULT_MAX_CHORDS,
    DEFAULT_TOLERANCE,
    MAX_SUBARC_ANGLE,
    sagitta,
)
from planner.geometry.primitives import (
    BOX,
    CAPSULE,
    CYLINDER,
    SPHERE,
    Primitives,
    box2_distance,
    point_distances,
)
from planner.geometry.sdf import segment_segment_closest

logger = logging.getLogger(__name__)

__all__ = [
    "SEARCH_POINTS",
    "SEARCH_ROUNDS",
    "CapsuleBatch",
    "Minima",
    "capsule_batch",
    "capsule_distances",
    "chords_batch",
    "group_minima",
    "pair_distances",
]

#: Samples per round of a cylinder pair's search (odd: the bracket shrinks by 8 a round).
SEARCH_POINTS = 17
#: Rounds of that search: the final bracket is 8^-12 (1.5e-11) of the capsule's axis.
SEARCH_ROUNDS = 12
#: Relative rounding guard of the rigorous lower bounds.
_ROUNDING = 1e-12


def _local(prims: Primitives, points: np.ndarray, obstacle: np.ndarray | None = None
           ) -> np.ndarray:
    """World ``points`` in obstacle frames: ``(P, 3) -> (P, J, 3)`` for every obstacle, or
    ``(M, 3) -> (M, 3)`` in the frame of ``obstacle[m]`` when given."""
    if obstacle is None:
        rel = points[:, None, :] - prims.origin[None]
        return np.einsum("pjk,jkl->pjl", rel, prims.rot)
    rel = points - prims.origin[obstacle]
    return np.einsum("mk,mkl->ml", rel, prims.rot[obstacle])


# ---- exact segment minima, per (segment, obstacle) pair, in the obstacle's frame ----

def _sphere_min(a: np.ndarray, b: np.ndarray, radius: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(min_t sd, t)`` of segments ``(M, 3)`` to spheres at the origin."""
    d = b - a
    dd = np.einsum("mi,mi->m", d, d)
    t = np.clip(np.divide(-np.einsum("mi,mi->m", a, d), dd, out=np.zeros_like(dd),
                          where=dd > 0.0), 0.0, 1.0)
    return np.linalg.norm(a + t[:, None] * d, axis=1) - radius, t


def _capsule_min(a: np.ndarray, b: np.ndarray, radius: np.ndarray, half_length: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(min_t sd, t)`` of segments ``(M, 3)`` to capsules along local z."""
    lo = np.zeros_like(a)
    lo[:, 2] = -half_length
    hi = -lo
    dist, s, _ = segment_segment_closest(a, b, lo, hi)
    return dist - radius, s


def _box_outside(a: np.ndarray, b: np.ndarray, half: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """``(distance, t)`` from segments ``(M, 3)`` to boxes ``|x_i| <= half_i`` ``(M, 3)``:
    the minimum of the piecewise quadratic squared distance (0 where a segment meets its
    box)."""
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        cuts = np.concatenate([(half - a) / d, (-half - a) / d], axis=1)  # (M, 6)
    cuts = np.where(np.isfinite(cuts), np.clip(cuts, 0.0, 1.0), 0.0)
    m = a.shape[0]
    knots = np.sort(np.concatenate([np.zeros((m, 1)), cuts, np.ones((m, 1))], axis=1), axis=1)
    mid = 0.5 * (knots[:, 1:] + knots[:, :-1])  # (M, 7): a point inside each piece
    p_mid = a[:, None, :] + mid[..., None] * d[:, None, :]
    h = half[:, None, :]
    active = np.abs(p_mid) > h  # the axes outside their slab on the piece
    sign = np.sign(p_mid)
    c0 = np.where(active, sign * a[:, None, :] - h, 0.0)
    c1 = np.where(active, sign * d[:, None, :], 0.0)
    alpha, beta = (c1 * c1).sum(axis=-1), (c0 * c1).sum(axis=-1)
    stationary = np.divide(-beta, alpha, out=mid.copy(), where=alpha > 0.0)
    stationary = np.clip(stationary, knots[:, :-1], knots[:, 1:])
    cand = np.concatenate([knots, stationary], axis=1)  # (M, 15)
    p = a[:, None, :] + cand[..., None] * d[:, None, :]
    g = (np.maximum(np.abs(p) - h, 0.0) ** 2).sum(axis=-1)
    j = g.argmin(axis=1)
    rows = np.arange(m)
    return np.sqrt(g[rows, j]), cand[rows, j]


def _box_inside(a: np.ndarray, b: np.ndarray, half: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(min_t max_i (|p_i(t)| - h_i), t)``: the lowest point of the upper envelope of the
    six lines ``+-p_i(t) - h_i`` on ``[0, 1]`` (at an end or where two lines cross)."""
    d = b - a
    c = np.concatenate([a - half, -a - half], axis=1)  # (M, 6) values at t = 0
    g = np.concatenate([d, -d], axis=1)  # (M, 6) slopes
    i, j = np.triu_indices(6, 1)
    dg = g[:, i] - g[:, j]
    cross = np.divide(c[:, j] - c[:, i], dg, out=np.zeros_like(dg), where=dg != 0.0)
    m = a.shape[0]
    cand = np.concatenate([np.zeros((m, 1)), np.ones((m, 1)), np.clip(cross, 0.0, 1.0)],
                          axis=1)  # (M, 17)
    env = (c[:, None, :] + g[:, None, :] * cand[..., None]).max(axis=-1)
    k = env.argmin(axis=1)
    rows = np.arange(m)
    return env[rows, k], cand[rows, k]


def _box_min(a: np.ndarray, b: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(min_t sd, t)`` of segments ``(M, 3)`` to boxes of half sizes ``(M, 3)``."""
    dist, t = _box_outside(a, b, half)
    meets = np.flatnonzero(dist <= 0.0)
    if meets.size:
        inside, t_in = _box_inside(a[meets], b[meets], half[meets])
        dist[meets], t[meets] = np.minimum(inside, 0.0), t_in
    return dist, t


def _cylinder_min(a: np.ndarray, b: np.ndarray, radius: np.ndarray, half_length: np.ndarray,
                  rounds: int = SEARCH_ROUNDS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(value, lower, t)`` of segments ``(M, 3)`` to cylinders along local z, by a
    bracketing grid search of the convex ``f(t) = sd(a + t (b - a))``: each round samples
    :data:`SEARCH_POINTS` evenly in the bracket, and the bracket becomes the two cells
    around the smallest sample (a convex function's minimiser lies there), 2 / (points - 1)
    of its width. ``value``: the smallest sample (an upper bound of the minimum); ``lower``:
    ``value - |b - a| (hi - lo)`` (the minimiser lies in the final bracket and ``f`` is
    ``|b - a|``-Lipschitz), less a rounding guard."""
    d = b - a
    m = a.shape[0]
    lo, hi = np.zeros(m), np.ones(m)
    grid = np.linspace(0.0, 1.0, SEARCH_POINTS)
    rows = np.arange(m)
    best_f, best_t = np.full(m, math.inf), np.zeros(m)
    last = SEARCH_POINTS - 1
    for _ in range(rounds):
        x = lo[:, None] + (hi - lo)[:, None] * grid[None]  # (M, points)
        p = a[:, None, :] + x[..., None] * d[:, None, :]
        fx = box2_distance(np.sqrt(p[..., 0] ** 2 + p[..., 1] ** 2), p[..., 2], radius[:, None],
                   half_length[:, None])
        j = fx.argmin(axis=1)
        f_j = fx[rows, j]
        better = f_j < best_f
        best_f, best_t = np.where(better, f_j, best_f), np.where(better, x[rows, j], best_t)
        lo, hi = x[rows, np.maximum(j - 1, 0)], x[rows, np.minimum(j + 1, last)]
    lipschitz = np.sqrt((d * d).sum(axis=1))
    lower = best_f - lipschitz * (hi - lo)
    lower = lower - _ROUNDING * (1.0 + np.abs(lower) + lipschitz)
    return best_f, lower, best_t


def pair_distances(prims: Primitives, starts: np.ndarray, ends: np.ndarray,
                   obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smallest signed distance [m] of segment ``m`` (``starts``, ``ends`` ``(M, 3)``,
    world) to primitive ``obstacle[m]`` ``(M,)``: ``(value, lower, t)``, each ``(M,)``.

    ``value = min_t sd(a + t (b - a))`` exactly for boxes, spheres and capsules (then
    ``lower == value``); for cylinders ``value`` is the search's smallest sample (within
    ~1e-11 of the axis length above the minimum) and ``lower`` a rigorous lower bound.
    ``t``: the segment fraction of the nearest (or deepest) point. Subtract a capsule's
    radius for its distance.
    """
    obstacle = np.asarray(obstacle, np.int64)
    a = _local(prims, np.asarray(starts, float).reshape(-1, 3), obstacle)
    b = _local(prims, np.asarray(ends, float).reshape(-1, 3), obstacle)
    m = obstacle.shape[0]
    value, lower, t = np.empty(m), np.empty(m), np.empty(m)
    kind = prims.kind[obstacle]
    for code in (BOX, SPHERE, CYLINDER, CAPSULE):
        sel = np.flatnonzero(kind == code)
        if not sel.size:
            continue
        j = obstacle[sel]
        if code == BOX:
            v, tt = _box_min(a[sel], b[sel], prims.half[j])
            lo = v
        elif code == SPHERE:
            v, tt = _sphere_min(a[sel], b[sel], prims.radius[j])
            lo = v
        elif code == CAPSULE:
            v, tt = _capsule_min(a[sel], b[sel], prims.radius[j], prims.half_length[j])
            lo = v
        else:
            v, lo, tt = _cylinder_min(a[sel], b[sel], prims.radius[j], prims.half_length[j])
        value[sel], lower[sel], t[sel] = v, lo, tt
    return value, lower, t


def capsule_distances(prims: Primitives, starts: np.ndarray, ends: np.ndarray,
                      radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance [m] of every capsule (axis ``starts`` -> ``ends`` ``(P, 3)``, radius
    ``radii`` ``(P,)``) to every primitive, dense: ``(value, lower)``, each ``(P, J)``
    (negative: minus the penetration depth; see :func:`pair_distances`)."""
    a, b = np.asarray(starts, float).reshape(-1, 3), np.asarray(ends, float).reshape(-1, 3)
    n_p, n_j = a.shape[0], len(prims)
    cap, obs = np.divmod(np.arange(n_p * n_j), n_j)
    v, lo, _ = pair_distances(prims, a[cap], b[cap], obs)
    r = np.asarray(radii, float).reshape(-1)[cap]
    return (v - r).reshape(n_p, n_j), (lo - r).reshape(n_p, n_j)


@dataclass(frozen=True)
class Minima:
    """Per group of capsules, its nearest (or deepest) primitive, ``(G,)`` arrays.

    ``value`` [m]: the smallest signed capsule distance (``inf`` for an empty group or no
    obstacles); ``lower`` [m]: a rigorous lower bound of it (equal but for cylinders);
    ``obstacle``: the primitive's index (``-1`` when none); ``capsule``: the capsule's row.
    """

    value: np.ndarray
    lower: np.ndarray
    obstacle: np.ndarray
    capsule: np.ndarray


def group_minima(prims: Primitives, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray,
                 group: np.ndarray, n_groups: int, active: np.ndarray | None = None) -> Minima:
    """The nearest primitive of each group of capsules (module docstring: pruned, then
    measured exactly).

    Args:
        prims: the obstacles.
        starts, ends: ``(P, 3)`` capsule axes [m]; radii: ``(P,)`` [m].
        group: ``(P,)`` int in ``[0, n_groups)``, the group of each capsule.
        active: ``(P,)`` bool, the capsules to measure (default all); the others count as
            infinitely far.

    Returns:
        :class:`Minima` of ``n_groups`` groups. Among equal distances the lowest capsule row,
        then obstacle index, is named (the order of
        :func:`planner.geometry.results.pair_order`).
    """
    value = np.full(n_groups, math.inf)
    lower = np.full(n_groups, math.inf)
    obstacle = np.full(n_groups, -1, np.int64)
    capsule = np.full(n_groups, -1, np.int64)
    rows = np.arange(np.shape(radii)[0]) if active is None else np.flatnonzero(active)
    if len(prims) == 0 or rows.size == 0:
        return Minima(value, lower, obstacle, capsule)
    a, b, r, g = starts[rows], ends[rows], radii[rows], group[rows]
    half_len = 0.5 * np.sqrt(((b - a) ** 2).sum(axis=1))
    at_mid = point_distances(prims, 0.5 * (a + b)) - r[:, None]  # (R, J) upper bounds
    upper = np.full(n_groups, math.inf)
    np.minimum.at(upper, g, at_mid.min(axis=1))
    low = at_mid - half_len[:, None]  # lower bounds (sd is 1-Lipschitz)
    guard = _ROUNDING * (1.0 + np.abs(upper[g]))
    cand_row, cand_obs = np.nonzero(low <= (upper[g] + guard)[:, None])
    # cylinders last: their enclosing capsules (closed form) rule most of them out against
    # what the other candidates and those capsules' nearest points already reach
    cyl = prims.kind[cand_obs] == CYLINDER
    if cyl.any():
        rest, cy = np.flatnonzero(~cyl), np.flatnonzero(cyl)
        v_rest, _, _ = pair_distances(prims, a[cand_row[rest]], b[cand_row[rest]],
                                      cand_obs[rest])
        upper2 = np.full(n_groups, math.inf)
        np.minimum.at(upper2, g[cand_row[rest]], v_rest - r[cand_row[rest]])
        ci, co = cand_row[cy], cand_obs[cy]
        la, lb = _local(prims, a[ci], co), _local(prims, b[ci], co)
        enclosing, t = _capsule_min(la, lb, prims.radius[co], prims.half_length[co])
        p = la + t[:, None] * (lb - la)
        at_t = box2_distance(np.sqrt(p[:, 0] ** 2 + p[:, 1] ** 2), p[:, 2], prims.radius[co],
                     prims.half_length[co])
        np.minimum.at(upper2, g[ci], at_t - r[ci])
        keep = enclosing - r[ci] <= upper2[g[ci]] + _ROUNDING * (1.0 + np.abs(upper2[g[ci]]))
        sel = np.concatenate([rest, cy[keep]])
        cand_row, cand_obs = cand_row[sel], cand_obs[sel]
    v, lo, _ = pair_distances(prims, a[cand_row], b[cand_row], cand_obs)
    v, lo = v - r[cand_row], lo - r[cand_row]
    cg = g[cand_row]
    order = np.lexsort((cand_obs, cand_row, v, cg))  # per group: smallest, then by pair
    first = order[np.r_[True, cg[order][1:] != cg[order][:-1]]]
    gi = cg[first]
    value[gi], obstacle[gi], capsule[gi] = v[first], cand_obs[first], rows[cand_row[first]]
    np.minimum.at(lower, cg, lo)
    return Minima(value, lower, obstacle, capsule)


# ---- the capsule chains of many configurations ----

def chords_batch(s: np.ndarray, kappa: np.ndarray, tolerance: float,
                 max_chords: int = DEFAULT_MAX_CHORDS) -> np.ndarray:
    """:func:`planner.geometry.capsules.chords_for_tolerance` of arrays of arcs (lengths
    ``s`` [m], curvatures ``kappa`` [1/m], any shape): the chords per arc, int, same shape
    (a warning is logged where ``max_chords`` binds)."""
    if tolerance <= 0.0:
        raise ValueError(f"tolerance must be positive, got {tolerance}")
    s, kappa = np.broadcast_arrays(np.asarray(s, float), np.asarray(kappa, float))
    bent = (kappa > 0.0) & (s > 0.0)
    k = np.where(bent, kappa, 1.0)
    x = k * tolerance / 2.0
    h_sag = np.where(x >= 1.0, math.inf, 4.0 * np.arcsin(np.sqrt(np.minimum(x, 1.0))) / k)
    h_max = np.minimum(h_sag, MAX_SUBARC_ANGLE / k)
    n = np.where(bent, np.maximum(1.0, np.ceil(s / h_max)), 1.0).astype(np.int64)
    while True:  # guard the ceil against rounding, as the scalar version does
        grow = bent & (n < max_chords) & ((sagitta(k, s / n) > tolerance)
                                          | (k * s / n > MAX_SUBARC_ANGLE))
        if not grow.any():
            break
        n = n + grow
    capped = bent & (n >= max_chords)
    if capped.any():
        n = np.where(capped, max_chords, n)
        logger.warning("%d sections need more than %d chords for tolerance %.3g m",
                       int(capped.sum()), max_chords, tolerance)
    return n


@dataclass(frozen=True)
class CapsuleBatch:
    """The capsule chains of ``S`` configurations, concatenated sample by sample (within
    a sample proximal first, as :func:`planner.geometry.capsules.arm_capsules`).

    Attributes:
        starts, ends: ``(P, 3)`` chord endpoints [m]. radii: ``(P,)`` [m].
        sample, section: ``(P,)`` int, the sample and 0-based section of each capsule.
        group: ``(P,)`` int, ``sample * n_sections + section``.
        chords: ``(S, n_sections)`` chords per section. sagittas: ``(S, n_sections)`` [m].
    """

    starts: np.ndarray
    ends: np.ndarray
    radii: np.ndarray
    sample: np.ndarray
    section: np.ndarray
    group: np.ndarray
    chords: np.ndarray
    sagittas: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.chords.shape[0])

    @property
    def n_sections(self) -> int:
        return int(self.chords.shape[1])


def capsule_batch(robot: Robot, qs: np.ndarray, tolerance: float = DEFAULT_TOLERANCE,
                  max_chords: int = DEFAULT_MAX_CHORDS) -> CapsuleBatch:
    """The capsule chains of configurations ``qs`` ``(S, n_sections, 3)`` (rows
    ``(s [m], kx [1/m], ky [1/m])``), each the chain
    :func:`planner.geometry.capsules.arm_capsules` builds, in one vectorised pass."""
    qs = np.asarray(qs, float)
    if qs.ndim != 3:
        raise ValueError(f"configurations of shape (S, n_sections, 3) expected, got {qs.shape}")
    robot.check_config(qs)
    n_s, n = qs.shape[:2]
    kappa = np.hypot(qs[..., 1], qs[..., 2])
    counts = chords_batch(qs[..., 0], kappa, tolerance, max_chords)  # (S, n)
    sags = sagitta(kappa, qs[..., 0] / counts)
    if n_s == 0:
        empty = np.zeros((0, 3))
        none = np.zeros(0, np.int64)
        return CapsuleBatch(empty, empty, np.zeros(0), none, none, none, counts, sags)
    frames = robot.section_frames(qs)  # n + 1 of (S, 4, 4)
    T = np.stack([np.broadcast_to(f, (n_s, 4, 4)) for f in frames[:n]], axis=1)
    T = T.reshape(-1, 4, 4)  # (S n, 4, 4) section bases
    cnt = counts.ravel()
    npts = cnt + 1
    owner = np.repeat(np.arange(n_s * n), npts)  # the (sample, section) of every point
    first = np.cumsum(npts) - npts
    fraction = (np.arange(owner.size) - first[owner]) / cnt[owner]
    qf = qs.reshape(-1, 3)
    s = fraction * qf[owner, 0]
    u, v = s * qf[owner, 1], s * qf[owner, 2]
    ca, cb = bend_coefficients(u * u + v * v)
    local = np.stack([s * cb * u, s * cb * v, s * ca], axis=-1)
    pts = np.einsum("pij,pj->pi", T[owner, :3, :3], local) + T[owner, :3, 3]
    is_start = np.ones(owner.size, bool)
    is_start[np.cumsum(npts) - 1] = False
    group = owner[is_start]
    diameters = np.array([sec.diameter for sec in robot.sections], float)
    section = group % n
    radii = diameters[section] / 2.0 + sags.ravel()[group]
    return CapsuleBatch(pts[is_start], pts[np.roll(is_start, 1)], radii, group // n,
                        section, group, counts, sags)
