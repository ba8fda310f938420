"""tentacle-planner: optimisation-based whole-arm motion planning for continuum robots.

The public API: scenes (:func:`load_scene`, :func:`scene_from_dict`), the planner
(:func:`plan` with :class:`PlanOptions` -> :class:`PlanResult` and its
:class:`PlanStatus`), the independent judge (:func:`verify`) and the collision world the
plans are judged by. Everything else can move between versions. Example::

    >>> import planner
    >>> scene = planner.load_scene("scenes/octarm.yaml")          # doctest: +SKIP
    >>> result = planner.plan(scene, planner.PlanOptions(seed=0))  # doctest: +SKIP
    >>> result.success, result.status.name                         # doctest: +SKIP
    (True, 'SOLVED')
    >>> planner.verify(scene, result.path).accepted                # doctest: +SKIP
    True

Units are SI (metres, radians, newtons, pascals); a path is an array of shape
``(K, n_sections, 3)`` of configurations ``(s, kx, ky)``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from planner.geometry.world import Clearance, CollisionCheck, CollisionWorld
    from planner.nlp import PlannerWorkspace
    from planner.options import PlanOptions
    from planner.pipeline import plan
    from planner.result import PlanResult, PlanStatus
    from planner.scene.model import (
        PlannerOptions,
        ReachGoal,
        Scene,
        SceneError,
        WrapGoal,
        load_scene,
        scene_from_dict,
    )
    from planner.verification import (
        Verification,
        VerifyOptions,
        Violation,
        ViolationKind,
        verify,
    )

#: Where each public name lives: imported on first use (PEP 562), so that ``import
#: planner.cli`` or ``import planner.scene`` does not load the solver stack.
_HOMES = {
    "Clearance": "planner.geometry.world", "CollisionCheck": "planner.geometry.world",
    "CollisionWorld": "planner.geometry.world", "PlannerWorkspace": "planner.nlp",
    "PlanOptions": "planner.options", "plan": "planner.pipeline",
    "PlanResult": "planner.result", "PlanStatus": "planner.result",
    "PlannerOptions": "planner.scene.model", "ReachGoal": "planner.scene.model",
    "Scene": "planner.scene.model", "SceneError": "planner.scene.model",
    "WrapGoal": "planner.scene.model", "load_scene": "planner.scene.model",
    "scene_from_dict": "planner.scene.model", "Verification": "planner.verification",
    "VerifyOptions": "planner.verification", "Violation": "planner.verification",
    "ViolationKind": "planner.verification", "verify": "planner.verification",
}


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'planner' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOMES))


__version__ = "0.1.0"

__all__ = [
    "Clearance",
    "CollisionCheck",
    "CollisionWorld",
    "PlanOptions",
    "PlanResult",
    "PlanStatus",
    "PlannerOptions",
    "PlannerWorkspace",
    "ReachGoal",
    "Scene",
    "SceneError",
    "Verification",
    "VerifyOptions",
    "Violation",
    "ViolationKind",
    "WrapGoal",
    "__version__",
    "load_scene",
    "plan",
    "scene_from_dict",
    "verify",
]
