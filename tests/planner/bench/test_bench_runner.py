"""The worker pool: hard timeouts, crashes and errors recorded, JSONL resume after a kill.

The planners here are test-only configurations named ``test_bench_runner:NAME`` (the
worker processes import this module: spawn hands them the test's ``sys.path``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from planner.bench.baselines import Attempt, BenchStatus, RunRecord
from planner.bench.runner import ResultsFile, Task, run_local
from planner.cli.main import main

ROOT = Path(__file__).resolve().parents[3]
HERE = Path(__file__).resolve().parent
SCENE = str(ROOT / "scenes" / "air-octor.yaml")


# ---- test-only planner configurations ----
def fake_ok(scene, *, seed, time_limit, workspace):
    """'Solves' with a path derived from the seed: start, then a seeded nudge."""
    rng = np.random.default_rng(seed)
    q = np.array(scene.start, float)
    goal = q.copy()
    goal[:, 0] += rng.uniform(0.0, 0.01, len(q))
    path = np.linspace(0, 1, 4)[:, None, None] * (goal - q)[None] + q[None]
    time.sleep(0.05)
    return Attempt(BenchStatus.SOLVED, path, None, 3, f"fake:{seed % 97}")


def fake_slow(scene, *, seed, time_limit, workspace):
    time.sleep(0.6)
    return fake_ok(scene, seed=seed, time_limit=time_limit, workspace=workspace)


def fake_hang(scene, *, seed, time_limit, workspace):
    while True:
        time.sleep(1.0)


def fake_crash(scene, *, seed, time_limit, workspace):
    os._exit(3)


def fake_raise(scene, *, seed, time_limit, workspace):
    raise RuntimeError("boom")


def fake_options(scene, *, seed, time_limit, workspace):
    """Fails, saying whether its workspace compiles derivatives."""
    return Attempt(BenchStatus.SOLVER_FAILED,
                   message=f"compile={workspace.options.compile_derivatives}")


def fake_where(scene, *, seed, time_limit, workspace):
    """Fails, saying which process and which cores it ran on."""
    cores = sorted(os.sched_getaffinity(0))
    where = f"pid={os.getpid()} cores={json.dumps(cores, separators=(',', ':'))}"
    return Attempt(BenchStatus.SOLVER_FAILED, message=where)


def _task(problem: str, planner: str, seed: int = 1) -> Task:
    return Task(problem, "fam", SCENE, f"test_bench_runner:{planner}", seed, 0.5)


def test_hangs_crashes_and_errors_are_recorded_and_the_batch_goes_on():
    tasks = [_task("p0", "fake_ok"), _task("p1", "fake_hang"), _task("p2", "fake_crash"),
             _task("p3", "fake_raise"), _task("p4", "fake_ok", seed=5)]
    got: list[RunRecord] = []
    t0 = time.perf_counter()
    run_local(tasks, got.append, jobs=2, grace=1.0)
    assert time.perf_counter() - t0 < 40
    by = {r.problem: r for r in got}
    assert sorted(by) == ["p0", "p1", "p2", "p3", "p4"] and len(got) == 5
    assert by["p0"].status == "solved" and by["p0"].solved
    assert by["p0"].path is not None and by["p0"].path_length > 0
    assert by["p1"].status == "timeout" and 1.4 < by["p1"].time < 10
    assert by["p2"].status == "crash" and "exit code 3" in by["p2"].message
    assert by["p3"].status == "error" and "boom" in by["p3"].message
    assert by["p4"].status == "solved" and by["p4"].seed == 5


def test_the_workers_solver_options_survive_a_worker_restart():
    from planner.nlp import SolverOptions

    tasks = [_task("p0", "fake_options"), _task("p1", "fake_crash"),
             _task("p2", "fake_options")]
    got: list[RunRecord] = []
    run_local(tasks, got.append, jobs=1, grace=1.0,
              options=SolverOptions(compile_derivatives=True))
    by = {r.problem: r for r in got}
    assert by["p1"].status == "crash"
    assert "compile=True" in by["p0"].message and "compile=True" in by["p2"].message


def _where(records: list[RunRecord]) -> dict[str, tuple[str, str]]:
    out = {}
    for r in records:
        pid, cores = r.message.split()
        out[r.problem] = (pid, cores)
    return out


def test_fresh_runs_every_task_in_its_own_process_and_pin_keeps_one_core():
    tasks = [_task(f"p{i}", "fake_where") for i in range(4)]
    warm: list[RunRecord] = []
    run_local(tasks, warm.append, jobs=1, grace=5.0)
    assert len({pid for pid, _ in _where(warm).values()}) == 1
    fresh: list[RunRecord] = []
    run_local(tasks, fresh.append, jobs=2, grace=5.0, fresh=True, pin=True)
    where = _where(fresh)
    assert sorted(where) == ["p0", "p1", "p2", "p3"]
    assert len({pid for pid, _ in where.values()}) == 4
    allowed = sorted(os.sched_getaffinity(0))
    for _, cores in where.values():
        got = json.loads(cores.removeprefix("cores="))
        assert len(got) == 1 and got[0] in allowed


def test_results_file_ignores_a_torn_line_and_appends_after_it(tmp_path):
    f = ResultsFile(tmp_path / "r.jsonl")
    rec = RunRecord("p", "f", "x", "solved", True, 1.0, 1, 2.0)
    f.append(rec)
    with f.path.open("a") as fh:
        fh.write('{"problem": "q", "fam')  # killed mid-write
    assert f.done() == {("p", "x")}
    f.append(RunRecord("q", "f", "x", "timeout", False, 1.0, 1, 2.0))
    assert f.done() == {("p", "x"), ("q", "x")}
    assert all(json.loads(line) for line in f.path.read_text().splitlines())


def _suite(tmp_path: Path) -> Path:
    path = tmp_path / "suite.yaml"
    path.write_text(f"""version: 1
name: tiny
seed: 3
time_limit: 2
families:
  - name: octor
    base: {SCENE}
    count: 3
    goal: {{position: 0.01}}
""")
    return path


def _resume(suite: Path, out: Path, planners: list[str], *extra: str) -> int:
    """``tentacle bench SUITE -o OUT --planners ... --resume`` in this process (this test
    module importable, for its test-only planners)."""
    sys.path.insert(0, str(HERE))
    try:
        return main(["bench", str(suite), "-o", str(out), "--planners", *planners,
                     "--resume", *extra])
    finally:
        sys.path.remove(str(HERE))


def test_resume_after_a_kill_repeats_nothing_and_loses_nothing(tmp_path):
    suite, out = _suite(tmp_path), tmp_path / "out"
    planners = ["test_bench_runner:fake_slow", "test_bench_runner:fake_ok"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(ROOT)]))
    proc = subprocess.Popen([sys.executable, "-m", "planner", "bench", str(suite), "-o",
                             str(out), "--planners", *planners], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    results = out / "results.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline:
        if results.exists() and len(results.read_text().splitlines()) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    before = results.read_text().splitlines()
    assert 2 <= len(before) < 6
    # without --resume the folder is refused
    assert main(["bench", str(suite), "-o", str(out), "--planners", *planners]) == 2
    assert _resume(suite, out, planners, "--jobs", "2") == 0
    after = results.read_text().splitlines()
    assert after[:len(before)] == before  # nothing rewritten
    keys = [(json.loads(line)["problem"], json.loads(line)["planner"]) for line in after]
    assert len(keys) == len(set(keys)) == 6  # no repeats, no losses
    assert (out / "summary.md").exists() and (out / "ompl" / "octor.log").exists()
    # a second resume has nothing to do
    assert _resume(suite, out, planners) == 0
    assert results.read_text().splitlines() == after


def test_twenty_kill_9s_of_the_driver_lose_and_repeat_no_row(tmp_path):
    """The driver killed with SIGKILL at 20 seeded random moments (every other one at any
    moment, start-up included; the rest shortly after the batch has written a row, while
    workers run and it writes), each time resumed: at the end every (problem, planner)
    pair is recorded exactly once, and what a kill left is never rewritten."""
    import random

    suite, out = _suite(tmp_path), tmp_path / "out"
    suite.write_text(suite.read_text().replace("count: 3", "count: 100"))
    planners = ["test_bench_runner:fake_slow", "test_bench_runner:fake_ok"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), str(ROOT)]))
    results = out / "results.jsonl"
    rng = random.Random(20)
    kept: list[str] = []
    grew = 0
    for kill in range(20):
        args = [sys.executable, "-m", "planner", "bench", str(suite), "-o", str(out),
                "--planners", *planners, "--jobs", "2"] + (["--resume"] if kill else [])
        proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)
        if kill % 2:
            time.sleep(rng.uniform(0.5, 3.5))
        else:  # however slow the start-up on a busy machine: once rows are coming
            _wait_for_rows(results, len(kept) + 1, timeout=60.0)
            time.sleep(rng.uniform(0.0, 1.0))
        proc.kill()  # SIGKILL: no handler runs
        proc.wait(timeout=30)
        if _alive_group(proc.pid):  # orphaned workers
            os.killpg(proc.pid, signal.SIGKILL)
        now = results.read_text().splitlines(keepends=True) if results.exists() else []
        complete = [line for line in now if line.endswith("\n")]
        assert complete[:len(kept)] == kept  # nothing a kill left is rewritten
        grew += len(complete) > len(kept)
        kept = complete
    assert grew >= 10  # most kills land between rows of a running batch
    assert _resume(suite, out, planners, "--jobs", "2") == 0
    after = results.read_text().splitlines()
    keys = [(json.loads(line)["problem"], json.loads(line)["planner"]) for line in after]
    assert len(keys) == len(set(keys)) == 200  # 100 problems x 2 planners: no repeat, no loss
    assert json.loads((out / "run.json").read_text())["problems"] == 100


def _wait_for_rows(results: Path, rows: int, timeout: float) -> None:
    """Until ``results`` holds ``rows`` complete lines, or ``timeout`` [s] has passed."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if results.exists() and results.read_text().count("\n") >= rows:
            return
        time.sleep(0.05)


def _alive_group(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except (ProcessLookupError, PermissionError):
        return False
    return True


def test_bad_input_gives_exit_codes_not_tracebacks(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nname: x\nseed: 1\nfamilies:\n  - name: a\n    count: 1\n")
    assert main(["bench", str(bad), "-o", str(tmp_path / "o")]) == 3
    assert f"{bad}:5: families[0]: missing required key 'base'" in capsys.readouterr().err
    suite = _suite(tmp_path)
    assert main(["bench", str(suite), "-o", str(tmp_path / "o"), "--planners", "nope"]) == 2
    assert main(["bench", str(suite), "-o", str(tmp_path / "o"), "--jobs", "0"]) == 2
    assert main(["bench", str(suite), "-o", str(tmp_path / "g"), "--generate-only"]) == 0
    assert len(list((tmp_path / "g" / "problems" / "octor").glob("*.yaml"))) == 3
