"""OMPL's view of a continuum arm: the normalised state space, the edge resolution and the
state validity test of :mod:`planner.guesses.ompl_guess` (see its docstring for why each is
as it is). Nothing here imports OMPL.
"""

from __future__ import annotations

import math

import numpy as np

from kinematics import Statics
from kinematics.robot import Robot
from planner.geometry.capsules import DEFAULT_TOLERANCE, ArmCapsules, arm_capsules
from planner.geometry.motion import displacement_bound
from planner.geometry.world import ArmObjects
from planner.scene.model import Scene, WrapGoal
from planner.verification import VerifyOptions, Worlds

__all__ = ["Validity", "edge_resolution", "from_normalised", "to_normalised"]


def _scales(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """``(offset, scale)`` ``(n_sections, 3)``: ``q = offset + scale * u`` [m, 1/m]."""
    offset, scale = [], []
    for sec in robot.sections:
        s_min, s_max = sec.length
        k = 2.0 / sec.diameter * (s_max - s_min) / (s_max + s_min)
        offset.append((s_min, 0.0, 0.0))
        scale.append((s_max - s_min, k, k))
    return np.array(offset, dtype=float), np.array(scale, dtype=float)


def to_normalised(robot: Robot, q: np.ndarray) -> np.ndarray:
    """``(3 n,)`` normalised coordinates of configuration ``q`` ``(n_sections, 3)``."""
    offset, scale = _scales(robot)
    return ((np.asarray(q, dtype=float) - offset) / scale).ravel()


def from_normalised(robot: Robot, u: np.ndarray) -> np.ndarray:
    """Configuration ``(n_sections, 3)`` [m, 1/m] of normalised coordinates ``u`` ``(3 n,)``."""
    offset, scale = _scales(robot)
    return offset + scale * np.asarray(u, dtype=float).reshape(offset.shape)


def edge_resolution(robot: Robot, clearance: float, configs: list[np.ndarray]) -> float:
    """Normalised step ``L`` between checked states on an edge (see the module docstring).

    ``configs``: configurations ``(n_sections, 3)`` where the tip speed is sampled.
    """
    _, scale = _scales(robot)
    gain = 0.0
    for q in configs:
        J = np.asarray(robot.jacobian(q), dtype=float)[:3] * scale.ravel()[None, :]
        gain = max(gain, float(np.linalg.norm(J, 2)))
    clearance = clearance if clearance > 0.0 else 5e-3
    return clearance / (2.0 * max(gain, 1e-6))


# ---- validity ----

class Validity:
    """The state-validity test of this module, usable outside OMPL.

    ``__call__(q)`` takes ``(n_sections, 3)`` [m, 1/m] and returns a Python bool;
    :meth:`reasons` says why a configuration is invalid (empty when valid).

    The clearance test remembers the last :attr:`REMEMBERED` configurations it found clear,
    each with its spare distance ``room = D - clearance - sigma`` (``D`` the capsule
    chain's distance, ``sigma`` the chain's largest radius inflation). A configuration
    that :func:`~planner.geometry.motion.displacement_bound` puts within ``room`` of one of
    them keeps the
    clearance (the body moves at most that far, and the chain hugs the body within
    ``sigma``), so FCL is not asked. Statics use :meth:`Statics.batch` (closed form where it
    applies; the same verdict as :meth:`Statics.min_efforts`).
    """

    #: Clear configurations remembered for the displacement test.
    REMEMBERED = 16

    def __init__(self, scene: Scene, clearance: float | None = None):
        self.robot = scene.robot
        self.clearance = scene.planner.clearance if clearance is None else float(clearance)
        # verify's worlds: the obstacles, and a wrap goal's object apart (its wrapping
        # sections may touch it)
        worlds = Worlds.of(scene)
        self.world, self.wrapped = worlds.main, worlds.wrapped
        goal = scene.goal
        self.wrapping = (frozenset(k - 1 for k in goal.sections)
                         if isinstance(goal, WrapGoal) else frozenset())
        robot = scene.robot
        self.statics = (Statics(robot, scene.gravity, scene.payload_mass)
                        if all(sec.stiffness is not None for sec in robot.sections) else None)
        self.checks = 0
        self.fcl_queries = 0
        self._arm, self._arm_wrapped = ArmObjects(), ArmObjects()
        self._clear = np.zeros((0, robot.n_sections, 3))
        self._room = np.zeros(0)

    def _keeps_clearance(self, q: np.ndarray) -> str | None:
        """Why ``q`` is closer than the clearance to an obstacle (or, wrapping sections,
        inside the wrapped object), None when it is not."""
        if len(self._room) and np.any(
                displacement_bound(self.robot, self._clear, q) <= self._room):
            return None
        self.fcl_queries += 1
        caps = arm_capsules(self.robot, q)
        room = math.inf
        if len(self.world):
            c = self.world.capsule_clearance(caps, refine=False, depth=False, arm=self._arm)
            if c.distance < self.clearance:
                return (f"distance {c.distance:.4g} m to {c.obstacle} is below the clearance "
                        f"{self.clearance:.4g} m")
            room = c.distance - self.clearance - DEFAULT_TOLERANCE
        if self.wrapped is not None:
            why, wrap_room = self._wrapped_clearance(caps)
            if why is not None:
                return why
            room = min(room, wrap_room)
        if room > 0.0 and self.REMEMBERED > 0:
            self._clear = np.concatenate([self._clear, q[None]])[-self.REMEMBERED:]
            self._room = np.append(self._room, room)[-self.REMEMBERED:]
        return None

    def _wrapped_clearance(self, caps: ArmCapsules) -> tuple[str | None, float]:
        """The wrapped object, as :func:`planner.verification.judge.verify` sees it: the other
        sections keep ``clearance (1 - clearance_slack)`` of :class:`VerifyOptions`, the
        wrapping ones may touch; the chain, up to :data:`DEFAULT_TOLERANCE` thicker than
        the body, may come that much nearer (the IK's goals, at the junction of a wrapping
        section with the section before it, are that near). Returns (why not, room):
        ``room`` [m] is how far the body may move and still pass (the displacement test:
        each distance less what it needs and the inflation)."""
        n = self.robot.n_sections
        required = VerifyOptions().required(self.clearance)
        room = math.inf
        for k, lazy in enumerate(self.wrapped.section_clearances(caps, range(n),
                                                                 arm=self._arm_wrapped)):
            touch = k in self.wrapping
            need = (0.0 if touch else required) - DEFAULT_TOLERANCE
            d = lazy.lower if lazy.lower >= need else lazy.exact().distance
            if d < need:
                what = ("inside" if touch else "below the clearance from")
                return (f"section {k + 1} is {what} the wrapped {lazy.exact().obstacle} "
                        f"(distance {d:.4g} m)"), 0.0
            room = min(room, d - need - DEFAULT_TOLERANCE)
        return None, room

    def reasons(self, q: np.ndarray) -> list[str]:
        """Every reason ``q`` ``(n_sections, 3)`` is invalid, cheapest test first (stops at
        the first failing test)."""
        self.checks += 1
        q = np.asarray(q, dtype=float)
        problems = self.robot.limit_violations(q)
        if problems:
            return problems
        if len(self.world) or self.wrapped is not None:
            why = self._keeps_clearance(q)
            if why is not None:
                return [why]
        if self.statics is not None:
            res = self.statics.batch(q[None])[0]
            if not res.feasible:
                return ["statics: " + "; ".join(res.violations)]
        return []

    def __call__(self, q: np.ndarray) -> bool:
        return not self.reasons(q)


