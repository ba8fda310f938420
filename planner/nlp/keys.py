"""What a built solver depends on: the scene's structure as a :class:`ProblemKey`, and how
the scene's obstacles are split between rows of their own and obstacle slots.

The NLPs (trajectory and IK) see a mesh obstacle as its convex pieces
(:mod:`planner.geometry.convex`: boxes whose union contains the mesh, kept per mesh
content in the cache directory's ``convex`` folder by a
:class:`~planner.geometry.convex.PieceStore`, :func:`piece_store`), in the mesh's place among
the scene's obstacles (:func:`nlp_obstacles`); only a wrap goal's object stays a mesh,
whose distance field is part of the key (:attr:`ProblemKey.meshes`). A mesh scene is then
a scene of primitives to the NLPs and shares their built solvers; verification and the
guesses use the real meshes.

Which obstacles have rows of their own (:func:`split_obstacles`): an NLP of a scene with no
more primitives than its slots (:attr:`planner.nlp.options.SolverOptions.obstacle_slots`
for the trajectory NLP, ``ik_slots`` for the IK; a wrap goal's object not counted) has rows
for every sample and every obstacle (typed distances). The NLPs of a more cluttered scene
keep only a wrap goal's object that way; every other primitive (the meshes' pieces too)
enters through *slots* (:mod:`planner.nlp.slots`): each sample of each configuration has
rows for the ``S`` primitives nearest it (on the guess; for the IK, where each solve
starts), as parameters of the kind-generic distance. That cuts the rows of a cluttered
scene by a large factor, and each IPOPT iteration with them, and one built solver then
serves every such scene of the robot.

The functions that see the NLPs' obstacles take the store of the meshes' pieces
(``store``): a workspace's (:class:`planner.nlp.workspace.PlannerWorkspace`) reads each
mesh's pieces once; None makes a store of the default cache directory for the call.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kinematics import Robot
from planner.geometry.convex import PieceStore
from planner.geometry.shapes import Mesh, Shape
from planner.nlp.compiled import cache_dir
from planner.nlp.distance import PRIMITIVE_KINDS, kind_of
from planner.scene.model import ReachGoal, Scene, WrapGoal


@dataclass(frozen=True)
class ProblemKey:
    """What a built solver depends on (its structure and everything baked into it)."""

    robot: Robot
    kinds: tuple[str, ...]  # of the obstacles with rows of their own (split_obstacles)
    meshes: tuple[str, ...]  # field_key of a wrap goal's mesh object; other meshes: pieces
    slots: int  # obstacle slots per sample (:mod:`planner.nlp.slots`)
    waypoints: int
    goal: tuple
    gravity: tuple[float, ...] | None
    payload_mass: float
    points: int


def _wrapped(scene: Scene) -> Shape | None:
    """``scene``'s wrap goal's object, or None for a reach goal."""
    return scene.obstacle(scene.goal.object) if isinstance(scene.goal, WrapGoal) else None


def piece_store(directory: str | os.PathLike[str] | None = None) -> PieceStore:
    """A store of meshes' convex pieces in the ``convex`` folder of ``directory`` (a
    :attr:`planner.nlp.options.SolverOptions.cache_dir`; None:
    :func:`planner.nlp.compiled.cache_dir`)."""
    return PieceStore((cache_dir() if directory is None else Path(directory)) / "convex")


def nlp_obstacles(scene: Scene, store: PieceStore | None = None) -> list[Shape]:
    """``scene``'s obstacles as the NLPs see them, in the scene's order: every mesh but a
    wrap goal's object replaced by its convex pieces (boxes named ``"<mesh>#<i>"``, from
    ``store``; None: :func:`piece_store` of the default cache directory)."""
    wrapped = _wrapped(scene)
    shapes: list[Shape] = []
    for o in scene.obstacles:
        if isinstance(o, Mesh) and o is not wrapped:
            store = piece_store() if store is None else store
            shapes.extend(store.boxes(o))
        else:
            shapes.append(o)
    return shapes


def _ordered(shapes: list[Shape]) -> list[Shape]:
    order = {kind: i for i, kind in enumerate((*PRIMITIVE_KINDS, "mesh"))}
    return sorted(shapes, key=lambda s: order[kind_of(s)])


def _slottable(shapes: list[Shape], wrapped: Shape | None) -> list[Shape]:
    return [o for o in shapes if not isinstance(o, Mesh) and o is not wrapped]


def _split(shapes: list[Shape], wrapped: Shape | None, slots: int
           ) -> tuple[list[Shape], list[Shape]]:
    """:func:`split_obstacles` of the NLPs' obstacles ``shapes``."""
    if slots == 0:
        return _ordered(shapes), []
    slotted = _slottable(shapes, wrapped)
    ids = {id(o) for o in slotted}
    return [o for o in _ordered(shapes) if id(o) not in ids], slotted


def ordered_obstacles(scene: Scene, store: PieceStore | None = None) -> list[Shape]:
    """The NLPs' obstacles (:func:`nlp_obstacles`, meshes' pieces from ``store``) in their
    order: primitives grouped by kind (stable: the scene's order within a kind), then a
    wrap goal's mesh."""
    return _ordered(nlp_obstacles(scene, store))


def slottable(scene: Scene, store: PieceStore | None = None) -> list[Shape]:
    """Every primitive of the NLPs (:func:`nlp_obstacles`: meshes as their pieces, from
    ``store``) but a wrap goal's object, in the scene's order."""
    return _slottable(nlp_obstacles(scene, store), _wrapped(scene))


def slot_count(scene: Scene, slots: int, store: PieceStore | None = None) -> int:
    """The obstacle slots per sample of an NLP of ``scene`` asked for ``slots``: that many
    when the scene has more slottable obstacles (:func:`slottable`, meshes' pieces from
    ``store``), else none (every obstacle its own rows: slots would not cut the rows, and
    the kind-generic distance costs more to evaluate than the typed ones)."""
    return _slot_count(len(slottable(scene, store)), slots)


def _slot_count(n_slottable: int, slots: int) -> int:
    return slots if 0 < slots < n_slottable else 0


def split_obstacles(scene: Scene, slots: int, store: PieceStore | None = None
                    ) -> tuple[list[Shape], list[Shape]]:
    """``(dedicated, slotted)`` for an NLP of ``scene`` with ``slots`` obstacle slots per
    sample (:func:`slot_count`), of the NLPs' obstacles (:func:`nlp_obstacles`: meshes as
    their pieces, from ``store``). Dedicated obstacles have rows of their own (every sample
    against each, typed distances in :func:`ordered_obstacles` order): all of them without
    slots, else a wrap goal's object. The slotted ones (every other primitive, in the
    scene's order) are kept clear through slots (:mod:`planner.nlp.slots`)."""
    return _split(nlp_obstacles(scene, store), _wrapped(scene), slots)


def points_per_section(robot: Robot, goal: Any) -> int:
    """Backbone samples per section used by the constraints (both ends included)."""
    return 12 if isinstance(goal, WrapGoal) else 9


def sample_margins(robot: Robot, m: int) -> np.ndarray:
    """``(n_sections,)`` [m]: a quarter of the largest sample spacing of every section (a
    rigorous bound would be half of it, needed only beside sharp edges; verify judges)."""
    return np.array([sec.length[1] / (m - 1) / 4.0 for sec in robot.sections])


def goal_signature(scene: Scene, slots: int = 0, store: PieceStore | None = None) -> tuple:
    """What a built solver takes from the goal: a reach goal's structure; a wrap goal's
    sections and the object's place among the dedicated obstacles of an NLP with ``slots``
    slots (:func:`split_obstacles`, meshes' pieces from ``store``; its rows are the
    object's). A wrap's axis, angle and gap are parameters
    (:func:`planner.nlp.params.goal_params`), not part of the key."""
    wrap = _wrapped(scene) is not None
    dedicated = split_obstacles(scene, slots, store)[0] if wrap else []
    return _goal_signature(scene, dedicated)


def _goal_signature(scene: Scene, dedicated: list[Shape]) -> tuple:
    """:func:`goal_signature` given the NLP's dedicated obstacles (unused for a reach
    goal)."""
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        return ("reach", goal.direction is not None)
    wrapped = _wrapped(scene)
    index = [o is wrapped for o in dedicated].index(True)
    return ("wrap", tuple(goal.sections), index)


def field_key(mesh: Mesh) -> str:
    """What a mesh's distance field (baked into a solver: a wrap goal's mesh object's)
    depends on: its data and pose."""
    return mesh.digest + repr(mesh.pose)


def problem_key(scene: Scene, waypoints: int, slots: int = 0,
                store: PieceStore | None = None) -> ProblemKey:
    """The key of ``scene``'s NLP over ``waypoints`` configurations asked for ``slots``
    obstacle slots per sample (:func:`slot_count`; meshes' pieces from ``store``)."""
    shapes, wrapped = nlp_obstacles(scene, store), _wrapped(scene)
    slots = _slot_count(len(_slottable(shapes, wrapped)), slots)
    own, _ = _split(shapes, wrapped, slots)
    return ProblemKey(
        robot=scene.robot, kinds=tuple(kind_of(o) for o in own),
        meshes=tuple(field_key(o) for o in own if isinstance(o, Mesh)),
        slots=slots,
        waypoints=waypoints, goal=_goal_signature(scene, own),
        gravity=None if scene.gravity is None else tuple(float(v) for v in scene.gravity),
        payload_mass=float(scene.payload_mass),
        points=points_per_section(scene.robot, scene.goal))
