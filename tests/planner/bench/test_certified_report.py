"""The certified families' report: counts and ratios from hand-made records."""

from __future__ import annotations

import math

import pytest

from planner.bench.baselines import RunRecord
from planner.bench.certified.report import (
    Problem,
    family_rows,
    peer_of,
    stage_of,
    summary_markdown,
)


def _record(problem: str, planner: str, status: str, time: float, seed: str | None = None,
            length: float | None = None, build: float = 0.0, nlp: tuple[int, int] = (0, 0)
            ) -> RunRecord:
    return RunRecord(problem, "fam", planner, status, status == "solved", time, 0, 10.0,
                     path_length=length, winning_seed=seed, build_time=build,
                     nlp_converged=nlp[0], nlp_rejected=nlp[1],
                     path=[[[0.1, 0.0, 0.0]]] if status == "solved" else None)


PROBLEMS = {
    "p0": Problem("p0", "fam", "p0.yaml", "p0.witness.json", True),
    "p1": Problem("p1", "fam", "p1.yaml", "p1.witness.json", True),
    "p2": Problem("p2", "fam", "p2.yaml", "p2.witness.json", True),
    "q0": Problem("q0", "fam", "q0.yaml", "q0.witness.json", False),
    "q1": Problem("q1", "fam", "q1.yaml", "q1.witness.json", False),
}


def test_stages_and_the_peer_are_named_from_labels() -> None:
    assert stage_of("straight") == "straight" and stage_of("pushed") == "pushed"
    assert stage_of("nlp:ompl:RRTConnect:0:clearance+1") == "nlp:ompl"
    assert stage_of("nlp:straight:steps/2") == "nlp:straight"
    assert stage_of("arc") == "arc" and stage_of("curl") == "curl"
    assert stage_of("nlp:arc:resumed") == "nlp:arc" and stage_of("nlp:curl") == "nlp:curl"
    assert stage_of("ompl:RRTConnect") == "other" and stage_of(None) == "other"
    assert peer_of(["pipeline", "ompl-rrtconnect", "ompl-peer-bitstar"]) == "ompl-peer-bitstar"
    assert peer_of(["pipeline", "ompl-bitstar"]) == "ompl-bitstar"
    assert peer_of(["pipeline"]) is None


def test_successes_no_plans_false_successes_and_ratios_are_counted() -> None:
    records = [
        _record("p0", "pipeline", "solved", 0.1, "straight", 0.5, build=1.0),
        _record("p1", "pipeline", "solved", 0.4, "nlp:leader", 0.7, build=3.0, nlp=(2, 1)),
        _record("p2", "pipeline", "time_limit", 10.0, build=2.0, nlp=(1, 1)),
        _record("q0", "pipeline", "unreachable_goal", 0.05),
        _record("q1", "pipeline", "solved", 0.2, "nlp:straight", 0.9),  # false: infeasible
        _record("p0", "ompl-peer-rrtconnect", "solved", 0.5, "ompl", 1.0),
        _record("p1", "ompl-peer-rrtconnect", "solved", 0.8, "ompl", 1.2),
        _record("p2", "ompl-peer-rrtconnect", "solved", 0.3, "ompl", 1.1),
        _record("q0", "ompl-peer-rrtconnect", "no_path", 10.0),
        _record("q1", "ompl-peer-rrtconnect", "crash", 1.0),  # not a "no plan"
    ]
    rejected = {("p1", "ompl-peer-rrtconnect")}  # the independent check says no

    rows = family_rows(records, PROBLEMS, lambda prob, r: (prob.id, r.planner) in rejected)
    mine, peer = rows
    assert (mine.planner, mine.feasible, mine.solved, mine.infeasible) == ("pipeline", 3, 2, 2)
    assert mine.no_plan == 1 and mine.false_successes == 1
    assert mine.median_time == pytest.approx(0.4)  # of 0.1, 0.4, 10.0
    assert mine.median_infeasible_time == pytest.approx(0.125)
    assert mine.median_length == pytest.approx(0.6)
    assert mine.peer_ratio == pytest.approx((0.1 / 0.5 + 0.4 / 0.8) / 2)  # median of two
    assert mine.length_ratio == pytest.approx((0.5 / 1.0 + 0.7 / 1.2) / 2)
    assert mine.stages == {"straight": 1, "nlp:leader": 1}
    assert mine.median_build == pytest.approx(2.0)  # of the feasible runs' 1, 3, 2
    assert (mine.nlp_converged, mine.nlp_rejected) == (3, 2)
    assert (peer.solved, peer.no_plan, peer.false_successes) == (3, 1, 1)
    assert math.isnan(peer.peer_ratio) and math.isnan(peer.length_ratio)
    text = summary_markdown(rows)
    assert "| fam | pipeline | 2 / 3 (67 %) | 1 / 2 | 1 |" in text
    assert "| 2 / 3 | straight 1, nlp:leader 1 |" in text


def test_the_independent_verdicts_are_the_checks_and_are_kept(tmp_path, monkeypatch) -> None:
    """A witness is accepted and the blocked straight line rejected by the generator's own
    check; the verdicts are kept in independent.jsonl and not computed again."""
    import json

    import numpy as np

    import planner.bench.certified.report as report
    from planner.bench.certified.families import generate_family

    (row,) = generate_family("detour-reach", 1, 3, tmp_path)
    witness = json.loads((tmp_path / row["witness"]).read_text())["path"]
    w = np.asarray(witness)
    straight = np.linspace(w[0], w[-1], 12).tolist()
    problem = Problem(row["id"], "detour-reach", row["file"], row["witness"], True)
    records = [RunRecord(row["id"], "detour-reach", name, "solved", True, 1.0, 0, 10.0,
                         path=path) for name, path in (("good", witness), ("bad", straight))]
    rejects = report.independent_rejects(tmp_path, records, {row["id"]: problem})
    assert not rejects(problem, records[0]) and rejects(problem, records[1])
    kept = [json.loads(line) for line in (tmp_path / "independent.jsonl").read_text()
            .splitlines()]
    assert {(k["planner"], k["ok"]) for k in kept} == {("good", True), ("bad", False)}

    def unused(item):
        raise AssertionError("checked again")

    monkeypatch.setattr(report, "_certify_one", unused)
    again = report.independent_rejects(tmp_path, records, {row["id"]: problem})
    assert not again(problem, records[0]) and again(problem, records[1])
