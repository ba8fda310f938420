"""The robot: its description with the conveniences that build a solver per call.

:class:`Robot` is a :class:`~kinematics.description.RobotDescription` (what the ``robot:``
block of a scene says, and the pure functions of it) plus the statics and Jacobian
conveniences, thin shells over :class:`kinematics.statics.Statics` and
:class:`kinematics.functions.RobotFunctions`. Those workspaces take a description, so this
module imports them and they never import it. ``RobotFunctions`` is imported inside
:meth:`Robot.jacobian`: it loads CasADi, which reading a scene does not need. The
description's types are re-exported here, where the planner imports them from.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics.description import (
    DEFAULT_SPEED,
    Actuation,
    ActuationKind,
    CentralChamber,
    RobotDescription,
    Section,
    Stiffness,
)
from kinematics.statics import Statics, StaticsResult

__all__ = [
    "DEFAULT_SPEED",
    "Actuation",
    "ActuationKind",
    "CentralChamber",
    "Robot",
    "RobotDescription",
    "Section",
    "Stiffness",
]


class Robot(RobotDescription):
    """A multi-section continuum robot, proximal section first (see
    :class:`~kinematics.description.RobotDescription` for its fields and functions).

    The statics and Jacobian methods build their workspace on every call: build a
    :class:`~kinematics.statics.Statics` or :class:`~kinematics.functions.RobotFunctions`
    yourself for repeated use.
    """

    # ---- statics and Jacobians (convenience: each call builds its workspace) ----
    def min_tensions(self, q: Any, gravity: Any = None, payload_mass: float = 0.0
                     ) -> StaticsResult:
        """The smallest efforts that hold ``q`` ``(n_sections, 3)`` inside their ranges.

        Returns a :class:`kinematics.statics.StaticsResult` (``.tensions`` in actuator
        order, ``.feasible``, ``.violations`` naming each actuator out of range). Builds a
        :class:`kinematics.statics.Statics` per call: build one yourself for repeated use.
        """
        return Statics(self, gravity, payload_mass).min_efforts(q)

    def shape_from_tensions(self, tensions: Any, pressures: Any = None, gravity: Any = None,
                            payload_mass: float = 0.0) -> np.ndarray:
        """Forward statics: configuration ``(n_sections, 3)`` held by ``tensions``
        ``(n_actuators,)`` [N; Pa for chambers] and central-chamber ``pressures``
        ``(n_sections,)`` [Pa] (entries of sections without a chamber are ignored; None
        puts every chamber at its minimum pressure)."""
        st = Statics(self, gravity, payload_mass)
        central = st.layout.central_sections
        if pressures is None:
            extra = [self.sections[k].chamber.pressure[0] for k in central]
        else:
            pressures = np.asarray(pressures, dtype=float).ravel()
            if pressures.size != self.n_sections:
                raise ValueError(f"pressures has one entry per section ({self.n_sections})")
            extra = [pressures[k] for k in central]
        efforts = np.concatenate([np.asarray(tensions, dtype=float).ravel(), extra])
        return st.shape_from_efforts(efforts)

    def jacobian(self, q: Any) -> np.ndarray:
        """``(6, 3 n)`` world-frame tip Jacobian ``[v; omega]`` at ``q`` (see
        :mod:`kinematics.functions`; build a ``RobotFunctions`` for repeated use)."""
        from kinematics.functions import RobotFunctions

        return RobotFunctions(self).tip_jacobian(q)
