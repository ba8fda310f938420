"""The nonlinear programs (CasADi + IPOPT): the goal-only IK and the trajectory NLP, their
variable and parameter layout, derivative assembly, compiled functions, obstacle slots and
the solver workspace that keeps built solvers between plans.

Modules, by job: :mod:`~planner.nlp.options` (settings), :mod:`~planner.nlp.keys` (what a
built solver depends on), :mod:`~planner.nlp.layout` (scaling and the layout of ``x`` and
``p``), :mod:`~planner.nlp.params` (the values of ``p``), :mod:`~planner.nlp.context` (the
symbolic rows of one configuration), :mod:`~planner.nlp.ik_problem` and
:mod:`~planner.nlp.trajectory` (the two NLPs), :mod:`~planner.nlp.solve` (built solvers and
running them), :mod:`~planner.nlp.status` (how a solve ended), :mod:`~planner.nlp.workspace`
(the solver cache), :mod:`~planner.nlp.refine` (a guess through the trajectory NLP) and
:mod:`~planner.nlp.ik` (the IK search). The names below are re-exported here; the functions
``refine`` and ``solve`` are not, so that they do not hide their modules.
"""

from planner.nlp.context import Context, MeshModel, mesh_data
from planner.nlp.ik_problem import build_ik
from planner.nlp.keys import (
    ProblemKey,
    goal_signature,
    ordered_obstacles,
    points_per_section,
    problem_key,
    sample_margins,
    slot_count,
    split_obstacles,
)
from planner.nlp.layout import (
    N_REACH_PARAMS,
    N_WRAP_PARAMS,
    ParameterLayout,
    Scaling,
    VariableLayout,
    slot_configs,
    z_bounds,
)
from planner.nlp.options import CostWeights, SolverOptions
from planner.nlp.params import (
    GOAL_CAP,
    GOAL_ROOM,
    GOAL_SAFETY,
    MARGIN_LADDER,
    WRAP_EXTRA,
    dedicated_params,
    goal_params,
    initial_efforts,
    parameters,
)
from planner.nlp.refine import SLOT_RETRIES, Refined, StepBound, step_bound
from planner.nlp.solve import SQP_TOL_PR, BuiltProblem, clearance_holds
from planner.nlp.status import SolveStatus
from planner.nlp.trajectory import build_trajectory
from planner.nlp.workspace import PlannerWorkspace

__all__ = [
    "GOAL_CAP", "GOAL_ROOM", "GOAL_SAFETY", "MARGIN_LADDER", "N_REACH_PARAMS", "N_WRAP_PARAMS",
    "SLOT_RETRIES", "SQP_TOL_PR", "WRAP_EXTRA", "BuiltProblem", "Context", "CostWeights",
    "MeshModel", "ParameterLayout", "PlannerWorkspace", "ProblemKey", "Refined", "Scaling",
    "SolveStatus", "SolverOptions", "StepBound", "VariableLayout", "build_ik",
    "build_trajectory", "clearance_holds", "dedicated_params", "goal_params",
    "goal_signature", "initial_efforts", "mesh_data", "ordered_obstacles", "parameters",
    "points_per_section", "problem_key", "sample_margins", "slot_configs",
    "slot_count", "split_obstacles", "step_bound", "z_bounds",
]
