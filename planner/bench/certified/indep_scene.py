"""The scene document (format v1) read into plain data, in metres, for the independent check.

Written from ``docs/scene-format.md`` alone, without the planner's loader: the check must
not share the planner's reading of a scene any more than its kinematics. The document is
the mapping ``yaml.safe_load`` gives; it is assumed valid (the planner's loader validates
it); what this reader cannot represent it refuses with ``ValueError`` (a missing or
malformed field it needs, an unknown length unit). ``units: {length: m | cm | mm}``
(:data:`LENGTH_UNITS`) scales every length field it reads to metres -- the base and
obstacle positions, sizes, radii and lengths, section lengths, diameters, offsets, rest
lengths, actuator length limits, start lengths (and start curvatures by its inverse), a
reach goal's position and tolerance, a wrap goal's gap and axis point, the clearance, and
mesh vertices (through the mesh's ``scale``); stiffness, areas, pressures, tensions,
masses and gravity stay SI, and so do the defaults of fields left out. Angles become
radians, poses ``(3, 3)`` rotations and ``(3,)`` positions. A mesh obstacle's file (a
path relative to ``base_dir``, the scene file's folder) is read here
(:func:`planner.bench.certified.indep_mesh.load_mesh`: a closed surface, vertices in the
scene's unit times ``scale``, then metres, in the obstacle's frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.bench.certified.indep_mesh import MeshData, load_mesh

#: Defaults of the format [m, deg] (SI, whatever the units).
DEFAULT_CLEARANCE = 0.005
DEFAULT_TOLERANCE = 0.005
DEFAULT_DIRECTION_TOLERANCE_DEG = 10.0
DEFAULT_GAP = 0.005

#: Metres per length unit of ``units: {length: ...}``.
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}

#: Actuator angles psi [deg] of the two patterns, before the section's ``angle``.
PATTERNS_DEG = {3: (90.0, 210.0, 330.0), 4: (0.0, 90.0, 180.0, 270.0)}


@dataclass(frozen=True)
class SectionData:
    """One section: material limits ``s_min, s_max`` [m], outer ``diameter`` [m], its
    actuators (``kind`` "cables" or "chambers", ``psi`` ``(count,)`` [rad], ``offset`` [m],
    ``segments`` = guides + 1 or None for the continuous model), effort bounds (tension [N]
    or pressure [Pa] with ``area`` [m^2]), optional actuator ``length`` bounds [m],
    optional stiffness ``(EI [N m^2], k [N/m], s0 [m])``, optional central chamber
    ``(p_min, p_max [Pa], area [m^2])`` and ``mass`` [kg]."""

    s_min: float
    s_max: float
    diameter: float
    kind: str
    psi: tuple[float, ...]
    offset: float
    segments: int | None
    effort: tuple[float, float]
    area: float | None
    length: tuple[float, float] | None
    stiffness: tuple[float, float, float] | None
    central: tuple[float, float, float] | None
    mass: float

    @property
    def radius(self) -> float:
        """The tube's radius d/2 [m]."""
        return self.diameter / 2.0


@dataclass(frozen=True)
class Obstacle:
    """A posed shape: ``kind`` (sphere, box, cylinder, capsule, mesh), world rotation ``R``
    ``(3, 3)`` and position ``p`` ``(3,)`` [m]; ``size`` (box full extents ``(3,)`` [m]),
    ``radius`` and ``length`` [m] (cylinder: full length; capsule: its straight part),
    ``file`` (as resolved), ``scale`` (metres per file unit) and the ``mesh`` read from it
    (mesh)."""

    name: str
    kind: str
    R: np.ndarray
    p: np.ndarray
    size: np.ndarray | None = None
    radius: float = 0.0
    length: float = 0.0
    file: str | None = None
    scale: float = 1.0
    mesh: MeshData | None = None


@dataclass(frozen=True)
class ReachData:
    """Tip within ``tolerance`` [m] of ``position`` ``(3,)``; if ``direction`` ``(3,)``
    (unit), its tangent within ``direction_tolerance`` [rad] of it."""

    position: np.ndarray
    tolerance: float
    direction: np.ndarray | None
    direction_tolerance: float


@dataclass(frozen=True)
class WrapData:
    """Sections ``sections`` (0-based, in the listed order) wind at least ``angle`` [rad]
    about the axis through ``axis_point`` along unit ``axis_direction`` of obstacle
    ``object``, staying within ``gap`` [m] of its surface."""

    object: str
    sections: tuple[int, ...]
    angle: float
    gap: float
    axis_point: np.ndarray
    axis_direction: np.ndarray


@dataclass(frozen=True)
class SceneData:
    """What the independent check needs of a scene: base pose ``(R (3, 3), p (3,))``, the
    sections, the start ``(n, 3)`` rows ``(s, kx, ky)``, gravity ``(3,)`` [m/s^2] or None,
    payload [kg], obstacles, the goal and the clearance [m]."""

    base_R: np.ndarray
    base_p: np.ndarray
    sections: tuple[SectionData, ...]
    start: np.ndarray
    gravity: np.ndarray | None
    payload: float
    obstacles: tuple[Obstacle, ...]
    goal: ReachData | WrapData
    clearance: float

    @property
    def n(self) -> int:
        return len(self.sections)

    def obstacle(self, name: str) -> Obstacle:
        for o in self.obstacles:
            if o.name == name:
                return o
        raise ValueError(f"no obstacle named {name!r}")


def rotation_rpy(rpy_deg: Any) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` ``(3, 3)`` from ``[roll, pitch, yaw]`` [deg]."""
    r, p, y = (math.radians(float(v)) for v in rpy_deg)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def rotation_quaternion(wxyz: Any) -> np.ndarray:
    """``(3, 3)`` rotation of the quaternion ``[w, x, y, z]`` (normalised here)."""
    w, x, y, z = np.asarray(wxyz, float) / np.linalg.norm(np.asarray(wxyz, float))
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def read_pose(block: Any, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``(R (3, 3), p (3,) [m])`` of a mapping with ``position`` (in the unit of ``scale``
    [m per unit]) and ``rpy`` [deg] or ``quaternion``, each defaulting to the identity."""
    block = block or {}
    p = np.asarray(block.get("position", (0.0, 0.0, 0.0)), float).reshape(3) * scale
    if "rpy" in block and "quaternion" in block:
        raise ValueError("a pose gives rpy or quaternion, not both")
    if "quaternion" in block:
        R = rotation_quaternion(block["quaternion"])
    else:
        R = rotation_rpy(block.get("rpy", (0.0, 0.0, 0.0)))
    return R, p


def _interval(block: Any, key: str, scale: float = 1.0) -> tuple[float, float] | None:
    value = block.get(key)
    if value is None:
        return None
    return float(value["min"]) * scale, float(value["max"]) * scale


def _section(block: dict, scale: float) -> SectionData:
    act = block["actuation"]
    kind = str(act["kind"])
    count = int(act["count"])
    if count not in PATTERNS_DEG:
        raise ValueError(f"actuation.count must be 3 or 4, got {count}")
    angle = float(act.get("angle", 0.0))
    psi = tuple(math.radians(a + angle) for a in PATTERNS_DEG[count])
    guides = act.get("guides")
    if kind == "cables":
        lo, hi = _interval(act, "tension")
        effort, area = (max(lo, 0.0), hi), None  # cables only pull
    elif kind == "chambers":
        pr = act["pressure"]
        effort, area = (float(pr["min"]), float(pr["max"])), float(pr["area"])
    else:
        raise ValueError(f"actuation.kind must be cables or chambers, got {kind!r}")
    st = block.get("stiffness")
    stiffness = None if st is None else (float(st["bending"]), float(st["axial"]),
                                         float(st["rest_length"]) * scale)
    ch = block.get("pressure")
    central = None if ch is None else (float(ch["min"]), float(ch["max"]), float(ch["area"]))
    length = _interval(block, "length", scale)
    return SectionData(
        s_min=length[0], s_max=length[1], diameter=float(block["diameter"]) * scale,
        kind=kind, psi=psi, offset=float(act["offset"]) * scale,
        segments=None if guides is None else int(guides) + 1, effort=effort, area=area,
        length=_interval(act, "length", scale), stiffness=stiffness, central=central,
        mass=float(block.get("mass", 0.0)))


def _obstacle(block: dict, base_dir: Path, scale: float) -> Obstacle:
    R, p = read_pose(block, scale)
    kind = str(block["kind"])
    name = str(block["name"])
    if kind == "box":
        return Obstacle(name, kind, R, p,
                        size=np.asarray(block["size"], float).reshape(3) * scale)
    if kind == "sphere":
        return Obstacle(name, kind, R, p, radius=float(block["radius"]) * scale)
    if kind in ("cylinder", "capsule"):
        return Obstacle(name, kind, R, p, radius=float(block["radius"]) * scale,
                        length=float(block["length"]) * scale)
    if kind == "mesh":
        file = Path(str(block["file"]))
        file = file if file.is_absolute() else base_dir / file
        metres = float(block.get("scale", 1.0)) * scale
        return Obstacle(name, kind, R, p, file=str(file), scale=metres,
                        mesh=load_mesh(file, metres))
    raise ValueError(f"obstacle {name!r}: unknown kind {kind!r}")


def _length(block: dict, key: str, default_m: float, scale: float) -> float:
    """Field ``key`` of ``block`` in metres (given in the unit of ``scale``), or
    ``default_m`` metres (not scaled) when it is left out."""
    return default_m if key not in block else float(block[key]) * scale


def _goal(block: dict, obstacles: tuple[Obstacle, ...], scale: float) -> ReachData | WrapData:
    kind = block["kind"]
    if kind == "reach":
        direction = block.get("direction")
        if direction is not None:
            direction = np.asarray(direction, float).reshape(3)
            direction = direction / np.linalg.norm(direction)
        return ReachData(
            position=np.asarray(block["position"], float).reshape(3) * scale,
            tolerance=_length(block, "tolerance", DEFAULT_TOLERANCE, scale),
            direction=direction,
            direction_tolerance=math.radians(float(block.get(
                "direction_tolerance", DEFAULT_DIRECTION_TOLERANCE_DEG))))
    if kind == "wrap":
        name = str(block["object"])
        target = next((o for o in obstacles if o.name == name), None)
        if target is None:
            raise ValueError(f"wrap goal: no obstacle named {name!r}")
        if target.kind in ("cylinder", "capsule"):
            point, direction = target.p, target.R[:, 2]
        else:
            axis = block["axis"]
            point = np.asarray(axis["point"], float).reshape(3) * scale
            direction = np.asarray(axis["direction"], float).reshape(3)
        return WrapData(object=name, sections=tuple(int(k) - 1 for k in block["sections"]),
                        angle=math.radians(float(block["angle"])),
                        gap=_length(block, "gap", DEFAULT_GAP, scale),
                        axis_point=np.asarray(point, float),
                        axis_direction=direction / np.linalg.norm(direction))
    raise ValueError(f"unknown goal kind {kind!r}")


def start_config(entries: Any, scale: float = 1.0) -> np.ndarray:
    """``(n, 3)`` rows ``(s [m], kappa cos phi, kappa sin phi [1/m])`` of the ``start:``
    entries (``length`` [unit], ``curvature`` [1/unit], ``direction`` [deg]; ``scale``
    [m per unit])."""
    rows = []
    for e in entries:
        s = float(e["length"]) * scale
        kappa = float(e.get("curvature", 0.0)) / scale
        phi = math.radians(float(e.get("direction", 0.0)))
        rows.append((s, kappa * math.cos(phi), kappa * math.sin(phi)))
    return np.array(rows, float).reshape(len(rows), 3)


def read_scene(doc: dict, base_dir: str | Path = ".") -> SceneData:
    """The scene document ``doc`` (format v1, any length unit of :data:`LENGTH_UNITS`) as
    :class:`SceneData` in metres; relative mesh files resolve against ``base_dir``.

    Raises:
        ValueError: a field the check needs is missing or malformed, an unknown
            ``units.length``, or a mesh file that cannot be read or is not closed.
    """
    units = (doc.get("units") or {}).get("length", "m")
    if units not in LENGTH_UNITS:
        raise ValueError(f"units.length must be one of {', '.join(LENGTH_UNITS)}, "
                         f"got {units!r}")
    scale = LENGTH_UNITS[units]
    if doc.get("version") != 1:
        raise ValueError(f"scene format version must be 1, got {doc.get('version')!r}")
    try:
        robot = doc["robot"]
        base_R, base_p = read_pose(robot.get("base"), scale)
        sections = tuple(_section(b, scale) for b in robot["sections"])
        start = start_config(doc["start"], scale)
        obstacles = tuple(_obstacle(b, Path(base_dir), scale)
                          for b in doc.get("obstacles") or ())
        goal = _goal(doc["goal"], obstacles, scale)
    except (KeyError, TypeError) as exc:
        raise ValueError(f"scene document lacks or misstates a field: {exc!r}") from exc
    if start.shape[0] != len(sections):
        raise ValueError(f"start has {start.shape[0]} entries, the robot {len(sections)} "
                         "sections")
    gravity = doc.get("gravity")
    payload = doc.get("payload")
    return SceneData(
        base_R=base_R, base_p=base_p, sections=sections, start=start,
        gravity=None if gravity is None else np.asarray(gravity, float).reshape(3),
        payload=0.0 if payload is None else float(payload.get("mass", 0.0)),
        obstacles=obstacles, goal=goal,
        clearance=_length(doc.get("planner") or {}, "clearance", DEFAULT_CLEARANCE, scale))
