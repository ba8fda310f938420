"""The FCL worlds the judge measures a scene's paths in, kept between calls.

:class:`Worlds` holds a scene's collision worlds (the obstacles, and for a wrap goal the
wrapped object apart) and the arm's reusable FCL objects; :class:`JudgePool` keeps worlds
and arm objects across the scenes a process judges, so that a caller judging many paths
builds each world once.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field

from planner.geometry.shapes import Shape
from planner.geometry.world import ArmObjects, CollisionWorld
from planner.scene.model import Scene, WrapGoal

__all__ = ["POOL_WORLDS", "JudgePool", "Worlds"]

#: Most collision worlds a :class:`JudgePool` keeps (the least recently used goes first).
POOL_WORLDS = 8


@dataclass(eq=False)
class JudgePool:
    """FCL state that judging keeps between calls in one process, for :meth:`Worlds.of`:
    the collision world of each set of obstacles (queries never change a world; the
    :data:`POOL_WORLDS` most recently used are kept) and the arm's reusable FCL objects
    per query (:class:`planner.geometry.world.ArmObjects`, one set per capsule count; they do
    not depend on the world). A :class:`planner.nlp.workspace.PlannerWorkspace` holds one, so
    that a plan does not rebuild its scene's obstacles. Not pickled, not thread-safe.
    """

    worlds: OrderedDict[tuple[Shape, ...], CollisionWorld] = field(
        default_factory=OrderedDict, repr=False)
    arms: dict[str, ArmObjects] = field(default_factory=dict, repr=False)

    def world(self, shapes: Iterable[Shape]) -> CollisionWorld:
        """The collision world of ``shapes`` (equal shapes, equal key), built once; shapes
        that cannot be hashed (a list for a size) get a new world every time."""
        key = tuple(shapes)
        try:
            hash(key)
        except TypeError:
            return CollisionWorld.from_shapes(key)
        world = self.worlds.get(key)
        if world is None:
            world = self.worlds[key] = CollisionWorld.from_shapes(key)
            while len(self.worlds) > POOL_WORLDS:
                self.worlds.popitem(last=False)
        self.worlds.move_to_end(key)
        return world


@dataclass(frozen=True, eq=False)
class Worlds:
    """The FCL worlds :func:`planner.verification.judge.verify` judges a scene's paths in:
    the obstacles, and (wrap goals) the wrapped object apart. Callers that judge many paths
    of one scene build them once (:meth:`of`) and pass them in, which saves building the
    worlds (a mesh's BVH above all) on every call. They also keep the arm's FCL objects
    between calls (:class:`planner.geometry.world.ArmObjects`). Both may come from a
    :class:`JudgePool` shared by the worlds of several scenes. Holds FCL state: one per
    process, not pickled."""

    scene: Scene
    main: CollisionWorld
    wrapped: CollisionWorld | None
    #: The arm's reusable FCL objects per query, filled by ``verify``.
    arms: dict[str, ArmObjects] = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, scene: Scene, pool: JudgePool | None = None) -> Worlds:
        """The worlds of ``scene``, from ``pool`` (its worlds and arm objects, used and
        filled; a new pool when None)."""
        pool = JudgePool() if pool is None else pool
        goal = scene.goal
        wrap_name = goal.object if isinstance(goal, WrapGoal) else None
        main = pool.world(o for o in scene.obstacles if o.name != wrap_name)
        wrapped = pool.world([scene.obstacle(wrap_name)]) if wrap_name else None
        return cls(scene, main, wrapped, pool.arms)
