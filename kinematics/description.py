"""The immutable robot description: what the ``robot:`` block of a scene says.

:class:`RobotDescription` holds the sections (SI units, radians inside) and the base pose,
reads them from scene format v1 and forwards to the pure functions of this package
(kinematics, actuator lengths, limits). It imports no workspace: the statics
(:mod:`kinematics.statics`) and the CasADi functions (:mod:`kinematics.functions`) take a
description, and :class:`kinematics.robot.Robot`, the description with the conveniences
that build those workspaces, sits above all three: neither workspace imports the robot
back.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Self

import numpy as np

from kinematics.actuators import actuator_angles
from kinematics.arc import polar_from_xy, xy_from_polar
from kinematics.chain import (
    backbone,
    n_sections_of,
    section_frames,
    section_params,
    tip_transform,
)
from kinematics.limits import material_constraints_xy
from kinematics.routing import Route, SectionActuators, route_lengths, untangle
from kinematics.spec import Reader, SpecError, pose_from, read_interval

#: Speed [m/s] of an actuator whose section gives no ``actuation.speed`` (the scene
#: format's default, whatever the scene's length unit).
DEFAULT_SPEED = 0.05


class ActuationKind(enum.StrEnum):
    """How a section is driven: cables that only pull, or chambers that only push."""

    CABLES = "cables"
    CHAMBERS = "chambers"


@dataclass(frozen=True)
class Actuation:
    """A section's actuators: ``count`` of them at radius ``offset`` [m], pattern rotated by
    ``angle`` [rad]; ``segments`` straight cable segments (guides + 1) or None (continuous).

    Cables carry ``tension`` bounds [N]; chambers ``pressure`` bounds [Pa] and ``area``
    [m^2]. ``length`` [m] optionally bounds each actuator's length. ``speed`` [m/s]
    optionally bounds how fast each actuator's length may change (used to time a path,
    :func:`planner.output.trajectory.time_parameterise`); None means :data:`DEFAULT_SPEED`.
    """

    kind: ActuationKind
    count: int
    offset: float
    angle: float = 0.0
    segments: int | None = None
    tension: tuple[float, float] | None = None
    pressure: tuple[float, float] | None = None
    area: float | None = None
    length: tuple[float, float] | None = None
    speed: float | None = None

    @property
    def angles(self) -> np.ndarray:
        """``(count,)`` actuator angles psi [rad]."""
        return actuator_angles(self.count, self.angle)


@dataclass(frozen=True)
class Stiffness:
    """Linear elastic backbone: bending ``EI`` [N m^2], axial ``k`` [N/m], rest length [m]."""

    bending: float
    axial: float
    rest_length: float


@dataclass(frozen=True)
class CentralChamber:
    """An optional central pressure chamber: pressure bounds [Pa], piston area [m^2]."""

    pressure: tuple[float, float]
    area: float


@dataclass(frozen=True)
class Section:
    """One constant-curvature section: material length limits ``length = (s_min, s_max)``
    [m] (the seed's ``s_l, s_m``), outer ``diameter`` [m], actuation, optional stiffness,
    central chamber and distributed ``mass`` [kg]."""

    length: tuple[float, float]
    diameter: float
    actuation: Actuation
    stiffness: Stiffness | None = None
    chamber: CentralChamber | None = None
    mass: float = 0.0


@dataclass(frozen=True)
class RobotDescription:
    """A multi-section continuum robot, proximal section first: its data and the pure
    functions of it (no solver; :class:`kinematics.robot.Robot` adds those).

    ``base_pose`` is ``T_world_base`` as a flat tuple of 16 numbers (row-major) so the
    description stays hashable; :attr:`T_world_base` returns it as a ``(4, 4)`` array.
    """

    sections: tuple[Section, ...]
    base_pose: tuple[float, ...] = tuple(float(v) for v in np.eye(4).ravel())

    # ---- construction ----
    @classmethod
    def from_dict(cls, block: Any, *, length_scale: float = 1.0, path: tuple = ("robot",)) -> Self:
        """Build from the ``robot:`` mapping of scene format v1 (angles in degrees).

        Args:
            block: the parsed mapping. length_scale: metres per length unit of the block
                (0.01 for a scene in cm). path: field path prefix used in error messages.

        Raises:
            SpecError: naming the field path, for any unknown key, wrong type or bad value.
        """
        r = Reader(block, path, ("base", "sections"))
        base = r.child("base", required=False, allowed=("position", "rpy", "quaternion"))
        T = np.eye(4) if base is None else pose_from(base, length_scale=length_scale)
        raw_sections = r.raw("sections")
        if not isinstance(raw_sections, list) or not raw_sections:
            raise SpecError((*path, "sections"), "must be a non-empty list of sections")
        sections = tuple(
            _read_section(Reader(sec, (*path, "sections", i), _SECTION_KEYS), length_scale)
            for i, sec in enumerate(raw_sections)
        )
        r.done()
        return cls(sections=sections, base_pose=tuple(float(v) for v in T.ravel()))

    # ---- structure ----
    @property
    def T_world_base(self) -> np.ndarray:
        """``(4, 4)`` base pose in the world."""
        return np.array(self.base_pose, dtype=float).reshape(4, 4)

    @property
    def n_sections(self) -> int:
        return len(self.sections)

    @property
    def max_length(self) -> float:
        """The arm's greatest length [m]: every section at its maximum length."""
        return float(sum(sec.length[1] for sec in self.sections))

    @cached_property
    def routes(self) -> tuple[Route, ...]:
        """Every actuator's path, section by section, actuators in pattern order."""
        routes = []
        for k, sec in enumerate(self.sections):
            first = 0 if sec.actuation.kind is ActuationKind.CABLES else k
            routes.extend(Route(first, k, float(psi), sec.actuation.offset)
                          for psi in sec.actuation.angles)
        return tuple(routes)

    @property
    def n_actuators(self) -> int:
        return len(self.routes)

    @cached_property
    def actuator_sections(self) -> tuple[SectionActuators, ...]:
        """Per section, the indices of the actuators that end in it (for the untangle)."""
        out, start = [], 0
        for sec in self.sections:
            a = sec.actuation
            out.append(SectionActuators(tuple(range(start, start + a.count)), a.offset,
                                        a.angle, a.segments))
            start += a.count
        return tuple(out)

    @property
    def segments(self) -> tuple[int | None, ...]:
        return tuple(sec.actuation.segments for sec in self.sections)

    def actuator_names(self) -> list[str]:
        """Human names, e.g. ``"section 2 cable 3"``, in actuator order."""
        return [f"section {k + 1} {sec.actuation.kind.value[:-1]} {i + 1}"
                for k, sec in enumerate(self.sections) for i in range(sec.actuation.count)]

    # ---- configurations ----
    def config_from_polar(self, arcs: Any) -> np.ndarray:
        """``(n, 3)`` rows ``(s [m], kappa [1/m], phi [rad])`` -> configuration ``(n, 3)``."""
        arcs = np.asarray(arcs, dtype=float)
        return np.stack(np.broadcast_arrays(*xy_from_polar(arcs[..., 0], arcs[..., 1],
                                                           arcs[..., 2])), axis=-1)

    @staticmethod
    def polar_from_config(q: Any) -> np.ndarray:
        """Configuration ``(..., n, 3)`` -> rows ``(s, kappa, phi [rad])``."""
        q = np.asarray(q, dtype=float)
        return np.stack(np.broadcast_arrays(*polar_from_xy(q[..., 0], q[..., 1], q[..., 2])),
                        axis=-1)

    def check_config(self, q: Any) -> None:
        """Raise ValueError unless ``q`` has this robot's ``(..., n_sections, 3)`` shape."""
        n = n_sections_of(q)
        if n != self.n_sections:
            raise ValueError(f"configuration has {n} sections, robot has {self.n_sections}")

    # ---- kinematics ----
    def section_frames(self, q: Any) -> list[Any]:
        """World frames of the base and of every section tip (see ``chain.section_frames``)."""
        self.check_config(q)
        return section_frames(q, self.T_world_base)

    def tip_transform(self, q: Any) -> Any:
        """``T_world_tip``: ``(..., 4, 4)`` NumPy, or 4x4 CasADi for a symbolic ``q``."""
        self.check_config(q)
        return tip_transform(q, self.T_world_base)

    def backbone(self, q: Any, points_per_section: int = 10) -> tuple[Any, Any]:
        """Backbone points [m] and unit tangents, ``(..., n_sections, m, 3)`` each (NumPy) or
        ``(n_sections m) x 3`` CasADi matrices."""
        self.check_config(q)
        return backbone(q, self.T_world_base, points_per_section)

    # ---- actuator space ----
    def actuator_lengths(self, q: Any) -> Any:
        """Every actuator's length [m], ``(..., n_actuators)`` (NumPy) or a CasADi column."""
        self.check_config(q)
        return route_lengths(q, self.routes, self.segments)

    def config_from_lengths(self, lengths: Any) -> np.ndarray:
        """Configuration ``(..., n_sections, 3)`` from every actuator length (the untangle)."""
        lengths = np.asarray(lengths, dtype=float)
        if lengths.shape[-1] != self.n_actuators:
            raise ValueError(f"expected {self.n_actuators} lengths, got {lengths.shape[-1]}")
        return untangle(lengths, self.routes, self.actuator_sections)

    # ---- limits ----
    def material_constraints(self, q: Any) -> list[Any]:
        """Smooth ``g <= 0`` material-limit inequalities (4 per section, eqs. 2-4)."""
        self.check_config(q)
        out: list[Any] = []
        for k, sec in enumerate(self.sections):
            s, kx, ky = section_params(q, k)
            out.extend(material_constraints_xy(s, kx, ky, *sec.length, sec.diameter))
        return out

    def actuator_length_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, ``(n_actuators,)`` each [m]: per-actuator length limits (+-inf where
        a section gives none)."""
        lo, hi = [], []
        for sec in self.sections:
            a = sec.actuation
            bounds = a.length if a.length is not None else (-np.inf, np.inf)
            lo += [bounds[0]] * a.count
            hi += [bounds[1]] * a.count
        return np.array(lo), np.array(hi)

    def limit_excess(self, q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """How far ``q`` ``(..., n_sections, 3)`` exceeds each limit [m] (> 0: violated).

        Returns ``(outer, inner, lengths)``: ``outer`` ``(..., n_sections)`` = outer fibre
        minus ``length.max`` (eq. 2), ``inner`` = ``length.min`` minus inner fibre (eq. 3),
        ``lengths`` ``(..., n_actuators)`` = distance of each actuator length outside its
        bounds (0 inside). Batched over leading axes; the one formula behind
        :meth:`limit_violations`.
        """
        q = np.asarray(q, dtype=float)
        self.check_config(q)
        return self._excess(q, np.asarray(self.actuator_lengths(q)))

    def _excess(self, q: np.ndarray, lengths: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`limit_excess` from the actuator ``lengths`` of ``q``, already computed."""
        s = q[..., 0]
        kappa = np.hypot(q[..., 1], q[..., 2])
        half_d = np.array([sec.diameter / 2 for sec in self.sections])
        s_min = np.array([sec.length[0] for sec in self.sections])
        s_max = np.array([sec.length[1] for sec in self.sections])
        outer = s * (1 + kappa * half_d) - s_max
        inner = s_min - s * (1 - kappa * half_d)
        lo, hi = self.actuator_length_bounds()
        beyond = np.maximum(lo - lengths, lengths - hi)
        return outer, inner, np.where(np.isnan(lengths), np.inf, np.maximum(beyond, 0.0))

    def limit_violations(self, q: Any, tol: float = 1e-9) -> list[str]:
        """Human descriptions of every material or actuator-length limit that ``q``
        ``(n_sections, 3)`` violates by more than ``tol`` [m]; empty when inside."""
        q = np.asarray(q, dtype=float)
        self.check_config(q)
        lengths = np.asarray(self.actuator_lengths(q))
        outer, inner, beyond = self._excess(q, lengths)
        if not (np.any(outer > tol) or np.any(inner > tol) or np.any(beyond > tol)):
            return []
        problems = []
        for k, sec in enumerate(self.sections):
            s_min, s_max = sec.length
            if outer[k] > tol:
                problems.append(f"section {k + 1}: outer fibre {outer[k] + s_max:.6g} m "
                                f"exceeds length.max {s_max:.6g} m (eq. 2)")
            if inner[k] > tol:
                problems.append(f"section {k + 1}: inner fibre {s_min - inner[k]:.6g} m is "
                                f"below length.min {s_min:.6g} m (eq. 3)")
        lo, hi = self.actuator_length_bounds()
        for name, l, a, b, x in zip(self.actuator_names(), lengths, lo, hi, beyond,
                                    strict=True):
            if x > tol:
                problems.append(f"{name}: length {l:.6g} m outside [{a:.6g}, {b:.6g}] m")
        return problems


_SECTION_KEYS = ("length", "diameter", "actuation", "stiffness", "pressure", "mass")
_ACTUATION_KEYS = ("kind", "count", "offset", "angle", "guides", "tension", "pressure", "length",
                   "speed")
_PRESSURE_KEYS = ("min", "max", "area")


def _read_section(r: Reader, length_scale: float) -> Section:
    length = read_interval(r, "length", scale=length_scale, positive=True)
    diameter = r.number("diameter", positive=True, scale=length_scale)
    actuation = _read_actuation(r.child("actuation", allowed=_ACTUATION_KEYS), length_scale,
                                diameter)
    stiffness = None
    st = r.child("stiffness", required=False, allowed=("bending", "axial", "rest_length"))
    if st is not None:
        stiffness = Stiffness(
            bending=st.number("bending", positive=True),
            axial=st.number("axial", positive=True),
            rest_length=st.number("rest_length", positive=True, scale=length_scale),
        )
        st.done()
    chamber = None
    pr = r.child("pressure", required=False, allowed=_PRESSURE_KEYS)
    if pr is not None:
        if actuation.kind is ActuationKind.CHAMBERS:
            raise SpecError(pr.path, "a chamber-driven section has no central chamber: give "
                            "pressure under actuation instead")
        chamber = _read_pressure(pr)
    mass = r.number("mass", 0.0, nonnegative=True)
    r.done()
    return Section(length=length, diameter=diameter, actuation=actuation,
                   stiffness=stiffness, chamber=chamber, mass=mass)


def _read_pressure(pr: Reader) -> CentralChamber:
    lo = pr.number("min", nonnegative=True)
    hi = pr.number("max", nonnegative=True)
    if hi < lo:
        raise SpecError((*pr.path, "max"), f"must be at least pressure.min ({lo:g})")
    area = pr.number("area", positive=True)
    pr.done()
    return CentralChamber(pressure=(lo, hi), area=area)


def _read_actuation(a: Reader, length_scale: float, diameter: float) -> Actuation:
    kind = ActuationKind(a.choice("kind", [k.value for k in ActuationKind]))
    count = a.integer("count")
    if count not in (3, 4):
        raise SpecError((*a.path, "count"), f"must be one of 3, 4, got {count}")
    offset = a.number("offset", positive=True, scale=length_scale)
    if offset > diameter / 2:
        raise SpecError((*a.path, "offset"), f"must be at most the section's radius "
                        f"diameter/2 ({diameter / 2 / length_scale:g})")
    angle = float(np.deg2rad(a.number("angle", 0.0)))
    guides = a.integer("guides", None, minimum=0)
    length = read_interval(a, "length", scale=length_scale, positive=True, required=False)
    speed = a.number("speed", None, positive=True, scale=length_scale)  # length unit per s
    tension = pressure = area = None
    if kind is ActuationKind.CABLES:
        tension = read_interval(a, "tension", nonnegative=True, strict=False)
    else:
        ch = _read_pressure(a.child("pressure", allowed=_PRESSURE_KEYS))
        pressure, area = ch.pressure, ch.area
    a.done()
    return Actuation(kind=kind, count=count, offset=offset, angle=angle,
                     segments=None if guides is None else guides + 1, tension=tension,
                     pressure=pressure, area=area, length=length, speed=speed)
