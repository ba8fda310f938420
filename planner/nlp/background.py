"""The detached process that compiles a trajectory structure in the background
(started by :func:`planner.nlp.structure.start_background_compile`)."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

from planner.nlp.context import Context
from planner.nlp.ik_problem import compile_ik
from planner.nlp.keys import piece_store
from planner.nlp.structure import (
    CompileJob,
    compile_structure,
    failure_record,
    hold_lock,
    load_structure,
)
from planner.nlp.trajectory import trajectory_functions


def run_job(job_file: str) -> int:
    """The background process: build the job's Functions and compile them, holding the
    directory's lock (recording a failure, so that it is not retried)."""
    os.nice(19)
    with open(job_file, "rb") as f:
        job: CompileJob = pickle.load(f)
    os.unlink(job_file)
    directory = Path(job.directory)
    lock = hold_lock(directory)
    if lock is None or load_structure(directory, job.digest) is not None:
        return 0
    try:
        ctx = Context(job.scene, job.key, pieces=piece_store(job.options.cache_dir))
        if job.kind == "ik":
            compile_ik(ctx, job.options, directory, job.digest, concurrent=False)
        else:
            compile_structure(trajectory_functions(ctx, job.weights, job.key.waypoints),
                              directory, job.digest, concurrent=False)
        return 0
    except Exception as exc:
        failure_record(directory, job.digest).write_text(f"{type(exc).__name__}: {exc}\n")
        return 1
    finally:
        lock.close()
