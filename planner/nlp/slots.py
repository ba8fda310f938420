"""Obstacle slots: which primitives each backbone sample of the NLPs is kept clear of.

Rather than one clearance row for every (sample, obstacle) pair, each backbone sample
``j`` of each configuration gets ``S`` rows, one per *slot*, and a slot holds the
kind-generic parameters (:func:`planner.nlp.distance.generic_params`) of one of the ``S``
primitives nearest that sample in a reference configuration (the guess). A built solver
then serves every scene of a robot whatever its obstacles' number and kinds, and its rows
no longer grow with the obstacles (``S`` rows per sample instead of one per obstacle: a
smaller NLP and cheaper iterations in a cluttered scene).

A sample whose nearest obstacles change as the optimiser moves it can come too close to
one outside its slots: :func:`uncovered` finds that at the solution, and the caller
solves again with the slots taken there (:func:`assign`). verify judges every path
against every obstacle regardless.

A mesh's convex pieces (boxes, :func:`planner.nlp.keys.nlp_obstacles`) are primitives
here like any other; a wrap goal's object keeps rows of its own (:mod:`planner.nlp.keys`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.geometry.primitives import Primitives, point_distances
from planner.geometry.shapes import Shape
from planner.nlp.distance import N_GENERIC_PARAMS, generic_params


@dataclass(frozen=True)
class Slots:
    """The slot assignment of ``C`` configurations of ``M`` samples each.

    ``index``: ``(C, M, S)`` obstacle indices (into the slotted shapes), nearest first;
    ``params``: ``(C, M S 17)`` their kind-generic parameters, sample-major then slot
    (one column of the NLP's per-configuration input each)."""

    index: np.ndarray
    params: np.ndarray

    @property
    def count(self) -> int:
        return self.index.shape[2]


@functools.lru_cache(maxsize=32)
def _prepared(shapes: tuple[Shape, ...]) -> tuple[Primitives, np.ndarray]:
    """``shapes`` as arrays (:class:`~planner.geometry.primitives.Primitives`) and their
    kind-generic parameters ``(n_shapes, 17)``, kept for the last few sets of shapes: a
    plan assigns the slots of the same obstacles at every IK start and every solve."""
    table = (np.stack([generic_params(s) for s in shapes]) if shapes
             else np.zeros((0, N_GENERIC_PARAMS)))
    table.flags.writeable = False
    return Primitives.of(shapes), table


def distances(shapes: Sequence[Shape], points: np.ndarray) -> np.ndarray:
    """``(n_shapes, ...)``: the exact signed distance [m] of every point ``(..., 3)`` to
    every shape (primitives), in one vectorised call
    (:func:`~planner.geometry.primitives.point_distances`)."""
    pts = np.asarray(points, float)
    if not shapes:
        return np.zeros((0, *pts.shape[:-1]))
    prims, _ = _prepared(tuple(shapes))
    by_column = point_distances(prims, pts.reshape(-1, 3))  # (P, n) in the arrays' order
    out = np.empty((len(shapes), by_column.shape[0]))
    out[prims.source] = by_column.T
    return out.reshape(len(shapes), *pts.shape[:-1])


def assign(shapes: Sequence[Shape], points: np.ndarray, count: int) -> Slots:
    """The ``count`` shapes nearest each point of ``points`` ``(C, M, 3)`` [m] (ties to the
    lower index; ``count <= len(shapes)``)."""
    if count > len(shapes):
        raise ValueError(f"{count} slots for {len(shapes)} obstacles")
    C, M = points.shape[:2]
    D = distances(shapes, points)  # (n, C, M)
    index = np.argsort(D, axis=0, kind="stable")[:count].transpose(1, 2, 0)  # (C, M, S)
    table = _prepared(tuple(shapes))[1] if shapes else np.zeros((0, N_GENERIC_PARAMS))
    return Slots(index, table[index].reshape(C, M * count * N_GENERIC_PARAMS))


def uncovered(shapes: Sequence[Shape], points: np.ndarray, slots: Slots,
              need: np.ndarray) -> bool:
    """True when some point of ``points`` ``(C, M, 3)`` lies closer than ``need`` ``(M,)``
    [m] to a shape that is not in its slots (the slotted rows did not see it)."""
    if slots.count == len(shapes):
        return False
    D = distances(shapes, points)  # (n, C, M)
    seen = np.zeros(D.shape, bool)
    C, M, _ = slots.index.shape
    c, m = np.meshgrid(np.arange(C), np.arange(M), indexing="ij")
    for s in range(slots.count):
        seen[slots.index[:, :, s], c, m] = True
    return bool(((D < need[None, None, :]) & ~seen).any())
