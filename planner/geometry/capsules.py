"""The arm as a chain of capsules that provably covers its tube.

Each constant-curvature section ``k`` (outer diameter ``d_k`` [m], arc length ``s_k``,
curvature ``kappa_k``) is cut into ``n_k`` sub-arcs of equal arc length ``h = s_k / n_k``;
the chord of every sub-arc becomes the axis of a capsule of radius ``d_k / 2 + sigma_k``,
where ``sigma_k`` is the sub-arc's sagitta

    ``sigma(kappa, h) = (1 - cos(kappa h / 2)) / kappa = 2 sin^2(kappa h / 4) / kappa
    <= kappa h^2 / 8``.

Covering bound (what :func:`arm_capsules` guarantees). Let the tube of a section be every
point within ``d/2`` of its backbone arc (the robot's body, discs of diameter ``d`` normal to
the backbone, lies inside it; the tube adds round caps at both ends). If every sub-arc turns
by ``kappa h <= pi`` (we keep ``kappa h <= pi / 2``), each backbone point of a sub-arc lies
within ``sigma`` of the sub-arc's chord *segment* (its foot on the chord line falls inside
the segment, and the largest distance, at the middle, is ``sigma``), so by the triangle
inequality **the union of the capsules of radius d/2 + sigma contains the tube**. Conversely
every chord point lies within ``sigma`` of the arc, so every capsule point lies within
``d/2 + 2 sigma`` of the backbone: a distance measured to the capsules is never larger than
the distance to the tube and at most ``2 sigma`` smaller. :func:`chords_for_tolerance` picks
``n_k`` so that ``sigma_k <= tolerance``; :attr:`ArmCapsules.max_inflation` reports the
largest ``sigma_k`` actually used.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from kinematics.arc import bend_coefficients
from kinematics.robot import Robot

logger = logging.getLogger(__name__)

#: Default covering tolerance: the largest radius inflation (sagitta) allowed [m].
DEFAULT_TOLERANCE = 1e-3
#: Default cap on the chords of one section (a warning is logged when it binds).
DEFAULT_MAX_CHORDS = 512
#: Largest bend of one sub-arc [rad]; the covering argument needs at most pi.
MAX_SUBARC_ANGLE = math.pi / 2


def sagitta(kappa: float | np.ndarray, h: float | np.ndarray) -> np.ndarray:
    """Sagitta [m] of a circular arc of curvature ``kappa`` [1/m] spanning arc length ``h``
    [m]: the largest distance between the arc and its chord, ``(1 - cos(kappa h/2))/kappa``.

    Computed as ``2 sin^2(kappa h / 4) / kappa`` (no cancellation), ``0`` when straight.
    Broadcasts; returns a float array of the broadcast shape (for two scalars a NumPy
    scalar, computed with :mod:`math`, which costs less than NumPy on scalars:
    :func:`chords_for_tolerance` asks once per section of every capsule chain).
    """
    if np.ndim(kappa) == 0 and np.ndim(h) == 0:
        k, length = float(kappa), float(h)
        return np.float64(2.0 * math.sin(k * length / 4.0) ** 2 / k if k > 0.0 else 0.0)
    kappa, h = np.broadcast_arrays(np.asarray(kappa, float), np.asarray(h, float))
    safe = np.where(kappa > 0.0, kappa, 1.0)
    return np.where(kappa > 0.0, 2.0 * np.sin(safe * h / 4.0) ** 2 / safe, 0.0)


def chords_for_tolerance(s: float, kappa: float, tolerance: float,
                         max_chords: int = DEFAULT_MAX_CHORDS) -> int:
    """Fewest equal sub-arcs of an arc (length ``s`` [m], curvature ``kappa`` [1/m]) whose
    sagitta is at most ``tolerance`` [m] and whose bend is at most ``MAX_SUBARC_ANGLE``.

    Returns at least 1 and at most ``max_chords`` (logging a warning when that cap binds,
    in which case the sagitta exceeds ``tolerance``).
    """
    if tolerance <= 0.0:
        raise ValueError(f"tolerance must be positive, got {tolerance}")
    if kappa <= 0.0 or s <= 0.0:
        return 1
    # sigma(h) = tol  <=>  sin^2(kappa h / 4) = kappa tol / 2.
    x = kappa * tolerance / 2.0
    h_sag = math.inf if x >= 1.0 else 4.0 * math.asin(math.sqrt(x)) / kappa
    h_max = min(h_sag, MAX_SUBARC_ANGLE / kappa)
    n = max(1, math.ceil(s / h_max))
    # Guard the ceil against rounding: step until both conditions hold.
    while n < max_chords and (float(sagitta(kappa, s / n)) > tolerance
                              or kappa * s / n > MAX_SUBARC_ANGLE):
        n += 1
    if n >= max_chords:
        n = max_chords
        logger.warning("section needs more than %d chords for tolerance %.3g m; sagitta is "
                       "%.3g m", max_chords, tolerance, float(sagitta(kappa, s / n)))
    return n


def _arc_points(s: np.ndarray, kx: float, ky: float) -> np.ndarray:
    """``(len(s), 3)`` positions of an arc's points at arc lengths ``s`` [m] in its base
    frame: the translation column of :func:`kinematics.arc.arc_transform_xy`, computed with
    the same operations (so the same values) without assembling the transforms."""
    u = s * kx
    v = s * ky
    a, b = bend_coefficients(u * u + v * v)
    return np.stack([s * b * u, s * b * v, s * a], axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of ``(K, 3)`` arrays (``np.cross`` without its overhead)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def _frame_along(u: np.ndarray) -> np.ndarray:
    """``(K, 3, 3)`` rotations whose z axis is the unit vector ``u`` ``(K, 3)``."""
    helper = np.where(np.abs(u[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    x = _cross(helper, u)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = _cross(u, x)
    return np.stack([x, y, u], axis=-1)


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class ArmCapsules:
    """The capsule chain of one configuration, world frame, capsules proximal first.

    Attributes:
        starts, ends: ``(K, 3)`` chord endpoints [m] (capsule axis segments).
        radii: ``(K,)`` capsule radii [m], ``d/2 + sagitta`` of the capsule's section.
        sections: ``(K,)`` int, 0-based section index of each capsule.
        sagittas: ``(n_sections,)`` radius inflation [m] used in each section.
        chords: chords per section (``points per section - 1``).
        tolerance: the requested bound on the sagitta [m].
    """

    starts: np.ndarray = field(repr=False, compare=False)
    ends: np.ndarray = field(repr=False, compare=False)
    radii: np.ndarray = field(repr=False, compare=False)
    sections: np.ndarray = field(repr=False, compare=False)
    sagittas: np.ndarray = field(repr=False, compare=False)
    chords: tuple[int, ...]
    tolerance: float

    @classmethod
    def from_segments(cls, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray | float,
                      sections: np.ndarray | None = None) -> ArmCapsules:
        """Capsules given directly (no inflation): ``(K, 3)`` endpoints [m], radii [m]
        (scalar or ``(K,)``), 0-based section per capsule (default all 0)."""
        a = np.array(starts, float).reshape(-1, 3)
        b = np.array(ends, float).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radii, float), (a.shape[0],)).copy()
        sec = (np.zeros(a.shape[0], np.int64) if sections is None
               else np.array(sections, np.int64).reshape(-1))
        n_sec = int(sec.max(initial=-1)) + 1
        arrays = [a, b, r, sec, np.zeros(n_sec)]
        for x in arrays:
            x.flags.writeable = False
        return cls(*arrays, chords=tuple(int(np.sum(sec == k)) for k in range(n_sec)),
                   tolerance=DEFAULT_TOLERANCE)

    def section(self, k: int) -> ArmCapsules:
        """The capsules of 0-based section ``k`` only (views where they are contiguous, as
        in every chain :func:`arm_capsules` makes)."""
        idx = np.flatnonzero(self.sections == k)
        part = (slice(int(idx[0]), int(idx[-1]) + 1)
                if idx.size and idx[-1] - idx[0] + 1 == idx.size else idx)
        arrays = [x[part] for x in (self.starts, self.ends, self.radii, self.sections)]
        for x in arrays:
            x.flags.writeable = False
        return ArmCapsules(*arrays, self.sagittas, chords=self.chords,
                           tolerance=self.tolerance)

    @property
    def n_capsules(self) -> int:
        return int(self.radii.shape[0])

    @property
    def max_inflation(self) -> float:
        """Largest radius inflation over all sections [m] (the sagitta, ``<= tolerance``
        unless the chord cap bound). The capsules contain the tube; every capsule point is
        within ``2 * max_inflation`` of it, so distances to the capsules underestimate
        distances to the tube by at most :attr:`distance_slack`."""
        return float(self.sagittas.max(initial=0.0))

    @property
    def distance_slack(self) -> float:
        """``2 * max_inflation`` [m]: how much smaller than the tube's a capsule distance
        can be (the conservatism of every distance reported from these capsules)."""
        return 2.0 * self.max_inflation

    # Derived arrays, computed once per chain on first use (FCL poses its capsules from
    # them one at a time), read-only like the fields.
    @cached_property
    def centers(self) -> np.ndarray:
        """``(K, 3)`` capsule centres [m] (chord midpoints)."""
        return _frozen(0.5 * (self.starts + self.ends))

    @cached_property
    def lengths(self) -> np.ndarray:
        """``(K,)`` chord lengths [m] (FCL's capsule ``lz``)."""
        return _frozen(np.linalg.norm(self.ends - self.starts, axis=1))

    @cached_property
    def rotations(self) -> np.ndarray:
        """``(K, 3, 3)`` capsule orientations, local z along the chord."""
        d = self.ends - self.starts
        n = np.linalg.norm(d, axis=1, keepdims=True)
        u = np.divide(d, n, out=np.tile([0.0, 0.0, 1.0], (d.shape[0], 1)), where=n > 1e-15)
        return _frozen(_frame_along(u))

    def aabbs(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, ``(K, 3)`` each: world axis-aligned boxes of the capsules [m]."""
        r = self.radii[:, None]
        return (np.minimum(self.starts, self.ends) - r, np.maximum(self.starts, self.ends) + r)

    def distance_to_points(self, points: np.ndarray) -> np.ndarray:
        """Signed distance [m] from points ``(N, 3)`` to the union of capsules, ``(N,)``
        (negative inside): ``min_k |p - seg_k| - r_k``."""
        p = np.asarray(points, float)[:, None, :]
        a, d = self.starts[None], (self.ends - self.starts)[None]
        dd = np.einsum("...i,...i->...", d, d)
        t = np.clip(np.divide(np.einsum("...i,...i->...", p - a, d), dd,
                              out=np.zeros(np.broadcast_shapes(p.shape[:-1], dd.shape)),
                              where=dd > 0.0), 0.0, 1.0)
        foot = a + t[..., None] * d
        return (np.linalg.norm(p - foot, axis=-1) - self.radii[None]).min(axis=1)


def arm_capsules(robot: Robot, q: np.ndarray, tolerance: float = DEFAULT_TOLERANCE,
                 max_chords: int = DEFAULT_MAX_CHORDS) -> ArmCapsules:
    """Capsule chain covering the arm of ``robot`` at configuration ``q``.

    Args:
        robot: the robot (section diameters, base pose).
        q: ``(n_sections, 3)`` configuration, rows ``(s [m], kx [1/m], ky [1/m])``.
        tolerance: largest radius inflation allowed [m]; sets the chords per section.
        max_chords: cap on chords per section.

    Returns:
        The chain; see the module docstring for the covering bound it satisfies.
    """
    q = np.asarray(q, dtype=float)
    robot.check_config(q)
    if q.ndim != 2:
        raise ValueError(f"one configuration of shape (n_sections, 3) expected, got {q.shape}")
    frames = robot.section_frames(q)
    kappa = np.hypot(q[:, 1], q[:, 2])
    chords = tuple(chords_for_tolerance(float(s), float(k), tolerance, max_chords)
                   for s, k in zip(q[:, 0], kappa, strict=True))
    counts = np.array(chords)
    sags = sagitta(kappa, q[:, 0] / counts)
    # Every section's chord points at once: arc lengths 0, s/n, ..., s (n + 1 per section).
    section = np.repeat(np.arange(len(chords)), counts + 1)
    first = np.concatenate([[0], np.cumsum(counts + 1)[:-1]])
    fraction = (np.arange(section.size) - first[section]) / counts[section]
    local = _arc_points(fraction * q[section, 0], q[section, 1], q[section, 2])
    T = np.stack([frames[k] for k in range(len(chords))])  # (n, 4, 4) section bases
    pts = np.einsum("pij,pj->pi", T[section, :3, :3], local) + T[section, :3, 3]
    last = np.cumsum(counts + 1) - 1  # each section's final point starts no chord
    is_start = np.ones(section.size, bool)
    is_start[last] = False
    diameters = np.array([sec.diameter for sec in robot.sections])
    caps_section = section[is_start]
    arrays = [pts[is_start], pts[np.roll(is_start, 1)], diameters[caps_section] / 2.0
              + sags[caps_section], caps_section.astype(np.int64), np.asarray(sags, float)]
    for a in arrays:
        a.flags.writeable = False
    return ArmCapsules(*arrays, chords=chords, tolerance=float(tolerance))
