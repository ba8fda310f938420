"""Certified problem families: scenes generated from a seed with a witness of their answer.

(One module of ~550 lines: the families share one drawing context and certification loop.)

Every problem is a scene file (format v1, metres) and a witness file. A feasible problem is
feasible by construction: its witness path ``(K, n_sections, 3)`` (start -> via -> goal
configuration, each leg a straight line in configuration space) keeps the material and
actuator limits and cable-only statics at every sample (its configurations are forward
statics of tensions inside their bounds, see :mod:`planner.bench.certified.witness`),
keeps the clearance plus :data:`MARGIN` from every obstacle, and is accepted by
:func:`planner.verify` and by the independent check
(:func:`planner.bench.certified.check.certify_path`). The straight line in configuration
space from the start to the witness's goal configuration is blocked: obstacles sit where
its backbone passes (``verify`` rejects it for collision, and
:func:`~planner.bench.certified.check.certify_blocked` agrees). An infeasible problem
carries no path, only the reason it has no plan (a goal beyond the reach bound, inside an
obstacle, or enclosed by a closed shell of boxes).

Families (:data:`FAMILIES`):

- ``detour-reach``: a reach goal at the witness goal's tip (tolerance 5 mm) among 10-20
  primitives (a table, 1-3 obstacles on the straight sweep, the rest at random);
- ``detour-direction``: the same with the tip direction of the witness goal (10 deg);
- ``infeasible``: problem ``i`` is of kind ``i mod 3``: beyond reach (the goal farther
  from the base than the sum of the sections' max lengths plus the tolerance), goal inside
  an obstacle (a sphere about it larger than the tolerance plus the largest section
  radius), goal enclosed (a closed shell of six boxes, walls 2-3 cm thick, the base
  outside).

Determinism: problem ``i`` of family ``name`` with seed ``seed`` draws only from
``numpy.random.default_rng(problem_seed(seed, name, i))``, redrawing (at most
:data:`MAX_DRAWS` times, each rejection logged) until a draw is certified; the same seed
gives byte-identical files. Numbers in the scene are rounded to 7 decimals before the
scene is built, so the written file is what was certified.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import logging
import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import yaml

from kinematics import Robot, Statics
from planner.bench.certified.witness import (
    Sweep,
    bounding_radius,
    draw_held,
    held,
    interpolate,
    join_legs,
    shape_of,
    within_limits,
)
from planner.scene.model import Scene, scene_from_dict
from planner.verification import ViolationKind, verify

__all__ = [
    "CLEARANCE",
    "FAMILIES",
    "MARGIN",
    "MAX_DRAWS",
    "ROBOT",
    "TOLERANCE",
    "FamilySpec",
    "generate_family",
    "problem_seed",
]

logger = logging.getLogger(__name__)

#: The robot block of ``scenes/cluttered-reach.yaml``: three cable sections, metres.
ROBOT: dict[str, Any] = {
    "base": {"position": [0, 0, 0]},
    "sections": [
        {"length": {"min": 0.12, "max": 0.32}, "diameter": 0.035,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.013, "angle": 0,
                       "tension": {"min": 0, "max": 80}},
         "stiffness": {"bending": 0.04, "axial": 4000.0, "rest_length": 0.24}},
        {"length": {"min": 0.12, "max": 0.32}, "diameter": 0.030,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.011, "angle": 40,
                       "tension": {"min": 0, "max": 60}},
         "stiffness": {"bending": 0.02, "axial": 3000.0, "rest_length": 0.24}},
        {"length": {"min": 0.12, "max": 0.32}, "diameter": 0.025,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.009, "angle": 80,
                       "tension": {"min": 0, "max": 40}},
         "stiffness": {"bending": 0.01, "axial": 2000.0, "rest_length": 0.24}},
    ],
}
#: The scenes' ``planner.clearance`` [m].
CLEARANCE = 0.005
#: Distance [m] a witness keeps beyond the clearance (certified by the independent check).
MARGIN = 0.002
#: Reach-goal tolerance [m] (the format's default).
TOLERANCE = 0.005
#: Tip-direction tolerance [deg] of ``detour-direction``.
DIRECTION_TOLERANCE = 10.0
#: Draws of one problem before generation gives up.
MAX_DRAWS = 60
#: The table every scene stands on, its top 4 cm below the base (the base capsule's cap
#: reaches 17.5 mm below it; clearance + margin need 7 mm more).
TABLE: dict[str, Any] = {"name": "table", "kind": "box", "size": [1.2, 1.2, 0.05],
                         "position": [0.0, 0.0, -0.065]}
#: Primitive kinds of the generated obstacles.
KINDS = ("sphere", "box", "cylinder", "capsule")
#: Sampling region of uniform clutter: ``(min (3,), max (3,))`` [m].
REGION = (np.array([-0.6, -0.6, 0.0]), np.array([0.6, 0.6, 0.9]))
#: Motion [m] of any arm point between the samples of a generation sweep.
SWEEP_STEP = 2e-3
#: Extra distance [m] a generated obstacle keeps beyond clearance + margin + sweep step
#: (absorbs the rounding of the written numbers).
ROUNDING_SLACK = 1e-5
#: Smallest bounding radius [m] of an obstacle on the straight sweep.
BLOCKER_MIN = 0.012


class _Reject(Exception):
    """A draw that does not make a certified problem (logged, then redrawn)."""


@dataclass(frozen=True)
class _Context:
    """What every draw of one generation shares: the robot and its statics."""

    robot: Robot
    statics: Statics

    @property
    def need(self) -> float:
        """Distance [m] a generated obstacle keeps from a witness sweep's capsules."""
        return CLEARANCE + MARGIN + SWEEP_STEP + ROUNDING_SLACK


@dataclass(frozen=True)
class _Draw:
    """One candidate problem: the scene mapping (metres, rounded) and the witness fields;
    ``straight`` is the straight line ``(K, n, 3)`` that must be blocked (None when
    infeasible)."""

    doc: dict[str, Any]
    witness: dict[str, Any]
    straight: np.ndarray | None = None


@dataclass(frozen=True)
class FamilySpec:
    """A family: its ``name``, whether its problems are ``feasible``, a one-line
    ``description`` and the draw of one candidate problem (from the generation's context,
    the problem's generator and its index)."""

    name: str
    feasible: bool
    description: str
    draw: Callable[[_Context, np.random.Generator, int], _Draw]


# ---- small helpers ----
def problem_seed(seed: int, family: str, index: int) -> int:
    """The seed of problem ``index`` of ``family``: a function of ``seed``, the family's
    name and the index only (``SeedSequence(seed, (crc32(family), index))``)."""
    state = np.random.SeedSequence(int(seed), spawn_key=(zlib.crc32(family.encode()), index))
    return int(state.generate_state(1)[0])


def _round(x: Any) -> Any:
    if isinstance(x, float | np.floating):
        return round(float(x), 7)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, list | tuple | np.ndarray):
        return [_round(v) for v in x]
    if isinstance(x, dict):
        return {k: _round(v) for k, v in x.items()}
    return x


def _start_rows(robot: Robot, q: np.ndarray) -> tuple[list[dict[str, float]], np.ndarray]:
    """Scene-file ``start`` rows of ``q`` ``(n, 3)`` (rounded) and the configuration the
    loader makes of them."""
    rows, arcs = [], []
    for s, kappa, phi in robot.polar_from_config(q):
        row = _round({"length": float(s), "curvature": float(kappa),
                      "direction": float(math.degrees(phi))})
        rows.append(row)
        arcs.append((row["length"], row["curvature"], math.radians(row["direction"])))
    return rows, robot.config_from_polar(arcs)


def _tip(robot: Robot, q: np.ndarray) -> np.ndarray:
    return np.asarray(robot.tip_transform(q))[:3, 3]


def _entry(rng: np.random.Generator, kind: str, name: str, centre: np.ndarray,
           radius: float) -> dict[str, Any]:
    """An obstacle entry of ``kind`` centred at ``centre`` ``(3,)`` [m], inside the ball of
    ``radius`` [m] about it, with random proportions and orientation (rounded)."""
    rpy = rng.uniform(-180.0, 180.0, 3)
    if kind == "sphere":
        body: dict[str, Any] = {"radius": radius}
        rpy = None
    elif kind == "box":
        a = rng.uniform(0.4, 1.0, 3)
        body = {"size": (2.0 * radius * a / np.linalg.norm(a)).tolist()}
    elif kind == "cylinder":
        r = radius * float(rng.uniform(0.35, 0.8))
        body = {"radius": r, "length": 2.0 * math.sqrt(radius**2 - r**2)}
    else:
        r = radius * float(rng.uniform(0.3, 0.6))
        body = {"radius": r, "length": 2.0 * (radius - r)}
    entry = {"name": name, "kind": kind, **body, "position": centre.tolist()}
    if rpy is not None:
        entry["rpy"] = rpy.tolist()
    # rounding may grow the shape by ~1e-7 m; shrink so the bound still holds
    rounded = _round(entry)
    while bounding_radius(rounded) > radius:
        for key in ("radius", "size", "length"):
            if key in entry:
                entry[key] = (np.asarray(entry[key]) * (1.0 - 1e-6)).tolist() \
                    if isinstance(entry[key], list) else entry[key] * (1.0 - 1e-6)
        rounded = _round(entry)
    return rounded


def _scene_doc(pid: str, start_rows: list[dict[str, float]], obstacles: list[dict[str, Any]],
               goal: dict[str, Any]) -> dict[str, Any]:
    return _round({"version": 1, "name": pid, "robot": copy.deepcopy(ROBOT),
                   "start": start_rows, "obstacles": obstacles, "goal": goal,
                   "planner": {"clearance": CLEARANCE}})


def _clear_of(sweep: Sweep, entry: dict[str, Any], need: float) -> bool:
    centre = np.asarray(entry["position"], float)
    return sweep.shape_distance(shape_of(entry), centre, bounding_radius(entry), need) >= need


def _clutter(ctx: _Context, rng: np.random.Generator, sweep: Sweep, count: int,
             taken: list[dict[str, Any]], near: float = 0.6) -> list[dict[str, Any]]:
    """``count`` random primitives, each keeping ``ctx.need`` from ``sweep``: a fraction
    ``near`` placed within 12 cm of the sweep's capsules, the rest uniformly in
    :data:`REGION`. Raises :class:`_Reject` when they do not fit."""
    items: list[dict[str, Any]] = []
    mids = 0.5 * (sweep.starts + sweep.ends)[::7]
    for _ in range(150 * max(count, 1)):
        if len(items) == count:
            return items
        kind = KINDS[int(rng.integers(len(KINDS)))]
        radius = float(rng.uniform(0.015, 0.05))
        if rng.uniform() < near:
            u = rng.normal(size=3)
            c = mids[int(rng.integers(mids.shape[0]))] + u / np.linalg.norm(u) * float(
                rng.uniform(ctx.need + radius, ctx.need + radius + 0.12))
        else:
            c = rng.uniform(*REGION)
        if c[2] < radius - 0.035:  # keep it above the table's top
            continue
        entry = _entry(rng, kind, f"clutter{len(items) + len(taken)}", c, radius)
        if _clear_of(sweep, entry, ctx.need):
            items.append(entry)
    raise _Reject(f"placed {len(items)} of {count} clutter obstacles")


def _blockers(ctx: _Context, rng: np.random.Generator, sweep: Sweep, straight: np.ndarray,
              count: int) -> list[dict[str, Any]]:
    """Up to ``count`` obstacles centred on backbone points of the straight line
    ``straight`` ``(K, n, 3)`` (its inner 70 %), each keeping ``ctx.need`` from ``sweep``
    (the witness). Raises :class:`_Reject` when no backbone point is far enough from the
    witness."""
    K = straight.shape[0]
    inner = straight[int(0.15 * K):math.ceil(0.85 * K)]
    points = np.asarray(ctx.robot.backbone(inner, 10)[0]).reshape(-1, 3)
    room = sweep.point_distance(points, ctx.need + 0.06) - ctx.need
    cands = np.flatnonzero(room >= BLOCKER_MIN)
    if cands.size == 0:
        raise _Reject(f"the straight line passes within {ctx.need + room.max():.4f} m of the "
                      "witness everywhere")
    out: list[dict[str, Any]] = []
    for b in range(count):
        far = cands[[all(np.linalg.norm(points[c] - np.asarray(o["position"])) > 0.08
                         for o in out) for c in cands]] if out else cands
        if far.size == 0:
            break
        c = int(far[int(rng.integers(far.size))])
        radius = min(float(rng.uniform(0.02, 0.05)), float(room[c]))
        out.append(_entry(rng, KINDS[int(rng.integers(len(KINDS)))], f"block{b}",
                          points[c], radius))
    return out


# ---- feasible families ----
def _detour(ctx: _Context, rng: np.random.Generator, direction: bool) -> _Draw:
    robot, statics = ctx.robot, ctx.statics
    drawn = [draw_held(rng, robot, statics) for _ in range(3)]
    if any(q is None for q in drawn):
        raise _Reject("no configuration inside the limits")
    rows, q_s = _start_rows(robot, drawn[0])  # type: ignore[arg-type]
    q_v, q_g = drawn[1], drawn[2]
    assert q_v is not None and q_g is not None
    if np.linalg.norm(_tip(robot, q_s) - _tip(robot, q_g)) < 0.12:
        raise _Reject("start and goal tips closer than 12 cm")
    path = join_legs(robot, [q_s, q_v, q_g])
    sweep = Sweep.of(robot, path, SWEEP_STEP)
    if not within_limits(robot, sweep.samples, 1e-6) or not held(statics, sweep.samples):
        raise _Reject("the witness leaves the limits or statics between waypoints")
    table = _round(TABLE)
    if not _clear_of(sweep, table, ctx.need):
        raise _Reject("the witness comes too close to the table")
    straight = interpolate(q_s, q_g, path.shape[0] - 1)
    blocks = _blockers(ctx, rng, sweep, straight, int(rng.integers(1, 4)))
    total = int(rng.integers(10, 21))
    clutter = _clutter(ctx, rng, sweep, total - 1 - len(blocks), blocks)
    tip_T = np.asarray(robot.tip_transform(q_g))
    goal: dict[str, Any] = {"kind": "reach", "position": tip_T[:3, 3].tolist(),
                            "tolerance": TOLERANCE}
    if direction:
        goal["direction"] = tip_T[:3, 2].tolist()
        goal["direction_tolerance"] = DIRECTION_TOLERANCE
    doc = _scene_doc("", rows, [table, *blocks, *clutter], goal)
    names = ", ".join(b["name"] for b in blocks)
    return _Draw(doc, {"feasible": True,
                       "reason": f"witness start -> via -> goal ({path.shape[0]} waypoints); "
                                 f"the straight line to its goal is blocked by {names}",
                       "path": path}, straight)


def _detour_reach(ctx: _Context, rng: np.random.Generator, index: int) -> _Draw:
    return _detour(ctx, rng, direction=False)


def _detour_direction(ctx: _Context, rng: np.random.Generator, index: int) -> _Draw:
    return _detour(ctx, rng, direction=True)


# ---- infeasible family ----
_INFEASIBLE_KINDS = ("beyond-reach", "inside-obstacle", "enclosed")


def _reachable_point(rng: np.random.Generator) -> np.ndarray:
    """A point 0.25-0.55 m from the base, 10 cm or more above it."""
    while True:
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        p = u * float(rng.uniform(0.25, 0.55))
        if p[2] >= 0.1:
            return p


def _infeasible(ctx: _Context, rng: np.random.Generator, kind: str) -> _Draw:
    robot = ctx.robot
    q0 = draw_held(rng, robot, ctx.statics)
    if q0 is None:
        raise _Reject("no start inside the limits")
    rows, q_s = _start_rows(robot, q0)
    sweep = Sweep.of(robot, q_s[None], SWEEP_STEP)
    base = robot.T_world_base[:3, 3]
    reach = robot.max_length
    obstacles: list[dict[str, Any]] = [_round(TABLE)]
    if kind == "beyond-reach":
        u = rng.normal(size=3)
        u[2] = abs(u[2])
        u /= np.linalg.norm(u)
        goal_p = base + u * (reach + TOLERANCE + float(rng.uniform(0.05, 0.3)))
        goal_p = np.asarray(_round(goal_p.tolist()))
        dist = float(np.linalg.norm(goal_p - base))
        reason = (f"beyond reach: the goal is {dist:.4f} m from the base, farther than the "
                  f"sum of the sections' max lengths {reach:.4f} m plus the tolerance "
                  f"{TOLERANCE} m")
    elif kind == "inside-obstacle":
        goal_p = np.asarray(_round(_reachable_point(rng).tolist()))
        r_sec = max(sec.diameter / 2 for sec in robot.sections)
        radius = TOLERANCE + r_sec + float(rng.uniform(0.01, 0.04))
        ball = _round({"name": "goalball", "kind": "sphere", "radius": radius,
                       "position": goal_p.tolist()})
        obstacles.append(ball)
        reason = (f"goal inside an obstacle: sphere goalball of radius {ball['radius']} m "
                  f"around the goal is larger than the tolerance {TOLERANCE} m plus the "
                  f"largest section radius {r_sec} m")
    else:
        goal_p = np.asarray(_round(_reachable_point(rng).tolist()))
        walls, (h, w, yaw) = _shell(rng, goal_p)
        obstacles += walls
        if np.all(np.abs(_shell_local(goal_p, yaw, base)) <= h + w):
            raise _Reject("the base lies inside the shell")
        reason = (f"goal enclosed: a closed shell of six boxes (cavity half extent {h} m, "
                  f"walls {w} m thick) surrounds the goal; the arm's base lies outside")
    for o in obstacles:
        if not _clear_of(sweep, o, ctx.need):
            raise _Reject(f"the start comes too close to {o['name']}")
    extra = _clutter(ctx, rng, sweep, int(rng.integers(3, 9)), obstacles, near=0.3)
    goal = {"kind": "reach", "position": goal_p.tolist(), "tolerance": TOLERANCE}
    doc = _scene_doc("", rows, obstacles + extra, goal)
    return _Draw(doc, {"feasible": False, "reason": reason, "path": None})


def _shell(rng: np.random.Generator, centre: np.ndarray
           ) -> tuple[list[dict[str, Any]], tuple[float, float, float]]:
    """Six boxes closing a cube cavity about ``centre`` ``(3,)`` [m], yawed as one, and the
    shell's ``(inner half extent [m], wall thickness [m], yaw [deg])``."""
    h = round(float(rng.uniform(0.03, 0.06)), 6)
    w = round(float(rng.uniform(0.02, 0.03)), 6)
    yaw = round(float(rng.uniform(-180.0, 180.0)), 6)
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    full = 2.0 * (h + w)
    walls = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            offset = np.zeros(3)
            offset[axis] = sign * (h + w / 2.0)
            size = [full, full, full]
            size[axis] = w
            walls.append(_round({"name": f"shell{len(walls)}", "kind": "box", "size": size,
                                 "position": (centre + R @ offset).tolist(),
                                 "rpy": [0.0, 0.0, yaw]}))
    return walls, (h, w, yaw)


def _shell_local(centre: np.ndarray, yaw_deg: float, p: np.ndarray) -> np.ndarray:
    """``p`` ``(3,)`` in the frame of the shell about ``centre`` yawed by ``yaw_deg``."""
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    d = p - centre
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def _infeasible_draw(ctx: _Context, rng: np.random.Generator, index: int) -> _Draw:
    return _infeasible(ctx, rng, _INFEASIBLE_KINDS[index % len(_INFEASIBLE_KINDS)])


#: The families by name.
FAMILIES: dict[str, FamilySpec] = {
    "detour-reach": FamilySpec("detour-reach", True, "reach goal behind obstacles on the "
                               "straight sweep; witness via one configuration", _detour_reach),
    "detour-direction": FamilySpec("detour-direction", True, "detour-reach with the witness "
                                   "goal's tip direction (10 deg)", _detour_direction),
    "infeasible": FamilySpec("infeasible", False, "goal beyond reach, inside an obstacle or "
                             "enclosed by a shell of boxes (index mod 3)", _infeasible_draw),
}


# ---- certification and writing ----
def _independent_check() -> ModuleType | None:
    """The independent check module, or None while it does not exist."""
    if importlib.util.find_spec("planner.bench.certified.check") is None:
        return None
    import planner.bench.certified.check as check

    return check


def _certify(draw: _Draw, doc: dict[str, Any], scene: Scene) -> np.ndarray | None:
    """The witness path ``(K, n, 3)`` if every certification of a feasible draw holds;
    raises :class:`_Reject` naming the first that fails."""
    path = np.asarray(draw.witness["path"], float)
    if not np.allclose(path[0], scene.start, rtol=0.0, atol=1e-12):
        raise _Reject("the witness does not start at the scene's start")
    path[0] = scene.start
    verdict = verify(scene, path)
    if not verdict.accepted:
        raise _Reject(f"verify rejects the witness: {verdict.message}")
    assert draw.straight is not None
    straight = draw.straight.copy()
    straight[0] = scene.start
    blocked = verify(scene, straight)
    if not any(v.kind is ViolationKind.COLLISION for v in blocked.violations):
        raise _Reject(f"verify finds no collision on the straight line: {blocked.message}")
    check = _independent_check()
    if check is None:
        logger.warning("planner.bench.certified.check is missing: the independent check "
                       "is skipped")
        return path
    cert = check.certify_path(doc, path, margin=MARGIN)
    if not cert.ok:
        raise _Reject(f"the independent check rejects the witness: {cert.reasons}")
    is_blocked, why = check.certify_blocked(doc, straight)
    if not is_blocked:
        raise _Reject(f"the independent check finds the straight line free: {why}")
    return path


def _texts(pid: str, family: str, pseed: int, draws: int, draw: _Draw
           ) -> tuple[str, dict[str, Any]]:
    doc = copy.deepcopy(draw.doc)
    doc["name"] = pid
    header = (f"# {pid}: generated certified benchmark problem (family {family}, "
              f"problem seed {pseed}, draw {draws})\n")
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None,
                                   width=100), doc


def _one(ctx: _Context, spec: FamilySpec, index: int, seed: int
         ) -> tuple[str, dict[str, Any], int]:
    """The scene text, witness mapping and draws of problem ``index``."""
    pid = f"{spec.name}-{index:04d}"
    pseed = problem_seed(seed, spec.name, index)
    rng = np.random.default_rng(pseed)
    for n in range(1, MAX_DRAWS + 1):
        try:
            draw = spec.draw(ctx, rng, index)
            text, _ = _texts(pid, spec.name, pseed, n, draw)
            doc = yaml.safe_load(text)
            scene = scene_from_dict(doc, source=pid)
            path = _certify(draw, doc, scene) if spec.feasible else None
        except _Reject as exc:
            logger.info("%s draw %d rejected: %s", pid, n, exc)
            continue
        witness = {"feasible": spec.feasible, "reason": draw.witness["reason"],
                   "path": None if path is None else path.tolist(), "margin": MARGIN,
                   "straight_blocked": spec.feasible, "seed": pseed}
        logger.info("%s accepted at draw %d", pid, n)
        return text, witness, n
    raise RuntimeError(f"{pid}: no certified problem in {MAX_DRAWS} draws (seed {seed})")


def generate_family(name: str, count: int, seed: int, out_dir: Path) -> list[dict]:
    """Generate ``count`` problems of family ``name`` (see :data:`FAMILIES`) from ``seed``.

    Writes ``<out_dir>/<name>/<name>-NNNN.yaml`` (the scene, format v1, metres) and
    ``<name>-NNNN.witness.json`` (``feasible``, ``reason``, ``path`` ``(K, n, 3)`` or null,
    ``margin`` [m], ``straight_blocked``, ``seed``: the problem's own seed).

    Returns:
        Manifest rows ``{"id", "family", "file", "witness", "feasible", "seed"}``.

    Raises:
        KeyError: an unknown family.
        RuntimeError: a problem found no certified draw in :data:`MAX_DRAWS`.
    """
    spec = FAMILIES[name]
    robot = Robot.from_dict(ROBOT)
    ctx = _Context(robot, Statics(robot))
    folder = Path(out_dir) / name
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for index in range(count):
        text, witness, _ = _one(ctx, spec, index, seed)
        pid = f"{name}-{index:04d}"
        scene_file, witness_file = folder / f"{pid}.yaml", folder / f"{pid}.witness.json"
        scene_file.write_text(text, encoding="utf-8")
        witness_file.write_text(json.dumps(witness) + "\n", encoding="utf-8")
        rows.append({"id": pid, "family": name, "file": str(scene_file),
                     "witness": str(witness_file), "feasible": witness["feasible"],
                     "seed": witness["seed"]})
    return rows
