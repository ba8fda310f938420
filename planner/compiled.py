"""CasADi Functions generated as C, compiled with the system's C compiler and cached on disk.

The trajectory NLP's per-configuration derivative blocks (:mod:`planner.assembly`) are SX
Functions that CasADi's virtual machine evaluates once per configuration and iteration.
Compiled, they are several times faster: on ``scenes/reach-through-gap.yaml`` (45
configurations, one mesh) the mapped Hessian block took 16.5 ms in the virtual machine and
3.4 ms compiled with ``gcc -O1`` (the Jacobian block 5.2 vs 1.6 ms); ``-O0`` gained almost
nothing (13 ms), ``-O2`` no more than ``-O1`` for twice the compile time (25 vs 14 s).

A compiled library is named by a hash of its generated source, the compiler command and
the CasADi version, and kept in :func:`cache_dir`: the first build of a problem structure
pays the compile (the blocks of one trajectory NLP are compiled in parallel), later ones in
any process load the library. A library is written under a temporary name and renamed into
place, so concurrent processes never load a half-written file.
"""

from __future__ import annotations

import hashlib
import logging
import os
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

logger = logging.getLogger(__name__)

#: The compiler command (the C compiler on ``PATH``) and its flags.
COMPILER = ("gcc", "-O1", "-shared", "-fPIC")


class CompileError(RuntimeError):
    """The C compiler is missing or failed on generated code."""


def cache_dir() -> Path:
    """Where compiled libraries are kept: ``$TENTACLE_CACHE``, else
    ``$XDG_CACHE_HOME/tentacle-planner``, else ``~/.cache/tentacle-planner``."""
    if os.environ.get("TENTACLE_CACHE"):
        return Path(os.environ["TENTACLE_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "tentacle-planner"


def _source(fn: ca.Function) -> str:
    """The C source of ``fn`` (CasADi's code generator, no main, no header)."""
    gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    gen.add(fn)
    return gen.dump()


def library_path(fn: ca.Function, directory: Path) -> tuple[Path, str]:
    """``(path of fn's compiled library in directory, its C source)``."""
    source = _source(fn)
    key = hashlib.sha256("\0".join([source, " ".join(COMPILER), ca.__version__])
                         .encode()).hexdigest()[:20]
    return directory / f"{fn.name()}-{key}.so", source


def compile_functions(fns: Sequence[ca.Function], directory: Path | None = None
                      ) -> list[ca.Function]:
    """``fns`` compiled (from the cache where there already): the same inputs, outputs and
    values, evaluated as machine code. The missing libraries are compiled concurrently.

    Raises:
        CompileError: the compiler is not on ``PATH``, or it rejected a source (its
            message included).
    """
    directory = cache_dir() if directory is None else Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = [library_path(fn, directory) for fn in fns]
    jobs = []
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        for fn, (path, source) in zip(fns, paths, strict=True):
            if path.exists():
                continue
            c_file = Path(tmp) / f"{fn.name()}.c"
            c_file.write_text(source)
            target = Path(tmp) / path.name
            try:
                proc = subprocess.Popen([*COMPILER, str(c_file), "-o", str(target), "-lm"],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                        text=True)
            except FileNotFoundError as exc:
                raise CompileError(f"C compiler {COMPILER[0]!r} not found on PATH") from exc
            jobs.append((fn, path, target, proc))
        for fn, path, target, proc in jobs:
            _, errors = proc.communicate()
            if proc.returncode != 0:
                raise CompileError(f"{COMPILER[0]} failed on {fn.name()}: "
                                   f"{errors.strip()[-2000:]}")
            os.replace(target, path)
            logger.info("compiled %s -> %s", fn.name(), path)
    return [ca.external(fn.name(), str(path)) for fn, (path, _) in zip(fns, paths, strict=True)]
