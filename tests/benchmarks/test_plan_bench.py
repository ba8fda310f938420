"""The planner benchmark's measurements on one example scene (a smoke test of its fields;
its numbers are measured, never asserted as limits)."""

from __future__ import annotations

from pathlib import Path

from benchmarks.plan_bench import bench_scene, main
from planner.nlp import PlannerWorkspace

SCENES = Path(__file__).parents[2] / "scenes"


def test_bench_scene_reports_the_ik_its_checks_and_the_plans() -> None:
    ws = PlannerWorkspace()
    r = bench_scene(SCENES / "octarm.yaml", 2, False, ws)
    assert r["scene"] == "octarm" and r["ik_success"] == 1.0 and r["success"] == 1.0
    assert r["ik_build"] > 0.0
    assert 0.0 < r["ik_check"][0] < r["ik"][0]  # the check is part of the IK's time
    assert sum(r["outcomes"].values()) == 2
    again = bench_scene(SCENES / "octarm.yaml", 1, False, ws)
    assert again["ik_build"] < r["ik_build"]  # the workspace kept the built solver


def test_main_prints_one_row_per_scene_and_guess_mode(capsys) -> None:
    assert main(["octarm", "--runs", "1"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split()[:3] == ["scene", "ompl", "IK"]
    assert [ln.split()[:2] for ln in lines[1:]] == [["octarm", "False"], ["octarm", "True"]]
