"""Compiling a batch's shared problem structures before its runs (``tentacle bench
--warmup``).

A structure (:mod:`planner.nlp.structure`) shared by several of a batch's problems is
compiled once, up front, so that every run of it loads machine code instead of building
(the situation of a user whose robot is already in the cache); structures of one problem
only are left to the virtual machine, as a user's first plan of a new scene would be. A
wrap's axis is a parameter and the NLPs see meshes as their convex pieces, so wrap and
mesh scenes share structures as other scenes do; a wrap goal's mesh object (its distance
field is part of the key) is never compiled as a structure.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from planner.geometry.convex import PieceStore
from planner.nlp import PlannerWorkspace, SolverOptions
from planner.nlp.keys import problem_key
from planner.nlp.options import CostWeights
from planner.nlp.structure import structure_digest
from planner.scene.model import Scene, load_scene

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Warmup:
    """What :func:`warm_shared` compiled: ``structures`` (trajectory structures shared by
    at least two problems), ``scenes`` warmed (one per such structure) and ``seconds``."""

    structures: int
    scenes: int
    seconds: float


def _digest(scene: Scene, options: SolverOptions, store: PieceStore) -> str | None:
    """The trajectory structure of ``scene``'s plans (meshes' pieces from ``store``), None
    where its key holds a mesh field (a wrap goal's mesh object: never compiled as a
    structure)."""
    key = problem_key(scene, scene.planner.waypoints, options.obstacle_slots, store)
    if key.meshes:
        return None
    return structure_digest("trajectory", key, options, CostWeights())


def warm_shared(files: Iterable[str | Path], min_share: int = 2) -> Warmup:
    """Compile (or find compiled) the solvers of one scene per trajectory structure that
    at least ``min_share`` of ``files`` share: its IK, its trajectory NLP and the pushed
    line's waypoint IK, into the cache directory.

    Raises:
        planner.nlp.compiled.CompileError: the compiler is missing or failed.
    """
    from planner.bench.baselines import warm

    t0 = time.perf_counter()
    options = SolverOptions(compile_derivatives=True)
    workspace = PlannerWorkspace(options)
    first: dict[str, Scene] = {}
    count: Counter[str] = Counter()
    for file in dict.fromkeys(str(f) for f in files):
        scene = load_scene(file)
        digest = _digest(scene, options, workspace.pieces)
        if digest is not None:
            count[digest] += 1
            first.setdefault(digest, scene)
    shared = [d for d, n in count.items() if n >= min_share]
    for digest in shared:
        logger.info("warming structure %s (%d problems)", digest, count[digest])
        warm(first[digest], workspace, ("ik", "trajectory", "pushed"))
    return Warmup(len(shared), len(shared), time.perf_counter() - t0)
