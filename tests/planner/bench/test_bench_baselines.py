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
