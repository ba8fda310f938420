"""Compiled CasADi Functions: the same values as CasADi's virtual machine, built once."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import planner.compiled as pc
from planner.compiled import CompileError, compile_functions, library_path


def _functions() -> list[ca.Function]:
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    f = ca.Function("f_test", [x, p], [ca.sin(x) * p[0] + ca.dot(x, x) * p[1]])
    g = ca.Function("g_test", [x], [ca.jacobian(ca.exp(x[0]) * x, x)])
    return [f, g]


def test_compiled_functions_equal_the_virtual_machine_and_are_cached(tmp_path) -> None:
    fns = _functions()
    compiled = compile_functions(fns, tmp_path)
    rng = np.random.default_rng(3)
    x, p = rng.normal(size=3), rng.normal(size=2)
    # against the closed forms, not only against CasADi
    np.testing.assert_allclose(np.asarray(compiled[0](x, p)).ravel(),
                               np.sin(x) * p[0] + x @ x * p[1], rtol=1e-14)
    expect = np.exp(x[0]) * (np.eye(3) + np.outer(x, [1.0, 0.0, 0.0]))
    np.testing.assert_allclose(np.asarray(compiled[1](x)), expect, rtol=1e-14)
    # mapped like any Function
    xs = rng.normal(size=(3, 4))
    np.testing.assert_allclose(np.asarray(compiled[0].map(4)(xs, p)),
                               np.asarray(fns[0].map(4)(xs, p)), rtol=1e-14)
    libraries = sorted(tmp_path.glob("*.so"))
    assert [lib.name for lib in libraries] == sorted(library_path(f, tmp_path)[0].name
                                                     for f in fns)
    stamps = [lib.stat().st_mtime_ns for lib in libraries]
    compile_functions(fns, tmp_path)  # from the cache: nothing rebuilt
    assert [lib.stat().st_mtime_ns for lib in libraries] == stamps


def test_a_missing_compiler_is_an_error_not_a_fallback(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(pc, "COMPILER", ("no-such-compiler-here", "-O1", "-shared", "-fPIC"))
    with pytest.raises(CompileError, match="not found"):
        compile_functions(_functions(), tmp_path)


def test_a_compiler_failure_names_the_function(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(pc, "COMPILER", ("gcc", "-O1", "-shared", "-fPIC", "-fno-such-option-here"))
    with pytest.raises(CompileError, match="f_test"):
        compile_functions(_functions()[:1], tmp_path)


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("TENTACLE_CACHE", str(tmp_path / "here"))
    assert pc.cache_dir() == tmp_path / "here"
    monkeypatch.delenv("TENTACLE_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert pc.cache_dir() == tmp_path / "tentacle-planner"
