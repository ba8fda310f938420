"""Witness paths of certified benchmark problems: held configurations, their sweeps and
the distances that place obstacles around them.

A witness is built in configuration space (rows ``(s [m], kx [1/m], ky [1/m])``, proximal
section first) from configurations held by forward statics (:func:`draw_held`: cable
tensions, and central-chamber pressures, drawn inside their bounds, mapped by
:meth:`kinematics.Statics.shape_from_efforts`, the map behind
:meth:`kinematics.Robot.shape_from_tensions`). Without gravity that map is affine in the
tensions, so every configuration on the straight line between two held ones is held by the
interpolated tensions (inside their bounds: the bounds are a box); with gravity statics
is still checked at every sample. A :class:`Sweep` is a capsule chain containing the arm's
tube (the covering argument of :mod:`planner.geometry.capsules`) along a path sampled so
densely that no point of the arm moves farther than ``step`` [m] between samples: a
distance ``D`` from the sweep's capsules bounds the distance from the whole motion below by
``D - step``. Shapes are built from scene-file obstacle entries (metres, degrees) by
:func:`shape_of`, as the scene loader builds them.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from kinematics import Robot, Statics
from kinematics.spec import rpy_matrix
from planner.geometry.capsules import MAX_SUBARC_ANGLE, sagitta
from planner.geometry.motion import displacement_bound
from planner.geometry.sdf import segment_distance
from planner.geometry.shapes import Box, Capsule, Cylinder, Shape, Sphere, pose_tuple

__all__ = [
    "Sweep",
    "bounding_radius",
    "draw_held",
    "held",
    "interpolate",
    "join_legs",
    "leg_segments",
    "shape_of",
    "within_limits",
]

#: Chords per section of a :class:`Sweep`'s capsules.
CHORDS = 12
#: Fraction of each tension range kept free at both ends when drawing tensions, so that a
#: drawn configuration is held with room to spare after its numbers are rounded.
TENSION_GUARD = 0.02


# ---- configurations held by forward statics ----
def draw_held(rng: np.random.Generator, robot: Robot, statics: Statics,
              spread: tuple[float, float] = (0.12, 0.45), tries: int = 50,
              lengths: tuple[float, float] = (0.45, 0.9)) -> np.ndarray | None:
    """A configuration ``(n_sections, 3)`` held by efforts drawn inside their bounds.

    Every actuator effort (tension [N]) is drawn uniformly in ``[lo + g, lo + f (hi -
    lo)]`` with ``g`` the :data:`TENSION_GUARD` of its range and ``f`` one draw from
    ``spread`` per configuration. A central chamber's pressure [Pa] (if any section has
    one) is the one that, without gravity, sets its section to a length drawn uniformly at
    the fractions ``lengths`` of its material range ``[s_min, s_max]`` against the drawn
    cable tensions (clipped to its bounds less the guard): independent draws of tensions
    and pressures would almost never balance the axial spring. The configuration is the
    efforts' forward statics (with the statics' gravity and payload). Draws outside the
    material or actuator-length limits, or whose forward statics finds no equilibrium, are
    redrawn, at most ``tries`` times (None then).
    """
    lay = statics.layout
    lo, hi = lay.lower, lay.upper
    width = hi - lo
    na = lay.n_actuators
    for _ in range(tries):
        frac = float(rng.uniform(*spread))
        if not lay.central_sections:
            x = lo + width * rng.uniform(TENSION_GUARD, max(frac, 2 * TENSION_GUARD), lo.shape)
        else:
            x = lo.copy()
            x[:na] = lo[:na] + width[:na] * rng.uniform(
                TENSION_GUARD, max(frac, 2 * TENSION_GUARD), na)
            axial = statics.A[:, :na] @ x[:na]  # cable compression per row
            for col, k in enumerate(lay.central_sections, start=na):
                sec = robot.sections[k]
                s_min, s_max = sec.length
                target = s_min + (s_max - s_min) * float(rng.uniform(*lengths))
                area = -float(statics.A[3 * k + 2, col])
                p = (axial[3 * k + 2] + sec.stiffness.axial
                     * (target - sec.stiffness.rest_length)) / area
                x[col] = np.clip(p, lo[col] + TENSION_GUARD * width[col],
                                 hi[col] - TENSION_GUARD * width[col])
        try:
            q = statics.shape_from_efforts(x)
        except RuntimeError:  # Newton found no equilibrium under gravity
            continue
        if within_limits(robot, q[None]):
            return q
    return None


def within_limits(robot: Robot, qs: np.ndarray, tol: float = 0.0) -> bool:
    """Whether every configuration of ``qs`` ``(N, n_sections, 3)`` keeps the material and
    actuator-length limits with ``tol`` [m] to spare."""
    outer, inner, lengths = robot.limit_excess(np.asarray(qs, float))
    return bool(np.all(outer <= -tol) and np.all(inner <= -tol) and np.all(lengths <= 0.0))


def held(statics: Statics, qs: np.ndarray) -> bool:
    """Whether statics holds every configuration of ``qs`` ``(N, n_sections, 3)``."""
    return not statics.unheld(np.asarray(qs, float))


# ---- paths ----
def interpolate(q_a: np.ndarray, q_b: np.ndarray, segments: int) -> np.ndarray:
    """``(segments + 1, n, 3)`` configurations evenly spaced on the straight line in
    configuration space from ``q_a`` to ``q_b`` ``(n, 3)``, both ends included exactly."""
    t = np.linspace(0.0, 1.0, segments + 1)[:, None, None]
    path = (1.0 - t) * q_a[None] + t * q_b[None]
    path[0], path[-1] = q_a, q_b
    return path


def leg_segments(robot: Robot, q_a: np.ndarray, q_b: np.ndarray, lo: int = 12, hi: int = 24,
                 step: float = 0.02) -> int:
    """Segments of a leg from ``q_a`` to ``q_b``: enough that no arm point moves more than
    ``step`` [m] per segment, clipped to ``[lo, hi]``."""
    bound = displacement_bound(robot, q_a, q_b)
    return int(np.clip(math.ceil(bound / step), lo, hi))


def join_legs(robot: Robot, configs: list[np.ndarray]) -> np.ndarray:
    """The witness path ``(K, n, 3)`` through ``configs`` (start, vias, goal), each leg
    interpolated in configuration space with :func:`leg_segments` segments."""
    legs = [interpolate(a, b, leg_segments(robot, a, b))
            for a, b in itertools.pairwise(configs)]
    return np.concatenate([legs[0]] + [leg[1:] for leg in legs[1:]])


def densify(robot: Robot, path: np.ndarray, step: float) -> np.ndarray:
    """``path`` ``(K, n, 3)`` with every segment cut into equal parts so that no arm point
    moves more than ``step`` [m] between consecutive samples; ``(M, n, 3)``."""
    parts = [path[:1]]
    bounds = np.atleast_1d(displacement_bound(robot, path[:-1], path[1:]))
    for k, bound in enumerate(bounds):
        n = max(1, math.ceil(bound / step))
        parts.append(interpolate(path[k], path[k + 1], n)[1:])
    return np.concatenate(parts)


# ---- sweeps and distances ----
@dataclass(frozen=True)
class Sweep:
    """The capsules of a densely sampled path (see the module docstring).

    Each section of each sample is cut into :data:`CHORDS` equal sub-arcs whose chords,
    with radius ``d/2`` plus the sub-arc's sagitta
    (:func:`planner.geometry.capsules.sagitta`), contain its tube (the covering argument
    of :mod:`planner.geometry.capsules`).

    ``samples``: ``(M, n, 3)`` configurations; ``starts``, ``ends``: ``(C, 3)`` capsule
    axis endpoints [m]; ``radii``: ``(C,)`` [m]; ``step``: the largest motion of any arm
    point between samples [m].
    """

    samples: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    radii: np.ndarray
    step: float

    @classmethod
    def of(cls, robot: Robot, path: np.ndarray, step: float = 2e-3) -> Sweep:
        """The sweep of ``path`` ``(K, n, 3)``, sampled so that arm points move at most
        ``step`` [m] between samples."""
        samples = densify(robot, np.asarray(path, float), step)
        pts = np.ascontiguousarray(robot.backbone(samples, CHORDS + 1)[0])  # (M, n, m, 3)
        kappa = np.hypot(samples[..., 1], samples[..., 2])
        h = samples[..., 0] / CHORDS
        if np.any(kappa * h > MAX_SUBARC_ANGLE):
            raise ValueError("a sub-arc bends by more than the covering argument allows")
        half_d = np.array([sec.diameter / 2.0 for sec in robot.sections])
        radii = np.broadcast_to((half_d + sagitta(kappa, h))[..., None],
                                pts[..., 1:, 0].shape)
        return cls(samples, pts[..., :-1, :].reshape(-1, 3), pts[..., 1:, :].reshape(-1, 3),
                   radii.reshape(-1).copy(), step)

    @cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(0.5 * (self.starts + self.ends))

    @cached_property
    def _reach(self) -> float:
        """Largest half chord plus radius [m]: a capsule lies within it of its midpoint."""
        return float((0.5 * np.linalg.norm(self.ends - self.starts, axis=1)
                      + self.radii).max())

    def _near(self, point: np.ndarray, within: float) -> np.ndarray:
        """Indices of the capsules that may come within ``within`` [m] of ``point``."""
        return np.asarray(self._tree.query_ball_point(point, within + self._reach), int)

    def point_distance(self, points: np.ndarray, cap: float) -> np.ndarray:
        """``(N,)`` distances [m] from ``points`` ``(N, 3)`` to the nearest capsule surface
        (negative inside a capsule), exact below ``cap`` [m] and ``cap`` above it."""
        points = np.asarray(points, float).reshape(-1, 3)
        out = np.full(points.shape[0], cap)
        for i, p in enumerate(points):
            idx = self._near(p, cap)
            if idx.size:
                a, d = self.starts[idx], self.ends[idx] - self.starts[idx]
                dd = np.einsum("ij,ij->i", d, d)
                t = np.clip(np.divide(np.einsum("ij,ij->i", p - a, d), dd,
                                      out=np.zeros(dd.size), where=dd > 0.0), 0.0, 1.0)
                dist = np.linalg.norm(p - a - t[:, None] * d, axis=1) - self.radii[idx]
                out[i] = min(cap, float(dist.min()))
        return out

    def shape_distance(self, shape: Shape, centre: np.ndarray, radius: float,
                       enough: float) -> float:
        """Distance [m] from ``shape`` to the nearest capsule surface, exact where it is
        below ``enough`` [m] (otherwise any value ``>= enough``). ``centre`` ``(3,)`` and
        ``radius`` bound the shape (every point of it within ``radius`` of ``centre``)."""
        idx = self._near(np.asarray(centre, float), enough + radius)
        if idx.size == 0:
            return enough
        dist, _ = segment_distance(shape, self.starts[idx], self.ends[idx])
        return float((dist - self.radii[idx]).min())


# ---- shapes from scene-file entries ----
def shape_of(entry: dict[str, Any]) -> Shape:
    """The shape of a scene-file obstacle entry (metres, ``rpy`` in degrees): a box,
    sphere, cylinder or capsule posed as :func:`planner.load_scene` poses it."""
    T = np.eye(4)
    T[:3, 3] = entry.get("position", [0.0, 0.0, 0.0])
    T[:3, :3] = rpy_matrix(*np.radians(entry.get("rpy", [0.0, 0.0, 0.0])))
    pose = pose_tuple(T)
    kind, name = entry["kind"], entry["name"]
    if kind == "box":
        return Box(name, tuple(float(v) for v in entry["size"]), pose)  # type: ignore[arg-type]
    if kind == "sphere":
        return Sphere(name, float(entry["radius"]), pose)
    if kind == "cylinder":
        return Cylinder(name, float(entry["radius"]), float(entry["length"]), pose)
    if kind == "capsule":
        return Capsule(name, float(entry["radius"]), float(entry["length"]), pose)
    raise ValueError(f"no primitive kind {kind!r}")


def bounding_radius(entry: dict[str, Any]) -> float:
    """Radius [m] of the ball about an entry's ``position`` that holds the whole shape."""
    kind = entry["kind"]
    if kind == "box":
        return 0.5 * float(np.linalg.norm(entry["size"]))
    if kind == "sphere":
        return float(entry["radius"])
    if kind == "cylinder":
        return float(math.hypot(entry["radius"], 0.5 * entry["length"]))
    return float(entry["radius"] + 0.5 * entry["length"])
