"""tentacle-planner: optimisation-based whole-arm motion planning for continuum robots.

The public API: scenes (:func:`load_scene`, :func:`scene_from_dict`) and the collision
world the plans are judged by. Example::

    >>> import planner
    >>> scene = planner.load_scene("scenes/air-octor.yaml")      # doctest: +SKIP
    >>> scene.robot.n_sections                                     # doctest: +SKIP
    2
"""

from planner.collision import Clearance, CollisionCheck, CollisionWorld
from planner.scene import (
    PlannerOptions,
    ReachGoal,
    Scene,
    SceneError,
    WrapGoal,
    load_scene,
    scene_from_dict,
)

__version__ = "0.1.0"

__all__ = [
    "Clearance",
    "CollisionCheck",
    "CollisionWorld",
    "PlannerOptions",
    "ReachGoal",
    "Scene",
    "SceneError",
    "WrapGoal",
    "__version__",
    "load_scene",
    "scene_from_dict",
]
