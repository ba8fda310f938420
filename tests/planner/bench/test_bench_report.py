"""Summary statistics, the Markdown summary and the plots."""

from __future__ import annotations

import math

import pytest

from planner.bench.baselines import RunRecord
from planner.bench.metrics import limit_utilisation, path_length, smoothness
from planner.bench.report import ALL, cells, summary_markdown, write_plots


def _r(problem, planner, solved, t, length=None, fam="f"):
    return RunRecord(problem, fam, planner, "solved" if solved else "time_limit", solved, t,
                     1, 4.0, path_length=length)


RECORDS = [
    _r("a", "pipeline", True, 1.0, 0.5), _r("a", "ompl-rrtconnect", True, 3.0, 1.0),
    _r("b", "pipeline", True, 2.0, 0.4), _r("b", "ompl-rrtconnect", False, 4.0),
    _r("c", "pipeline", False, 4.0), _r("c", "ompl-rrtconnect", False, 4.0),
    _r("d", "pipeline", True, 0.5, 0.3, fam="g"), _r("e", "pipeline", True, 6.0, 0.3, fam="g"),
]


def test_cells_per_family_and_overall():
    by = {(c.family, c.planner): c for c in cells(RECORDS)}
    p = by[("f", "pipeline")]
    assert (p.runs, p.solved, p.in_time, p.time_median) == (3, 2, 2, 1.5)
    assert p.relative_length == 1.0 and p.failure == "time_limit"
    o = by[("f", "ompl-rrtconnect")]
    assert (o.solved, o.time_median, o.relative_length) == (1, 3.0, 2.0)
    assert by[(ALL, "pipeline")].runs == 5 and by[(ALL, "pipeline")].solved == 4
    assert by[("g", "pipeline")].in_time == 1  # 6 s > the 4 s limit: no credit
    assert ("g", "ompl-rrtconnect") not in by
    assert math.isclose(by[("f", "pipeline")].time_p98, 1.0 + 0.98 * 1.0)


def test_summary_and_plots(tmp_path):
    text = summary_markdown(RECORDS, title="t", meta={"time_limit": 4, "jobs": 2,
                                                        "command": "tentacle bench s"})
    assert "| f | 3 | 67 / 67 % · 1.50 s · 1.00× | 33 / 33 % · 3.00 s · 2.00× |" in text
    assert "| g | 2 | 100 / 50 % · 3.25 s · 1.00× |  |" in text
    assert "`tentacle bench s`" in text
    paths = write_plots(RECORDS, tmp_path)
    assert sorted(p.name for p in paths) == ["outcomes.png", "success.png", "time.png"]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)


def test_path_measures():
    import numpy as np

    line = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    assert path_length(line) == 2.0 and smoothness(line) == 0.0
    corner = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], float)
    assert smoothness(corner) == pytest.approx((2 * (math.pi / 2) / 2) ** 2)

    class Sec:
        diameter, length = 0.02, (0.1, 0.3)

    class Robot:
        sections = (Sec(),)

    # mid length, straight: 0; at the max length: 1; bent so the outer fibre hits the max: 1
    assert limit_utilisation(Robot(), np.array([[[0.2, 0, 0]]])) == 0.0
    assert limit_utilisation(Robot(), np.array([[[0.3, 0, 0]]])) == pytest.approx(1.0)
    kappa = (0.3 / 0.25 - 1) / 0.01
    assert limit_utilisation(Robot(), np.array([[[0.25, kappa, 0]]])) == pytest.approx(1.0)
