"""The benchmark's planner configurations (planner/bench/baselines.py): what each builds
before its timed runs."""

from __future__ import annotations

from plan_scenes import STIFFNESS, cable_section

from planner import scene_from_dict
from planner.bench.baselines import needs, warm
from planner.guesses.pushed import waypoint_problem
from planner.nlp import PlannerWorkspace

SECTION = cable_section(stiffness=STIFFNESS)


def _scene() -> object:
    """One cable section reaching with a tip direction: the pushed line's waypoints (no
    direction) need an IK of their own."""
    return scene_from_dict({
        "version": 1, "name": "warm", "robot": {"sections": [SECTION]},
        "start": [{"length": 0.19}],
        "goal": {"kind": "reach", "position": [0.05, 0.0, 0.18], "direction": [1, 0, 0],
                 "direction_tolerance": 30},
        "planner": {"waypoints": 4}})


def test_the_pipeline_builds_the_pushed_lines_ik_before_its_runs_nlp_straight_does_not():
    scene = _scene()
    assert "pushed" in needs("pipeline") and "pushed" not in needs("nlp-straight")
    straight = PlannerWorkspace()
    warm(scene, straight, needs("nlp-straight"))
    n = len(straight)
    straight.ik(waypoint_problem(scene))
    assert len(straight) == n + 1  # built only now
    pipeline = PlannerWorkspace()
    assert warm(scene, pipeline, needs("pipeline")) > 0.0
    n = len(pipeline)
    pipeline.ik(waypoint_problem(scene))
    assert len(pipeline) == n  # built by warm, found in the cache
    assert warm(scene, pipeline, needs("pipeline")) == 0.0


def test_a_plans_nlp_counts_early_stops_too_reach_the_record() -> None:
    """The pipeline's counts of judged NLP solutions, early stops among them, go from the
    plan's timings into the run's attempt, and the targets table sums them per family."""
    import types

    import numpy as np

    from benchmarks.optimiser_targets import family_targets
    from planner.bench.baselines import _from_plan
    from planner.result import PlanStatus

    timings = {"nlp_converged": 3.0, "nlp_rejected": 2.0, "nlp_early": 2.0,
               "nlp_early_rejected": 1.0}
    result = types.SimpleNamespace(status=PlanStatus.SOLVED, path=np.zeros((2, 1, 3)),
                                   verification=None, iterations=7, seed="nlp:straight",
                                   message="", timings=timings)
    attempt = _from_plan(result)
    assert (attempt.nlp_converged, attempt.nlp_rejected) == (3, 2)
    assert (attempt.nlp_early, attempt.nlp_early_rejected) == (2, 1)
    records = [{"problem": f"p{i}", "family": "detour-reach", "planner": "pipeline",
                "solved": True, "time": 1.0, "iterations": 7, "winning_seed": "nlp:straight",
                "path_length": 1.0, "nlp_converged": 3, "nlp_rejected": 2, "nlp_early": 2,
                "nlp_early_rejected": i} for i in range(3)]
    row = family_targets(records, "detour-reach", "peer")
    assert row["NLP rejected / converged"] == "6/9"
    assert row["of them early stops"] == "3/6"
