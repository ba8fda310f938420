"""What every draw of the certified families (:mod:`planner.bench.certified.families`)
shares: the drawing context, the candidate problem, the rejection of a draw, the scenes'
constants, the scene mapping and the obstacles placed about a witness sweep (clutter kept
clear of it, blockers on the straight line). The placements make primitives unless told
otherwise: a family may pass its own entry maker and clearance test (the mesh obstacles of
:mod:`planner.bench.certified.gen_mesh`)."""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from kinematics import Robot, Statics
from planner.bench.certified.gen_robots import CABLE3, RobotSpec
from planner.bench.certified.witness import Sweep, bounding_radius, shape_of

__all__ = [
    "BLOCKER_MIN",
    "CLEARANCE",
    "KINDS",
    "MARGIN",
    "REGION",
    "ROUNDING_SLACK",
    "SWEEP_STEP",
    "TABLE",
    "TOLERANCE",
    "BlockerMaker",
    "ClearTest",
    "ClutterMaker",
    "Context",
    "Draw",
    "Reject",
    "clear_of",
    "place_blockers",
    "place_clutter",
    "primitive_blocker",
    "primitive_clutter",
    "round_numbers",
    "scene_doc",
    "start_rows",
]

#: The scenes' ``planner.clearance`` [m].
CLEARANCE = 0.005
#: Distance [m] a witness keeps beyond the clearance (certified by the independent check).
MARGIN = 0.002
#: Reach-goal tolerance [m] (the format's default).
TOLERANCE = 0.005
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


class Reject(Exception):
    """A draw that does not make a certified problem (logged, then redrawn)."""


@dataclass(frozen=True)
class Context:
    """What every draw of one generation shares: the robot and its statics."""

    robot: Robot
    statics: Statics
    spec: RobotSpec = CABLE3

    @property
    def need(self) -> float:
        """Distance [m] a generated obstacle keeps from a witness sweep's capsules."""
        return CLEARANCE + MARGIN + SWEEP_STEP + ROUNDING_SLACK


@dataclass(frozen=True)
class Draw:
    """One candidate problem: the scene mapping (in its unit, rounded) and the witness fields;
    ``straight`` is the straight line ``(K, n, 3)`` that must be blocked (None when
    infeasible); ``meshes`` maps the ``file`` of each mesh obstacle of ``doc`` (a bare file
    name) to the file's bytes, written beside the scene file
    (:func:`planner.bench.certified.families.generate_family` prefixes the names with the
    problem's id)."""

    doc: dict[str, Any]
    witness: dict[str, Any]
    straight: np.ndarray | None = None
    meshes: Mapping[str, bytes] = field(default_factory=dict)


#: Makes a clutter obstacle entry: ``(rng, kind, name, centre (3,) [m], radius [m])``, the
#: whole shape within ``radius`` of ``centre`` (rounded, metres).
ClutterMaker = Callable[[np.random.Generator, str, str, np.ndarray, float], dict[str, Any]]
#: Makes a blocker entry: ``(rng, name, centre (3,) [m], radius [m])``, the whole shape
#: within ``radius`` of ``centre`` and ``centre`` inside its solid (rounded, metres).
BlockerMaker = Callable[[np.random.Generator, str, np.ndarray, float], dict[str, Any]]
#: Whether an entry keeps a distance [m] from a sweep's capsules: ``(sweep, entry, need)``.
ClearTest = Callable[[Sweep, dict[str, Any], float], bool]


def round_numbers(x: Any) -> Any:
    """``x`` with every float (and NumPy float) rounded to 7 decimals, NumPy integers and
    arrays as Python ones, inside lists, tuples and dicts too."""
    if isinstance(x, float | np.floating):
        return round(float(x), 7)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, list | tuple | np.ndarray):
        return [round_numbers(v) for v in x]
    if isinstance(x, dict):
        return {k: round_numbers(v) for k, v in x.items()}
    return x


def start_rows(robot: Robot, q: np.ndarray, scale: float = 1.0
                ) -> tuple[list[dict[str, float]], np.ndarray]:
    """Scene-file ``start`` rows of ``q`` ``(n, 3)`` (SI) in the length unit of ``scale``
    [m per unit] (rounded) and the configuration (SI) the loader makes of them."""
    rows, arcs = [], []
    for s, kappa, phi in robot.polar_from_config(q):
        row = round_numbers({"length": float(s) / scale, "curvature": float(kappa) * scale,
                      "direction": float(math.degrees(phi))})
        rows.append(row)
        arcs.append((row["length"] * scale, row["curvature"] / scale,
                     math.radians(row["direction"])))
    return rows, robot.config_from_polar(arcs)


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
    rounded = round_numbers(entry)
    while bounding_radius(rounded) > radius:
        for key in ("radius", "size", "length"):
            if key in entry:
                entry[key] = (np.asarray(entry[key]) * (1.0 - 1e-6)).tolist() \
                    if isinstance(entry[key], list) else entry[key] * (1.0 - 1e-6)
        rounded = round_numbers(entry)
    return rounded


#: Length fields of obstacle entries and goals (scaled by the scene's unit).
_LENGTH_KEYS = ("position", "size", "radius", "length", "tolerance", "gap", "point")


def _in_units(entry: dict[str, Any], scale: float) -> dict[str, Any]:
    """``entry`` (an obstacle or a goal, metres) with its length fields (a wrap axis's
    point too) in the unit of ``scale`` [m per unit], rounded; unchanged (and not
    recomputed) in metres."""
    if scale == 1.0:
        return entry
    return round_numbers({k: (np.asarray(v, float) / scale).tolist() if k in _LENGTH_KEYS else
                   _in_units(v, scale) if isinstance(v, dict) else v
                   for k, v in entry.items()})


def scene_doc(ctx: Context, start_rows: list[dict[str, float]],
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
    doc["planner"] = {"clearance": round_numbers(spec.clearance / scale)}
    return round_numbers(doc)


def clear_of(sweep: Sweep, entry: dict[str, Any], need: float) -> bool:
    """Whether the primitive ``entry`` keeps ``need`` [m] from ``sweep``'s capsules."""
    centre = np.asarray(entry["position"], float)
    return sweep.shape_distance(shape_of(entry), centre, bounding_radius(entry), need) >= need


def primitive_clutter(rng: np.random.Generator, kind: str, name: str, centre: np.ndarray,
                      radius: float) -> dict[str, Any]:
    """A primitive of ``kind`` (:data:`KINDS`) within ``radius`` [m] of ``centre``."""
    return _entry(rng, kind, name, centre, radius)


def primitive_blocker(rng: np.random.Generator, name: str, centre: np.ndarray,
                      radius: float) -> dict[str, Any]:
    """A primitive of a random kind (:data:`KINDS`) centred at ``centre`` within ``radius``."""
    return _entry(rng, KINDS[int(rng.integers(len(KINDS)))], name, centre, radius)


def place_clutter(ctx: Context, rng: np.random.Generator, sweep: Sweep, count: int,
                  taken: list[dict[str, Any]], near: float = 0.6,
                  kinds: Sequence[str] = KINDS, radii: tuple[float, float] = (0.015, 0.05),
                  make: ClutterMaker = primitive_clutter, clear: ClearTest = clear_of
                  ) -> list[dict[str, Any]]:
    """``count`` random obstacles of ``kinds`` made by ``make`` (primitives by default),
    each within a ball of radius drawn in ``radii`` [m] and keeping ``ctx.need`` from
    ``sweep`` by ``clear``: a fraction ``near`` placed within 12 cm of the sweep's
    capsules, the rest uniformly in :data:`REGION`. Raises :class:`Reject` when they do
    not fit."""
    items: list[dict[str, Any]] = []
    mids = 0.5 * (sweep.starts + sweep.ends)[::7]
    for _ in range(150 * max(count, 1)):
        if len(items) == count:
            return items
        kind = kinds[int(rng.integers(len(kinds)))]
        radius = float(rng.uniform(*radii))
        if rng.uniform() < near:
            u = rng.normal(size=3)
            c = mids[int(rng.integers(mids.shape[0]))] + u / np.linalg.norm(u) * float(
                rng.uniform(ctx.need + radius, ctx.need + radius + 0.12))
        else:
            c = rng.uniform(*REGION)
        if c[2] < radius - 0.035:  # keep it above the table's top
            continue
        entry = make(rng, kind, f"clutter{len(items) + len(taken)}", c, radius)
        if clear(sweep, entry, ctx.need):
            items.append(entry)
    raise Reject(f"placed {len(items)} of {count} clutter obstacles")


def place_blockers(ctx: Context, rng: np.random.Generator, sweep: Sweep, straight: np.ndarray,
                   count: int, make: BlockerMaker = primitive_blocker
                   ) -> list[dict[str, Any]]:
    """Up to ``count`` obstacles made by ``make`` (primitives by default) about backbone
    points of the straight line ``straight`` ``(K, n, 3)`` (its inner 70 %), each point
    inside its obstacle's solid and the obstacle within a ball about it that keeps
    ``ctx.need`` from ``sweep`` (the witness). Raises :class:`Reject` when no backbone
    point is far enough from the witness."""
    K = straight.shape[0]
    inner = straight[int(0.15 * K):math.ceil(0.85 * K)]
    points = np.asarray(ctx.robot.backbone(inner, 10)[0]).reshape(-1, 3)
    room = sweep.point_distance(points, ctx.need + 0.06) - ctx.need
    cands = np.flatnonzero(room >= BLOCKER_MIN)
    if cands.size == 0:
        raise Reject(f"the straight line passes within {ctx.need + room.max():.4f} m of the "
                      "witness everywhere")
    out: list[dict[str, Any]] = []
    for b in range(count):
        far = cands[[all(np.linalg.norm(points[c] - np.asarray(o["position"])) > 0.08
                         for o in out) for c in cands]] if out else cands
        if far.size == 0:
            break
        c = int(far[int(rng.integers(far.size))])
        radius = min(float(rng.uniform(0.02, 0.05)), float(room[c]))
        out.append(make(rng, f"block{b}", points[c], radius))
    return out
