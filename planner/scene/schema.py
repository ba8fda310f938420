"""JSON Schema (draft 2020-12) of scene format version 1, built from the loader's constants.

:func:`scene_schema` is what ``tentacle schema`` prints, for editors and other tools. It
checks structure, types, units and single-field ranges; checks that relate fields (``max >
min``, a start inside the robot's limits, a wrap object that exists, closed meshes) are
the loader's, and the descriptions say so. Every object has ``additionalProperties: false``
like the loader, which rejects unknown keys. Defaults come from :mod:`planner.scene.model`, so the
two cannot drift apart.
"""

from __future__ import annotations

from typing import Any

from kinematics.robot import DEFAULT_SPEED
from planner.scene import model as sc
from planner.scene.mesh import MAX_MESH_BYTES, MAX_MESH_FACES

_NUMBER = {"type": "number"}
_POSITIVE = {"type": "number", "exclusiveMinimum": 0}
_NONNEGATIVE = {"type": "number", "minimum": 0}


def _obj(properties: dict[str, Any], required: tuple[str, ...] = (), description: str = "",
         **extra: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object"}
    if description:
        out["description"] = description
    out |= {"properties": properties, "additionalProperties": False}
    if required:
        out["required"] = list(required)
    return out | extra


def _d(schema: dict[str, Any], description: str, **extra: Any) -> dict[str, Any]:
    return schema | {"description": description} | extra


def _vec(n: int, description: str, item: dict[str, Any] = _NUMBER) -> dict[str, Any]:
    return {"type": "array", "items": item, "minItems": n, "maxItems": n,
            "description": description}


_POSE = {
    "position": _vec(3, "[x, y, z], a length (scaled by units.length); default [0, 0, 0]"),
    "rpy": _vec(3, "[roll, pitch, yaw] in degrees, fixed axes x-y-z; default [0, 0, 0]; "
                "never together with quaternion"),
    "quaternion": _vec(4, "[w, x, y, z], normalised by the loader; never together with rpy"),
}
_NOT_BOTH = {"not": {"required": ["rpy", "quaternion"]}}


def _interval(item: dict[str, Any], description: str) -> dict[str, Any]:
    return _obj({"min": item, "max": item}, ("min", "max"), description)


def _pressure(description: str) -> dict[str, Any]:
    return _obj({"min": _NONNEGATIVE, "max": _NONNEGATIVE,
                 "area": _d(_POSITIVE, "piston area [m^2], not scaled")},
                ("min", "max", "area"), description + " [Pa]; the loader requires max >= min")


def _actuation() -> dict[str, Any]:
    return _obj(
        {
            "kind": {"enum": ["cables", "chambers"]},
            "count": _d({"enum": [3, 4]}, "3 (at 90, 210, 330 deg) or 4 (at 0, 90, 180, 270 deg)"),
            "offset": _d(_POSITIVE, "radial distance of the actuators from the backbone, a "
                         "length; the loader requires offset <= diameter / 2"),
            "angle": _d(_NUMBER, "rotation of the pattern about z [deg]; default 0"),
            "guides": _d({"type": "integer", "minimum": 0},
                         "cable guides per section; omit for the continuous model"),
            "tension": _interval(_NONNEGATIVE, "cables only: tension bounds [N], min >= 0 "
                                 "(cables only pull); the loader requires max >= min"),
            "pressure": _pressure("chambers only: each chamber's pressure bounds"),
            "length": _interval(_POSITIVE, "optional per-actuator length limits, lengths; "
                                "the loader requires max > min"),
            "speed": _d(_POSITIVE, "optional: the fastest any actuator of this section (and "
                        "its central chamber) may change length, a length per second (scaled "
                        "by units.length: cm/s in a cm scene); times the trajectory outputs "
                        "of tentacle plan so that a controller can replay them; default "
                        f"{DEFAULT_SPEED} m/s whatever the units"),
        },
        ("kind", "count", "offset"),
        "how the section is driven",
        allOf=[{
            "if": {"properties": {"kind": {"const": "cables"}}},
            "then": {"required": ["tension"], "not": {"required": ["pressure"]}},
            "else": {"required": ["pressure"], "not": {"required": ["tension"]}},
        }],
    )


def _section() -> dict[str, Any]:
    return _obj(
        {
            "length": _interval(_POSITIVE, "material length limits s_l, s_m (eqs. 2-4), "
                                "lengths; the loader requires max > min"),
            "diameter": _d(_POSITIVE, "outer diameter d of eqs. (2)-(4), a length"),
            "actuation": _actuation(),
            "stiffness": _obj({"bending": _d(_POSITIVE, "EI [N m^2]"),
                               "axial": _d(_POSITIVE, "k [N/m]"),
                               "rest_length": _d(_POSITIVE, "s0, a length")},
                              ("bending", "axial", "rest_length"), "optional linear elastic "
                              "backbone (not scaled: only rest_length is a length)"),
            "pressure": _pressure("optional central chamber (not with chambers actuation)"),
            "mass": _d(_NONNEGATIVE, "optional, kg, spread along the section; default 0"),
        },
        ("length", "diameter", "actuation"),
        "one constant-curvature section",
        allOf=[{
            "if": {"properties": {"actuation": {"properties": {"kind": {"const": "chambers"}}}},
                   "required": ["actuation"]},
            "then": {"not": {"required": ["pressure"]}},
        }],
    )


def _shape(kind: str, properties: dict[str, Any], required: tuple[str, ...],
           description: str) -> dict[str, Any]:
    props = {"name": {"type": "string", "minLength": 1,
                      "description": "unique among the obstacles (checked by the loader)"},
             "kind": {"const": kind}, **properties, **_POSE}
    return _obj(props, ("name", "kind", *required), description, **_NOT_BOTH)


def _obstacle() -> dict[str, Any]:
    return {"oneOf": [
        _shape("box", {"size": _vec(3, "full extents [x, y, z], lengths", _POSITIVE)}, ("size",),
               "box centred on its frame"),
        _shape("sphere", {"radius": _POSITIVE}, ("radius",), "sphere"),
        _shape("cylinder", {"radius": _POSITIVE, "length": _POSITIVE}, ("radius", "length"),
               "cylinder along local z, centred, flat ends"),
        _shape("capsule", {"radius": _POSITIVE, "length": _NONNEGATIVE}, ("radius", "length"),
               "capsule: straight part of length along local z, hemispherical caps of "
               "radius beyond each end (as FCL)"),
        _shape("mesh", {
            "file": {"type": "string", "minLength": 1, "pattern": r"(?i)\.(stl|obj|ply)$",
                     "description": "STL, OBJ or PLY, relative to the scene file's folder; "
                     "must be a closed (watertight) surface with at most "
                     f"{MAX_MESH_FACES} faces and {MAX_MESH_BYTES // 2**20} MiB"},
            "scale": _d(_POSITIVE, "project addition to the unit rule: vertex coordinates "
                        "are in the scene's length unit, multiplied by scale; default 1"),
        }, ("file",), "closed triangle mesh"),
    ]}


def _goal() -> dict[str, Any]:
    reach = _obj(
        {
            "kind": {"const": "reach"},
            "position": _vec(3, "target tip position, a length"),
            "tolerance": _d(_POSITIVE, "a length; project default "
                            f"{sc.DEFAULT_TOLERANCE} m whatever the units"),
            "direction": _vec(3, "optional tip tangent, normalised by the loader; not zero"),
            "direction_tolerance": _d({"type": "number", "exclusiveMinimum": 0, "maximum": 180},
                                      "degrees; needs direction; project default "
                                      f"{sc.DEFAULT_DIRECTION_TOLERANCE_DEG}"),
        },
        ("kind", "position"), "bring the tip to a point",
        dependentRequired={"direction_tolerance": ["direction"]},
    )
    wrap = _obj(
        {
            "kind": {"const": "wrap"},
            "object": {"type": "string", "description": "an obstacle's name (checked by the "
                       "loader)"},
            "sections": {"type": "array", "minItems": 1, "uniqueItems": True,
                         "items": {"type": "integer", "minimum": 1},
                         "description": "1-based sections that wrap the object (the loader "
                         "checks the robot has them)"},
            "angle": _d(_POSITIVE, "minimum winding angle about the object's axis [deg]"),
            "gap": _d(_NONNEGATIVE, "wrapping sections stay within this distance of the "
                      f"surface, a length; project default {sc.DEFAULT_GAP} m"),
            "axis": _obj({"point": _vec(3, "a point on the axis, a length"),
                          "direction": _vec(3, "axis direction, not zero")},
                         ("point", "direction"), "required for objects other than cylinders "
                         "and capsules, which use their own axis and must omit it"),
        },
        ("kind", "object", "sections", "angle"), "whole-arm grasp",
    )
    return {"oneOf": [reach, wrap]}


def _start_entry() -> dict[str, Any]:
    return _obj(
        {"length": _d(_POSITIVE, "arc length s, a length"),
         "curvature": _d(_NONNEGATIVE, "kappa [1/length]; project default 0"),
         "direction": _d(_NUMBER, "bending-plane angle phi [deg]; project default 0")},
        ("length",), "one section's arc; the loader checks the robot's limits",
    )


def scene_schema() -> dict[str, Any]:
    """The JSON Schema of scene format v1 as a plain dict (JSON-serialisable)."""
    defaults = sc.PlannerOptions()
    planner = _obj(
        {
            "clearance": _d(_NONNEGATIVE, "minimum surface-to-surface distance from "
                            f"obstacles, a length; default {defaults.clearance} m"),
            "waypoints": _d({"type": "integer", "minimum": 2},
                            f"configurations on the path; default {defaults.waypoints}"),
            "seed": _d({"type": "integer", "minimum": 0}, f"default {defaults.seed}"),
            "time_limit": _d(_POSITIVE, "seconds, wall clock, whole plan; default "
                             f"{defaults.time_limit}"),
        },
        description="all optional",
    )
    robot = _obj(
        {"base": _obj(dict(_POSE), description="base pose; default identity", **_NOT_BOTH),
         "sections": {"type": "array", "minItems": 1, "items": _section(),
                      "description": "proximal first"}},
        ("sections",),
        "also what kinematics.Robot.from_dict takes",
    )
    return _obj(
        {
            "version": {"const": sc.FORMAT_VERSION},
            "name": {"type": "string", "minLength": 1,
                     "description": "project default: the file name without extension"},
            "units": _obj({"length": {"enum": list(sc.LENGTH_UNITS)}},
                          description="scales every length and curvature (1/length); "
                          "stiffness, areas, pressures, tensions, masses, gravity stay SI"),
            "robot": robot,
            "start": {"type": "array", "minItems": 1, "items": _start_entry(),
                      "description": "one entry per section, proximal first (checked by "
                      "the loader)"},
            "gravity": _vec(3, "[m/s^2], not scaled; omit for a weightless model"),
            "payload": _obj({"mass": _NONNEGATIVE}, ("mass",), "at the tip [kg]"),
            "obstacles": {"type": "array", "items": _obstacle()},
            "goal": _goal(),
            "planner": planner,
        },
        ("version", "robot", "start", "goal"),
        "tentacle-planner scene, format version 1 (shared/docs/scene-format.md)",
        **{"$schema": "https://json-schema.org/draft/2020-12/schema",
           "title": "tentacle-planner scene v1"},
    )
