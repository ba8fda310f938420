"""The worlds the judge measures a scene's paths in, kept between calls.

:class:`Worlds` holds a scene's collision worlds (the obstacles, and for a wrap goal the
wrapped object apart) and the arm's reusable FCL objects; :meth:`Worlds.batched` gives the
same obstacles as the batched judge measures them (:class:`BatchWorld`: primitives as
arrays, meshes in FCL). :class:`JudgePool` keeps all of them across the scenes a process
judges, so that a caller judging many paths builds each world once.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass, field

from planner.geometry.primitives import Primitives
from planner.geometry.shapes import Mesh, Shape
from planner.geometry.world import ArmObjects, CollisionWorld
from planner.scene.model import Scene, WrapGoal

__all__ = ["POOL_WORLDS", "BatchWorld", "JudgePool", "Worlds"]

#: Most collision worlds a :class:`JudgePool` keeps (the least recently used goes first).
POOL_WORLDS = 8


@dataclass(eq=False)
class JudgePool:
    """FCL state that judging keeps between calls in one process, for :meth:`Worlds.of`:
    the collision world of each set of obstacles (queries never change a world; the
    :data:`POOL_WORLDS` most recently used are kept) and the arm's reusable FCL objects
    per query (:class:`planner.geometry.world.ArmObjects`, one set per capsule count; they do
    not depend on the world), and the same sets of obstacles as the batched judge measures
    them (:class:`BatchWorld`, kept alike). A
    :class:`planner.nlp.workspace.PlannerWorkspace` holds one, so that a plan does not
    rebuild its scene's obstacles. Not pickled, not thread-safe.
    """

    worlds: OrderedDict[tuple[Shape, ...], CollisionWorld] = field(
        default_factory=OrderedDict, repr=False)
    arms: dict[str, ArmObjects] = field(default_factory=dict, repr=False)
    batches: OrderedDict[tuple[Shape, ...], BatchWorld] = field(
        default_factory=OrderedDict, repr=False)

    def batch(self, shapes: Iterable[Shape]) -> BatchWorld:
        """The :class:`BatchWorld` of ``shapes`` (kept like :meth:`world`; its meshes' FCL
        world comes from :meth:`world`, built on first use)."""
        key = tuple(shapes)
        try:
            hash(key)
        except TypeError:
            return BatchWorld.of(key, self)
        found = self.batches.get(key)
        if found is None:
            found = self.batches[key] = BatchWorld.of(key, self)
            while len(self.batches) > POOL_WORLDS:
                self.batches.popitem(last=False)
        self.batches.move_to_end(key)
        return found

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


@dataclass(eq=False)
class BatchWorld:
    """A set of obstacles as the batched judge measures it: the primitives as arrays
    (:class:`planner.geometry.primitives.Primitives`, measured in NumPy) and the meshes as an
    FCL :class:`~planner.geometry.world.CollisionWorld` (None without meshes), built on
    first use (:meth:`mesh_world`)."""

    primitives: Primitives
    meshes: tuple[Mesh, ...]
    pool: JudgePool | None = field(default=None, repr=False)
    _mesh_world: CollisionWorld | None = field(default=None, repr=False)

    @classmethod
    def of(cls, shapes: Iterable[Shape], pool: JudgePool | None = None) -> BatchWorld:
        """Split ``shapes`` into primitives and meshes (each in the order given)."""
        shapes = tuple(shapes)
        meshes = tuple(s for s in shapes if isinstance(s, Mesh))
        return cls(Primitives.of(s for s in shapes if not isinstance(s, Mesh)), meshes, pool)

    def adopt(self, world: CollisionWorld) -> None:
        """Take the meshes' FCL world from ``world``, one already built that holds them
        all: ``world`` itself when it holds only them, else its restriction to them
        (:meth:`~planner.geometry.world.CollisionWorld.restricted`: no BVH built again)."""
        if self._mesh_world is None and self.meshes:
            self._mesh_world = (world if world.shapes == self.meshes
                                else world.restricted(self.meshes))

    def mesh_world(self) -> CollisionWorld | None:
        """The FCL world of the meshes (None without meshes)."""
        if self.meshes and self._mesh_world is None:
            self._mesh_world = (self.pool.world(self.meshes) if self.pool is not None
                                else CollisionWorld.from_shapes(self.meshes))
        return self._mesh_world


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
    #: The pool the worlds came from (the batched worlds are kept there too).
    pool: JudgePool | None = field(default=None, repr=False)

    def batched(self) -> tuple[BatchWorld, BatchWorld | None]:
        """The obstacles and (wrap goals) the wrapped object as :class:`BatchWorld`."""
        pool = self.pool if self.pool is not None else JudgePool()
        out = []
        for world in (self.main, self.wrapped):
            batch = None if world is None else pool.batch(world.shapes)
            if batch is not None:
                batch.adopt(world)  # the meshes' FCL world from the one already built
            out.append(batch)
        return out[0], out[1]

    @classmethod
    def of(cls, scene: Scene, pool: JudgePool | None = None) -> Worlds:
        """The worlds of ``scene``, from ``pool`` (its worlds and arm objects, used and
        filled; a new pool when None)."""
        pool = JudgePool() if pool is None else pool
        goal = scene.goal
        wrap_name = goal.object if isinstance(goal, WrapGoal) else None
        main = pool.world(o for o in scene.obstacles if o.name != wrap_name)
        wrapped = pool.world([scene.obstacle(wrap_name)]) if wrap_name else None
        return cls(scene, main, wrapped, pool.arms, pool)
