"""Scenes: a robot, its start configuration, obstacles, a goal and planner options.

:func:`load_scene` reads a scene file of format version 1 (``shared/docs/scene-format.md``;
the JSON Schema is :func:`planner.scene.schema.scene_schema`) into an immutable
:class:`Scene` in SI units with angles in radians. Every problem with the input raises
:class:`SceneError`, whose text names the file, the line, the field path and the problem::

    reach.yaml:14: robot.sections[1].length.max: must be greater than length.min (0.3)

Example::

    >>> from planner.scene.model import load_scene
    >>> scene = load_scene("scenes/reach-through-gap.yaml")   # doctest: +SKIP
    >>> scene.start.shape, scene.goal.position                 # doctest: +SKIP
    ((2, 3), array([0.3, 0. , 0.3]))

Project additions to the contract (also in the schema's descriptions): ``name`` defaults to
the file's stem; ``units`` is ``{length: m|cm|mm}``; a start entry's ``curvature`` and
``direction`` default to 0; ``goal.tolerance`` and ``goal.gap`` default to
:data:`DEFAULT_TOLERANCE` / :data:`DEFAULT_GAP` metres whatever the units; a mesh's
vertices are in the scene's length unit, times ``scale``; meshes are bounded by
``planner.scene.mesh.MAX_MESH_BYTES`` (checked before loading) and ``MAX_MESH_FACES``.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from kinematics.robot import Robot
from kinematics.spec import Reader, SpecError, as_vector, format_path, pose_from
from planner.geometry.shapes import Box, Capsule, Cylinder, Shape, Sphere, pose_matrix, pose_tuple
from planner.scene.mesh import MeshFileError, load_mesh
from planner.scene.reader import YamlError, parse_yaml

logger = logging.getLogger(__name__)

FORMAT_VERSION = 1
#: Metres per length unit accepted by ``units: {length: ...}``.
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
OBSTACLE_KINDS = ("box", "sphere", "cylinder", "capsule", "mesh")
#: Largest scene file read [bytes]: hand-written scenes are a few kB.
MAX_SCENE_BYTES = 4 * 2**20
#: Default ``goal.tolerance`` of a reach goal [m].
DEFAULT_TOLERANCE = 0.005
#: Default ``goal.direction_tolerance`` of a reach goal [deg].
DEFAULT_DIRECTION_TOLERANCE_DEG = 10.0
#: Default ``goal.gap`` of a wrap goal [m].
DEFAULT_GAP = 0.005
TOP_LEVEL_KEYS = ("version", "name", "units", "robot", "start", "gravity", "payload",
                  "obstacles", "goal", "planner")
_POSE_KEYS = ("position", "rpy", "quaternion")
_SHAPE_KEYS = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"),
               "capsule": ("radius", "length"), "mesh": ("file", "scale")}
_GOAL_KEYS = {"reach": ("kind", "position", "tolerance", "direction", "direction_tolerance"),
              "wrap": ("kind", "object", "sections", "angle", "gap", "axis")}


class SceneError(ValueError):
    """A scene file or mapping is invalid: ``file:line: field.path: message``.

    Attributes: ``file`` (the path as given, or the ``source`` of a mapping), ``line``
    (1-based, None when unknown), ``path`` (field path, indices 0-based), ``message``.
    """

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 path: tuple[str | int, ...] = ()):
        self.file, self.line, self.path, self.message = file, line, tuple(path), message
        where = ":".join(str(p) for p in (file, line) if p is not None)
        field_path = format_path(self.path)
        super().__init__(": ".join(p for p in (where, field_path, message) if p))


class _ValueEq:
    """Value equality and hashing for frozen dataclasses that hold NumPy arrays."""

    def _key(self) -> tuple:
        return tuple(_hashable(getattr(self, f.name)) for f in fields(self))  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(self._key())


def _hashable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return (value.shape, value.tobytes())
    return value


def _frozen_array(values: Any) -> np.ndarray:
    out = np.array(values, dtype=float)
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False)
class ReachGoal(_ValueEq):
    """Bring the tip within ``tolerance`` [m] of ``position`` ``(3,)`` [m, world]; if
    ``direction`` ``(3,)`` (unit) is given, the tip tangent must be within
    ``direction_tolerance`` [rad] of it."""

    position: np.ndarray
    tolerance: float = DEFAULT_TOLERANCE
    direction: np.ndarray | None = None
    direction_tolerance: float = math.radians(DEFAULT_DIRECTION_TOLERANCE_DEG)

    kind = "reach"


@dataclass(frozen=True, eq=False)
class WrapGoal(_ValueEq):
    """Whole-arm grasp: ``sections`` (1-based) wind at least ``angle`` [rad] about the axis
    of obstacle ``object`` (through ``axis_point`` ``(3,)`` [m] along unit
    ``axis_direction`` ``(3,)``), staying within ``gap`` [m] of its surface."""

    object: str
    sections: tuple[int, ...]
    angle: float
    gap: float
    axis_point: np.ndarray
    axis_direction: np.ndarray

    kind = "wrap"


Goal = ReachGoal | WrapGoal


@dataclass(frozen=True)
class PlannerOptions:
    """``clearance`` [m] kept from obstacles, ``waypoints`` of the path (>= 2), random
    ``seed`` of the initial guesses, wall-clock ``time_limit`` [s] of a whole plan.

    12 waypoints by default, as in the study the planner issue cites: verify proves the
    motion between them, and the trajectory NLP is half the size of 24's."""

    clearance: float = 0.005
    waypoints: int = 12
    seed: int = 0
    time_limit: float = 10.0


@dataclass(frozen=True, eq=False)
class Scene(_ValueEq):
    """One planning problem, SI units, radians.

    ``start``: read-only ``(n_sections, 3)`` configuration, rows ``(s [m], kx, ky [1/m])``.
    ``gravity``: ``(3,)`` [m/s^2] or None (weightless). ``payload_mass`` [kg] at the tip.
    ``source``: the scene file as given (or the mapping's ``source``); ``sha256``: of the
    file's bytes (of canonical JSON for a mapping; meshes carry their own ``digest``).
    """

    name: str
    robot: Robot
    start: np.ndarray
    obstacles: tuple[Shape, ...]
    goal: Goal
    planner: PlannerOptions = field(default_factory=PlannerOptions)
    gravity: np.ndarray | None = None
    payload_mass: float = 0.0
    source: str = ""
    sha256: str = ""

    def obstacle(self, name: str) -> Shape:
        """The obstacle called ``name`` (KeyError if there is none)."""
        for shape in self.obstacles:
            if shape.name == name:
                return shape
        raise KeyError(name)


# ---- entry points ----
def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file (format version 1).

    Args:
        path: the YAML file; relative mesh paths resolve against its folder. Errors name
            it as given.

    Raises:
        SceneError: for an unreadable file, invalid YAML, or any invalid field or mesh.
    """
    path = Path(path)
    name = str(path)
    try:
        if path.stat().st_size > MAX_SCENE_BYTES:
            raise SceneError(f"file is larger than {MAX_SCENE_BYTES // 2**20} MiB; a scene "
                             "file is hand-written YAML", file=name)
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneError(f"cannot read scene file: {exc.strerror or exc}", file=name) from None
    try:
        located = parse_yaml(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise SceneError(f"not UTF-8 text (byte {exc.start})", file=name) from None
    except YamlError as exc:
        raise SceneError(exc.message, file=name, line=exc.line) from None
    return _build(located.data, path.parent, name, hashlib.sha256(raw).hexdigest(),
                  located.line_of)


def scene_from_dict(data: Any, base_dir: str | Path = ".", source: str = "<dict>") -> Scene:
    """Validate an already parsed scene mapping (same format, same units as a file).

    Args:
        data: plain data (dicts, lists, str, numbers, bool, None).
        base_dir: folder that relative mesh paths resolve against.
        source: name used in error messages and as :attr:`Scene.source`.

    Raises:
        SceneError: naming ``source`` and the field path (no line).
    """
    try:
        canonical = json.dumps(data, sort_keys=True, default=repr).encode()
    except (TypeError, ValueError) as exc:
        raise SceneError(f"not plain data: {exc}", file=source) from None
    return _build(data, Path(base_dir), source, hashlib.sha256(canonical).hexdigest(), None)


def _build(data: Any, base_dir: Path, source: str, sha256: str,
           line_of: Callable[[tuple], int] | None) -> Scene:
    try:
        scene = _read_scene(data, base_dir, source, sha256)
    except SpecError as exc:
        line = line_of(exc.path) if line_of is not None else None
        raise SceneError(exc.message, file=source, line=line, path=exc.path) from None
    _warn_if_out_of_reach(scene)
    logger.info("loaded scene %r from %s: %d sections, %d obstacles, goal %s", scene.name,
                source, scene.robot.n_sections, len(scene.obstacles), scene.goal.kind)
    return scene


# ---- the scene mapping ----
def _read_scene(data: Any, base_dir: Path, source: str, sha256: str) -> Scene:
    if not isinstance(data, dict):
        raise SpecError((), "a scene must be a mapping (version, robot, start, goal, ...)")
    version = data.get("version")
    if "version" not in data:
        raise SpecError(("version",), f"is required (write 'version: {FORMAT_VERSION}' first)")
    if isinstance(version, bool) or version != FORMAT_VERSION:
        raise SpecError(("version",), f"unsupported format version {version!r}: this "
                        f"tentacle-planner reads version {FORMAT_VERSION}")
    r = Reader(data, ())
    _reject_unknown(r, TOP_LEVEL_KEYS)
    _reject_nulls(data)
    r.raw("version")
    name = r.raw("name", Path(source).stem or "scene")
    if not isinstance(name, str) or not name.strip():
        raise SpecError(("name",), "must be a non-empty string")
    scale = _read_units(r.child("units", required=False))
    robot = Robot.from_dict(r.raw("robot"), length_scale=scale, path=("robot",))
    start = _read_start(r.raw("start"), robot, scale)
    gravity = r.vector("gravity", 3, None)
    payload = r.child("payload", required=False)
    payload_mass = 0.0
    if payload is not None:
        payload_mass = payload.number("mass", nonnegative=True)
        payload.done()
    obstacles = _read_obstacles(r.raw("obstacles", []), scale, base_dir)
    goal = _read_goal(r.child("goal"), robot, obstacles, scale)
    planner = _read_planner(r.child("planner", required=False), scale)
    r.done()
    return Scene(name=name, robot=robot, start=start, obstacles=obstacles, goal=goal,
                 planner=planner, gravity=None if gravity is None else _frozen_array(gravity),
                 payload_mass=payload_mass, source=source, sha256=sha256)


def _reject_nulls(data: Any) -> None:
    """No field of format v1 takes null (``key:`` with nothing after it): say so here rather
    than let a reader treat it as absent or trip over it."""
    stack: list[tuple[Any, tuple]] = [(data, ())]
    seen: set[int] = set()
    while stack:
        value, path = stack.pop()
        if value is None:
            raise SpecError(path, "has no value (null): give one, or leave the key out")
        if isinstance(value, dict | list) and id(value) not in seen:
            seen.add(id(value))  # aliases may share (or nest) containers
            items = value.items() if isinstance(value, dict) else enumerate(value)
            stack.extend((v, (*path, k if isinstance(k, int) and isinstance(value, list)
                              else str(k))) for k, v in items)


def _reject_unknown(r: Reader, allowed: tuple[str, ...]) -> None:
    """Unknown keys first, listing every allowed one (``Reader.done`` lists those read)."""
    for key in r.data:
        if key not in allowed:
            raise SpecError((*r.path, str(key)), "unknown key (expected one of: "
                            f"{', '.join(sorted(allowed))})")


def _read_units(units: Reader | None) -> float:
    if units is None:
        return 1.0
    length = units.choice("length", list(LENGTH_UNITS), "m")
    units.done()
    return LENGTH_UNITS[length]


def _length(r: Reader, key: str, default_m: float, scale: float, *,
            positive: bool = False) -> float:
    """A length in the scene's unit, or ``default_m`` metres (not scaled) when absent."""
    if not r.has(key):
        return default_m
    return r.number(key, positive=positive, nonnegative=not positive, scale=scale)


def _read_start(value: Any, robot: Robot, scale: float) -> np.ndarray:
    n = robot.n_sections
    if not isinstance(value, list):
        raise SpecError(("start",), f"must be a list with one entry per section ({n})")
    if len(value) != n:
        raise SpecError(("start",), f"must have one entry per robot section ({n}), "
                        f"got {len(value)}")
    arcs = []
    for i, entry in enumerate(value):
        e = Reader(entry, ("start", i))
        s = e.number("length", positive=True, scale=scale)
        kappa = e.number("curvature", 0.0) / scale  # 1/length: divide by metres per unit
        if kappa < 0:
            raise SpecError(("start", i, "curvature"), f"must be >= 0, got {kappa * scale:g} "
                            "(bend the other way with direction + 180)")
        phi = math.radians(e.number("direction", 0.0))
        e.done()
        arcs.append((s, kappa, phi))
    q = robot.config_from_polar(arcs)
    problems = robot.limit_violations(q)
    if problems:
        match = re.match(r"section (\d+)", problems[0])
        where = ("start", int(match.group(1)) - 1) if match else ("start",)
        raise SpecError(where, "outside the robot's limits: " + "; ".join(problems))
    return _frozen_array(q)


# ---- obstacles ----
def _read_obstacles(value: Any, scale: float, base_dir: Path) -> tuple[Shape, ...]:
    if not isinstance(value, list):
        raise SpecError(("obstacles",), "must be a list of obstacles")
    shapes: list[Shape] = []
    first_index: dict[str, int] = {}
    for i, item in enumerate(value):
        o = Reader(item, ("obstacles", i))
        name = o.raw("name")
        if not isinstance(name, str) or not name.strip():
            raise SpecError(("obstacles", i, "name"), "must be a non-empty string")
        if name in first_index:
            raise SpecError(("obstacles", i, "name"), f"duplicate obstacle name {name!r} "
                            f"(also obstacles[{first_index[name]}])")
        first_index[name] = i
        shapes.append(_read_shape(o, name, scale, base_dir))
    return tuple(shapes)


def _read_shape(o: Reader, name: str, scale: float, base_dir: Path) -> Shape:
    kind = o.choice("kind", OBSTACLE_KINDS)
    _reject_unknown(o, ("name", "kind", *_POSE_KEYS, *_SHAPE_KEYS[kind]))
    pose = pose_tuple(pose_from(o, length_scale=scale, allow_extra=True))
    shape: Shape
    if kind == "box":
        size = o.vector("size", 3, scale=scale)
        for j, extent in enumerate(size):
            if not extent > 0:
                raise SpecError((*o.path, "size", j), f"must be > 0, got {extent / scale:g}")
        shape = Box(name, (float(size[0]), float(size[1]), float(size[2])), pose)
    elif kind == "sphere":
        shape = Sphere(name, o.number("radius", positive=True, scale=scale), pose)
    elif kind == "cylinder":
        shape = Cylinder(name, o.number("radius", positive=True, scale=scale),
                         o.number("length", positive=True, scale=scale), pose)
    elif kind == "capsule":
        shape = Capsule(name, o.number("radius", positive=True, scale=scale),
                        o.number("length", nonnegative=True, scale=scale), pose)
    else:
        file = o.raw("file")
        if not isinstance(file, str) or not file.strip():
            raise SpecError((*o.path, "file"), "must be a file name (STL, OBJ or PLY)")
        mesh_scale = o.number("scale", 1.0, positive=True)
        try:
            shape = load_mesh(name, file, base_dir, mesh_scale * scale, pose)
        except MeshFileError as exc:
            raise SpecError((*o.path, "file"), str(exc)) from None
    o.done()
    return shape


# ---- goal and planner options ----
def _read_goal(g: Reader, robot: Robot, obstacles: tuple[Shape, ...], scale: float) -> Goal:
    kind = g.choice("kind", list(_GOAL_KEYS))
    _reject_unknown(g, _GOAL_KEYS[kind])
    goal = _read_reach(g, scale) if kind == "reach" else _read_wrap(g, robot, obstacles, scale)
    g.done()
    return goal


def _unit(value: Any, path: tuple) -> np.ndarray:
    v = as_vector(value, 3, path)
    norm = float(np.linalg.norm(v))
    if norm < 1e-9:
        raise SpecError(path, "must not be the zero vector")
    return _frozen_array(v / norm)


def _read_reach(g: Reader, scale: float) -> ReachGoal:
    position = _frozen_array(g.vector("position", 3, scale=scale))
    tolerance = _length(g, "tolerance", DEFAULT_TOLERANCE, scale, positive=True)
    direction = None
    if g.has("direction"):
        direction = _unit(g.raw("direction"), (*g.path, "direction"))
    if g.has("direction_tolerance") and direction is None:
        raise SpecError((*g.path, "direction_tolerance"), "needs direction")
    tol_deg = g.number("direction_tolerance", DEFAULT_DIRECTION_TOLERANCE_DEG)
    if not 0 < tol_deg <= 180:
        raise SpecError((*g.path, "direction_tolerance"), f"must be in (0, 180] degrees, "
                        f"got {tol_deg:g}")
    return ReachGoal(position=position, tolerance=tolerance, direction=direction,
                     direction_tolerance=math.radians(tol_deg))


def _read_wrap(g: Reader, robot: Robot, obstacles: tuple[Shape, ...],
               scale: float) -> WrapGoal:
    name = g.raw("object")
    by_name = {shape.name: shape for shape in obstacles}
    if not isinstance(name, str) or name not in by_name:
        known = ", ".join(by_name) or "none"
        raise SpecError((*g.path, "object"), f"no obstacle named {name!r} (obstacles: {known})")
    target = by_name[name]
    sections = g.raw("sections")
    spath = (*g.path, "sections")
    if not isinstance(sections, list) or not sections:
        raise SpecError(spath, "must be a non-empty list of 1-based section numbers")
    for j, k in enumerate(sections):
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= robot.n_sections:
            raise SpecError((*spath, j), f"must be a section number 1..{robot.n_sections} "
                            f"(1-based), got {k!r}")
        if k in sections[:j]:
            raise SpecError((*spath, j), f"section {k} is listed twice")
    angle = math.radians(g.number("angle", positive=True))
    gap = _length(g, "gap", DEFAULT_GAP, scale)
    axis = g.child("axis", required=False)
    kind = type(target).__name__.lower()
    if isinstance(target, Cylinder | Capsule):
        if axis is not None:
            raise SpecError(axis.path, f"must be omitted: the axis of {kind} {name!r} is its "
                            "own local z axis")
        T = pose_matrix(target.pose)
        point, direction = _frozen_array(T[:3, 3]), _frozen_array(T[:3, 2])
    else:
        if axis is None:
            raise SpecError((*g.path, "axis"), f"is required: {kind} {name!r} has no axis of "
                            "its own (only cylinders and capsules do)")
        point = _frozen_array(axis.vector("point", 3, scale=scale))
        direction = _unit(axis.raw("direction"), (*axis.path, "direction"))
        axis.done()
    return WrapGoal(object=name, sections=tuple(sections), angle=angle, gap=gap,
                    axis_point=point, axis_direction=direction)


def _read_planner(p: Reader | None, scale: float) -> PlannerOptions:
    defaults = PlannerOptions()
    if p is None:
        return defaults
    options = PlannerOptions(
        clearance=_length(p, "clearance", defaults.clearance, scale),
        waypoints=p.integer("waypoints", defaults.waypoints, minimum=2),
        seed=p.integer("seed", defaults.seed, minimum=0),
        time_limit=p.number("time_limit", defaults.time_limit, positive=True),
    )
    p.done()
    return options


def _warn_if_out_of_reach(scene: Scene) -> None:
    if not isinstance(scene.goal, ReachGoal):
        return
    reach = scene.robot.max_length
    distance = float(np.linalg.norm(scene.goal.position - scene.robot.T_world_base[:3, 3]))
    if distance > reach + scene.goal.tolerance:
        logger.warning("%s: the goal is %.3f m from the base, beyond the arm's longest "
                       "reach (%.3f m)", scene.source, distance, reach)
