"""Running benchmark tasks: long-lived worker processes with hard timeouts, JSONL results.

A :class:`Task` is one problem x one planner configuration. :func:`run_local` keeps
``jobs`` worker processes (``multiprocessing`` context ``spawn``), each with its own
:class:`~planner.nlp.PlannerWorkspace` kept across tasks so built solvers stay warm, and
hands each idle worker one task at a time. A worker first builds (or finds cached) the
solvers of the task's scene structure -- not timed, at most ``warm_timeout`` s -- and says
so; from then on it has ``time_limit + grace`` s, after which the parent kills it, records
``timeout`` and starts a fresh worker. A worker that dies records ``crash``; an exception
in a planner records ``error``. Nothing of that stops the batch.

With ``fresh=True`` every task gets a new worker process (one process per run): nothing
built or imported for one problem helps the next, and the record's ``build_time`` is what
a user's first plan of that scene pays. With ``pin=True`` worker ``i`` runs on one core of
the parent's allowed set (core ``i mod n``), so runs do not migrate or share a core.

Every finished run is appended to ``results.jsonl`` (:class:`ResultsFile`: one JSON object
per line, flushed and fsynced), so a killed batch resumed with the same file repeats no
(problem, planner) pair already recorded and loses none that finished.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing as mp
import os
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, TextIO

from planner.bench.baselines import BenchStatus, RunRecord, failure

logger = logging.getLogger(__name__)

#: Seconds beyond a task's time limit before its worker is killed (a kill loses the
#: worker's warm solvers, and a planner may overrun its deadline: a solve or a verify that
#: does not stop at it).
DEFAULT_GRACE = 60.0
#: Seconds a worker may spend building the solvers of a new structure.
DEFAULT_WARM_TIMEOUT = 300.0


@dataclass(frozen=True)
class Task:
    """One run: ``planner`` (a configuration name) on the scene file ``scene_path``."""

    problem: str
    family: str
    scene_path: str
    planner: str
    seed: int
    time_limit: float

    @property
    def key(self) -> tuple[str, str]:
        return (self.problem, self.planner)


# ---- results ----
class ResultsFile:
    """Append-only JSONL of :class:`RunRecord` s; a torn last line (a kill mid-write) is
    ignored and overwritten on the next append."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def records(self) -> list[RunRecord]:
        """Every complete record, in file order (later duplicates win in :meth:`done`)."""
        if not self.path.exists():
            return []
        out = []
        with self.path.open("r", encoding="utf-8") as fh:
            for n, line in enumerate(fh, 1):
                if not line.endswith("\n"):
                    logger.warning("%s:%d: torn last line ignored", self.path, n)
                    break
                try:
                    out.append(RunRecord.from_dict(json.loads(line)))
                except (ValueError, TypeError) as exc:
                    logger.warning("%s:%d: unreadable record ignored (%s)", self.path, n, exc)
        return out

    def done(self) -> set[tuple[str, str]]:
        """``(problem, planner)`` pairs already recorded."""
        return {(r.problem, r.planner) for r in self.records()}

    def _repair(self) -> None:
        """Cut a torn last line so appends start on a fresh line."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with self.path.open("r+b") as fh:
                fh.truncate(cut)

    def append(self, record: RunRecord) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._repair()
        line = json.dumps(record.to_dict(), allow_nan=False) + "\n"
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(line)
            fh.flush()
            os.fsync(fh.fileno())


# ---- the worker ----
def prepare(task: Task, workspace: Any) -> tuple[Any, float]:
    """Load ``task``'s scene and build (or find cached) its solvers: ``(scene, build
    seconds)``. Untimed: the run's clock starts after it."""
    from planner.bench.baselines import needs, warm
    from planner.scene.model import load_scene

    solvers = needs(task.planner)  # fails early on a bad name
    scene = load_scene(task.scene_path)
    return scene, warm(scene, workspace, solvers)


def perform(task: Task, scene: Any, workspace: Any, build: float = 0.0) -> RunRecord:
    """Run ``task``'s configuration on ``scene`` (timed) and measure it."""
    from planner.bench.baselines import measure, resolve

    fn = resolve(task.planner)
    t0 = time.perf_counter()
    attempt = fn(scene, seed=task.seed, time_limit=task.time_limit, workspace=workspace)
    seconds = time.perf_counter() - t0
    return measure(scene, task.planner, task.problem, task.family, task.seed,
                   task.time_limit, attempt, seconds, workspace, build)


def error_record(task: Task, exc: BaseException, seconds: float) -> RunRecord:
    """The ``error`` record of a planner (or scene load, or build) that raised."""
    logger.error("%s on %s raised: %s", task.planner, task.problem,
                 traceback.format_exc(limit=4))
    return failure(BenchStatus.ERROR, planner=task.planner, problem=task.problem,
                   family=task.family, seed=task.seed, time_limit=task.time_limit,
                   seconds=seconds, message=f"{type(exc).__name__}: {exc}")


def execute(task: Task, workspace: Any, started: Callable[[float], None] | None = None
            ) -> RunRecord:
    """Run ``task`` in this process: :func:`prepare` (then ``started(build_seconds)``),
    :func:`perform`. Exceptions become an ``error`` record."""
    t0 = time.perf_counter()
    try:
        scene, build = prepare(task, workspace)
        if started is not None:
            started(build)
        t0 = time.perf_counter()
        return perform(task, scene, workspace, build)
    except Exception as exc:  # recorded, never fatal to the batch
        return error_record(task, exc, time.perf_counter() - t0)


def _worker_main(conn: Any, log_path: str | None, options: Any = None,
                 cpu: int | None = None) -> None:
    """Entry point of a worker process: tasks in, ``("started", s)`` and ``("done",
    record)`` out, until it receives None. ``options``: the workspace's
    :class:`~planner.nlp.SolverOptions` (None: the defaults); ``cpu``: the one core to run
    on (None: any)."""
    if cpu is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cpu})
    from planner.nlp import PlannerWorkspace

    root = logging.getLogger()
    root.handlers[:] = [logging.FileHandler(log_path) if log_path else logging.NullHandler()]
    root.setLevel(logging.INFO if log_path else logging.WARNING)
    workspace = PlannerWorkspace(options)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, KeyboardInterrupt):
            return
        if msg is None:
            return
        task = Task(**msg)
        record = execute(task, workspace, lambda s: conn.send(("started", s)))
        conn.send(("done", record.to_dict()))


def worker_cpus(jobs: int) -> list[int]:
    """The core of each of ``jobs`` pinned workers: the parent's allowed cores, in order,
    reused round robin when there are fewer cores than jobs."""
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
    return [allowed[i % len(allowed)] for i in range(jobs)]


class _Worker:
    def __init__(self, ctx: Any, log_path: str | None, options: Any = None,
                 cpu: int | None = None) -> None:
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child, log_path, options, cpu),
                                daemon=False)
        self.options, self.cpu = options, cpu
        self.proc.start()
        child.close()
        self.task: Task | None = None
        self.deadline = math.inf
        self.started = 0.0
        self.running = False

    def send(self, task: Task, warm_timeout: float) -> None:
        self.task, self.running = task, False
        self.started = time.perf_counter()
        self.deadline = self.started + warm_timeout
        self.conn.send(asdict(task))

    def stop(self, kill: bool = False) -> None:
        if not kill:
            try:
                self.conn.send(None)
                self.proc.join(5.0)
            except (OSError, BrokenPipeError):
                pass
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join()
        self.conn.close()


def run_local(tasks: Iterable[Task], sink: Callable[[RunRecord], None], *, jobs: int = 1,
              grace: float = DEFAULT_GRACE, warm_timeout: float = DEFAULT_WARM_TIMEOUT,
              log_dir: str | Path | None = None, options: Any = None, fresh: bool = False,
              pin: bool = False) -> None:
    """Run ``tasks`` on ``jobs`` worker processes; ``sink`` gets each record as it finishes
    (in completion order). See the module docstring for timeouts, ``fresh`` and ``pin``.
    ``options``: the workers' :class:`~planner.nlp.SolverOptions` (None: the defaults)."""
    ctx = mp.get_context("spawn")
    pending = deque(tasks)
    if not pending:
        return
    logs = [None if log_dir is None else str(Path(log_dir) / f"worker-{i}.log")
            for i in range(jobs)]
    cpus: list[int | None] = list(worker_cpus(jobs)) if pin else [None] * jobs
    workers = [_Worker(ctx, logs[i], options, cpus[i])
               for i in range(min(jobs, len(pending)))]
    try:
        while pending or any(w.task is not None for w in workers):
            for w in workers:
                if w.task is None and pending:
                    w.send(pending.popleft(), warm_timeout)
            busy = [w for w in workers if w.task is not None]
            now = time.perf_counter()
            timeout = max(0.0, min(w.deadline for w in busy) - now)
            ready = wait([w.conn for w in busy], timeout=min(timeout, 1.0))
            for w in busy:
                if w.conn not in ready:
                    continue
                task = w.task
                assert task is not None
                try:
                    kind, payload = w.conn.recv()
                except (EOFError, OSError):
                    code = w.proc.exitcode if not w.proc.is_alive() else None
                    w.proc.join(1.0)
                    code = w.proc.exitcode if code is None else code
                    sink(failure(BenchStatus.CRASH, planner=task.planner, problem=task.problem,
                                 family=task.family, seed=task.seed,
                                 time_limit=task.time_limit,
                                 seconds=time.perf_counter() - w.started,
                                 message=f"worker died (exit code {code})"))
                    _replace(workers, w, ctx, logs)
                    continue
                if kind == "started":
                    w.running = True
                    w.started = time.perf_counter()
                    w.deadline = w.started + task.time_limit + grace
                else:
                    sink(RunRecord.from_dict(payload))
                    w.task = None
                    if fresh:
                        _replace(workers, w, ctx, logs, kill=False)
            now = time.perf_counter()
            for w in list(workers):
                if w.task is not None and now > w.deadline:
                    task = w.task
                    what = "run" if w.running else "solver build"
                    sink(failure(BenchStatus.TIMEOUT, planner=task.planner,
                                 problem=task.problem, family=task.family, seed=task.seed,
                                 time_limit=task.time_limit, seconds=now - w.started,
                                 message=f"{what} exceeded its limit; worker killed"))
                    logger.warning("%s on %s: %s timed out, worker restarted", task.planner,
                                   task.problem, what)
                    _replace(workers, w, ctx, logs, kill=True)
    finally:
        for w in workers:
            w.stop(kill=w.task is not None)


def _replace(workers: list[_Worker], w: _Worker, ctx: Any, logs: list[str | None],
             kill: bool = True) -> None:
    i = workers.index(w)
    w.task = None
    w.stop(kill=kill)
    workers[i] = _Worker(ctx, logs[i], w.options, w.cpu)


# ---- progress ----
class Progress:
    """A one-line progress bar on ``stream`` (``\\r``-redrawn on a terminal, a line per
    5 % otherwise): done/total, solved share, elapsed and remaining time."""

    def __init__(self, total: int, stream: TextIO | None = None, label: str = "bench",
                 initial: int = 0) -> None:
        self.total, self.stream, self.label = total, stream or sys.stderr, label
        self.done, self.solved, self.initial = initial, 0, initial
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._step = -1

    def update(self, record: RunRecord) -> None:
        self.done += 1
        self.solved += bool(record.solved)
        self.draw()

    def draw(self, final: bool = False) -> None:
        now = time.perf_counter()
        frac = self.done / self.total if self.total else 1.0
        step = int(frac * 20)
        if self._tty and not final and now - self._last < 0.25:
            return
        if not self._tty and not final and step == self._step:
            return
        self._last, self._step = now, step
        run = self.done - self.initial
        elapsed = now - self.t0
        eta = elapsed / run * (self.total - self.done) if run else math.nan
        bar = "#" * int(frac * 30) + "." * (30 - int(frac * 30))
        share = f"{100 * self.solved / run:.0f}%" if run else "-"
        eta_s = "?" if math.isnan(eta) else f"{eta / 60:.1f} min"
        line = (f"{self.label} [{bar}] {self.done}/{self.total}  solved {share}  "
                f"{elapsed / 60:.1f} min, eta {eta_s}")
        self.stream.write(("\r" + line) if self._tty else line + "\n")
        if final and self._tty:
            self.stream.write("\n")
        self.stream.flush()
