"""Actuator space <-> configuration <-> tip pose for a scene's robot, as plain data.

What ``tentacle kin`` prints: for people with hardware, every cable length, the tip pose
and the efforts that hold a configuration, as a JSON-ready dict.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kinematics import Robot, Statics


def describe(robot: Robot, q: np.ndarray, gravity: Any = None,
             payload_mass: float = 0.0) -> dict[str, Any]:
    """JSON-ready description of configuration ``q`` ``(n_sections, 3)``.

    Keys: ``config`` (rows ``[s, kx, ky]``, SI), ``arcs`` (rows ``{length [m], curvature
    [1/m], direction [deg]}``), ``tip`` (``position`` [m], ``rotation`` 3x3, ``tangent``),
    ``actuators`` (``name``, ``length`` [m]), ``limits`` (list of violations), and
    ``statics`` (``feasible``, ``message``, ``efforts`` with names and units) when every
    section has stiffness.
    """
    q = np.asarray(q, dtype=float)
    robot.check_config(q)
    T = robot.tip_transform(q)
    arcs = robot.polar_from_config(q)
    out: dict[str, Any] = {
        "config": q.tolist(),
        "arcs": [{"length": float(s), "curvature": float(k), "direction": float(np.degrees(p))}
                 for s, k, p in arcs],
        "tip": {"position": T[:3, 3].tolist(), "rotation": T[:3, :3].tolist(),
                "tangent": T[:3, 2].tolist()},
        "actuators": [{"name": n, "length": float(v)}
                      for n, v in zip(robot.actuator_names(), robot.actuator_lengths(q),
                                      strict=True)],
        "limits": robot.limit_violations(q),
    }
    if all(sec.stiffness is not None for sec in robot.sections):
        statics = Statics(robot, gravity, payload_mass)
        res = statics.min_efforts(q)
        out["statics"] = {
            "feasible": res.feasible,
            "message": res.message,
            "efforts": [{"name": n, "value": float(v), "unit": u} for n, v, u in
                        zip(statics.layout.names, res.efforts, statics.layout.units,
                            strict=True)],
        }
    return out


def config_from_arcs(robot: Robot, rows: Any) -> np.ndarray:
    """Rows ``[s [m], kappa [1/m], phi [deg]]`` -> configuration ``(n_sections, 3)``."""
    arcs = np.asarray(rows, dtype=float)
    if arcs.shape != (robot.n_sections, 3):
        raise ValueError(f"expected {robot.n_sections} rows of [length, curvature, "
                         f"direction_deg], got shape {arcs.shape}")
    arcs = arcs.copy()
    arcs[:, 2] = np.radians(arcs[:, 2])
    return robot.config_from_polar(arcs)
