"""What the collision world's queries return: overlaps, clearances and deferred clearances.

All results are immutable; witness points are read-only ``(3,)`` arrays in the world frame
[m]. :data:`Pair` is the internal per-pair record the queries compare and combine.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Clearance",
    "CollisionCheck",
    "LazyClearance",
    "Overlap",
    "OverlapKind",
    "Pair",
    "empty_clearance",
    "make_clearance",
    "pair_order",
]


class OverlapKind(enum.StrEnum):
    """How a capsule meets an obstacle: crossing its surface, or wholly inside a mesh."""

    SURFACE = "surface"
    CONTAINED = "contained"


@dataclass(frozen=True)
class Overlap:
    """Capsule ``capsule`` of section ``section`` (0-based) overlaps obstacle ``obstacle``."""

    obstacle: str
    section: int
    capsule: int
    kind: OverlapKind


@dataclass(frozen=True)
class CollisionCheck:
    """Every overlapping (capsule, obstacle) pair; true when there is any.

    ``max_inflation`` [m] is the capsule chain's radius inflation (its conservatism).
    """

    overlaps: tuple[Overlap, ...]
    max_inflation: float

    def __bool__(self) -> bool:
        return bool(self.overlaps)

    @property
    def colliding(self) -> bool:
        return bool(self.overlaps)

    @property
    def obstacles(self) -> tuple[str, ...]:
        """Names of the obstacles hit, sorted."""
        return tuple(sorted({o.obstacle for o in self.overlaps}))

    @property
    def sections(self) -> tuple[int, ...]:
        """0-based indices of the sections that hit something, sorted."""
        return tuple(sorted({o.section for o in self.overlaps}))


@dataclass(frozen=True)
class Clearance:
    """Smallest signed distance between the arm's capsules and the world.

    Attributes:
        distance: [m]; negative when overlapping (minus the penetration depth), ``inf``
            for an empty world.
        obstacle, section, capsule: the nearest (or deepest) pair; None for an empty world.
        point_arm, point_obstacle: ``(3,)`` world witness points [m]:
            ``|point_arm - point_obstacle| = |distance|``; when overlapping, translating the
            arm by ``point_obstacle - point_arm`` separates the pair.
        max_inflation: the chain's radius inflation [m]; the distance to the true tube lies
            in ``[distance, distance + 2 max_inflation]`` (for separated shapes).
    """

    distance: float
    obstacle: str | None
    section: int | None
    capsule: int | None
    point_arm: np.ndarray = field(compare=False)
    point_obstacle: np.ndarray = field(compare=False)
    max_inflation: float = 0.0

    @property
    def in_collision(self) -> bool:
        return self.distance < 0.0

    @property
    def penetration_depth(self) -> float:
        """``max(0, -distance)`` [m]."""
        return max(0.0, -self.distance)

    @property
    def distance_slack(self) -> float:
        """``2 * max_inflation`` [m]: the most the capsules can underestimate the distance."""
        return 2.0 * self.max_inflation


def make_clearance(d: float, obstacle: str | None, section: int | None, capsule: int | None,
                   p_arm: np.ndarray, p_obs: np.ndarray, inflation: float) -> Clearance:
    """A :class:`Clearance` holding read-only float copies of the witness points."""
    p_arm, p_obs = np.array(p_arm, float), np.array(p_obs, float)
    p_arm.flags.writeable = p_obs.flags.writeable = False
    return Clearance(float(d), obstacle, section, capsule, p_arm, p_obs, inflation)


def empty_clearance(max_inflation: float) -> Clearance:
    """The clearance of an empty world (or chain): ``inf``, no pair, NaN witnesses."""
    nan = np.full(3, np.nan)
    return make_clearance(math.inf, None, None, None, nan, nan, max_inflation)


#: A pair's result: (signed distance [m], capsule, obstacle, arm witness, obstacle witness).
Pair = tuple[float, int, int, np.ndarray, np.ndarray]


def pair_order(pair: Pair) -> tuple[float, int, int]:
    """Sort key of pair results: distance, then (capsule, obstacle), so that the nearest
    pair does not depend on the order in which the pairs were visited."""
    return pair[0], pair[1], pair[2]


class LazyClearance:
    """A clearance whose exact refinement is deferred (:meth:`CollisionWorld.lazy_clearance`).

    ``lower`` [m] is a lower bound on the refined distance; :meth:`exact` computes (once)
    and returns the refined :class:`Clearance`, the same as ``capsule_clearance``.
    """

    __slots__ = ("_compute", "_exact", "lower")

    def __init__(self, lower: float, compute) -> None:
        self.lower = float(lower)
        self._compute, self._exact = compute, None

    @classmethod
    def final(cls, clearance: Clearance) -> LazyClearance:
        lazy = cls(clearance.distance, None)
        lazy._exact = clearance
        return lazy

    @property
    def resolved(self) -> bool:
        return self._exact is not None

    def exact(self) -> Clearance:
        if self._exact is None:
            self._exact = self._compute()
            self._compute = None
            self.lower = self._exact.distance
        return self._exact
