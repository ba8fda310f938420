"""What a built solver depends on: the scene's structure as a :class:`ProblemKey`, and how
the scene's obstacles are split between rows of their own and obstacle slots.

Which obstacles have rows of their own (:func:`split_obstacles`): an NLP of a scene with no
more primitives than its slots (:attr:`planner.nlp.options.SolverOptions.obstacle_slots`
for the trajectory NLP, ``ik_slots`` for the IK; a wrap goal's object not counted) has rows
for every sample and every obstacle (typed distances). The NLPs of a more cluttered scene
keep only a wrap goal's object and the meshes that way; every other primitive enters
through *slots* (:mod:`planner.nlp.slots`): each sample of each configuration has rows for
the ``S`` primitives nearest it (on the guess; for the IK, where each solve starts), as
parameters of the kind-generic distance. That cuts the rows of a cluttered scene by a
large factor, and each IPOPT iteration with them, and one built solver then serves every
such scene of the robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from kinematics import Robot
from planner.geometry.shapes import Mesh, Shape
from planner.nlp.distance import PRIMITIVE_KINDS, kind_of
from planner.scene.model import ReachGoal, Scene, WrapGoal


@dataclass(frozen=True)
class ProblemKey:
    """What a built solver depends on (its structure and everything baked into it)."""

    robot: Robot
    kinds: tuple[str, ...]  # of the obstacles with rows of their own (split_obstacles)
    meshes: tuple[str, ...]
    slots: int  # obstacle slots per sample (:mod:`planner.nlp.slots`)
    waypoints: int
    goal: tuple
    gravity: tuple[float, ...] | None
    payload_mass: float
    points: int


def ordered_obstacles(scene: Scene) -> list[Shape]:
    """Obstacles in the NLP's order: primitives grouped by kind, then meshes."""
    order = {kind: i for i, kind in enumerate((*PRIMITIVE_KINDS, "mesh"))}
    return sorted(scene.obstacles, key=lambda s: order[kind_of(s)])


def slottable(scene: Scene) -> list[Shape]:
    """Every primitive but a wrap goal's object, in the scene's order."""
    wrapped = scene.goal.object if isinstance(scene.goal, WrapGoal) else None
    return [o for o in scene.obstacles if not isinstance(o, Mesh) and o.name != wrapped]


def slot_count(scene: Scene, slots: int) -> int:
    """The obstacle slots per sample of an NLP of ``scene`` asked for ``slots``: that many
    when the scene has more slottable obstacles (:func:`slottable`), else none (every
    obstacle its own rows: slots would not cut the rows, and the kind-generic distance
    costs more to evaluate than the typed ones)."""
    return slots if 0 < slots < len(slottable(scene)) else 0


def split_obstacles(scene: Scene, slots: int) -> tuple[list[Shape], list[Shape]]:
    """``(dedicated, slotted)`` for an NLP of ``scene`` with ``slots`` obstacle slots per
    sample (:func:`slot_count`). Dedicated obstacles have rows of their own (every sample
    against each, typed distances in :func:`ordered_obstacles` order): all of them without
    slots, else a wrap goal's object and the meshes. The slotted ones (every other
    primitive, in the scene's order) are kept clear through slots (:mod:`planner.nlp.slots`)."""
    if slots == 0:
        return ordered_obstacles(scene), []
    slotted = slottable(scene)
    return [o for o in ordered_obstacles(scene) if not any(o is s for s in slotted)], slotted


def points_per_section(robot: Robot, goal: Any) -> int:
    """Backbone samples per section used by the constraints (both ends included)."""
    return 12 if isinstance(goal, WrapGoal) else 9


def sample_margins(robot: Robot, m: int) -> np.ndarray:
    """``(n_sections,)`` [m]: a quarter of the largest sample spacing of every section (a
    rigorous bound would be half of it, needed only beside sharp edges; verify judges)."""
    return np.array([sec.length[1] / (m - 1) / 4.0 for sec in robot.sections])


def goal_signature(scene: Scene, slots: int = 0) -> tuple:
    """What a built solver takes from the goal: a reach goal's structure; a wrap goal's
    sections, axis and the object's place among the dedicated obstacles of an NLP with
    ``slots`` slots (:func:`split_obstacles`; its rows are the object's)."""
    goal = scene.goal
    if isinstance(goal, ReachGoal):
        return ("reach", goal.direction is not None)
    index = [o.name for o in split_obstacles(scene, slots)[0]].index(goal.object)
    return ("wrap", tuple(goal.sections), index, tuple(goal.axis_point),
            tuple(goal.axis_direction))


def field_key(mesh: Mesh) -> str:
    """What a mesh's distance field (baked into a solver) depends on: its data and pose."""
    return mesh.digest + repr(mesh.pose)


def problem_key(scene: Scene, waypoints: int, slots: int = 0) -> ProblemKey:
    """The key of ``scene``'s NLP over ``waypoints`` configurations asked for ``slots``
    obstacle slots per sample (:func:`slot_count`)."""
    slots = slot_count(scene, slots)
    own, _ = split_obstacles(scene, slots)
    return ProblemKey(
        robot=scene.robot, kinds=tuple(kind_of(o) for o in own),
        meshes=tuple(field_key(o) for o in own if isinstance(o, Mesh)),
        slots=slots,
        waypoints=waypoints, goal=goal_signature(scene, slots),
        gravity=None if scene.gravity is None else tuple(float(v) for v in scene.gravity),
        payload_mass=float(scene.payload_mass),
        points=points_per_section(scene.robot, scene.goal))
