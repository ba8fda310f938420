"""Kinematics and statics of multi-section constant-curvature continuum robots.

Configurations are ``(n_sections, 3)`` arrays of ``(s [m], kx [1/m], ky [1/m])`` per
section, proximal first, ``(kx, ky) = kappa (cos phi, sin phi)``; conventions are those of
``shared/docs/kinematics-conventions.md`` (base tangent +z, Webster & Jones eq. 3).

Example::

    >>> import numpy as np, kinematics
    >>> robot = kinematics.Robot.from_dict({"sections": [
    ...     {"length": {"min": 0.1, "max": 0.3}, "diameter": 0.04,
    ...      "actuation": {"kind": "cables", "count": 3, "offset": 0.015,
    ...                    "tension": {"min": 0, "max": 60}}}]})
    >>> q = np.array([[0.2, 0.0, 0.0]])           # straight, 20 cm
    >>> robot.tip_transform(q)[:3, 3].round(6).tolist()
    [0.0, 0.0, 0.2]
    >>> robot.actuator_lengths(q).round(6).tolist()
    [0.2, 0.2, 0.2]
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from kinematics.actuators import actuator_angles, arc_to_lengths, lengths_to_arc
from kinematics.arc import arc_transform, arc_transform_xy, polar_from_xy, xy_from_polar
from kinematics.chain import backbone, section_frames, tip_transform
from kinematics.dh import dh_transform, seed_dh_parameters
from kinematics.limits import curvature_limit, length_limits, material_constraints_xy
from kinematics.robot import (
    Actuation,
    ActuationKind,
    CentralChamber,
    Robot,
    Section,
    Stiffness,
)
from kinematics.spec import SpecError
from kinematics.statics import Statics, StaticsResult, StaticsStatus

if TYPE_CHECKING:
    from kinematics.functions import RobotFunctions
    from kinematics.rate import RateStatus, RateStep, ResolvedRate

#: Names whose modules build CasADi functions at import: imported on first use (PEP 562),
#: so that NumPy-only work (reading a scene, ``tentacle check``) never loads CasADi.
_LAZY = {
    "RobotFunctions": "kinematics.functions",
    "RateStatus": "kinematics.rate", "RateStep": "kinematics.rate",
    "ResolvedRate": "kinematics.rate",
}


def __getattr__(name: str) -> Any:
    home = _LAZY.get(name)
    if home is None:
        raise AttributeError(f"module 'kinematics' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "Actuation",
    "ActuationKind",
    "CentralChamber",
    "RateStatus",
    "RateStep",
    "ResolvedRate",
    "Robot",
    "RobotFunctions",
    "Section",
    "SpecError",
    "Statics",
    "StaticsResult",
    "StaticsStatus",
    "Stiffness",
    "actuator_angles",
    "arc_to_lengths",
    "arc_transform",
    "arc_transform_xy",
    "backbone",
    "curvature_limit",
    "dh_transform",
    "length_limits",
    "lengths_to_arc",
    "material_constraints_xy",
    "polar_from_xy",
    "section_frames",
    "seed_dh_parameters",
    "tip_transform",
    "xy_from_polar",
]
