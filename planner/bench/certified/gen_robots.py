"""The robots of the certified families (:mod:`planner.bench.certified.families`): their
scene-file ``robot:`` blocks and :class:`RobotSpec`, a block with the units, gravity,
payload, effort spread and clearance of the scenes that carry it.

The blocks are written out here rather than read from the example scenes, so that a
family's problems stay the same when an example is edited."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from kinematics import Robot, Statics

__all__ = [
    "AIR_OCTOR",
    "AIR_OCTOR_SPEC",
    "CABLE3",
    "LENGTH_UNITS",
    "ROBOT",
    "TRUNK",
    "TRUNK4",
    "WRAP_ROBOT",
    "WRAP_SPEC",
    "RobotSpec",
]

#: A three-section cable arm (three cables per section, patterns turned 40 deg per
#: section), metres: the arm of the cluttered-reach example.
ROBOT: dict[str, Any] = {
    "base": {"position": [0, 0, 0]},
    "sections": [
        {"length": {"min": 0.12, "max": 0.32}, "diameter": 0.035,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.013, "angle": 0,
                       "tension": {"min": 0, "max": 80}},
         "stiffness": {"bending": 0.04, "axial": 4000.0, "rest_length": 0.24}},
        {"length": {"min": 0.12, "max": 0.32}, "diameter": 0.030,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.011, "angle": 40,
                       "tension": {"min": 0, "max": 60}},
         "stiffness": {"bending": 0.02, "axial": 3000.0, "rest_length": 0.24}},
        {"length": {"min": 0.12, "max": 0.32}, "diameter": 0.025,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.009, "angle": 80,
                       "tension": {"min": 0, "max": 40}},
         "stiffness": {"bending": 0.01, "axial": 2000.0, "rest_length": 0.24}},
    ],
}
#: The robot block of ``trunk-detour``: a four-section trunk, four cables per section at
#: 90 deg (patterns turned 22.5 deg per section), lengths, diameters, offsets, tension
#: bounds and stiffness decreasing from base to tip, metres.
TRUNK: dict[str, Any] = {
    "base": {"position": [0, 0, 0]},
    "sections": [
        {"length": {"min": 0.12, "max": 0.30}, "diameter": 0.040,
         "actuation": {"kind": "cables", "count": 4, "offset": 0.015, "angle": 0,
                       "tension": {"min": 0, "max": 100}},
         "stiffness": {"bending": 0.08, "axial": 6000.0, "rest_length": 0.24}},
        {"length": {"min": 0.10, "max": 0.26}, "diameter": 0.034,
         "actuation": {"kind": "cables", "count": 4, "offset": 0.013, "angle": 22.5,
                       "tension": {"min": 0, "max": 70}},
         "stiffness": {"bending": 0.045, "axial": 4500.0, "rest_length": 0.21}},
        {"length": {"min": 0.08, "max": 0.22}, "diameter": 0.028,
         "actuation": {"kind": "cables", "count": 4, "offset": 0.011, "angle": 45,
                       "tension": {"min": 0, "max": 50}},
         "stiffness": {"bending": 0.024, "axial": 3000.0, "rest_length": 0.18}},
        {"length": {"min": 0.06, "max": 0.18}, "diameter": 0.022,
         "actuation": {"kind": "cables", "count": 4, "offset": 0.009, "angle": 67.5,
                       "tension": {"min": 0, "max": 30}},
         "stiffness": {"bending": 0.012, "axial": 2000.0, "rest_length": 0.15}},
    ],
}
#: The Air-Octor-like trunk (centimetres, ``units: {length: cm}``) of the example: two
#: cable sections (three cables, four guides) with a pressurised central chamber each,
#: masses 0.15 kg; the scenes add its gravity and 20 g payload.
AIR_OCTOR: dict[str, Any] = {
    "base": {"position": [0, 0, 0], "rpy": [0, 0, 0]},
    "sections": [
        {"length": {"min": 5, "max": 25}, "diameter": 4,
         "actuation": {"kind": "cables", "count": 3, "offset": 1.6, "angle": 0, "guides": 4,
                       "tension": {"min": 0, "max": 80}},
         "stiffness": {"bending": 0.02, "axial": 200.0, "rest_length": 15},
         "pressure": {"min": 0, "max": 200000, "area": 0.00045}, "mass": 0.15},
        {"length": {"min": 5, "max": 25}, "diameter": 4,
         "actuation": {"kind": "cables", "count": 3, "offset": 1.6, "angle": 60, "guides": 4,
                       "tension": {"min": 0, "max": 80}},
         "stiffness": {"bending": 0.02, "axial": 200.0, "rest_length": 15},
         "pressure": {"min": 0, "max": 200000, "area": 0.00045}, "mass": 0.15},
    ],
}
#: A three-section slim cable arm (nine guides per section), metres: the arm of the
#: wrap example.
WRAP_ROBOT: dict[str, Any] = {
    "sections": [
        {"length": {"min": 0.10, "max": 0.30}, "diameter": 0.022,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.010, "angle": 90,
                       "tension": {"min": 0, "max": 60}, "guides": 9},
         "stiffness": {"bending": 0.02, "axial": 4000.0, "rest_length": 0.235}},
        {"length": {"min": 0.10, "max": 0.30}, "diameter": 0.022,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.008, "angle": 30,
                       "tension": {"min": 0, "max": 40}, "guides": 9},
         "stiffness": {"bending": 0.01, "axial": 3000.0, "rest_length": 0.18}},
        {"length": {"min": 0.10, "max": 0.30}, "diameter": 0.018,
         "actuation": {"kind": "cables", "count": 3, "offset": 0.006, "angle": 30,
                       "tension": {"min": 0, "max": 30}, "guides": 9},
         "stiffness": {"bending": 0.005, "axial": 2000.0, "rest_length": 0.18}},
    ],
}
#: Metres per length unit of ``units: {length: ...}``.
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


@dataclass(frozen=True)
class RobotSpec:
    """The robot of a family: its ``block`` (the scene file's ``robot:`` mapping, in
    ``units``), the scene's ``gravity`` ``(3,)`` [m/s^2] (None: weightless) and payload
    ``payload`` [kg], the ``spread`` of :func:`~planner.bench.certified.witness.draw_held`
    (fractions of each effort range drawn) and the scene's ``clearance`` [m] (generated
    obstacles keep :data:`~planner.bench.certified.gen_scene.CLEARANCE` or more whatever it is)."""

    block: dict[str, Any]
    units: str = "m"
    gravity: tuple[float, float, float] | None = None
    payload: float = 0.0
    spread: tuple[float, float] = (0.12, 0.45)
    clearance: float = 0.005

    @property
    def scale(self) -> float:
        """Metres per scene length unit."""
        return LENGTH_UNITS[self.units]

    def build(self) -> tuple[Robot, Statics]:
        """The robot (SI) and its statics under the spec's gravity and payload."""
        robot = Robot.from_dict(self.block, length_scale=self.scale)
        return robot, Statics(robot, self.gravity, self.payload)


#: The robot of the families detour-reach, detour-direction and infeasible.
CABLE3 = RobotSpec(ROBOT)
#: The robot of trunk-detour.
TRUNK4 = RobotSpec(TRUNK)
#: The robot of air-octor-detour: cable tensions drawn up to 8-20 % of their range (a
#: soft trunk, EI 0.02 N m^2: larger differences bend it past the material limits), chamber
#: pressures set for section lengths at 45-90 % of the material range.
AIR_OCTOR_SPEC = RobotSpec(AIR_OCTOR, "cm", (0.0, 0.0, -9.81), 0.02, spread=(0.08, 0.2))
#: The robot of wrap: a clearance of 2 mm (section 1 ends where the wrap starts, next to
#: the object), small tension draws for gentle starts.
WRAP_SPEC = RobotSpec(WRAP_ROBOT, spread=(0.05, 0.25), clearance=0.002)
