"""The per-process cache of built solvers (:class:`PlannerWorkspace`)."""

from __future__ import annotations

from kinematics import Statics
from planner.nlp.context import Fields
from planner.nlp.ik_problem import build_ik
from planner.nlp.keys import ProblemKey, piece_store, problem_key
from planner.nlp.options import CostWeights, SolverOptions
from planner.nlp.solve import BuiltProblem
from planner.nlp.trajectory import build_trajectory
from planner.scene.model import Scene
from planner.verification import JudgePool


class PlannerWorkspace:
    """Per-process cache of built solvers (never stored in a Scene), keyed by
    ``(kind, ProblemKey)``, of the mesh distance fields they share (a wrap goal's mesh
    object's, keyed by the mesh's digest and pose: the IK and the trajectory NLP of a scene
    sample it once; other meshes enter as convex pieces, :mod:`planner.geometry.convex`), and
    of the FCL state that judging builds (``judging``, the
    :class:`planner.verification.worlds.JudgePool` of :meth:`planner.verification.worlds.Worlds.of`:
    plans of the same scene then share their collision worlds and arm objects). Its
    ``pieces`` (:func:`planner.nlp.keys.piece_store` of ``options.cache_dir``) hold the
    meshes' convex pieces, read or decomposed once per mesh, that its keys and solvers
    take every scene's obstacles from. Not thread-safe; make one per process."""

    def __init__(self, options: SolverOptions | None = None,
                 weights: CostWeights | None = None) -> None:
        self.options = options or SolverOptions()
        self.weights = weights or CostWeights()
        self._built: dict[tuple[str, ProblemKey], BuiltProblem] = {}
        self._statics: dict[tuple, Statics] = {}
        self._fields: Fields = {}  # mesh distance fields, shared
        #: the meshes' convex pieces, shared
        self.pieces = piece_store(self.options.cache_dir)
        #: collision worlds and arm objects, for Worlds.of
        self.judging = JudgePool()

    def ik(self, scene: Scene) -> BuiltProblem:
        """The IK of ``scene`` (built on first use)."""
        key = problem_key(scene, 1, self.options.ik_slots, self.pieces)
        if ("ik", key) not in self._built:
            self._built[("ik", key)] = build_ik(scene, key, self.options, self._fields,
                                                self.pieces)
        return self._built[("ik", key)]

    def trajectory(self, scene: Scene, waypoints: int) -> BuiltProblem:
        """The trajectory NLP of ``scene`` over ``waypoints`` waypoints (built on first
        use)."""
        key = problem_key(scene, waypoints, self.options.obstacle_slots, self.pieces)
        if ("trajectory", key) not in self._built:
            self._built[("trajectory", key)] = build_trajectory(
                scene, key, self.options, self.weights, self._fields, self.pieces)
        return self._built[("trajectory", key)]

    def statics(self, scene: Scene) -> Statics | None:
        """The statics model of ``scene``'s robot, gravity and payload (None without
        stiffness data), shared."""
        robot = scene.robot
        if not all(sec.stiffness is not None for sec in robot.sections):
            return None
        key = (robot, None if scene.gravity is None else tuple(scene.gravity),
               scene.payload_mass)
        if key not in self._statics:
            self._statics[key] = Statics(robot, scene.gravity, scene.payload_mass)
        return self._statics[key]

    def __len__(self) -> int:
        return len(self._built)
