"""Trajectory outputs of a plan: a timed path in JSON, CSV or NPZ.

:func:`write_result` picks the format by the file's extension (:data:`FORMATS`);
:func:`result_document` is the JSON document (also what ``tentacle plan --json`` prints);
:func:`time_parameterise` times the path so that a controller can replay the actuator
trajectory directly.

Timing: between two waypoints every actuator's length changes at most its section's
``actuation.speed`` [m/s] (:data:`DEFAULT_SPEED` when the scene gives none). Chambers are
treated like cables (their length is the chamber's length), and a section's central chamber
(section-level ``pressure``) has the section's arc length ``s`` as its length and the same
speed. Each segment lasts as long as its slowest actuator needs (moving at its full speed),
so ``times`` start at 0 and grow strictly wherever the path moves.

Units everywhere: SI -- metres, seconds, radians, 1/m for curvatures ``kx, ky``, N for
tensions and Pa for pressures (each effort carries its unit).

JSON (:func:`result_document`, ``format: "tentacle-planner result"``, ``format_version``
:data:`FORMAT_VERSION`)::

    scene        {name, file, sha256 (of the scene file's bytes)}
    versions     {tentacle-planner, casadi, ompl, python-fcl, numpy, python} (None when
                 not installed)
    status, success, message, seed, timings [s], iterations, solver_status,
    min_clearance [m], min_tension [N], wrap_angle [rad], tip_error [m], verification
                 as :meth:`planner.result.PlanResult.to_dict` (NaN and inf as null)
    duration     times[-1] [s] (0 without a path)
    waypoints    K
    times        (K,) [s]
    path         (K, n_sections, 3) rows [s, kx, ky]
    tip          {positions (K, 3) [m], rotations (K, 3, 3)} world frame
    actuators    [{name, kind ("cable" | "chamber"), section (1-based), unit "m",
                 speed [m/s]}] in actuator order
    actuator_lengths (K, n_actuators) [m]
    efforts      {names, units, values (K, n_efforts)}: every holding effort
    tensions     {names, values (K, .)} [N]: the efforts in N (cables)
    pressures    {names, values (K, .)} [Pa]: the efforts in Pa (chambers, central chambers)

CSV: a header row, then one row per waypoint: ``time``, ``s1, kx1, ky1, s2, ...`` per
section, ``tip_x, tip_y, tip_z``, ``length: NAME`` for every actuator, ``effort: NAME
[UNIT]`` for every effort. Numbers are written with full precision (``nan`` where an effort
is unknown).

NPZ: the arrays of :data:`NPZ_KEYS` (strings as NumPy unicode arrays, so
``np.load(path)`` needs no pickle).
"""

from __future__ import annotations

import csv
import json
import platform
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from kinematics.robot import DEFAULT_SPEED, ActuationKind, Robot
from planner.result import PlanResult, json_ready
from planner.scene.model import Scene

#: Version of the JSON result document.
FORMAT_VERSION = 1
#: Output formats by file extension (lower case).
FORMATS: tuple[str, ...] = (".json", ".csv", ".npz")
#: Distributions whose versions a result records.
VERSIONED_PACKAGES: tuple[str, ...] = ("tentacle-planner", "casadi", "ompl", "python-fcl",
                                       "numpy")
#: Keys of the NPZ output and what they hold (K waypoints, n sections, A actuators,
#: E efforts).
NPZ_KEYS: dict[str, str] = {
    "times": "(K,) seconds from the start",
    "path": "(K, n, 3) configurations [s m, kx 1/m, ky 1/m]",
    "tip_positions": "(K, 3) tip positions [m, world]",
    "tip_rotations": "(K, 3, 3) tip orientations (world from tip)",
    "actuator_lengths": "(K, A) every actuator's length [m]",
    "actuator_names": "(A,) actuator names",
    "actuator_speeds": "(A,) speed limit of each actuator used by the timing [m/s]",
    "efforts": "(K, E) holding efforts (NaN where unknown)",
    "effort_names": "(E,) effort names",
    "effort_units": "(E,) 'N' or 'Pa'",
    "status": "() status name, e.g. 'solved'",
    "success": "() bool",
    "seed": "() the winning seed ('' when none)",
    "scene_name": "() the scene's name",
    "scene_sha256": "() sha256 of the scene file",
    "versions": "() JSON object of package versions",
    "document": "() the whole JSON document of result_document",
}


class OutputFormatError(ValueError):
    """An output path whose extension is not one of :data:`FORMATS`."""


# ---- timing ----
def actuator_speeds(robot: Robot, default: float = DEFAULT_SPEED) -> np.ndarray:
    """``(n_actuators,)`` speed limits [m/s] in actuator order (``default`` where a
    section gives no ``actuation.speed``)."""
    return np.array([_speed(sec, default) for sec in robot.sections
                     for _ in range(sec.actuation.count)], dtype=float)


def _speed(section: Any, default: float) -> float:
    speed = section.actuation.speed
    return float(default if speed is None else speed)


def time_parameterise(robot: Robot, path: Any, default_speed: float = DEFAULT_SPEED
                      ) -> np.ndarray:
    """Times [s] of the waypoints of ``path`` ``(K, n_sections, 3)`` at the actuators'
    speed limits.

    Segment ``i`` lasts ``max_a |L_a(q_{i+1}) - L_a(q_i)| / speed_a`` over every actuator
    ``a`` (cables and chambers, lengths from :meth:`Robot.actuator_lengths`) and every
    central chamber (length ``s`` of its section), so the slowest actuator sets it and no
    actuator exceeds its speed when lengths are interpolated linearly in time.

    Returns:
        ``(K,)`` times, ``times[0] = 0``, non-decreasing, strictly increasing across every
        segment in which some actuator length changes. Empty for an empty path.
    """
    q = np.asarray(path, dtype=float)
    if q.ndim != 3 or q.shape[1:] != (robot.n_sections, 3):
        raise ValueError(f"path must be (K, {robot.n_sections}, 3), got shape {q.shape}")
    if len(q) == 0:
        return np.zeros(0)
    lengths = np.asarray(robot.actuator_lengths(q), dtype=float).reshape(len(q), -1)
    speeds = actuator_speeds(robot, default_speed)
    central = [k for k, sec in enumerate(robot.sections) if sec.chamber is not None]
    if central:
        lengths = np.concatenate([lengths, q[:, central, 0]], axis=1)
        speeds = np.concatenate([speeds, [_speed(robot.sections[k], default_speed)
                                          for k in central]])
    durations = np.max(np.abs(np.diff(lengths, axis=0)) / speeds, axis=1, initial=0.0)
    return np.concatenate([[0.0], np.cumsum(durations)])


# ---- the document ----
def package_versions(packages: Sequence[str] = VERSIONED_PACKAGES) -> dict[str, str | None]:
    """Installed versions of ``packages`` (None when one is not installed), and Python's."""
    out: dict[str, str | None] = {}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    out["python"] = platform.python_version()
    return out


def _effort_units(robot: Robot, names: Sequence[str]) -> list[str]:
    from kinematics.statics import effort_layout

    layout = effort_layout(robot)
    known = dict(zip(layout.names, layout.units, strict=True))
    return [known[n] for n in names]


def _tip_rotations(robot: Robot, path: np.ndarray) -> np.ndarray:
    if len(path) == 0:
        return np.zeros((0, 3, 3))
    T = np.asarray(robot.tip_transform(path), dtype=float).reshape(len(path), 4, 4)
    return T[:, :3, :3]


def _table(values: Any, k: int, width: int) -> np.ndarray:
    """``values`` as a ``(k, width)`` float table (``width`` from a 2-D ``values`` if it is
    one); NaN-filled when ``values`` is empty but rows are expected."""
    a = np.asarray(values, dtype=float)
    if a.ndim == 2:
        width = a.shape[1]
    if a.size == 0:
        return np.full((k, width), np.nan) if k else np.zeros((0, width))
    return a.reshape(k, width)


def result_document(result: PlanResult, scene: Scene,
                    times: np.ndarray | None = None) -> dict[str, Any]:
    """The JSON-ready document of ``result`` for ``scene`` (layout in the module doc).

    ``times`` defaults to :func:`time_parameterise` of the result's path.
    """
    robot = scene.robot
    path = np.asarray(result.path, dtype=float).reshape(-1, robot.n_sections, 3)
    times = time_parameterise(robot, path) if times is None else np.asarray(times, float)
    efforts = _table(result.efforts, len(path), len(result.effort_names))
    names = list(result.effort_names)
    units = _effort_units(robot, names)
    speeds = actuator_speeds(robot)
    kinds = [sec.actuation.kind for sec in robot.sections for _ in range(sec.actuation.count)]
    sections = [k + 1 for k, sec in enumerate(robot.sections) for _ in range(sec.actuation.count)]

    def by_unit(unit: str) -> dict[str, Any]:
        cols = [i for i, u in enumerate(units) if u == unit]
        return {"names": [names[i] for i in cols], "unit": unit, "values": efforts[:, cols]}

    summary = result.to_dict()
    for key in ("path", "tip_positions", "actuator_lengths", "efforts", "effort_names"):
        summary.pop(key, None)
    doc: dict[str, Any] = {
        "format": "tentacle-planner result",
        "format_version": FORMAT_VERSION,
        "scene": {"name": scene.name, "file": scene.source, "sha256": scene.sha256},
        "versions": package_versions(),
        **summary,
        "duration": float(times[-1]) if len(times) else 0.0,
        "waypoints": len(path),
        "times": times,
        "path": path,
        "tip": {"positions": _table(result.tip_positions, len(path), 3),
                "rotations": _tip_rotations(robot, path)},
        "actuators": [{"name": n, "kind": "cable" if k is ActuationKind.CABLES else "chamber",
                       "section": s, "unit": "m", "speed": v}
                      for n, k, s, v in zip(robot.actuator_names(), kinds, sections, speeds,
                                            strict=True)],
        "actuator_lengths": _table(result.actuator_lengths, len(path), robot.n_actuators),
        "efforts": {"names": names, "units": units, "values": efforts},
        "tensions": by_unit("N"),
        "pressures": by_unit("Pa"),
    }
    return json_ready(doc)


# ---- writers ----
def extension_format(path: str | Path, formats: tuple[str, ...], what: str,
                     error: type[ValueError] = ValueError) -> str:
    """The lower-case extension of ``path`` when it is one of ``formats``; else raises
    ``error`` naming the path, the ``what`` ("output", "picture") and the choices."""
    ext = Path(path).suffix.lower()
    if ext not in formats:
        shown = f"'{ext}'" if ext else "none"
        raise error(f"{path}: unknown {what} format (extension {shown}); use one of "
                    f"{', '.join(formats)}")
    return ext


def output_format(path: str | Path) -> str:
    """The format (``".json"``, ``".csv"``, ``".npz"``) of ``path`` by its extension.

    Raises:
        OutputFormatError: for any other extension.
    """
    return extension_format(path, FORMATS, "output", OutputFormatError)


def write_result(path: str | Path, result: PlanResult, scene: Scene) -> Path:
    """Write ``result`` for ``scene`` to ``path`` in the format of its extension.

    Returns the path written. Raises :class:`OutputFormatError` for an unknown extension
    (before touching the file) and OSError when the file cannot be written.
    """
    path = Path(path)
    writer = {".json": write_json, ".csv": write_csv, ".npz": write_npz}[output_format(path)]
    writer(path, result, scene)
    return path


def write_json(path: str | Path, result: PlanResult, scene: Scene) -> None:
    """The document of :func:`result_document`, indented, UTF-8."""
    text = json.dumps(result_document(result, scene), indent=1, allow_nan=False)
    Path(path).write_text(text + "\n", encoding="utf-8")


def csv_header(robot: Robot, effort_names: Sequence[str]) -> list[str]:
    """The CSV columns (see the module doc)."""
    units = _effort_units(robot, effort_names)
    return (["time"]
            + [f"{c}{k + 1}" for k in range(robot.n_sections) for c in ("s", "kx", "ky")]
            + ["tip_x", "tip_y", "tip_z"]
            + [f"length: {n}" for n in robot.actuator_names()]
            + [f"effort: {n} [{u}]" for n, u in zip(effort_names, units, strict=True)])


def write_csv(path: str | Path, result: PlanResult, scene: Scene) -> None:
    """A header row, then one row per waypoint (columns of :func:`csv_header`)."""
    robot = scene.robot
    q = np.asarray(result.path, dtype=float).reshape(-1, robot.n_sections, 3)
    K = len(q)
    rows = np.concatenate([
        time_parameterise(robot, q)[:, None],
        q.reshape(K, 3 * robot.n_sections),
        _table(result.tip_positions, K, 3),
        _table(result.actuator_lengths, K, robot.n_actuators),
        _table(result.efforts, K, len(result.effort_names)),
    ], axis=1)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(csv_header(robot, result.effort_names))
        w.writerows([repr(float(v)) for v in row] for row in rows)


def write_npz(path: str | Path, result: PlanResult, scene: Scene) -> None:
    """The arrays of :data:`NPZ_KEYS`, compressed; the file is exactly ``path`` (NumPy
    would append ``.npz`` to a name without it)."""
    robot = scene.robot
    doc = result_document(result, scene)
    q = np.asarray(result.path, dtype=float).reshape(-1, robot.n_sections, 3)
    K = len(q)
    arrays = {
        "times": np.asarray(doc["times"], float).reshape(K),
        "path": q,
        "tip_positions": _table(result.tip_positions, K, 3),
        "tip_rotations": _tip_rotations(robot, q),
        "actuator_lengths": _table(result.actuator_lengths, K, robot.n_actuators),
        "actuator_names": np.array(robot.actuator_names(), dtype=str),
        "actuator_speeds": actuator_speeds(robot),
        "efforts": _table(result.efforts, K, len(result.effort_names)),
        "effort_names": np.array(list(result.effort_names), dtype=str),
        "effort_units": np.array(doc["efforts"]["units"], dtype=str),
        "status": np.array(doc["status"]),
        "success": np.array(result.success),
        "seed": np.array(result.seed or ""),
        "scene_name": np.array(scene.name),
        "scene_sha256": np.array(doc["scene"]["sha256"]),
        "versions": np.array(json.dumps(doc["versions"])),
        "document": np.array(json.dumps(doc, allow_nan=False)),
    }
    assert set(arrays) == set(NPZ_KEYS)
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)  # type: ignore[arg-type]
