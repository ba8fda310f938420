"""Run benchmark tasks on a Ray cluster (optional: ``pip install 'tentacle-planner[ray]'``).

Why Ray (not Dask): the workers must be *stateful* and long-lived -- each keeps a
:class:`~planner.nlp.PlannerWorkspace` whose built CasADi/IPOPT solvers (slow to
build) are reused across problems -- and a hung task must be killable without losing the
rest. Ray actors are exactly that: ``jobs`` actors, one task at a time each, and
``ray.kill`` ends a hung actor's process (a fresh actor replaces it). Dask's actors are
experimental, and a Dask task cannot be cancelled once it runs on a worker thread.

Semantics match :func:`planner.bench.runner.run_local`: an actor first loads the scene and
builds its solvers (untimed, ``warm_timeout``), then runs the configuration with
``time_limit + grace`` s before it is killed (``timeout``); an actor that dies records
``crash``; a planner exception records ``error``. Records are identical to the local
backend's for the same tasks (same seeds; the planners are deterministic when they finish
inside their time).
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import asdict
from typing import Any

from planner.bench.baselines import BenchStatus, RunRecord, failure
from planner.bench.runner import (
    DEFAULT_GRACE,
    DEFAULT_WARM_TIMEOUT,
    Task,
    error_record,
    perform,
    prepare,
)

logger = logging.getLogger(__name__)


class BenchActor:
    """The state of one Ray worker: a workspace (solvers kept warm) and the scene of the
    task being run."""

    def __init__(self, options: Any = None) -> None:
        from planner.nlp import PlannerWorkspace

        self.workspace = PlannerWorkspace(options)
        self.scene: Any = None
        self.build = 0.0
        self.error: dict | None = None

    def warm(self, task: dict) -> float:
        """Load the scene and build its solvers; seconds spent building."""
        t = Task(**task)
        t0 = time.perf_counter()
        self.error = None
        try:
            self.scene, self.build = prepare(t, self.workspace)
        except Exception as exc:
            self.scene = None
            self.error = error_record(t, exc, time.perf_counter() - t0).to_dict()
        return self.build

    def run(self, task: dict) -> dict:
        """The record (as a dict) of ``task`` on the scene :meth:`warm` loaded."""
        t = Task(**task)
        if self.error is not None:
            return self.error
        t0 = time.perf_counter()
        try:
            return perform(t, self.scene, self.workspace, self.build).to_dict()
        except Exception as exc:
            return error_record(t, exc, time.perf_counter() - t0).to_dict()


class _Slot:
    def __init__(self, actor: Any) -> None:
        self.actor = actor
        self.task: Task | None = None
        self.ref: Any = None
        self.phase = ""
        self.started = 0.0
        self.deadline = math.inf


def run_ray(tasks: Iterable[Task], sink: Callable[[RunRecord], None], *, jobs: int = 1,
            grace: float = DEFAULT_GRACE, warm_timeout: float = DEFAULT_WARM_TIMEOUT,
            address: str | None = None, init_kwargs: dict[str, Any] | None = None,
            options: Any = None) -> None:
    """Run ``tasks`` on ``jobs`` Ray actors; ``sink`` gets each record as it finishes.

    Uses the Ray session already initialised in this process if there is one; otherwise
    joins ``address`` (e.g. ``"ray://host:10001"`` or ``"auto"``) or starts a local cluster
    (``init_kwargs`` go to ``ray.init``), and shuts it down at the end. ``options``: the
    actors' :class:`~planner.nlp.SolverOptions` (None: the defaults).
    """
    import ray

    pending = deque(tasks)
    if not pending:
        return
    own = not ray.is_initialized()
    if own:
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is None:
            kw["num_cpus"] = jobs
        kw.update(init_kwargs or {})
        ray.init(address=address, **kw)
    pool = _Pool(min(jobs, len(pending)), sink, grace, warm_timeout, options)
    try:
        while pending or pool.busy():
            pool.fill(pending)
            pool.collect()
            pool.expire()
    finally:
        pool.close()
        if own:
            ray.shutdown()


class _Pool:
    """The actors of :func:`run_ray` and their tasks: each slot warms, then runs, one task
    at a time; a failed or overdue actor is killed and replaced by a fresh one."""

    def __init__(self, size: int, sink: Callable[[RunRecord], None], grace: float,
                 warm_timeout: float, options: Any) -> None:
        import ray

        self.sink, self.grace, self.warm_timeout, self.options = (sink, grace, warm_timeout,
                                                                  options)
        self.remote = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(BenchActor)
        self.slots = [_Slot(self.remote.remote(options)) for _ in range(size)]

    def busy(self) -> bool:
        return any(s.task is not None for s in self.slots)

    def fill(self, pending: deque[Task]) -> None:
        """Give every idle slot the next pending task (its warm-up first)."""
        for s in self.slots:
            if s.task is None and pending:
                s.task = pending.popleft()
                s.phase, s.started = "warm", time.perf_counter()
                s.deadline = s.started + self.warm_timeout
                s.ref = s.actor.warm.remote(asdict(s.task))

    def collect(self) -> None:
        """Wait (at most until the nearest deadline, and 1 s) for a result and handle every
        ready one: a warm-up starts the run, a run's record goes to the sink."""
        import ray
        from ray.exceptions import GetTimeoutError, RayActorError, RayError

        busy = [s for s in self.slots if s.task is not None]
        now = time.perf_counter()
        timeout = max(0.0, min(min(s.deadline for s in busy) - now, 1.0))
        ready, _ = ray.wait([s.ref for s in busy], num_returns=1, timeout=timeout)
        ready_ids = set(ready)
        for s in busy:
            if s.ref not in ready_ids:
                continue
            try:
                value = ray.get(s.ref, timeout=0)
            except (RayActorError, GetTimeoutError) as exc:
                self.fail(s, BenchStatus.CRASH, f"Ray actor died: {type(exc).__name__}")
                continue
            except RayError as exc:
                self.fail(s, BenchStatus.ERROR, f"Ray task failed: {exc}"[:500])
                continue
            task = s.task
            assert task is not None
            if s.phase == "warm":
                s.phase, s.started = "run", time.perf_counter()
                s.deadline = s.started + task.time_limit + self.grace
                s.ref = s.actor.run.remote(asdict(task))
            else:
                self.sink(RunRecord.from_dict(value))
                s.task, s.ref = None, None

    def expire(self) -> None:
        """Record ``timeout`` for, and replace, every actor past its deadline."""
        now = time.perf_counter()
        for s in self.slots:
            if s.task is not None and now > s.deadline:
                what = "run" if s.phase == "run" else "solver build"
                logger.warning("%s on %s: %s timed out, actor killed", s.task.planner,
                               s.task.problem, what)
                self.fail(s, BenchStatus.TIMEOUT, f"{what} exceeded its limit; actor killed")

    def fail(self, slot: _Slot, status: BenchStatus, message: str) -> None:
        """Record ``status`` for the slot's task, kill its actor and start a fresh one."""
        import ray
        from ray.exceptions import RayError

        task = slot.task
        assert task is not None
        self.sink(failure(status, planner=task.planner, problem=task.problem,
                          family=task.family, seed=task.seed, time_limit=task.time_limit,
                          seconds=time.perf_counter() - slot.started, message=message))
        try:
            ray.kill(slot.actor, no_restart=True)
        except RayError:
            pass
        slot.actor, slot.task, slot.ref = self.remote.remote(self.options), None, None

    def close(self) -> None:
        """Kill every actor."""
        import ray
        from ray.exceptions import RayError

        for s in self.slots:
            try:
                ray.kill(s.actor, no_restart=True)
            except RayError:
                pass
