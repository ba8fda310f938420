"""Compiled CasADi Functions: the same values as CasADi's virtual machine, built once."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import planner.nlp.compiled as pc
from planner.nlp.compiled import CompileError, compile_functions, library_path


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
    assert [lib.name for lib in libraries] == sorted(library_path(f, tmp_path).name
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


def test_common_subexpressions_keep_the_values_in_fewer_instructions() -> None:
    x = ca.SX.sym("x", 2)
    shared = ca.sin(x[0] * x[1])
    fn = ca.Function("twice", [x], [ca.vertcat(ca.sin(x[0] * x[1]) ** 2, shared + x[0])],
                     ["x"], ["y"])
    reduced = pc.common_subexpressions(fn)
    assert reduced.n_instructions() < fn.n_instructions()
    assert reduced.name_in() == ["x"] and reduced.name_out() == ["y"]
    v = np.array([0.3, -1.7])
    s = np.sin(v[0] * v[1])
    np.testing.assert_allclose(np.asarray(reduced(v)).ravel(), [s ** 2, s + v[0]], rtol=1e-15)


def test_a_library_of_several_functions_is_named_by_them_and_cached(tmp_path) -> None:
    fns = _functions()
    path = pc.compile_library("pair", fns, tmp_path, cse=True)
    assert path.exists() and path.name.startswith("pair-")
    assert path == library_path(fns, tmp_path, "pair", cse=True)
    assert path != library_path(fns, tmp_path, "pair")  # cse is part of the key
    assert path != library_path(fns[::-1], tmp_path, "pair", cse=True)
    f = ca.external("f_test", str(path))
    x, p = np.array([0.1, 0.2, 0.3]), np.array([2.0, -1.0])
    np.testing.assert_allclose(np.asarray(f(x, p)).ravel(), np.sin(x) * 2.0 - x @ x,
                               rtol=1e-14)
    stamp = path.stat().st_mtime_ns
    assert pc.compile_library("pair", fns, tmp_path, cse=True) == path
    assert path.stat().st_mtime_ns == stamp


@pytest.mark.parametrize("damage", ["truncate", "flip", "no-record"])
def test_a_damaged_library_is_compiled_again_not_loaded(tmp_path, damage) -> None:
    """A cached library cut short, with a flipped byte, or without its digest record is
    compiled again: afterwards it matches its record and computes the closed form."""
    fns = _functions()[:1]
    compile_functions(fns, tmp_path)
    lib = library_path(fns[0], tmp_path)
    good = lib.read_bytes()
    if damage == "truncate":
        lib.write_bytes(good[:len(good) // 3])
    elif damage == "flip":
        lib.write_bytes(good[:100] + bytes([good[100] ^ 0xFF]) + good[101:])
    else:
        (tmp_path / (lib.name + ".sha256")).unlink()
    assert not pc.is_intact(lib)
    compiled = compile_functions(fns, tmp_path)
    assert pc.is_intact(lib)
    x, p = np.array([0.1, -0.2, 0.3]), np.array([2.0, 0.5])
    np.testing.assert_allclose(np.asarray(compiled[0](x, p)).ravel(),
                               np.sin(x) * p[0] + x @ x * p[1], rtol=1e-14)


def test_processes_building_one_entry_at_once_leave_one_valid_entry(tmp_path) -> None:
    """Four processes compile the same function into one empty cache at the same moment:
    one library and one record remain, intact, and no temporary file."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys; sys.path.insert(0, sys.argv[2]); import test_compiled as t; "
            "from planner.nlp.compiled import compile_functions; "
            "compile_functions(t._functions()[:1], sys.argv[1])")
    here = str(Path(__file__).resolve().parent)
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path), here])
             for _ in range(4)]
    assert all(p.wait(timeout=300) == 0 for p in procs)
    lib = library_path(_functions()[0], tmp_path)
    assert sorted(f.name for f in tmp_path.iterdir()) == sorted([lib.name,
                                                                 lib.name + ".sha256"])
    assert pc.is_intact(lib)
