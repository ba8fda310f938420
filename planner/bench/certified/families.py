"""Certified problem families: scenes generated from a seed with a witness of their answer.

(One module of ~900 lines: the families share one drawing context and certification loop.)

Every problem is a scene file (format v1; metres, or the unit of its robot's
:class:`RobotSpec`) and a witness file (SI). A feasible problem is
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
- ``trunk-detour``: ``detour-reach`` with :data:`TRUNK`, a four-section trunk of four
  cables per section (its ``A`` is 12 x 16: statics is an LP on both sides);
- ``air-octor-detour``: ``detour-reach`` with the Air-Octor of ``scenes/air-octor.yaml``
  (:data:`AIR_OCTOR`, written in centimetres, with its gravity, masses, payload and
  central chambers; a chamber's pressure is drawn through the section length it sets,
  see :func:`~planner.bench.certified.witness.draw_held`; statics is checked at every
  sample since gravity makes it nonlinear);
- ``wrap``: sections 2 and 3 of the ``scenes/wrap-pole.yaml`` arm wind 180-330 deg
  (the goal's ``angle``; the witness 15 deg more) around a cylinder, capsule or square box
  (problem ``i``: kind ``i mod 3``) 3-9 cm across. The witness goal puts sections 2 and 3
  on one circle about the object's axis (lengths chosen where their own cables hold the
  drawn curvature), the object :data:`WRAP_STANDOFF` inside it; the path goes start ->
  via -> pre-wrap (the same with the distal curvature scaled down, section 1 unchanged:
  every circle between contains the wrap's, so the last leg keeps off the object) ->
  wrap. ``gap`` is the farthest the wrapping sections get from the object plus half the
  margin plus 0.5 mm (about 1 cm for round objects, more for a box's faces);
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
    TENSION_GUARD,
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
    "AIR_OCTOR",
    "CLEARANCE",
    "FAMILIES",
    "MARGIN",
    "MAX_DRAWS",
    "ROBOT",
    "TOLERANCE",
    "TRUNK",
    "WRAP_KINDS",
    "WRAP_ROBOT",
    "FamilySpec",
    "RobotSpec",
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
#: The robot block of ``trunk-detour``: a four-section trunk, four cables per section at
#: 90 deg (patterns turned 22.5 deg per section), lengths, diameters, offsets, tension
#: bounds and stiffness decreasing from base to tip, metres.
TRUNK: dict[str, Any] = {
    "base": {"position": [0, 0, 0]},
    "sections": [
        {"length": {"min": 0.12, "max": 0.30}, "diameter": 0.040,
         "actuation": {"kind": "cables", "count": 4, "offset": 0.015, "angle": 0,
                       "tension": {"min": 0, "max": 100}},
         "stiffness": {"bending": 0.08, "axial": 6000.0, "rest_length": 0.24}},
        {"length": {"min": 0.10, "max": 0.26}, "diameter": 0.034,
         "actuation": {"kind": "cables", "count": 4, "offset": 0.013, "angle": 22.5,
                       "tension": {"min": 0, "max": 70}},
         "stiffness": {"bending": 0.045, "axial": 4500.0, "rest_length": 0.21}},
        {"length": {"min": 0.08, "max": 0.22}, "diameter": 0.028,
         "actuation": {"kind": "cables", "count": 4, "offset": 0.011, "angle": 45,
                       "tension": {"min": 0, "max": 50}},
         "stiffness": {"bending": 0.024, "axial": 3000.0, "rest_length": 0.18}},
        {"length": {"min": 0.06, "max": 0.18}, "diameter": 0.022,
         "actuation": {"kind": "cables", "count": 4, "offset": 0.009, "angle": 67.5,
                       "tension": {"min": 0, "max": 30}},
         "stiffness": {"bending": 0.012, "axial": 2000.0, "rest_length": 0.15}},
    ],
}
#: The robot block of ``scenes/air-octor.yaml`` (centimetres, ``units: {length: cm}``): two
#: cable sections (three cables, four guides) with a pressurised central chamber each,
#: masses 0.15 kg; the scenes add its gravity and 20 g payload.
AIR_OCTOR: dict[str, Any] = {
    "base": {"position": [0, 0, 0], "rpy": [0, 0, 0]},
    "sections": [
        {"length": {"min": 5, "max": 25}, "diameter": 4,
         "actuation": {"kind": "cables", "count": 3, "offset": 1.6, "angle": 0, "guides": 4,
                       "tension": {"min": 0, "max": 80}},
         "stiffness": {"bending": 0.02, "axial": 200.0, "rest_length": 15},
         "pressure": {"min": 0, "max": 200000, "area": 0.00045}, "mass": 0.15},
        {"length": {"min": 5, "max": 25}, "diameter": 4,
         "actuation": {"kind": "cables", "count": 3, "offset": 1.6, "angle": 60, "guides": 4,
                       "tension": {"min": 0, "max": 80}},
         "stiffness": {"bending": 0.02, "axial": 200.0, "rest_length": 15},
         "pressure": {"min": 0, "max": 200000, "area": 0.00045}, "mass": 0.15},
    ],
}
#: The robot block of ``scenes/wrap-pole.yaml``: three slim cable sections (nine guides),
#: metres.
WRAP_ROBOT: dict[str, Any] = {
    "sections": [
        {"length": {"min": 0.10, "max": 0.30}, "diameter": 0.022,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.010, "angle": 90,
                       "tension": {"min": 0, "max": 60}, "guides": 9},
         "stiffness": {"bending": 0.02, "axial": 4000.0, "rest_length": 0.235}},
        {"length": {"min": 0.10, "max": 0.30}, "diameter": 0.022,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.008, "angle": 30,
                       "tension": {"min": 0, "max": 40}, "guides": 9},
         "stiffness": {"bending": 0.01, "axial": 3000.0, "rest_length": 0.18}},
        {"length": {"min": 0.10, "max": 0.30}, "diameter": 0.018,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.006, "angle": 30,
                       "tension": {"min": 0, "max": 30}, "guides": 9},
         "stiffness": {"bending": 0.005, "axial": 2000.0, "rest_length": 0.18}},
    ],
}
#: Metres per length unit of ``units: {length: ...}``.
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


@dataclass(frozen=True)
class RobotSpec:
    """The robot of a family: its ``block`` (the scene file's ``robot:`` mapping, in
    ``units``), the scene's ``gravity`` ``(3,)`` [m/s^2] (None: weightless) and payload
    ``payload`` [kg], the ``spread`` of :func:`~planner.bench.certified.witness.draw_held`
    (fractions of each effort range drawn) and the scene's ``clearance`` [m] (generated
    obstacles keep :data:`CLEARANCE` or more whatever it is)."""

    block: dict[str, Any]
    units: str = "m"
    gravity: tuple[float, float, float] | None = None
    payload: float = 0.0
    spread: tuple[float, float] = (0.12, 0.45)
    clearance: float = 0.005

    @property
    def scale(self) -> float:
        """Metres per scene length unit."""
        return LENGTH_UNITS[self.units]

    def build(self) -> tuple[Robot, Statics]:
        """The robot (SI) and its statics under the spec's gravity and payload."""
        robot = Robot.from_dict(self.block, length_scale=self.scale)
        return robot, Statics(robot, self.gravity, self.payload)


#: The robot of the families detour-reach, detour-direction and infeasible.
CABLE3 = RobotSpec(ROBOT)
#: The robot of trunk-detour.
TRUNK4 = RobotSpec(TRUNK)
#: The robot of air-octor-detour: cable tensions drawn up to 8-20 % of their range (a
#: soft trunk, EI 0.02 N m^2: larger differences bend it past the material limits), chamber
#: pressures set for section lengths at 45-90 % of the material range.
AIR_OCTOR_SPEC = RobotSpec(AIR_OCTOR, "cm", (0.0, 0.0, -9.81), 0.02, spread=(0.08, 0.2))
#: The robot of wrap: the clearance of ``scenes/wrap-pole.yaml`` (2 mm: section 1 ends
#: where the wrap starts, next to the object), small tension draws for gentle starts.
WRAP_SPEC = RobotSpec(WRAP_ROBOT, spread=(0.05, 0.25), clearance=0.002)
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
    spec: RobotSpec = CABLE3

    @property
    def need(self) -> float:
        """Distance [m] a generated obstacle keeps from a witness sweep's capsules."""
        return CLEARANCE + MARGIN + SWEEP_STEP + ROUNDING_SLACK


@dataclass(frozen=True)
class _Draw:
    """One candidate problem: the scene mapping (in its unit, rounded) and the witness fields;
    ``straight`` is the straight line ``(K, n, 3)`` that must be blocked (None when
    infeasible)."""

    doc: dict[str, Any]
    witness: dict[str, Any]
    straight: np.ndarray | None = None


@dataclass(frozen=True)
class FamilySpec:
    """A family: its ``name``, whether its problems are ``feasible``, a one-line
    ``description``, the draw of one candidate problem (from the generation's context,
    the problem's generator and its index) and the ``robot`` its scenes carry."""

    name: str
    feasible: bool
    description: str
    draw: Callable[[_Context, np.random.Generator, int], _Draw]
    robot: RobotSpec = CABLE3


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


def _start_rows(robot: Robot, q: np.ndarray, scale: float = 1.0
                ) -> tuple[list[dict[str, float]], np.ndarray]:
    """Scene-file ``start`` rows of ``q`` ``(n, 3)`` (SI) in the length unit of ``scale``
    [m per unit] (rounded) and the configuration (SI) the loader makes of them."""
    rows, arcs = [], []
    for s, kappa, phi in robot.polar_from_config(q):
        row = _round({"length": float(s) / scale, "curvature": float(kappa) * scale,
                      "direction": float(math.degrees(phi))})
        rows.append(row)
        arcs.append((row["length"] * scale, row["curvature"] / scale,
                     math.radians(row["direction"])))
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


#: Length fields of obstacle entries and goals (scaled by the scene's unit).
_LENGTH_KEYS = ("position", "size", "radius", "length", "tolerance", "gap", "point")


def _in_units(entry: dict[str, Any], scale: float) -> dict[str, Any]:
    """``entry`` (an obstacle or a goal, metres) with its length fields (a wrap axis's
    point too) in the unit of ``scale`` [m per unit], rounded; unchanged (and not
    recomputed) in metres."""
    if scale == 1.0:
        return entry
    return _round({k: (np.asarray(v, float) / scale).tolist() if k in _LENGTH_KEYS else
                   _in_units(v, scale) if isinstance(v, dict) else v
                   for k, v in entry.items()})


def _scene_doc(ctx: _Context, start_rows: list[dict[str, float]],
               obstacles: list[dict[str, Any]], goal: dict[str, Any]) -> dict[str, Any]:
    """The scene mapping (rounded) of ``ctx``'s robot: ``start_rows`` already in its unit,
    ``obstacles`` and ``goal`` in metres (converted here)."""
    spec, scale = ctx.spec, ctx.spec.scale
    doc: dict[str, Any] = {"version": 1, "name": ""}
    if spec.units != "m":
        doc["units"] = {"length": spec.units}
    doc["robot"] = copy.deepcopy(spec.block)
    doc["start"] = start_rows
    if spec.gravity is not None:
        doc["gravity"] = list(spec.gravity)
        if spec.payload > 0:
            doc["payload"] = {"mass": spec.payload}
    doc["obstacles"] = [_in_units(o, scale) for o in obstacles]
    doc["goal"] = _in_units(goal, scale)
    doc["planner"] = {"clearance": _round(spec.clearance / scale)}
    return _round(doc)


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
    drawn = [draw_held(rng, robot, statics, ctx.spec.spread) for _ in range(3)]
    if any(q is None for q in drawn):
        raise _Reject("no configuration inside the limits")
    rows, q_s = _start_rows(robot, drawn[0], ctx.spec.scale)  # type: ignore[arg-type]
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
    doc = _scene_doc(ctx, rows, [table, *blocks, *clutter], goal)
    names = ", ".join(b["name"] for b in blocks)
    return _Draw(doc, {"feasible": True,
                       "reason": f"witness start -> via -> goal ({path.shape[0]} waypoints); "
                                 f"the straight line to its goal is blocked by {names}",
                       "path": path}, straight)


def _detour_reach(ctx: _Context, rng: np.random.Generator, index: int) -> _Draw:
    return _detour(ctx, rng, direction=False)


def _detour_direction(ctx: _Context, rng: np.random.Generator, index: int) -> _Draw:
    return _detour(ctx, rng, direction=True)


# ---- wrap family ----
#: Wrapped objects of ``wrap`` (problem ``i`` wraps kind ``i mod 3``).
WRAP_KINDS = ("cylinder", "capsule", "box")
#: Surface distance [m] from the wrapped object of the thickest wrapping section and of
#: section 1's tip (where the wrap starts): the scene's clearance (2 mm) plus the margin
#: plus the generation sweep's step plus 0.5 mm.
WRAP_STANDOFF = 0.0065
#: Winding [deg] of the witness beyond the goal's ``angle``.
WRAP_EXTRA = 15.0


def _rpy_z(axis: np.ndarray) -> list[float]:
    """``[roll, pitch, yaw]`` [deg] of a rotation whose local z axis is the unit ``axis``
    ``(3,)`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``)."""
    z = axis / np.linalg.norm(axis)
    x = np.cross(np.eye(3)[int(np.argmin(np.abs(z)))], z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z], axis=1)
    pitch = -math.asin(float(np.clip(R[2, 0], -1.0, 1.0)))
    return [math.degrees(math.atan2(R[2, 1], R[2, 2])), math.degrees(pitch),
            math.degrees(math.atan2(R[1, 0], R[0, 0]))]


def _own_length(ctx: _Context, rng: np.random.Generator, q: np.ndarray, x: np.ndarray,
                k: int) -> float:
    """A length [m] of section ``k`` (its curvature ``q[k, 1:]`` fixed) at which its own
    cables' tensions, given the distal ones in ``x`` ``(nx,)``, lie inside their bounds
    less the guard, and the material limits hold: drawn uniformly in the interval where
    both do (weightless statics; the tensions are affine in the length). Sets those
    tensions in ``x``. Raises :class:`_Reject` when the interval is empty."""
    statics, sec = ctx.statics, ctx.robot.sections[k]
    lay = statics.layout
    rows = slice(3 * k, 3 * k + 3)
    own = slice(3 * k, 3 * k + 3)
    st = sec.stiffness
    kappa = float(np.hypot(q[k, 1], q[k, 2]))
    rest = statics.A[rows, 3 * (k + 1):] @ x[3 * (k + 1):]
    b0 = np.array([st.bending * q[k, 1], st.bending * q[k, 2], 0.0])
    inv = np.linalg.inv(statics.A[rows, own])
    tau0 = inv @ (b0 - rest)  # at s = s0
    slope = inv @ np.array([0.0, 0.0, -st.axial])  # per metre of s - s0
    guard = TENSION_GUARD * (lay.upper[own] - lay.lower[own])
    lo_s = max(sec.length[0] / (1.0 - kappa * sec.diameter / 2.0),
               0.0) + 1e-5  # inner fibre >= s_min
    hi_s = sec.length[1] / (1.0 + kappa * sec.diameter / 2.0) - 1e-5  # outer fibre <= s_max
    for t0, d, a, b in zip(tau0, slope, lay.lower[own] + guard, lay.upper[own] - guard,
                           strict=True):
        # a <= t0 + (s - s0) d <= b
        e1, e2 = (a - t0) / d + st.rest_length, (b - t0) / d + st.rest_length
        lo_s, hi_s = max(lo_s, min(e1, e2)), min(hi_s, max(e1, e2))
    if not lo_s < hi_s:
        raise _Reject(f"no length of section {k + 1} holds the wrap's curvature")
    length = float(rng.uniform(lo_s, hi_s))
    x[own] = tau0 + (length - st.rest_length) * slope
    return length


def _wrap_goal(ctx: _Context, rng: np.random.Generator
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """A held goal configuration ``(3, 3)`` whose sections 2 and 3 lie on one circle
    (same bending plane and curvature 10-22 /m, drawn) and section 1 bends gently (up to
    3 /m, drawn), each section's length chosen where its own cables hold it
    (:func:`_own_length`, distal first; the statics is block triangular: a section's rows
    hold only the cables ending in it or beyond); the configuration is the forward statics
    of those tensions. Returns it, the circle's centre ``(3,)`` [m], axis ``(3,)`` (unit),
    radius [m] and the winding [deg] of sections 2-3 about it. Raises :class:`_Reject`
    when no lengths hold the curvatures or the result leaves the limits."""
    robot, statics = ctx.robot, ctx.statics
    kappa = float(rng.uniform(10.0, 22.0))
    phi = float(rng.uniform(-math.pi, math.pi))
    kx, ky = kappa * math.cos(phi), kappa * math.sin(phi)
    k1, phi1 = float(rng.uniform(0.0, 3.0)), float(rng.uniform(-math.pi, math.pi))
    q = np.array([[0.0, k1 * math.cos(phi1), k1 * math.sin(phi1)], [0.0, kx, ky],
                  [0.0, kx, ky]])
    x = np.zeros(statics.layout.lower.shape)
    for k in (2, 1, 0):
        q[k, 0] = _own_length(ctx, rng, q, x, k)
    q_g = statics.shape_from_efforts(x)
    if not np.allclose(q_g[1:], q[1:], rtol=0.0, atol=1e-9):
        raise _Reject("forward statics does not reproduce the wrapping sections")
    if not within_limits(robot, q_g[None]):
        raise _Reject("the wrap leaves the material limits")
    T1 = np.asarray(robot.section_frames(q_g)[1])
    centre = T1[:3, 3] + T1[:3, :3] @ np.array([math.cos(phi), math.sin(phi), 0.0]) / kappa
    axis = T1[:3, :3] @ np.array([-math.sin(phi), math.cos(phi), 0.0])
    winding = math.degrees(kappa * (q_g[1, 0] + q_g[2, 0]))
    return q_g, centre, axis, 1.0 / kappa, winding


def _sections_of(sweep: Sweep, n: int, sections: tuple[int, ...]) -> Sweep:
    """The capsules of ``sweep`` (of an ``n``-section arm) that belong to ``sections``
    (0-based)."""
    per = sweep.starts.shape[0] // (sweep.samples.shape[0] * n)  # capsules per section
    which = (np.arange(sweep.starts.shape[0]) // per) % n
    keep = np.isin(which, sections)
    return Sweep(sweep.samples, sweep.starts[keep], sweep.ends[keep], sweep.radii[keep],
                 sweep.step)


def _pre_wrap(ctx: _Context, rng: np.random.Generator, q_g: np.ndarray) -> np.ndarray:
    """The goal ``q_g`` ``(3, 3)`` with the curvature of sections 2 and 3 scaled by a factor
    ``c`` in [0.3, 0.9] at which statics holds it (section 1 unchanged: its tensions take
    up the distal cables' smaller moments). The unique efforts are affine in ``c``, so the
    factors that hold form an interval ending at 1 (the goal); ``c`` is drawn in its lower
    part. Raises :class:`_Reject` when it starts above 0.9."""
    statics, lay = ctx.statics, ctx.statics.layout
    inv = np.linalg.inv(statics.A)

    def efforts(c: float) -> np.ndarray:
        q = q_g.copy()
        q[1:, 1:] *= c
        return inv @ np.asarray(statics.rhs(q)).ravel()

    x0, x1 = efforts(0.0), efforts(1.0)
    guard = TENSION_GUARD * (lay.upper - lay.lower)
    c_lo = 0.3
    for a, b, lo, hi in zip(x0, x1, lay.lower + guard, lay.upper - guard, strict=True):
        # lo <= a + c (b - a) <= hi with c <= 1 (held at c = 1)
        d = b - a
        if d > 0:
            c_lo = max(c_lo, (lo - a) / d)
        elif d < 0:
            c_lo = max(c_lo, (hi - a) / d)
    if c_lo > 0.9:
        raise _Reject(f"the pre-wrap holds only above {c_lo:.2f} of the wrap's curvature")
    q_p = q_g.copy()
    q_p[1:, 1:] *= float(rng.uniform(c_lo, min(0.9, c_lo + 0.2)))
    if not within_limits(ctx.robot, q_p[None]) or not held(statics, q_p[None]):
        raise _Reject("the pre-wrap leaves the limits or statics")
    return q_p


def _wrap(ctx: _Context, rng: np.random.Generator, index: int) -> _Draw:
    """A wrap of 180-330 deg by sections 2 and 3 around a cylinder or capsule (see
    :data:`FAMILIES`); the witness goes start -> via -> pre-wrap -> wrap."""
    robot, statics = ctx.robot, ctx.statics
    kind = WRAP_KINDS[index % len(WRAP_KINDS)]
    q_g, centre, axis, rho, winding = _wrap_goal(ctx, rng)
    angle = math.floor(10.0 * (winding - WRAP_EXTRA)) / 10.0
    if not 180.0 <= angle <= 330.0:
        raise _Reject(f"the wrap winds {winding:.1f} deg, outside 195-345 deg")
    r_wrap = [robot.sections[k].diameter / 2.0 for k in (1, 2)]
    # nearest point of the object to the axis-centred circle: its radius (a box: its
    # edges, at half a side times sqrt 2); farthest: a box's face
    radius = rho - max(r_wrap) - WRAP_STANDOFF
    inner = radius if kind != "box" else radius / math.sqrt(2.0)
    gap = math.ceil((rho - min(r_wrap) - inner + MARGIN / 2 + 5e-4) * 1e4) / 1e4
    length = float(rng.uniform(0.12, 0.3))
    body: dict[str, Any] = ({"size": [2 * inner, 2 * inner, length]} if kind == "box" else
                            {"radius": radius, "length": length if kind == "cylinder"
                             else length - 2 * radius})
    pole = _round({"name": "pole", "kind": kind, **body, "position": centre.tolist(),
                   "rpy": _rpy_z(axis)})
    if pole.get("length", 1.0) <= 0.02:
        raise _Reject("the capsule's straight part is too short")
    # the pre-wrap: the goal with sections 2 and 3 on a wider circle (same plane, start
    # and tangent) -- every circle between contains the wrap's, so the last leg keeps off
    # the object
    q_p = _pre_wrap(ctx, rng, q_g)
    drawn = [draw_held(rng, robot, statics, ctx.spec.spread) for _ in range(2)]
    if any(q is None for q in drawn):
        raise _Reject("no configuration inside the limits")
    rows, q_s = _start_rows(robot, drawn[0])  # type: ignore[arg-type]
    q_v = drawn[1]
    assert q_v is not None
    path = join_legs(robot, [q_s, q_v, q_p, q_g])
    sweep = Sweep.of(robot, path, SWEEP_STEP)
    if not within_limits(robot, sweep.samples, 1e-6) or not held(statics, sweep.samples):
        raise _Reject("the witness leaves the limits or statics between waypoints")
    table = _round(TABLE)
    if not _clear_of(sweep, table, ctx.need):
        raise _Reject("the witness comes too close to the table")
    slack = MARGIN + SWEEP_STEP + ROUNDING_SLACK
    if not _clear_of(_sections_of(sweep, robot.n_sections, (0,)), pole,
                     ctx.spec.clearance + slack):
        raise _Reject("section 1 comes within the clearance of the object")
    if not _clear_of(_sections_of(sweep, robot.n_sections, (1, 2)), pole, slack):
        raise _Reject("a wrapping section comes within the margin of the object")
    straight = interpolate(q_s, q_g, path.shape[0] - 1)
    blocks = _blockers(ctx, rng, sweep, straight, int(rng.integers(1, 4)))
    total = int(rng.integers(10, 21))
    clutter = _clutter(ctx, rng, sweep, total - 2 - len(blocks), [pole, *blocks])
    goal: dict[str, Any] = {"kind": "wrap", "object": "pole", "sections": [2, 3],
                            "angle": angle, "gap": gap}
    if kind == "box":  # the axis of the box's local z through its centre
        z = np.asarray(shape_of(pole).pose, float).reshape(4, 4)[:3, 2]
        goal["axis"] = _round({"point": pole["position"], "direction": z.tolist()})
    doc = _scene_doc(ctx, rows, [table, pole, *blocks, *clutter], goal)
    names = ", ".join(b["name"] for b in blocks)
    return _Draw(doc, {"feasible": True,
                       "reason": f"witness start -> via -> pre-wrap -> wrap ({path.shape[0]} "
                                 f"waypoints), sections 2-3 on a circle of radius "
                                 f"{rho:.4f} m winding {winding:.1f} deg about the "
                                 f"{kind}'s axis; the straight line to its goal is blocked "
                                 f"by {names}",
                       "path": path}, straight)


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
    q0 = draw_held(rng, robot, ctx.statics, ctx.spec.spread)
    if q0 is None:
        raise _Reject("no start inside the limits")
    rows, q_s = _start_rows(robot, q0, ctx.spec.scale)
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
    doc = _scene_doc(ctx, rows, obstacles + extra, goal)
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
    "trunk-detour": FamilySpec("trunk-detour", True, "detour-reach with a four-section "
                               "four-cable trunk", _detour_reach, TRUNK4),
    "wrap": FamilySpec("wrap", True, "sections 2-3 wind 180-330 deg around a cylinder, "
                       "capsule or box (index mod 3) 3-9 cm across; straight line blocked",
                       _wrap, WRAP_SPEC),
    "air-octor-detour": FamilySpec("air-octor-detour", True, "detour-reach with the "
                                   "Air-Octor (centimetres, gravity, central chambers)",
                                   _detour_reach, AIR_OCTOR_SPEC),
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

    Writes ``<out_dir>/<name>/<name>-NNNN.yaml`` (the scene, format v1, in the unit of
    the family's robot) and
    ``<name>-NNNN.witness.json`` (``feasible``, ``reason``, ``path`` ``(K, n, 3)`` or null,
    ``margin`` [m], ``straight_blocked``, ``seed``: the problem's own seed).

    Returns:
        Manifest rows ``{"id", "family", "file", "witness", "feasible", "seed"}``.

    Raises:
        KeyError: an unknown family.
        RuntimeError: a problem found no certified draw in :data:`MAX_DRAWS`.
    """
    spec = FAMILIES[name]
    robot, statics = spec.robot.build()
    ctx = _Context(robot, statics, spec.robot)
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
