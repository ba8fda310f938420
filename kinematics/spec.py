"""Strict reading of description mappings (parsed YAML) with errors that name the field.

:class:`SpecError` carries the field path (``("robot", "sections", 1, "length", "max")``)
so a file loader can add the file name and line; :func:`format_path` renders it as
``robot.sections[1].length.max``.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

Path = tuple[str | int, ...]

#: The largest magnitude of any number of a description: far beyond every physical
#: quantity a continuum arm's description holds (forces [N], stiffnesses, pressures [Pa]),
#: yet small enough that squares and sums of such numbers stay finite.
MAX_MAGNITUDE = 1e12
#: The largest magnitude of a length [m] (a number read with a length ``scale``): a
#: kilometre, far beyond every arm, obstacle and distance of a scene.
MAX_LENGTH = 1e3


def format_path(path: Path) -> str:
    """``("a", 1, "b") -> "a[1].b"``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else part
    return out


class SpecError(ValueError):
    """A description field is missing, unknown, of the wrong type or out of range."""

    def __init__(self, path: Path, message: str):
        self.path = tuple(path)
        self.message = message
        super().__init__(f"{format_path(self.path)}: {message}" if path else message)


class Reader:
    """A view of one mapping at ``path`` that records which keys were read.

    With ``allowed`` given, unknown keys are rejected at once (before any "is required",
    so a misspelt key is reported as such, with a suggestion); otherwise call :meth:`done`
    after reading. An explicit null value is an error.
    """

    def __init__(self, data: Any, path: Path, allowed: Sequence[str] | None = None):
        if not isinstance(data, Mapping):
            raise SpecError(path, f"must be a mapping, got {_type_name(data)}")
        self.data = data
        self.path = path
        self._seen: set[str] = set()
        if allowed is not None:
            self._reject_unknown(allowed)

    def _reject_unknown(self, allowed: Sequence[str]) -> None:
        for key in self.data:
            if key not in allowed:
                close = difflib.get_close_matches(str(key), list(allowed), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise SpecError((*self.path, str(key)),
                                f"unknown key ({hint}expected one of: {', '.join(allowed)})")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ..., *, required: bool = True) -> Any:
        self._seen.add(key)
        if key in self.data:
            if self.data[key] is None:
                raise SpecError((*self.path, key), "has no value (null)")
            return self.data[key]
        if default is not ... or not required:
            return None if default is ... else default
        raise SpecError((*self.path, key), "is required")

    def child(self, key: str, *, required: bool = True,
              allowed: Sequence[str] | None = None) -> Reader | None:
        value = self.raw(key, required=required)
        if value is None and not required:
            return None
        return Reader(value, (*self.path, key), allowed)

    def number(
        self,
        key: str,
        default: float | None = ...,  # type: ignore[assignment]
        *,
        positive: bool = False,
        nonnegative: bool = False,
        scale: float | None = None,
    ) -> float | None:
        """The number at ``key``; ``scale``, given for a length, converts it to metres
        (and bounds it by :data:`MAX_LENGTH`)."""
        value = self.raw(key, default)
        if value is None:
            return None
        value = as_number(value, (*self.path, key))
        if positive and not value > 0:
            raise SpecError((*self.path, key), f"must be > 0, got {value}")
        if nonnegative and not value >= 0:
            raise SpecError((*self.path, key), f"must be >= 0, got {value}")
        if scale is None:
            return value
        return float(_length(np.array([value]), scale, (*self.path, key))[0])

    def integer(self, key: str, default: int | None = ..., *, minimum: int | None = None):  # type: ignore[assignment]
        value = self.raw(key, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError((*self.path, key), f"must be an integer, got {_type_name(value)}")
        if minimum is not None and value < minimum:
            raise SpecError((*self.path, key), f"must be >= {minimum}, got {value}")
        return value

    def choice(self, key: str, options: Sequence[Any], default: Any = ...) -> Any:
        value = self.raw(key, default)
        if value not in options:
            raise SpecError(
                (*self.path, key), f"must be one of {', '.join(map(str, options))}, got {value!r}"
            )
        return value

    def vector(self, key: str, size: int, default: Any = ..., *, scale: float | None = None):
        """The ``size`` numbers at ``key``; ``scale``, given for lengths, as for
        :meth:`number`."""
        value = self.raw(key, default)
        if value is None:
            return None
        v = as_vector(value, size, (*self.path, key))
        return v if scale is None else _length(v, scale, (*self.path, key))

    def done(self) -> None:
        self._reject_unknown(sorted(self._seen))


def _type_name(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(value), type(value).__name__
    )


def as_number(value: Any, path: Path) -> float:
    """A finite real number (bool is not a number) of magnitude at most
    :data:`MAX_MAGNITUDE`."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SpecError(path, f"must be a number, got {_type_name(value)}")
    if isinstance(value, int) and abs(value) > MAX_MAGNITUDE:
        raise SpecError(path, f"must be at most {MAX_MAGNITUDE:g} in magnitude (far outside "
                        f"any robot's scale), got {value:.3g}")
    if not math.isfinite(value):
        raise SpecError(path, f"must be finite, got {value}")
    if abs(value) > MAX_MAGNITUDE:
        raise SpecError(path, f"must be at most {MAX_MAGNITUDE:g} in magnitude (far outside "
                        f"any robot's scale), got {value:.3g}")
    return float(value)


def _length(values: np.ndarray, scale: float, path: Path) -> np.ndarray:
    """``values`` in the description's length unit, times ``scale`` [m per unit]; refused
    beyond :data:`MAX_LENGTH` metres in magnitude."""
    metres = values * scale
    for i, m in enumerate(metres):
        if abs(m) > MAX_LENGTH:
            where = path if metres.size == 1 else (*path, i)
            raise SpecError(where, f"must be at most {MAX_LENGTH:g} m in magnitude (far "
                            f"outside any robot's scale), got {m:.3g} m")
    return metres


def as_vector(value: Any, size: int, path: Path) -> np.ndarray:
    """A list of ``size`` finite numbers as a ``(size,)`` float array."""
    if not isinstance(value, list) or len(value) != size:
        raise SpecError(path, f"must be a list of {size} numbers, got {_type_name(value)}"
                        + (f" of length {len(value)}" if isinstance(value, list) else ""))
    return np.array([as_number(v, (*path, i)) for i, v in enumerate(value)])


def read_interval(
    reader: Reader, key: str, *, scale: float | None = None, nonnegative: bool = False,
    positive: bool = False, strict: bool = True, required: bool = True,
) -> tuple[float, float] | None:
    """A ``{min, max}`` block; ``max > min`` (``>=`` when ``strict`` is False)."""
    block = reader.child(key, required=required)
    if block is None:
        return None
    lo = block.number("min", nonnegative=nonnegative, positive=positive, scale=scale)
    hi = block.number("max", nonnegative=nonnegative, positive=positive, scale=scale)
    block.done()
    if hi < lo or (strict and hi == lo):
        raise SpecError(
            (*block.path, "max"),
            f"must be greater than {key}.min ({lo / (scale or 1.0):g})" if strict
            else f"must be at least {key}.min ({lo / (scale or 1.0):g})",
        )
    return lo, hi


def pose_from(
    reader: Reader, *, length_scale: float = 1.0, allow_extra: bool = False
) -> np.ndarray:
    """Read ``position`` and ``rpy``/``quaternion`` of ``reader`` into a ``(4, 4)`` transform.

    Does not call ``done()`` (shapes add their own keys) unless ``allow_extra`` is False.
    """
    T = np.eye(4)
    position = reader.vector("position", 3, default=[0.0, 0.0, 0.0], scale=length_scale)
    if reader.has("rpy") and reader.has("quaternion"):
        raise SpecError((*reader.path, "quaternion"), "give rpy or quaternion, never both")
    if reader.has("quaternion"):
        w, x, y, z = reader.vector("quaternion", 4)
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if norm < 1e-9:
            raise SpecError((*reader.path, "quaternion"), "must not be zero")
        T[:3, :3] = quaternion_matrix(np.array([w, x, y, z]) / norm)
    else:
        roll, pitch, yaw = np.deg2rad(reader.vector("rpy", 3, default=[0.0, 0.0, 0.0]))
        T[:3, :3] = rpy_matrix(roll, pitch, yaw)
    T[:3, 3] = position
    if not allow_extra:
        reader.done()
    return T


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation for fixed-axis roll about x, then pitch about y, then yaw about z [rad]:
    ``Rz(yaw) Ry(pitch) Rx(roll)``, ``(3, 3)``."""
    cr, sr, cp, sp, cy, sy = (np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch),
                              np.cos(yaw), np.sin(yaw))
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def quaternion_matrix(wxyz: np.ndarray) -> np.ndarray:
    """Rotation ``(3, 3)`` of a unit quaternion ``[w, x, y, z]``."""
    w, x, y, z = wxyz
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])
