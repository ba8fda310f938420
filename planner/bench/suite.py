"""Benchmark suites: the suite file, seeded problem generation, well-posedness.

A suite file (YAML, strict like scene files: unknown keys are errors, every error is
``file:line: field.path: message``) lists scene *families*. A family is a base scene (a
scene file, path relative to the suite file) plus seeded random variations and a count::

    version: 1
    name: continuum-v1
    seed: 2026                 # every problem and planner seed derives from it
    time_limit: 5              # default seconds per run (the command line may override)
    families:
      - name: cluttered-reach  # no spaces: it names an OMPL experiment
        base: ../../scenes/cluttered-reach.yaml
        count: 120
        length_scales: [1.0, 0.94]          # section-length variants (each a robot)
        obstacles: {position: 0.015, size: 0.15, yaw: 15}   # +- m, +- fraction, +- deg
        goal: {position: 0.03}                              # +- m per axis
        fixed: [table]                      # obstacles left exactly as in the base
        fixed_pose: []                      # obstacles whose pose is kept (size varies)
        clutter:                            # extra primitives, a few discrete counts
          counts: [0, 8, 16]
          kind: sphere                      # sphere | box | mesh (+ file: a cm-unit mesh)
          size: [0.015, 0.035]              # radius, half extent [m]; mesh: 100 x scale
          region: {min: [-0.4, -0.4, 0.05], max: [0.5, 0.5, 0.8]}
          keep_out: {axis: 0.08, goal: 0.06}   # [m] from the base's z axis and the goal
        mesh_layouts: 2                     # mesh poses drawn per layout, not per problem

Amounts in metres are converted to the base scene's length unit. Why the discrete
variants: a built NLP (~9 s for three sections) is keyed by the robot, the obstacle kinds
in order (the IK's; a trajectory NLP slots its primitives), the mesh poses and the goal
structure (:func:`planner.nlp.problems.problem_key`), so a family keeps these fixed within a
*variant* (length scale x clutter count x mesh layout) and only moves what the NLP takes
as parameters (primitive poses and sizes, the reach goal's position).

Problem ``i`` of a family has the id ``<family>-<i:04d>`` and variant ``i mod V``; its
random draws come from ``SeedSequence(suite seed, (crc32(family), i, attempt))``, and the
planners' seed from :func:`planner_seed` -- never from the order of a run, so results do
not depend on ``--jobs``. A draw that is not well posed (:func:`check_problem`: the start
is in collision, outside a limit, not held or closer than the clearance to an obstacle;
the goal is out of reach, inside an obstacle, or a wrap that the sections cannot make) is
redrawn with the next ``attempt``, at most :data:`MAX_ATTEMPTS` times.
"""

from __future__ import annotations

import copy
import logging
import math
import os
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.scene.model import ReachGoal, Scene, SceneError, WrapGoal, scene_from_dict
from planner.scene.reader import LocatedData, YamlError, parse_yaml

logger = logging.getLogger(__name__)

#: Redraws of one problem before the family is declared ill posed.
MAX_ATTEMPTS = 60
#: Metres per scene length unit.
UNIT_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_SUITE_KEYS = ("version", "name", "seed", "time_limit", "families")
_FAMILY_KEYS = ("name", "base", "count", "length_scales", "obstacles", "goal", "fixed",
                "fixed_pose", "clutter", "mesh_layouts", "description")
_JITTER_KEYS = ("position", "size", "yaw")
_CLUTTER_KEYS = ("counts", "kind", "size", "region", "keep_out", "file")


class SuiteError(ValueError):
    """An invalid suite file: ``file:line: field.path: message`` (like SceneError)."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 path: tuple[str | int, ...] = ()):
        self.file, self.line, self.path, self.message = file, line, tuple(path), message
        where = ":".join(str(p) for p in (file, line) if p is not None)
        field_path = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)
        super().__init__(": ".join(p for p in (where, field_path.lstrip("."), message) if p))


# ---- the suite description (immutable) ----
@dataclass(frozen=True)
class Jitter:
    """Uniform perturbation half-widths: ``position`` [m] per axis, ``size`` (fraction of
    each size, radius or length), ``yaw`` [deg] about world z (added to ``rpy[2]``)."""

    position: float = 0.0
    size: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class Clutter:
    """Extra obstacles: ``counts`` (discrete variants), ``kind`` (sphere, box, mesh),
    ``size`` ``(lo, hi)``: radius or box half extent [m]; for a mesh the file's scale
    factor is ``size / 100`` (meshes modelled in centimetres, like
    ``scenes/meshes/rock.stl``, whose extent is taken as ~5 cm for the keep-out); sampling
    ``region`` ``(min (3,), max (3,))`` [m, world]; ``keep_out`` distances [m] from the
    base's z axis and from the goal; ``file``: the mesh (absolute; relative to the suite
    file in the suite file). Mesh clutter is drawn per mesh layout, primitives per
    problem."""

    counts: tuple[int, ...] = (0,)
    kind: str = "sphere"
    size: tuple[float, float] = (0.01, 0.03)
    region: tuple[tuple[float, ...], tuple[float, ...]] = ((0, 0, 0), (0, 0, 0))
    keep_out_axis: float = 0.0
    keep_out_goal: float = 0.0
    file: str | None = None


@dataclass(frozen=True)
class Family:
    """A base scene (``base``: absolute path), its variations and ``count`` problems."""

    name: str
    base: Path
    count: int
    length_scales: tuple[float, ...] = (1.0,)
    obstacles: Jitter = Jitter()
    goal: Jitter = Jitter()
    fixed: tuple[str, ...] = ()
    fixed_pose: tuple[str, ...] = ()
    clutter: Clutter | None = None
    mesh_layouts: int = 1
    description: str = ""

    @property
    def variants(self) -> int:
        """Number of structural variants (length scale x clutter count x mesh layout)."""
        counts = len(self.clutter.counts) if self.clutter else 1
        return len(self.length_scales) * counts * self.mesh_layouts

    def variant(self, v: int) -> tuple[float, int, int]:
        """``(length scale, clutter count, mesh layout)`` of variant ``v``."""
        counts = self.clutter.counts if self.clutter else (0,)
        layout = v % self.mesh_layouts
        v //= self.mesh_layouts
        count = counts[v % len(counts)]
        v //= len(counts)
        return self.length_scales[v % len(self.length_scales)], count, layout


@dataclass(frozen=True)
class Suite:
    """A parsed suite file: ``families`` in file order; ``source`` the file as given."""

    name: str
    seed: int
    time_limit: float
    families: tuple[Family, ...]
    source: str = ""

    @property
    def size(self) -> int:
        return sum(f.count for f in self.families)


@dataclass(frozen=True)
class Problem:
    """One generated problem: its scene as a plain mapping (``doc``, in the base scene's
    units, mesh paths absolute until written) and where it came from."""

    id: str
    family: str
    index: int
    variant: int
    seed: int
    attempts: int
    doc: dict = field(repr=False, compare=False)
    scene: Scene = field(repr=False, compare=False)


# ---- seeds ----
def _crc(text: str) -> int:
    return zlib.crc32(text.encode("utf-8"))


def planner_seed(suite_seed: int, problem_id: str) -> int:
    """The planners' seed of a problem: a function of the suite seed and the id only."""
    state = np.random.SeedSequence(int(suite_seed), spawn_key=(_crc(problem_id), 0xB3)
                                   ).generate_state(1)[0]
    return int(state) % (2**31 - 1)


def _rng(suite_seed: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(int(suite_seed), spawn_key=key))


# ---- parsing ----
def load_suite(path: str | Path) -> Suite:
    """Read and validate a suite file.

    Raises:
        SuiteError: unreadable file, bad YAML, an unknown or invalid field, or a base scene
            that does not load (with the base scene's own error).
    """
    path = Path(path)
    name = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SuiteError(f"cannot read suite file: {exc}", file=name) from None
    try:
        located = parse_yaml(text)
    except YamlError as exc:
        raise SuiteError(exc.message, file=name, line=exc.line) from None
    return _read_suite(located, path.parent, name)


class _Reader:
    def __init__(self, located: LocatedData, source: str):
        self.located, self.source = located, source

    def fail(self, path: tuple, message: str) -> SuiteError:
        try:
            line = self.located.line_of(path)
        except Exception:  # a path into a value that is not a mapping: no line
            line = None
        return SuiteError(message, file=self.source, line=line, path=path)

    def mapping(self, value: Any, path: tuple, keys: tuple[str, ...]) -> dict:
        if not isinstance(value, dict):
            raise self.fail(path, "must be a mapping")
        for k in value:
            if k not in keys:
                raise self.fail((*path, k), f"unknown key; expected one of {', '.join(keys)}")
        return value

    def number(self, value: Any, path: tuple, *, lo: float = -math.inf,
               positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value):
            raise self.fail(path, f"must be a finite number, got {value!r}")
        if value < lo or (positive and value <= 0):
            raise self.fail(path, f"must be {'> 0' if positive else f'>= {lo}'}, got {value}")
        return float(value)

    def integer(self, value: Any, path: tuple, lo: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise self.fail(path, f"must be an integer >= {lo}, got {value!r}")
        return int(value)

    def names(self, value: Any, path: tuple) -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.fail(path, "must be a list of obstacle names")
        return tuple(value)

    def vec3(self, value: Any, path: tuple) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != 3:
            raise self.fail(path, "must be [x, y, z]")
        return tuple(self.number(v, (*path, i)) for i, v in enumerate(value))


def _read_suite(located: LocatedData, folder: Path, source: str) -> Suite:
    r = _Reader(located, source)
    doc = r.mapping(located.data, (), _SUITE_KEYS)
    for key in ("version", "name", "seed", "families"):
        if key not in doc:
            raise r.fail((), f"missing required key {key!r}")
    if doc["version"] != 1:
        raise r.fail(("version",), f"must be 1, got {doc['version']!r}")
    if not isinstance(doc["name"], str) or not doc["name"]:
        raise r.fail(("name",), "must be a non-empty string")
    seed = r.integer(doc["seed"], ("seed",))
    time_limit = r.number(doc.get("time_limit", 5.0), ("time_limit",), positive=True)
    if not isinstance(doc["families"], list) or not doc["families"]:
        raise r.fail(("families",), "must be a non-empty list")
    families = []
    for i, fam in enumerate(doc["families"]):
        families.append(_read_family(r, fam, ("families", i), folder))
    names = [f.name for f in families]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise r.fail(("families", i, "name"), f"family {n!r} is listed twice")
    return Suite(doc["name"], seed, time_limit, tuple(families), source)


def _read_jitter(r: _Reader, value: Any, path: tuple) -> Jitter:
    m = r.mapping(value, path, _JITTER_KEYS)
    return Jitter(**{k: r.number(v, (*path, k), lo=0.0) for k, v in m.items()})


def _read_family(r: _Reader, value: Any, path: tuple, folder: Path) -> Family:
    m = r.mapping(value, path, _FAMILY_KEYS)
    for key in ("name", "base", "count"):
        if key not in m:
            raise r.fail(path, f"missing required key {key!r}")
    name = m["name"]
    if not isinstance(name, str) or not name or any(c.isspace() for c in name):
        raise r.fail((*path, "name"), "must be a non-empty string without spaces")
    if not isinstance(m["base"], str):
        raise r.fail((*path, "base"), "must be a path to a scene file")
    base = (folder / m["base"]).resolve()
    count = r.integer(m["count"], (*path, "count"), lo=1)
    scales = m.get("length_scales", [1.0])
    if not isinstance(scales, list) or not scales:
        raise r.fail((*path, "length_scales"), "must be a non-empty list of numbers")
    scales_t = tuple(r.number(s, (*path, "length_scales", j), positive=True)
                     for j, s in enumerate(scales))
    clutter = None
    if "clutter" in m:
        clutter = _read_clutter(r, m["clutter"], (*path, "clutter"), folder)
    layouts = r.integer(m.get("mesh_layouts", 1), (*path, "mesh_layouts"), lo=1)
    fam = Family(name=name, base=base, count=count, length_scales=scales_t,
                 obstacles=_read_jitter(r, m.get("obstacles", {}), (*path, "obstacles")),
                 goal=_read_jitter(r, m.get("goal", {}), (*path, "goal")),
                 fixed=r.names(m.get("fixed", []), (*path, "fixed")),
                 fixed_pose=r.names(m.get("fixed_pose", []), (*path, "fixed_pose")),
                 clutter=clutter, mesh_layouts=layouts,
                 description=str(m.get("description", "")))
    try:
        base_doc = _load_base(base)
        scene_from_dict(base_doc, base.parent, source=str(base))
    except SceneError as exc:
        raise r.fail((*path, "base"), f"base scene does not load: {exc}") from None
    known = {o["name"] for o in base_doc.get("obstacles", [])}
    for key in ("fixed", "fixed_pose"):
        for j, n in enumerate(getattr(fam, key)):
            if n not in known:
                raise r.fail((*path, key, j), f"no obstacle {n!r} in the base scene")
    return fam


def _read_clutter(r: _Reader, value: Any, path: tuple, folder: Path) -> Clutter:
    m = r.mapping(value, path, _CLUTTER_KEYS)
    kind = m.get("kind", "sphere")
    if kind not in ("sphere", "box", "mesh"):
        raise r.fail((*path, "kind"), f"must be sphere, box or mesh, got {kind!r}")
    counts = m.get("counts", [0])
    if not isinstance(counts, list) or not counts:
        raise r.fail((*path, "counts"), "must be a non-empty list of integers")
    counts_t = tuple(r.integer(c, (*path, "counts", j)) for j, c in enumerate(counts))
    size = m.get("size", [0.01, 0.03])
    if not isinstance(size, list) or len(size) != 2:
        raise r.fail((*path, "size"), "must be [lo, hi]")
    lo, hi = (r.number(s, (*path, "size", j), positive=True) for j, s in enumerate(size))
    if hi < lo:
        raise r.fail((*path, "size"), "hi must be >= lo")
    region = r.mapping(m.get("region"), (*path, "region"), ("min", "max"))
    if "min" not in region or "max" not in region:
        raise r.fail((*path, "region"), "needs min and max")
    rmin, rmax = r.vec3(region["min"], (*path, "region", "min")), r.vec3(
        region["max"], (*path, "region", "max"))
    if any(a > b for a, b in zip(rmin, rmax, strict=True)):
        raise r.fail((*path, "region"), "min must be <= max on every axis")
    keep = r.mapping(m.get("keep_out", {}), (*path, "keep_out"), ("axis", "goal"))
    file = None
    if kind == "mesh":
        if not isinstance(m.get("file"), str):
            raise r.fail((*path, "file"), "a mesh clutter needs a file")
        file = str((folder / m["file"]).resolve())
        if not Path(file).is_file():
            raise r.fail((*path, "file"), f"no such file: {file}")
    return Clutter(counts_t, kind, (lo, hi), (rmin, rmax),
                   r.number(keep.get("axis", 0.0), (*path, "keep_out", "axis"), lo=0.0),
                   r.number(keep.get("goal", 0.0), (*path, "keep_out", "goal"), lo=0.0),
                   file)


def _load_base(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SceneError(f"cannot read scene file: {exc.strerror or exc}", file=str(path)
                         ) from None
    try:
        return parse_yaml(text).data
    except YamlError as exc:
        raise SceneError(exc.message, file=str(path), line=exc.line) from None


# ---- well-posedness ----
def check_problem(scene: Scene, workspace: Any = None) -> list[str]:
    """Why ``scene`` is not a well-posed benchmark problem (empty when it is).

    Start: inside the limits, collision free, statically held
    (:func:`planner.pipeline.check_start`) and at least ``planner.clearance`` from every
    obstacle (the OMPL baselines require that margin too). Goal plausibly reachable: not
    beyond the fully extended arm (:func:`planner.nlp.ik.out_of_reach`); a reach point at least
    the tip radius plus the clearance outside every obstacle; a wrap object around which
    the wrapping sections can bend (curvature limit) and which they are long enough to
    wind ``angle`` around. These are necessary conditions, not a proof of a solution.
    """
    import fcl

    from planner.geometry.world import CollisionWorld, fcl_geometry, fcl_transform
    from planner.nlp.ik import out_of_reach
    from planner.nlp.problems import PlannerWorkspace
    from planner.pipeline import check_start

    workspace = PlannerWorkspace() if workspace is None else workspace
    why = check_start(scene, workspace)
    if why is not None:
        return [f"start: {why}"]
    problems: list[str] = []
    robot, clearance = scene.robot, scene.planner.clearance
    world = CollisionWorld.from_shapes(scene.obstacles)
    if len(world):
        d = float(world.min_distance(robot, scene.start).distance)
        if d < clearance:
            problems.append(f"start: {d * 1e3:.1f} mm from an obstacle, below the clearance "
                            f"{clearance * 1e3:.1f} mm")
    if out_of_reach(scene):
        problems.append("goal: beyond the fully extended arm")
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        r_tip = robot.sections[-1].diameter / 2
        probe = fcl.CollisionObject(fcl.Sphere(r_tip), fcl.Transform(np.asarray(
            goal.position, float)))
        for shape in scene.obstacles:
            obj = fcl.CollisionObject(fcl_geometry(shape), fcl_transform(shape.pose))
            d = fcl.distance(probe, obj, fcl.DistanceRequest(), fcl.DistanceResult())
            if d < clearance:
                problems.append(f"goal: the tip would be {max(d, 0.0) * 1e3:.1f} mm from "
                                f"{shape.name}, below the clearance")
    elif isinstance(goal, WrapGoal):
        problems += _wrap_problems(scene, goal)
    return problems


def _wrap_problems(scene: Scene, goal: WrapGoal) -> list[str]:
    from kinematics.limits import curvature_limit

    obj = scene.obstacle(goal.object)
    radius = getattr(obj, "radius", None)
    if radius is None:
        return []
    out = []
    secs = [scene.robot.sections[k - 1] for k in goal.sections]
    r_min = max(radius + sec.diameter / 2 for sec in secs)
    for k, sec in zip(goal.sections, secs, strict=True):
        lo, hi = sec.length
        kmax = float(curvature_limit(0.5 * (lo + hi), lo, hi, sec.diameter))
        if kmax * (radius + sec.diameter / 2) < 1.0:
            out.append(f"goal: section {k} cannot bend to the wrap radius "
                       f"{(radius + sec.diameter / 2) * 1e3:.1f} mm (curvature limit "
                       f"{kmax:.1f} 1/m)")
    total = sum(sec.length[1] for sec in secs)
    if total < goal.angle * r_min:
        out.append(f"goal: the wrapping sections ({total:.3f} m) are too short to wind "
                   f"{math.degrees(goal.angle):.0f} deg around radius {r_min:.3f} m")
    return out


# ---- generation ----
class _DrawError(ValueError):
    """A random draw that cannot make a problem (counts as an ill-posed attempt)."""


def _size_keys(kind: str) -> tuple[str, ...]:
    return {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"),
            "capsule": ("radius", "length"), "mesh": ()}[kind]


def _scale_lengths(doc: dict, factor: float) -> None:
    """Scale every section's length range, rest length, actuator lengths and start."""
    if factor == 1.0:
        return
    for sec in doc["robot"]["sections"]:
        sec["length"] = {k: v * factor for k, v in sec["length"].items()}
        if "stiffness" in sec and "rest_length" in sec["stiffness"]:
            sec["stiffness"]["rest_length"] *= factor
        act = sec.get("actuation", {})
        if "length" in act:
            act["length"] = {k: v * factor for k, v in act["length"].items()}
    for row in doc["start"]:
        row["length"] = row["length"] * factor
        if "curvature" in row:
            row["curvature"] = row["curvature"] / factor


def _jitter_pose(ob: dict, rng: np.random.Generator, jit: Jitter, unit: float) -> None:
    if jit.position > 0:
        pos = np.asarray(ob.get("position", [0, 0, 0]), float)
        ob["position"] = (pos + rng.uniform(-1, 1, 3) * jit.position / unit).tolist()
    if jit.yaw > 0 and "quaternion" not in ob:
        rpy = list(ob.get("rpy", [0.0, 0.0, 0.0]))
        rpy[2] = float(rpy[2]) + float(rng.uniform(-1, 1)) * jit.yaw
        ob["rpy"] = rpy


def _jitter_size(ob: dict, rng: np.random.Generator, jit: Jitter) -> None:
    if jit.size <= 0:
        return
    for key in _size_keys(ob["kind"]):
        value = ob[key]
        if isinstance(value, list):
            ob[key] = [v * (1 + float(rng.uniform(-1, 1)) * jit.size) for v in value]
        else:
            ob[key] = value * (1 + float(rng.uniform(-1, 1)) * jit.size)


def _clutter_items(fam: Family, rng: np.random.Generator, count: int, unit: float,
                   goal_m: np.ndarray | None, base_m: np.ndarray) -> list[dict]:
    c = fam.clutter
    assert c is not None
    lo, hi = np.asarray(c.region[0]), np.asarray(c.region[1])
    items: list[dict] = []
    for _ in range(200 * count):
        if len(items) == count:
            break
        p = rng.uniform(lo, hi)
        size = float(rng.uniform(*c.size))
        reach = size if c.kind != "mesh" else 0.05 * size  # a rock is ~5 cm at scale 1
        if np.hypot(*(p - base_m)[:2]) < c.keep_out_axis + reach:
            continue
        if goal_m is not None and np.linalg.norm(p - goal_m) < c.keep_out_goal + reach:
            continue
        name = f"clutter{len(items)}"  # CasADi names: no "-"
        pos = (p / unit).tolist()
        if c.kind == "sphere":
            items.append({"name": name, "kind": "sphere", "radius": size / unit,
                          "position": pos})
        elif c.kind == "box":
            items.append({"name": name, "kind": "box", "size": [2 * size / unit] * 3,
                          "position": pos,
                          "rpy": [0.0, 0.0, float(rng.uniform(0, 90))]})
        else:
            items.append({"name": name, "kind": "mesh", "file": c.file,
                          "scale": 0.01 * size / unit, "position": pos,
                          "rpy": rng.uniform(0, 360, 3).tolist()})
    if len(items) < count:
        raise _DrawError(f"clutter: placed {len(items)} of {count} obstacles in the region "
                         "outside the keep-out distances")
    return items


def _round(x: Any) -> Any:
    if isinstance(x, float):
        return round(x, 7)
    if isinstance(x, list):
        return [_round(v) for v in x]
    if isinstance(x, dict):
        return {k: _round(v) for k, v in x.items()}
    return x


def _draw(fam: Family, base: dict, suite_seed: int, index: int, attempt: int) -> tuple[
        dict, int]:
    """One candidate scene mapping of problem ``index`` (mesh paths absolute)."""
    variant = index % fam.variants
    scale, count, layout = fam.variant(variant)
    doc = copy.deepcopy(base)
    unit = UNIT_METRES[doc.get("units", {}).get("length", "m")]
    fam_key = _crc(fam.name)
    rng = _rng(suite_seed, fam_key, index, attempt)
    layout_rng = _rng(suite_seed, fam_key, 0xA11, layout)
    _scale_lengths(doc, scale)
    doc["name"] = f"{fam.name}-{index:04d}"
    for ob in doc.get("obstacles", []):
        if ob["kind"] == "mesh":
            ob["file"] = str((fam.base.parent / ob["file"]).resolve())
        if ob["name"] in fam.fixed:
            continue
        # mesh poses are baked into the NLP: drawn per layout, not per problem
        pose_rng = layout_rng if ob["kind"] == "mesh" else rng
        if ob["name"] not in fam.fixed_pose and (ob["kind"] != "mesh" or layout > 0):
            _jitter_pose(ob, pose_rng, fam.obstacles, unit)
        if ob["kind"] != "mesh":
            _jitter_size(ob, rng, fam.obstacles)
    goal = doc["goal"]
    goal_m = None
    if goal["kind"] == "reach":
        if fam.goal.position > 0:
            goal["position"] = (np.asarray(goal["position"], float) + rng.uniform(-1, 1, 3)
                                * fam.goal.position / unit).tolist()
        goal_m = np.asarray(goal["position"], float) * unit
    if fam.clutter and count:
        base_m = np.asarray(doc.get("robot", {}).get("base", {}).get("position", [0, 0, 0]),
                            float) * unit
        crng = layout_rng if fam.clutter.kind == "mesh" else rng
        doc.setdefault("obstacles", []).extend(
            _clutter_items(fam, crng, count, unit, goal_m, base_m))
    return _round(doc), variant


def generate_family(suite: Suite, fam: Family, *, check: bool = True,
                    workspace: Any = None) -> Iterator[Problem]:
    """The problems of one family, in index order (see the module docstring).

    Raises:
        SuiteError: a problem stayed ill posed after :data:`MAX_ATTEMPTS` draws.
    """
    base = _load_base(fam.base)
    for index in range(fam.count):
        reasons: list[str] = []
        for attempt in range(MAX_ATTEMPTS):
            pid = f"{fam.name}-{index:04d}"
            try:
                doc, variant = _draw(fam, base, suite.seed, index, attempt)
                scene = scene_from_dict(doc, fam.base.parent, source=pid)
            except (SceneError, _DrawError) as exc:
                reasons = [str(exc)]
                continue
            reasons = check_problem(scene, workspace) if check else []
            if not reasons:
                yield Problem(pid, fam.name, index, variant, planner_seed(suite.seed, pid),
                              attempt + 1, doc, scene)
                break
            logger.debug("%s attempt %d rejected: %s", pid, attempt, "; ".join(reasons))
        else:
            raise SuiteError(f"family {fam.name}: problem {index} is not well posed after "
                             f"{MAX_ATTEMPTS} draws (last: {'; '.join(reasons)})",
                             file=suite.source)


def generate(suite: Suite, *, families: tuple[str, ...] | None = None, check: bool = True,
             limit: int | None = None) -> Iterator[Problem]:
    """Every problem of ``suite`` (optionally only ``families``, the first ``limit`` of
    each), family by family in file order."""
    from planner.nlp.problems import PlannerWorkspace

    workspace = PlannerWorkspace()  # only statics are built by the checks
    for fam in suite.families:
        if families is not None and fam.name not in families:
            continue
        for problem in generate_family(suite, fam, check=check, workspace=workspace):
            if limit is not None and problem.index >= limit:
                break
            yield problem


def problem_path(outdir: str | Path, problem: Problem) -> Path:
    """Where :func:`write_problem` puts a problem: ``OUTDIR/problems/<family>/<id>.yaml``."""
    return Path(outdir) / "problems" / problem.family / f"{problem.id}.yaml"


def problem_yaml(problem: Problem, path: Path) -> str:
    """The scene file text of ``problem`` written at ``path`` (mesh paths made relative
    to its folder)."""
    doc = copy.deepcopy(problem.doc)
    for ob in doc.get("obstacles", []):
        if ob["kind"] == "mesh":
            ob["file"] = os.path.relpath(ob["file"], path.parent.resolve())
    header = (f"# {problem.id}: generated benchmark problem (family {problem.family}, "
              f"variant {problem.variant}, draw {problem.attempts}, planner seed "
              f"{problem.seed})\n")
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)


def write_problem(outdir: str | Path, problem: Problem) -> Path:
    """Write the scene file of ``problem`` (see :func:`problem_path`); returns the path."""
    path = problem_path(outdir, problem)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(problem_yaml(problem, path), encoding="utf-8")
    return path
