"""Per-structure compiled Functions of the NLPs, built in CasADi or loaded compiled.

A trajectory NLP of a scene without meshes is an MX graph of calls to a fixed set of SX
Functions (:class:`TrajectoryFunctions`: the rows of one configuration and their bounds,
the travel rows and the segment cost, each with the derivative blocks the assembled
Jacobian and Hessian are made of); the IK's solvers are as fixed
(:func:`planner.nlp.ik_problem.compile_ik`). They depend on the problem's structure only --
the :class:`planner.nlp.keys.ProblemKey`, the cost weights, the solver options and the
code that builds them -- so they are kept compiled in the cache directory
(:mod:`planner.nlp.compiled`) under a digest of exactly that (:func:`structure_digest`): a
process that finds them there loads them in milliseconds instead of building the SX
graphs (most of a build), and evaluates them as machine code.

A structure is compiled by :func:`compile_structure` (``tentacle warmup``, or a plan with
``compile_derivatives``) or in the background (:func:`start_background_compile`, a
detached process at the lowest priority, one per cache directory at a time), while plans
use the virtual machine. Its manifest ``<digest>.json`` is written last, by an atomic
rename, after every library and its digest record: a structure without a manifest, or
with a library that fails its digest check, is never loaded.
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import logging
import os
import pickle
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import IO, Any, TypeVar

import casadi as ca

from planner.nlp import compiled
from planner.nlp.keys import ProblemKey
from planner.nlp.options import CostWeights, SolverOptions

logger = logging.getLogger(__name__)

T = TypeVar("T")

#: The sources a structure's Functions are built from (globs below the project's root):
#: every module the builders (:mod:`planner.nlp.trajectory`, :mod:`planner.nlp.ik_problem`)
#: import, directly or not (a test checks the list against the import graph). The modules
#: that only drive built solvers (the IK's search, refinement, the workspace) are not in
#: it, so editing them keeps the compiled structures.
_SOURCES = ("kinematics/*.py",
            *(f"planner/nlp/{name}.py" for name in (
                "assembly", "compiled", "context", "distance", "field_derivatives",
                "ik_problem", "keys", "layout", "mesh_field", "options", "slots", "solve",
                "status", "structure", "trajectory")),
            *(f"planner/geometry/{name}.py" for name in (
                "convex", "primitives", "sdf", "shapes", "wrap")),
            *(f"planner/scene/{name}.py" for name in ("mesh", "model", "reader")))
#: Which Functions share a library (compiled concurrently, one compiler each).
_GROUPS = (("hess_inner",), ("hess_last",), ("jac_inner", "jac_last"),
           ("inner", "inner_bounds", "last", "last_bounds", "travel", "jac_travel",
            "hess_travel", "segment", "grad_segment", "hess_segment"))


@functools.cache
def source_digest() -> str:
    """SHA-256 of the source files the structures are built from (:data:`_SOURCES`), so
    that a changed formula never loads an old library."""
    root = Path(__file__).resolve().parents[2]
    digest = hashlib.sha256()
    for pattern in _SOURCES:
        for path in sorted(root.glob(pattern)):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


#: The fields of :class:`~planner.nlp.options.SolverOptions` that no compiled Function
#: depends on, left out of :func:`structure_digest`: where the files live and whether to
#: compile; the settings that ``nlpsol`` and ``sqpmethod`` take when a structure is loaded
#: (tolerances, iteration and line-search limits, the barrier strategy, the largest
#: Hessian perturbation, MUMPS's scaling, the early stop); and the slot counts, which the
#: problem key holds as the count a structure uses.
RUNTIME_OPTIONS = frozenset({
    "cache_dir", "compile_derivatives", "background_compile", "load_compiled", "early_stop",
    "tol", "constr_viol_tol", "max_iter", "mu_strategy", "max_hessian_perturbation",
    "mumps_permuting_scaling",
    "gauss_newton_iter", "gauss_newton_tol", "gauss_newton_line_search",
    "gauss_newton_beta", "obstacle_slots", "ik_slots"})


def structure_digest(kind: str, key: ProblemKey, options: SolverOptions,
                     weights: CostWeights) -> str:
    """The name of a structure's compiled Functions: a digest of ``kind``, the problem key,
    the cost weights, the solver options the Functions are built from (all but
    :data:`RUNTIME_OPTIONS`), the sources (:func:`source_digest`), CasADi's version and the
    compiler command."""
    digest = hashlib.sha256()
    baked = {f.name: getattr(options, f.name) for f in fields(options)
             if f.name not in RUNTIME_OPTIONS}
    for part in (kind, repr(key), repr(weights), repr(sorted(baked.items())),
                 source_digest(), ca.__version__, " ".join(compiled.COMPILER)):
        digest.update(part.encode())
        digest.update(b"\0")
    return f"{kind}-{digest.hexdigest()[:24]}"


@dataclass(frozen=True)
class TrajectoryFunctions:
    """The SX (or compiled) Functions a trajectory NLP without meshes is assembled from.

    ``inner`` / ``last``: ``(v, slots, clearance, obstacles, goal, margin_scale) -> rows``
    of an inner / the final configuration, ``v = (z row-major (3n,), e (nx,))``;
    ``inner_bounds`` / ``last_bounds``: ``(clearance, obstacles, goal) -> (lb, ub)`` of
    those rows; ``jac_*`` and ``hess_*``: their derivative blocks
    (:func:`planner.nlp.assembly.block_jacobian`, :func:`~planner.nlp.assembly.block_hessian`);
    ``travel``: ``(z_i, z_{i+1}) (6n,) -> (M - 1,)`` squared sample displacements;
    ``segment``: ``(z_i, z_{i+1}) -> cost`` of the terms coupling two waypoints,
    ``grad_segment``: ``-> (cost, gradient (6n,))``."""

    inner: ca.Function
    inner_bounds: ca.Function
    last: ca.Function
    last_bounds: ca.Function
    jac_inner: ca.Function
    jac_last: ca.Function
    hess_inner: ca.Function
    hess_last: ca.Function
    travel: ca.Function
    jac_travel: ca.Function
    hess_travel: ca.Function
    segment: ca.Function
    grad_segment: ca.Function
    hess_segment: ca.Function

    def named(self) -> dict[str, ca.Function]:
        """Every Function by its field name."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _manifest(directory: Path, digest: str) -> Path:
    return directory / f"{digest}.json"


def failure_record(directory: Path, digest: str) -> Path:
    """Where a failed compile of structure ``digest`` records its error."""
    return directory / f"{digest}.failed"


def read_manifest(directory: Path, digest: str) -> dict[str, Any] | None:
    """The manifest of structure ``digest`` (``{"libraries": {role: file}, "meta": {...}}``),
    or None when it is missing or unreadable, or one of its libraries is missing or fails
    its digest check (:func:`planner.nlp.compiled.is_intact`)."""
    try:
        manifest = json.loads(_manifest(directory, digest).read_text())
        files = set(manifest["libraries"].values())
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    for name in files:
        if not compiled.is_intact(directory / name):
            logger.warning("compiled library %s does not match its digest: not loaded",
                           directory / name)
            return None
    return manifest


def write_manifest(directory: Path, digest: str, libraries: dict[str, str],
                   meta: dict[str, Any] | None = None) -> None:
    """Record structure ``digest`` as compiled: its libraries by role (file names in
    ``directory``, each already installed with its digest record) and ``meta``; written
    under a temporary name and renamed into place."""
    with tempfile.NamedTemporaryFile("w", dir=directory, suffix=".json.tmp",
                                     delete=False) as tmp:
        json.dump({"libraries": libraries, "meta": meta or {}}, tmp)
    os.replace(tmp.name, _manifest(directory, digest))
    logger.info("compiled structure %s in %s", digest, directory)


def library_job(directory: Path, digest: str, role: str, fns: list[ca.Function], *,
                cse: bool = False) -> tuple[str, Path, Callable[[], str]]:
    """The :func:`planner.nlp.compiled.compile_sources` job of the library ``role`` of
    structure ``digest`` holding ``fns`` (``cse``: through
    :func:`planner.nlp.compiled.common_subexpressions` first)."""
    name = f"{digest}_{role}".replace("-", "_")

    def generate() -> str:
        return compiled.source(name, [compiled.common_subexpressions(f) for f in fns]
                               if cse else fns)

    return name, directory / f"{digest}-{role}.so", generate


def load_structure(directory: Path, digest: str) -> TrajectoryFunctions | None:
    """The compiled Functions of trajectory structure ``digest``, or None where
    :func:`read_manifest` finds none."""
    manifest = read_manifest(directory, digest)
    if manifest is None:
        return None
    try:
        return TrajectoryFunctions(**{
            name: ca.external(name, str(directory / manifest["libraries"][group[0]]))
            for group in _GROUPS for name in group})
    except (RuntimeError, TypeError, KeyError) as exc:
        logger.warning("compiled structure %s could not be loaded: %s", digest, exc)
        return None


def compile_structure(fns: TrajectoryFunctions, directory: Path, digest: str, *,
                      concurrent: bool = True) -> None:
    """Compile ``fns`` into the libraries of trajectory structure ``digest`` (one compiler
    per library at once, or one after another) and write its manifest.

    Raises:
        planner.nlp.compiled.CompileError: the compiler is missing or failed.
    """
    named = fns.named()
    jobs = [library_job(directory, digest, group[0], [named[n] for n in group])
            for group in _GROUPS]
    compiled.compile_sources(jobs, directory, concurrent=concurrent)
    write_manifest(directory, digest, {group[0]: path.name
                                       for group, (_, path, _) in zip(_GROUPS, jobs,
                                                                      strict=True)})


def cached_or_built(kind: str, scene: Any, key: ProblemKey, options: SolverOptions,
                    weights: CostWeights, *, load: Callable[[Path, str], T | None],
                    build: Callable[[], T], compile_into: Callable[[Path, str], None]) -> T:
    """A structure's solvers: ``load(directory, digest)`` from the cache where compiled;
    else, with ``compile_derivatives``, ``compile_into(directory, digest)`` now and load
    them; else ``build()`` for the virtual machine, starting a background compile where
    ``background_compile``.

    Raises:
        planner.nlp.compiled.CompileError: the compiler is missing or failed, or what it
            compiled does not load.
    """
    directory = compiled.ensure_directory(options.cache_dir)
    digest = structure_digest(kind, key, options, weights)
    loaded = load(directory, digest)
    if loaded is not None:
        return loaded
    if options.compile_derivatives:
        compile_into(directory, digest)
        loaded = load(directory, digest)
        if loaded is None:
            raise compiled.CompileError(f"compiled structure {digest} did not load")
        return loaded
    if options.background_compile:
        start_background_compile(CompileJob(kind, scene, key, options, weights,
                                            str(directory), digest))
    return build()


def hold_lock(directory: Path) -> IO[bytes] | None:
    """The cache directory's background-compile lock, held (an exclusive ``flock`` on
    ``background.lock``, released by the system when its holder exits however it exits),
    or None when another process holds it."""
    handle = open(directory / "background.lock", "ab")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    return handle


@dataclass(frozen=True)
class CompileJob:
    """What a background compile builds: the structure of ``kind`` for ``scene`` under
    ``key``, ``options`` and ``weights``, into ``directory`` as ``digest``."""

    kind: str
    scene: Any
    key: ProblemKey
    options: SolverOptions
    weights: CostWeights
    directory: str
    digest: str


def start_background_compile(job: CompileJob) -> bool:
    """Start a detached process that compiles ``job``'s structure, one compiler at a time
    at the lowest priority, unless a background compile of this cache directory is
    running (one at a time) or this structure failed to compile before (its record);
    True when one was started. The process outlives its parent."""
    directory = Path(job.directory)
    if failure_record(directory, job.digest).exists():
        return False
    lock = hold_lock(directory)
    if lock is None:
        return False
    lock.close()  # the child takes it; a second child started meanwhile finds it taken
    with tempfile.NamedTemporaryFile("wb", dir=directory, suffix=".job",
                                     delete=False) as tmp:
        pickle.dump(job, tmp)
    try:
        with open(directory / "background.log", "ab") as log:
            subprocess.Popen([sys.executable, "-c", _CHILD, tmp.name],
                             stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                             start_new_session=True, close_fds=True)
    except OSError as exc:
        logger.warning("background compile could not start: %s", exc)
        os.unlink(tmp.name)
        return False
    logger.info("compiling structure %s in the background", job.digest)
    return True


#: The background process's program (``python -c``; its argument: the job file).
_CHILD = ("import sys; from planner.nlp.background import run_job; "
          "sys.exit(run_job(sys.argv[1]))")
