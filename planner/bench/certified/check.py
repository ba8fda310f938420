"""The independent check of a certified problem's witness path.

Written for the family generator without the planner's or ``kinematics``' code (the
import contract ``certified-independent`` in ``pyproject.toml`` keeps it so): its own
scene reading (:mod:`~planner.bench.certified.indep_scene`), forward kinematics
(:mod:`~planner.bench.certified.indep_fk`), analytic distances
(:mod:`~planner.bench.certified.indep_distance`, meshes in
:mod:`~planner.bench.certified.indep_mesh`) and statics
(:mod:`~planner.bench.certified.indep_statics`). A path ``(K, n, 3)`` moves along straight
lines in ``(s, kx, ky)`` between its waypoints.

The arm is the union of balls of radius ``d/2`` centred on the backbone (what a chain of
capsules models). Its clearance is proven between samples, not merely sampled:

- each section's backbone is sampled at ``m_k`` evenly spaced arc fractions with
  ``s_max,k / (m_k - 1) <= margin``, so every backbone point of a sampled configuration
  lies within ``margin / 2`` (along the arc, so in space) of a sampled point;
- each segment is cut into ``ceil(V / margin)`` equal steps (at least ``gap_samples + 1``),
  ``V`` the segment's bound on the speed of any backbone point
  (:func:`~planner.bench.certified.indep_fk.segment_speed_bound`, derived there from the
  arc's derivatives: conservative because it bounds every term of the chain rule by its
  largest value along the segment), so every configuration of the motion lies within half
  a step, ``V dt / 2 <= margin / 2``, of a sample;
- distances are 1-Lipschitz, so a sample at ``clearance + margin`` keeps ``clearance``
  everywhere between.

A mesh obstacle (a closed surface, read from its file relative to ``base_dir``, the scene
file's folder) has the same signed distance, so the same argument: FCL's exact distance
from a backbone point to its triangles, negative inside (the winding number, carried
along the backbone where the side cannot change; see
:mod:`~planner.bench.certified.indep_mesh`).

Wrapping sections of a wrap goal may touch their object (they need ``0 + margin`` from it;
every other pair needs ``clearance + margin``). Limits and statics are checked at every
sample (they hold at the samples; no bound between them is claimed).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.bench.certified.indep_distance import chain_signed_distance, signed_distance
from planner.bench.certified.indep_fk import (
    backbone_points,
    segment_speed_bound,
    tip_poses,
)
from planner.bench.certified.indep_scene import (
    Obstacle,
    ReachData,
    SceneData,
    WrapData,
    read_scene,
)
from planner.bench.certified.indep_statics import StaticsCheck

__all__ = ["Certificate", "certify_blocked", "certify_path"]

_log = logging.getLogger(__name__)

#: The first waypoint must equal the scene's start to this [m, 1/m].
START_TOLERANCE = 1e-9
#: Limits may be exceeded by this [m] (rounding).
LIMIT_TOLERANCE = 1e-9
#: Backbone spacing and largest motion between samples [m] of :func:`certify_blocked`.
BLOCKED_RESOLUTION = 2e-3
#: Backbone points per distance evaluation (memory per chunk).
CHUNK_POINTS = 200_000
#: Reasons kept in a certificate (the first ones along the path).
MAX_REASONS = 40


@dataclass(frozen=True)
class Certificate:
    """The verdict of :func:`certify_path`.

    ``ok``: every check passed; ``min_distance`` [m]: smallest surface distance of the arm
    to any obstacle over all samples (inf without obstacles); ``min_margin`` [m]: the
    smallest distance minus what it requires (clearance, or 0 for a wrapping section and
    its object), ``>= margin > 0`` when ``ok``; ``reasons``: what failed, the first
    :data:`MAX_REASONS` along the path (empty when ``ok``); ``samples``: configurations
    checked.
    """

    ok: bool
    min_distance: float
    min_margin: float
    reasons: tuple[str, ...]
    samples: int


def _mm(x: float) -> str:
    return f"{x * 1e3:.3g} mm"


def _label(segment: int, t: float) -> str:
    """``waypoint i`` (0-based path row) or ``waypoint i->i+1 t=...``."""
    return f"waypoint {segment}" if t == 0.0 else f"waypoint {segment}->{segment + 1} t={t:.4g}"


def _samples(path: np.ndarray, step: float, minimum: int = 1
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples along ``path`` ``(K, n, 3)``: each segment cut into ``max(minimum,
    ceil(V / step))`` equal steps (``V`` its speed bound), plus the last waypoint.

    Returns ``(qs (N, n, 3), segment (N,), t (N,))``; the last waypoint has segment
    ``K - 1`` and ``t = 0``."""
    K = path.shape[0]
    qs, seg, ts = [], [], []
    if K > 1:
        V = segment_speed_bound(path[:-1], path[1:])
        for i in range(K - 1):
            steps = max(minimum, math.ceil(V[i] / step))
            t = np.arange(steps) / steps
            qs.append(path[i] + t[:, None, None] * (path[i + 1] - path[i]))
            seg.append(np.full(steps, i))
            ts.append(t)
    qs.append(path[-1:])
    seg.append(np.array([K - 1]))
    ts.append(np.zeros(1))
    return np.concatenate(qs), np.concatenate(seg), np.concatenate(ts)


def _fractions(scene: SceneData, spacing: float) -> list[np.ndarray]:
    """Per section, arc fractions ``(m_k,)`` spaced at most ``spacing`` [m] along the arc
    at any length up to ``s_max``."""
    return [np.linspace(0.0, 1.0, max(2, math.ceil(sec.s_max / spacing) + 1))
            for sec in scene.sections]


def _distances(scene: SceneData, qs: np.ndarray, fractions: list[np.ndarray],
               near: float) -> np.ndarray:
    """``(N, n, n_obstacles)``: per sample, section and obstacle, the smallest backbone
    sample distance minus the section's radius [m]. A mesh is measured exactly only at the
    backbone points whose ball (the section's radius) comes within ``near`` [m] of its
    bounding ball; farther, the bounding ball's distance stands in (a lower bound, larger
    than ``near``) -- see :func:`_mesh_distances`."""
    N, n = qs.shape[:2]
    out = np.empty((N, n, len(scene.obstacles)))
    per = max(1, CHUNK_POINTS // sum(len(f) for f in fractions))
    for a in range(0, N, per):
        pts = backbone_points(qs[a:a + per], scene.base_R, scene.base_p, fractions)
        for j, o in enumerate(scene.obstacles):
            per_section = (_mesh_distances(scene, o, pts, near) if o.kind == "mesh" else
                           [signed_distance(o, p) for p in pts])
            for k, (sec, d) in enumerate(zip(scene.sections, per_section, strict=True)):
                out[a:a + per, k, j] = d.min(axis=1) - sec.radius
    return out


def _mesh_distances(scene: SceneData, o: Obstacle, pts: list[np.ndarray], near: float
                    ) -> list[np.ndarray]:
    """Per section ``(N, m_k)`` [m]: the signed distances of the backbone points ``pts``
    (per section ``(N, m_k, 3)``) from the mesh ``o``, exact where a point's ball of the
    section's radius comes within ``near`` of ``o``'s bounding ball, that ball's distance
    elsewhere. The sections' points make one chain per sample, base to tip (a section's
    last point is the next one's first), along which the inside/outside side is carried
    (:func:`~planner.bench.certified.indep_distance.chain_signed_distance`)."""
    radii = np.concatenate([np.full(p.shape[1], sec.radius)
                            for p, sec in zip(pts, scene.sections, strict=True)])
    d = chain_signed_distance(o, np.concatenate(pts, axis=1), radii[None, :] + near)
    return np.split(d, np.cumsum([p.shape[1] for p in pts])[:-1], axis=1)


def _required(scene: SceneData) -> np.ndarray:
    """``(n, n_obstacles)`` [m]: the clearance each section needs from each obstacle (0
    for a wrap goal's wrapping sections and their object)."""
    req = np.full((scene.n, len(scene.obstacles)), scene.clearance)
    goal = scene.goal
    if isinstance(goal, WrapData):
        j = [o.name for o in scene.obstacles].index(goal.object)
        req[list(goal.sections), j] = 0.0
    return req


def _limit_reasons(scene: SceneData, qs: np.ndarray, seg: np.ndarray, ts: np.ndarray,
                   tol: float = LIMIT_TOLERANCE) -> list[str]:
    """The first sample breaking each material or actuator-length limit (eqs. 2-4) by more
    than ``tol`` [m]."""
    out = []
    s, kappa = qs[..., 0], np.hypot(qs[..., 1], qs[..., 2])
    for k, sec in enumerate(scene.sections):
        half = kappa[:, k] * sec.diameter / 2
        outer = s[:, k] * (1 + half)
        inner = s[:, k] * (1 - half)
        too_long = outer > sec.s_max + tol
        if too_long.any():
            i = int(np.argmax(too_long))
            out.append(f"{_label(seg[i], ts[i])}: section {k + 1} outer fibre "
                       f"{outer[i]:.6g} m above length.max {sec.s_max:.6g} m (eqs. 2-4)")
        too_short = inner < sec.s_min - tol
        if too_short.any():
            i = int(np.argmax(too_short))
            out.append(f"{_label(seg[i], ts[i])}: section {k + 1} inner fibre "
                       f"{inner[i]:.6g} m below length.min {sec.s_min:.6g} m (eqs. 2-4)")
        if sec.length is None:
            continue
        for a, psi in enumerate(sec.psi):
            length = _actuator_length(scene, qs, k, psi)
            bad = (length < sec.length[0] - tol) | (length > sec.length[1] + tol)
            if bad.any():
                i = int(np.argmax(bad))
                word = "cable" if sec.kind == "cables" else "chamber"
                out.append(f"{_label(seg[i], ts[i])}: section {k + 1} {word} {a + 1} length "
                           f"{length[i]:.6g} m outside [{sec.length[0]:.6g}, "
                           f"{sec.length[1]:.6g}] m")
    return out


def _actuator_length(scene: SceneData, qs: np.ndarray, k: int, psi: float) -> np.ndarray:
    """``(N,)`` [m]: the length of the actuator of section ``k`` at angle ``psi``: a cable
    through sections ``0..k`` at section ``k``'s offset (each crossed section's chord
    model: ``s sinc(kappa s / 2 n) (1 - r (kx cos psi + ky sin psi))``, continuous without
    guides), a chamber through its own section."""
    sec = scene.sections[k]
    crossed = range(k + 1) if sec.kind == "cables" else (k,)
    total = np.zeros(qs.shape[0])
    for j in crossed:
        s, kx, ky = qs[:, j, 0], qs[:, j, 1], qs[:, j, 2]
        factor = 1 - sec.offset * (kx * math.cos(psi) + ky * math.sin(psi))
        nseg = scene.sections[j].segments
        if nseg is not None:
            factor = factor * np.sinc(np.hypot(kx, ky) * s / (2 * nseg) / np.pi)
        total += s * factor
    return total


def _goal_reasons(scene: SceneData, q: np.ndarray, spacing: float) -> list[str]:
    """Why the final configuration ``q`` ``(n, 3)`` misses the goal (empty if it does not).

    Reach: the tip within ``tolerance`` of the position, its tangent within
    ``direction_tolerance`` of the direction. Wrap: the winding angle of the wrapping
    sections' backbone (in the listed order, sampled every ``spacing`` [m] at most) about
    the axis -- the sum of the turns between consecutive points projected on the plane
    normal to it -- at least ``angle`` either way; every sampled point within ``gap -
    spacing / 2`` of the object's surface (so that every point is within ``gap``)."""
    goal, K = scene.goal, "final waypoint"
    if isinstance(goal, ReachData):
        R, p = tip_poses(q[None], scene.base_R, scene.base_p)
        out = []
        err = float(np.linalg.norm(p[0] - goal.position))
        if not err <= goal.tolerance:
            out.append(f"{K}: tip {_mm(err)} from the goal, tolerance {_mm(goal.tolerance)}")
        if goal.direction is not None:
            angle = math.acos(float(np.clip(R[0, :, 2] @ goal.direction, -1.0, 1.0)))
            if not angle <= goal.direction_tolerance:
                out.append(f"{K}: tip direction {math.degrees(angle):.4g} deg off, tolerance "
                           f"{math.degrees(goal.direction_tolerance):.4g} deg")
        return out
    fractions = _fractions(scene, spacing)
    pts = backbone_points(q[None], scene.base_R, scene.base_p, fractions)
    chain = np.concatenate([pts[k][0] for k in goal.sections])
    radii = np.concatenate([np.full(len(fractions[k]), scene.sections[k].radius)
                            for k in goal.sections])
    a = goal.axis_direction
    rel = chain - goal.axis_point
    rel = rel - np.outer(rel @ a, a)
    e1 = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    angles = np.unwrap(np.arctan2(rel @ e2, rel @ e1))
    winding = abs(float(angles[-1] - angles[0]))
    out = []
    if winding < goal.angle:
        out.append(f"{K}: sections {[k + 1 for k in goal.sections]} wind "
                   f"{math.degrees(winding):.4g} deg, at least "
                   f"{math.degrees(goal.angle):.4g} deg required")
    gap = float((signed_distance(scene.obstacle(goal.object), chain) - radii).max())
    if gap + spacing / 2 > goal.gap + LIMIT_TOLERANCE:
        out.append(f"{K}: a wrapping section is {_mm(gap)} (+ {_mm(spacing / 2)} between "
                   f"samples) from {goal.object!r}, gap {_mm(goal.gap)}")
    return out


def _shape_reason(scene: SceneData, path: np.ndarray) -> str | None:
    if path.ndim != 3 or path.shape[0] < 1 or path.shape[1:] != (scene.n, 3):
        return f"path must be (K, {scene.n}, 3), got {path.shape}"
    if not np.all(np.isfinite(path)):
        return "path has non-finite entries"
    if np.any(path[..., 0] <= 0):
        return "path has a section length <= 0"
    return None


def certify_path(doc: dict, path: np.ndarray, *, margin: float,
                 gap_samples: int | None = None,
                 limit_tolerance: float = LIMIT_TOLERANCE,
                 base_dir: str | Path = ".") -> Certificate:
    """Check a witness ``path`` for the scene ``doc``, independently of the planner.

    Args:
        doc: the scene document (the mapping ``yaml.safe_load`` gives; format v1, any
            ``units.length``, read in metres).
        path: ``(K, n_sections, 3)`` configurations ``(s [m], kx, ky [1/m])``, linear
            interpolation between waypoints.
        margin: [m] > 0, kept beyond the clearance at every sample; it covers the motion
            between samples and between backbone points (see the module docstring).
        gap_samples: interior samples per segment at least (None: as many as the margin
            needs, which are always taken).
        limit_tolerance: [m] by which a material or actuator-length limit may be exceeded
            (a judge's own tolerance, when its verdicts are checked).
        base_dir: the folder relative mesh files resolve against (the scene file's).

    Checks (1) the start, (2) at every sample the material limits ``s (1 + kappa d/2) <=
    s_max``, ``s (1 - kappa d/2) >= s_min`` and the actuator length bounds, (3) the
    clearance (+ margin) of the tube from every obstacle, (4) statics when every section
    has stiffness, (5) the goal at the last waypoint.

    Raises:
        ValueError: ``margin <= 0``, a malformed ``doc``, or a mesh file that cannot be
            read or is not closed.
    """
    if not margin > 0:
        raise ValueError(f"margin must be > 0, got {margin}")
    scene = read_scene(doc, base_dir)
    path = np.asarray(path, dtype=float)
    bad = _shape_reason(scene, path)
    if bad is not None:
        return Certificate(False, math.inf, -math.inf, (bad,), 0)
    reasons: list[str] = []
    if not np.allclose(path[0], scene.start, rtol=0.0, atol=START_TOLERANCE):
        reasons.append("waypoint 0: differs from the scene's start")
    qs, seg, ts = _samples(path, margin, 1 + (gap_samples or 0))
    _log.debug("certify_path: %d samples for %d waypoints", qs.shape[0], path.shape[0])
    reasons += _limit_reasons(scene, qs, seg, ts, limit_tolerance)
    min_distance = min_margin = math.inf
    if scene.obstacles:
        required = _required(scene)
        fractions = _fractions(scene, margin)
        d = _distances(scene, qs, fractions, near=float(required.max()) + margin)
        min_distance = float(d.min())
        excess = d - required[None]
        min_margin = float(excess.min())
        short = excess < margin  # (N, n, n_obstacles)
        pairs = np.argwhere(short.any(axis=0))
        firsts = sorted((int(np.argmax(short[:, k, j])), int(k), int(j)) for k, j in pairs)
        for i, k, j in firsts:
            o = scene.obstacles[j]
            reasons.append(
                f"{_label(seg[i], ts[i])}: section {k + 1} {_mm(d[i, k, j])} from "
                f"{o.kind} {o.name!r} (needs {_mm(required[k, j])} + margin "
                f"{_mm(margin)})")
    if all(sec.stiffness is not None for sec in scene.sections):
        statics = StaticsCheck(scene)
        held = statics.held(qs)
        unheld = np.flatnonzero(~held)
        if unheld.size:
            i = int(unheld[0])
            reasons.append(f"{_label(seg[i], ts[i])}: {statics.describe(qs[i])} (and "
                           f"{unheld.size - 1} more samples not held)")
    reasons += _goal_reasons(scene, path[-1], margin)
    return Certificate(not reasons, min_distance, min_margin, tuple(reasons[:MAX_REASONS]),
                       int(qs.shape[0]))


def certify_blocked(doc: dict, path: np.ndarray, base_dir: str | Path = "."
                    ) -> tuple[bool, str]:
    """Whether ``path`` ``(K, n_sections, 3)`` (e.g. the straight line in configuration
    space from the start to the witness's goal) is in collision somewhere: some sample's
    tube overlaps an obstacle (distance < 0). Sampled with backbone points at most
    :data:`BLOCKED_RESOLUTION` apart and configurations whose points move at most that
    between samples, walked in path order; a collision found is a real one (at that
    configuration), none found is no proof of freedom. Relative mesh files resolve against
    ``base_dir`` (the scene file's folder).

    Returns:
        ``(True, where)`` for the first collision along the path, else ``(False, "")``.
    """
    scene = read_scene(doc, base_dir)
    path = np.asarray(path, dtype=float)
    bad = _shape_reason(scene, path)
    if bad is not None:
        raise ValueError(bad)
    if not scene.obstacles:
        return False, ""
    qs, seg, ts = _samples(path, BLOCKED_RESOLUTION)
    fractions = _fractions(scene, BLOCKED_RESOLUTION)
    per = max(1, CHUNK_POINTS // sum(len(f) for f in fractions))
    for a in range(0, qs.shape[0], per):
        d = _distances(scene, qs[a:a + per], fractions, near=0.0)
        hit = d < 0.0
        if hit.any():
            i, k, j = (int(v) for v in np.argwhere(hit)[0])
            o = scene.obstacles[j]
            return True, (f"{_label(seg[a + i], ts[a + i])}: section {k + 1} overlaps "
                          f"{o.kind} {o.name!r} by {_mm(-d[i, k, j])}")
    return False, ""
