"""CasADi Functions generated as C, compiled with the system's C compiler and cached on disk.

The trajectory NLP's per-configuration derivative blocks (:mod:`planner.nlp.assembly`) are SX
Functions that CasADi's virtual machine evaluates once per configuration and iteration.
Compiled, they are several times faster. They are compiled with ``-O1``: ``-O0`` gains
little over the virtual machine, and ``-O2`` gains no more than ``-O1`` for a longer
compile.

The IK's Gauss-Newton SQP is compiled the same way, as one library of its oracle and the
functions ``sqpmethod`` evaluates (:func:`compile_library`, loaded back by ``nlpsol``),
for a compile once per problem structure.

A compiled library is named by a hash of its functions (CasADi's serialisation), the
compiler command and the versions of CasADi and of this project, and kept in
:func:`cache_dir`: the first build of
a problem structure pays the compile (the libraries of one build are compiled in
parallel), later ones in any process load the library. A library is written under a
temporary name and renamed into place, so concurrent processes never load a half-written
file; beside it, ``<library>.sha256`` holds the SHA-256 of its bytes (written the same
way, after it). A library without that record, or whose bytes no longer match it
(truncated, corrupted, or half of a pair two builders wrote at once), is compiled again,
never loaded.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import logging
import os
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca
import platformdirs

logger = logging.getLogger(__name__)

#: The compiler command (the C compiler on ``PATH``) and its flags.
COMPILER = ("gcc", "-O1", "-shared", "-fPIC")
#: CasADi's code-generator options (part of every library's key).
_CODEGEN_OPTIONS = {"with_header": False}


class CompileError(RuntimeError):
    """The C compiler is missing or failed on generated code."""


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$TENTACLE_CACHE``, else the user's cache
    directory for ``tentacle-planner`` (:func:`platformdirs.user_cache_dir`: on Linux
    ``$XDG_CACHE_HOME/tentacle-planner``, by default ``~/.cache/tentacle-planner``)."""
    if os.environ.get("TENTACLE_CACHE"):
        return Path(os.environ["TENTACLE_CACHE"])
    return Path(platformdirs.user_cache_dir("tentacle-planner", appauthor=False))


def project_version() -> str:
    """This project's installed version (part of every library's key), or
    ``"uninstalled"`` when it runs from a source tree that pip never installed."""
    try:
        return importlib.metadata.version("tentacle-planner")
    except importlib.metadata.PackageNotFoundError:
        return "uninstalled"


def source(name: str, fns: Sequence[ca.Function]) -> str:
    """The C source of a library ``name`` holding ``fns`` (CasADi's code generator, no
    main, no header)."""
    gen = ca.CodeGenerator(f"{name}.c", dict(_CODEGEN_OPTIONS))
    for fn in fns:
        gen.add(fn)
    return gen.dump()


def library_path(fns: ca.Function | Sequence[ca.Function], directory: Path,
                 name: str | None = None, *, cse: bool = False) -> Path:
    """Where the compiled library of ``fns`` is kept in ``directory``: named ``name``
    (default: the one function's name) and a hash of the functions (CasADi's
    serialisation: cheaper than generating the source, so a cache hit costs little), the
    compiler command, the versions of CasADi and of this project
    (:func:`project_version`), the code-generator options and ``cse`` (see
    :func:`compile_library`)."""
    fns = [fns] if isinstance(fns, ca.Function) else list(fns)
    name = fns[0].name() if name is None else name
    digest = hashlib.sha256()
    for part in (name, " ".join(COMPILER), ca.__version__, project_version(),
                 repr(_CODEGEN_OPTIONS),
                 f"cse={cse}", *(fn.serialize() for fn in fns)):
        digest.update(part.encode())
        digest.update(b"\0")
    return directory / f"{name}-{digest.hexdigest()[:20]}.so"


def ensure_directory(directory: Path | str | None) -> Path:
    """``directory`` (default :func:`cache_dir`), created if missing."""
    directory = cache_dir() if directory is None else Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return directory


def _digest_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def is_intact(path: Path) -> bool:
    """Whether the library ``path`` exists with the SHA-256 its record beside it holds."""
    try:
        return _digest_path(path).read_text().strip() == _sha256(path)
    except OSError:
        return False


def _install(target: Path, path: Path) -> None:
    """Move the freshly compiled ``target`` to ``path``, then record its digest (both by
    atomic renames)."""
    digest = _sha256(target)
    os.replace(target, path)
    record = target.with_name(target.name + ".sha256")
    record.write_text(digest + "\n")
    os.replace(record, _digest_path(path))


def compile_sources(libraries: Sequence[tuple[str, Path, Callable[[], str]]],
                    directory: Path, *, concurrent: bool = True) -> None:
    """Compile each ``(name, path, generate)`` whose ``path`` is missing or not intact
    (:func:`is_intact`; ``generate()`` returns the C source): all at once, or with
    ``concurrent=False`` one after another."""
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        jobs = []
        for name, path, generate in libraries:
            if is_intact(path):
                continue
            if path.exists():
                logger.warning("compiled library %s does not match its digest: compiling "
                               "it again", path)
            c_file = Path(tmp) / f"{name}.c"
            c_file.write_text(generate())
            jobs.append((name, path, Path(tmp) / path.name,
                         _start_compiler(c_file, Path(tmp) / path.name)))
            if not concurrent:
                _finish(*jobs.pop())
        for job in jobs:
            _finish(*job)


def _start_compiler(c_file: Path, target: Path) -> subprocess.Popen[str]:
    try:
        return subprocess.Popen([*COMPILER, str(c_file), "-o", str(target), "-lm"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    except FileNotFoundError as exc:
        raise CompileError(f"C compiler {COMPILER[0]!r} not found on PATH") from exc


def _finish(name: str, path: Path, target: Path, proc: subprocess.Popen[str]) -> None:
    """Wait for ``proc`` compiling ``name`` into ``target``; install it as ``path``."""
    _, errors = proc.communicate()
    if proc.returncode != 0:
        raise CompileError(f"{COMPILER[0]} failed on {name}: {errors.strip()[-2000:]}")
    _install(target, path)
    logger.info("compiled %s -> %s", name, path)


def compile_functions(fns: Sequence[ca.Function], directory: Path | str | None = None
                      ) -> list[ca.Function]:
    """``fns`` compiled (from the cache where there already): the same inputs, outputs and
    values, evaluated as machine code. The missing libraries are compiled concurrently.

    Raises:
        CompileError: the compiler is not on ``PATH``, or it rejected a source (its
            message included).
    """
    directory = ensure_directory(directory)
    paths = [library_path(fn, directory) for fn in fns]
    compile_sources([(fn.name(), path, lambda fn=fn: source(fn.name(), [fn]))
              for fn, path in zip(fns, paths, strict=True)], directory)
    return [ca.external(fn.name(), str(path)) for fn, path in zip(fns, paths, strict=True)]


def compile_library(name: str, fns: Sequence[ca.Function],
                    directory: Path | str | None = None, *, cse: bool = False) -> Path:
    """One library named ``name`` holding ``fns``, compiled (or found in the cache): for
    example an ``nlpsol``'s oracle ``nlp`` and the derivative Functions it evaluates,
    loaded back with ``casadi.nlpsol(name, plugin, str(path), options)``. ``cse``: each
    function goes through :func:`common_subexpressions` first (only when compiling).

    Raises:
        CompileError: as :func:`compile_functions`.
    """
    directory = ensure_directory(directory)
    path = library_path(fns, directory, name, cse=cse)

    def generate() -> str:
        return source(name, [common_subexpressions(f) for f in fns] if cse else fns)

    compile_sources([(name, path, generate)], directory)
    return path


def common_subexpressions(fn: ca.Function) -> ca.Function:
    """``fn`` (an SX Function) rebuilt with CasADi's common-subexpression elimination: the
    same values in fewer instructions, so less C to compile."""
    sx = fn.sx_in()
    return ca.Function(fn.name(), sx, fn.call(sx), fn.name_in(), fn.name_out(), {"cse": True})
