"""The OMPL benchmark logs parse with the ompl wheel's own ompl_benchmark_statistics."""

from __future__ import annotations

import sqlite3
import subprocess
import sys

from planner.bench.baselines import BenchStatus, RunRecord
from planner.bench.ompl_log import PROPERTIES, write_logs


def _records() -> list[RunRecord]:
    out = []
    for fam, n in (("gap", 3), ("wrap", 2)):
        for i in range(n):
            pid = f"{fam}-{i:04d}"
            out.append(RunRecord(pid, fam, "pipeline", "solved", True, 0.5 + i, 11 + i, 4.0,
                                 path_length=0.3 + i, smoothness=2.0, clearance=0.01,
                                 tip_error=1e-3, min_tension=2.5, limit_utilisation=0.7,
                                 iterations=12, winning_seed="nlp:straight", build_time=3.0))
            out.append(RunRecord(pid, fam, "ompl-rrtconnect", "no_path", False, 4.0, 11 + i,
                                 4.0, winning_seed="ompl:RRTConnect", message="a; b"))
    out.append(RunRecord("wrap-0001", "wrap", "ompl-bitstar", "timeout", False, 64.0, 12,
                         4.0))
    return out


def test_logs_load_into_sqlite_with_the_real_parser(tmp_path):
    logs = write_logs(_records(), tmp_path / "ompl", suite_name="t", seed=5,
                      meta={"time_limit": 4.0, "host": "box", "command": "tentacle bench x"})
    assert [p.name for p in logs] == ["gap.log", "wrap.log"]
    db = tmp_path / "bench.db"
    proc = subprocess.run([sys.executable, "-m", "ompl.ompl_benchmark_statistics", "-d",
                           str(db), *map(str, logs)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    con = sqlite3.connect(db)
    exps = con.execute("SELECT name, timelimit, seed, runcount, suite, problems "
                       "FROM experiments ORDER BY id").fetchall()
    assert exps == [("gap", 4.0, "5", 3, "t", 3), ("wrap", 4.0, "5", 2, "t", 2)]
    planners = [r[0] for r in con.execute("SELECT name FROM plannerConfigs ORDER BY id")]
    assert planners == ["pipeline", "ompl-rrtconnect", "ompl-bitstar"]
    cols = [c[1] for c in con.execute("PRAGMA table_info(runs)")]
    for decl, _ in PROPERTIES:
        assert "_".join(decl.split()[:-1]) in cols
    rows = con.execute(
        "SELECT e.name, p.name, r.problem_id, r.time, r.solved, r.status, "
        "r.solution_length, r.tip_error, r.minimum_tension, r.ipopt_iterations, "
        "r.winning_seed, r.seed FROM runs r JOIN experiments e ON e.id = r.experimentid "
        "JOIN plannerConfigs p ON p.id = r.plannerid ORDER BY r.id").fetchall()
    assert len(rows) == 11
    assert rows[0] == ("gap", "pipeline", "gap-0000", 0.5, 1, 0, 0.3, 1e-3, 2.5, 12,
                       "nlp:straight", 11)
    no_path = next(r for r in rows if r[1] == "ompl-rrtconnect")
    assert no_path[4:10] == (0, list(BenchStatus).index(BenchStatus.NO_PATH), None, None,
                             None, None)
    timeout = [r for r in rows if r[1] == "ompl-bitstar"]
    assert timeout == [("wrap", "ompl-bitstar", "wrap-0001", 64.0, 0, 8, None, None, None,
                        None, None, 12)]
    enum = dict(con.execute("SELECT value, description FROM enums WHERE name = 'status'"))
    assert enum[0] == "solved" and enum[8] == "timeout"
    # the views Planner Arena reads were computed
    best = con.execute("SELECT COUNT(*) FROM bestPlannerConfigsPerExperiment").fetchone()
    assert best[0] >= 2
