"""How the NLPs' vectors are laid out: the scaling of the configuration variables, the
variable vector ``x`` (:class:`VariableLayout`) and the parameter vector ``p``
(:class:`ParameterLayout`). Code outside :mod:`planner.nlp` reads and writes these vectors
through the named slices here, never by index.

Scaling: every section's configuration is optimised as ``z = ((s - s_min) / (s_max -
s_min), kx d / 2, ky d / 2)`` (all O(1) inside the material limits), efforts as fractions
of their ranges.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from kinematics import Robot

#: Parameters of a reach goal: position (3), tolerance (1), direction (3), cos of the
#: direction tolerance (1).
N_REACH_PARAMS = 8
#: Parameters of a wrap goal: angle (1), gap (1), winding sign (1), then the axis: a point
#: on it (3) and the orthonormal basis ``e1, e2`` of the plane normal to it (3 each,
#: :func:`planner.geometry.wrap.plane_basis`), then the least distance [m] the wrapping
#: sections' samples keep from the object at the goal (1, ``touch`` of
#: :func:`planner.nlp.params.goal_params`).
N_WRAP_PARAMS = 13


@dataclass(frozen=True)
class Scaling:
    """``q = offset + scale * z`` per entry, ``(n_sections, 3)`` each."""

    offset: np.ndarray
    scale: np.ndarray

    @classmethod
    def of(cls, robot: Robot) -> Scaling:
        off = np.zeros((robot.n_sections, 3))
        sc = np.zeros((robot.n_sections, 3))
        for k, sec in enumerate(robot.sections):
            off[k, 0] = sec.length[0]
            sc[k, 0] = sec.length[1] - sec.length[0]
            sc[k, 1:] = 2.0 / sec.diameter
        return cls(off, sc)

    def to_z(self, q: np.ndarray) -> np.ndarray:
        return (np.asarray(q, float) - self.offset) / self.scale

    def to_q(self, z: Any) -> Any:
        if isinstance(z, ca.SX | ca.MX):
            return ca.DM(self.offset) + z * ca.DM(self.scale)
        return self.offset + self.scale * np.asarray(z, float)


def z_bounds(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """``(n_sections, 3)`` box bounds of ``z`` (material limits give |kappa| d/2 < 1)."""
    lo = np.tile([0.0, -1.0, -1.0], (robot.n_sections, 1))
    hi = np.tile([1.0, 1.0, 1.0], (robot.n_sections, 1))
    return lo, hi


@dataclass(frozen=True)
class VariableLayout:
    """The variable vector ``x`` of a built NLP: the scaled configurations of its
    ``n_configs`` free configurations (``3 n`` each, row-major ``(n, 3)``; the IK's one, a
    trajectory's waypoints ``1 .. K-1``), then ``n_efforts`` sets of ``nx`` scaled efforts
    (the IK's one; a trajectory's at waypoints ``1 .. K-1``, then at its ``K-1``
    midpoints). :class:`planner.nlp.assembly.TrajectoryLayout` indexes the same vector
    entry by entry for the derivative assembly."""

    n_sections: int
    n_configs: int
    nx: int
    n_efforts: int

    @property
    def path(self) -> slice:
        """The configuration part of ``x``."""
        return slice(0, 3 * self.n_sections * self.n_configs)

    @property
    def efforts(self) -> slice:
        """The effort part of ``x``."""
        return slice(self.path.stop, self.size)

    @property
    def size(self) -> int:
        return 3 * self.n_sections * self.n_configs + self.nx * self.n_efforts

    def z_of(self, x: np.ndarray) -> np.ndarray:
        """``(n_configs, n, 3)``: the scaled configurations of ``x``."""
        return np.asarray(x)[self.path].reshape(self.n_configs, self.n_sections, 3)

    def e_of(self, x: np.ndarray) -> np.ndarray:
        """``(n_efforts, nx)``: the scaled efforts of ``x``."""
        return np.asarray(x)[self.efforts].reshape(self.n_efforts, self.nx)

    def pack(self, z: np.ndarray, e: np.ndarray) -> np.ndarray:
        """``x`` of scaled configurations ``z`` ``(n_configs, n, 3)`` (or anything of that
        many entries, row-major) and efforts ``e`` (``n_efforts nx`` entries)."""
        return np.concatenate([np.ravel(z), np.ravel(e)])


#: The parts of the parameter vector, in its order.
PARAMETER_FIELDS = ("start", "clearance", "slots", "obstacles", "goal", "step", "travel",
                    "margin_scale")


@dataclass(frozen=True)
class ParameterLayout:
    """The parameter vector ``p`` of a built NLP, part by part (:data:`PARAMETER_FIELDS`):

    * ``start`` ``(3n,)``: the start's scaled configuration, row-major;
    * ``clearance`` (1) [m]: what every clearance row keeps beyond its sample's need;
    * ``slots`` (``n_slots``): the obstacle slots' parameters, configuration-major
      (:mod:`planner.nlp.slots`; none for an NLP without slots);
    * ``obstacles`` (``n_obstacles``): the dedicated primitives' shape parameters
      (:func:`planner.nlp.distance.shape_params` each);
    * ``goal`` (``n_goal``, :data:`N_REACH_PARAMS` or :data:`N_WRAP_PARAMS`);
    * ``step`` (1): the bound on the normalised step between waypoints (trajectory);
    * ``travel`` (1) [m]: the bound on every backbone sample's step (trajectory);
    * ``margin_scale`` (1): the scale ``mu`` of the sample margins.
    """

    n_sections: int
    n_slots: int
    n_obstacles: int
    n_goal: int

    def sizes(self) -> dict[str, int]:
        """Every part's length, in the vector's order."""
        return {"start": 3 * self.n_sections, "clearance": 1, "slots": self.n_slots,
                "obstacles": self.n_obstacles, "goal": self.n_goal, "step": 1, "travel": 1,
                "margin_scale": 1}

    def part(self, name: str) -> slice:
        """Where part ``name`` lies in ``p``."""
        start = 0
        for field_name, n in self.sizes().items():
            if field_name == name:
                return slice(start, start + n)
            start += n
        raise KeyError(name)

    @property
    def size(self) -> int:
        return sum(self.sizes().values())

    @property
    def start(self) -> slice:
        return self.part("start")

    @property
    def clearance(self) -> slice:
        return self.part("clearance")

    @property
    def slots(self) -> slice:
        return self.part("slots")

    @property
    def obstacles(self) -> slice:
        return self.part("obstacles")

    @property
    def goal(self) -> slice:
        return self.part("goal")

    @property
    def step(self) -> slice:
        return self.part("step")

    @property
    def travel(self) -> slice:
        return self.part("travel")

    @property
    def margin_scale(self) -> slice:
        return self.part("margin_scale")

    def pack(self, **parts: Any) -> np.ndarray:
        """``p`` of every part of :data:`PARAMETER_FIELDS` (arrays of their sizes, or
        numbers for the one-entry parts).

        Raises:
            ValueError: a part missing, unknown or of the wrong size."""
        if set(parts) != set(PARAMETER_FIELDS):
            raise ValueError(f"parameter parts {sorted(parts)}, want {PARAMETER_FIELDS}")
        p = np.empty(self.size)
        for name in PARAMETER_FIELDS:
            value = np.ravel(np.asarray(parts[name], float))
            where = self.part(name)
            if value.size != where.stop - where.start:
                raise ValueError(f"{value.size} {name} parameters, want "
                                 f"{where.stop - where.start}")
            p[where] = value
        return p

    def replace(self, p: np.ndarray, **parts: Any) -> np.ndarray:
        """A copy of ``p`` with the given parts replaced (as in :meth:`pack`)."""
        out = np.array(p, float)
        for name, value in parts.items():
            out[self.part(name)] = value
        return out


def slot_configs(path: np.ndarray) -> np.ndarray:
    """``(2K - 2, n, 3)``: the configurations of a trajectory ``path`` ``(K, n, 3)`` that
    have slots, in the trajectory NLP's order: waypoints ``1 .. K-2``, the midpoints of
    every segment, the final waypoint."""
    path = np.asarray(path, float)
    return np.concatenate([path[1:-1], 0.5 * (path[:-1] + path[1:]), path[-1:]])
