"""Reading back a plan written by ``tentacle plan -o`` (``.json`` or ``.npz``) for drawing.

Only what a picture needs is read: the path, its times, the status, and what identifies
the scene and robot it was planned for. A file that does not fit the scene (another
number of sections or actuators, a path of the wrong shape, values that are not finite)
raises :class:`ResultFileError`; a file planned for a scene whose bytes have changed since
is drawn with a logged warning.
"""

from __future__ import annotations

import json
import logging
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.scene.model import Scene

logger = logging.getLogger(__name__)

#: Result formats ``tentacle show --result`` reads, by extension (lower case).
RESULT_FORMATS: tuple[str, ...] = (".json", ".npz")
#: The ``format`` field of a result document (planner.output.trajectory).
RESULT_FORMAT_NAME = "tentacle-planner result"
#: Largest result file read [bytes]: a plan of thousands of waypoints is a few MB.
MAX_RESULT_BYTES = 256 * 2**20


class ResultFileError(ValueError):
    """A result file that is missing, unreadable, of another format, or not for this
    scene's robot. The message starts with the file name."""


@dataclass(frozen=True)
class ShownPlan:
    """A plan to draw.

    Attributes:
        path: ``(K, n_sections, 3)`` configurations ``(s [m], kx, ky [1/m])``; ``K`` may be
            0 (a plan that found no path).
        times: ``(K,)`` seconds from the start (non-decreasing).
        status: the plan's status name, e.g. ``"solved"``.
        source: the file it was read from.
    """

    path: np.ndarray
    times: np.ndarray
    status: str
    source: str = ""


def load_result(path: str | Path, scene: Scene) -> ShownPlan:
    """Read a ``.json`` or ``.npz`` result of ``tentacle plan`` and check it against
    ``scene``.

    Raises:
        ResultFileError: the file is missing or unreadable, has an unknown extension, is
            not a tentacle-planner result, or does not fit ``scene.robot``.
    """
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in RESULT_FORMATS:
        raise ResultFileError(f"{path}: unknown result format (extension "
                              f"{ext or 'none'}); use {' or '.join(RESULT_FORMATS)} written "
                              "by 'tentacle plan -o'")
    try:
        size = path.stat().st_size
        if not path.is_file():
            raise ResultFileError(f"{path}: not a file")
    except OSError as exc:
        raise ResultFileError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if size > MAX_RESULT_BYTES:
        raise ResultFileError(f"{path}: {size / 2**20:.0f} MiB is more than the "
                              f"{MAX_RESULT_BYTES // 2**20} MiB a result file may be")
    fields = _read_json(path) if ext == ".json" else _read_npz(path)
    return _check(fields, scene, str(path))


def _read_json(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ResultFileError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ResultFileError(f"{path}: not a JSON result file: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != RESULT_FORMAT_NAME:
        raise ResultFileError(f"{path}: not a tentacle-planner result (no \"format\": "
                              f"\"{RESULT_FORMAT_NAME}\"); write one with 'tentacle plan -o'")
    scene_doc = doc.get("scene") if isinstance(doc.get("scene"), dict) else {}
    actuators = doc.get("actuators")
    return {
        "format_version": doc.get("format_version"),
        "path": doc.get("path"),
        "times": doc.get("times"),
        "status": doc.get("status"),
        "scene_name": scene_doc.get("name"),
        "scene_sha256": scene_doc.get("sha256"),
        "actuator_names": None if not isinstance(actuators, list) else
        [a.get("name") if isinstance(a, dict) else None for a in actuators],
    }


def _read_npz(path: Path) -> dict[str, Any]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ResultFileError(f"{path}: not an NPZ result file: {exc}") from None
    missing = [k for k in ("path", "times", "status", "actuator_names", "document")
               if k not in arrays]
    if missing:
        raise ResultFileError(f"{path}: not a tentacle-planner result (no "
                              f"{', '.join(missing)}); write one with 'tentacle plan -o'")
    try:
        version = json.loads(str(arrays["document"])).get("format_version")
    except (json.JSONDecodeError, AttributeError) as exc:
        raise ResultFileError(f"{path}: its 'document' is not a result document: {exc}"
                              ) from None
    return {
        "format_version": version,
        "path": arrays["path"],
        "times": arrays["times"],
        "status": str(arrays["status"]),
        "scene_name": str(arrays.get("scene_name", "")),
        "scene_sha256": str(arrays.get("scene_sha256", "")),
        "actuator_names": [str(n) for n in arrays["actuator_names"]],
    }


def _check(fields: dict[str, Any], scene: Scene, source: str) -> ShownPlan:
    from planner.output.trajectory import FORMAT_VERSION

    if fields["format_version"] != FORMAT_VERSION:
        raise ResultFileError(f"{source}: result format version {fields['format_version']!r}"
                              f" is not the version {FORMAT_VERSION} this program reads")
    robot = scene.robot
    n = robot.n_sections
    try:
        q = np.asarray(fields["path"], dtype=float)
        times = np.asarray(fields["times"], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ResultFileError(f"{source}: path and times must be numbers: {exc}") from None
    if q.size == 0:
        q = q.reshape(0, n, 3)
    if q.ndim != 3 or q.shape[2] != 3:
        raise ResultFileError(f"{source}: path must have shape (K, n_sections, 3), got "
                              f"{q.shape}")
    if q.shape[1] != n:
        raise ResultFileError(f"{source}: the plan is for a robot of {q.shape[1]} "
                              f"section{'s' * (q.shape[1] != 1)}, the scene's robot has {n}")
    names = fields["actuator_names"]
    if names is not None and list(names) != robot.actuator_names():
        raise ResultFileError(f"{source}: the plan is for another robot: "
                              f"{_difference(list(names), robot.actuator_names())}")
    if times.shape != (len(q),):
        raise ResultFileError(f"{source}: times must have shape ({len(q)},) like the path, "
                              f"got {times.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(times))):
        raise ResultFileError(f"{source}: the path or its times hold values that are not "
                              "finite")
    if np.any(q[..., 0] <= 0):
        raise ResultFileError(f"{source}: every section length s must be positive")
    status = fields["status"]
    if not isinstance(status, str) or not status:
        raise ResultFileError(f"{source}: no status")
    if fields["scene_sha256"] and scene.sha256 and fields["scene_sha256"] != scene.sha256:
        logger.warning("%s was planned for scene %r as it was then (sha256 %.12s...); %s has "
                       "changed since (sha256 %.12s...): drawing it anyway", source,
                       fields["scene_name"], fields["scene_sha256"], scene.source,
                       scene.sha256)
    q.flags.writeable = False
    times.flags.writeable = False
    return ShownPlan(path=q, times=times, status=status, source=source)


def _difference(plan: list[Any], scene: list[str]) -> str:
    """Where two actuator lists differ, in words."""
    if len(plan) != len(scene):
        return f"{len(plan)} actuators, the scene's robot has {len(scene)}"
    i = next(i for i, (a, b) in enumerate(zip(plan, scene, strict=True)) if a != b)
    return f"its actuator {i + 1} is {plan[i]!r}, the scene's is {scene[i]!r}"
