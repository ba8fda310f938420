"""The same scene, options and seed give the same plan in two fresh processes, to the bit,
with the virtual machine and with compiled derivatives (from an empty and from a full
cache), and the compiled plan is the virtual machine's."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from planner.bench.certified.families import generate_family

ROOT = Path(__file__).resolve().parents[2]

#: The NLP alone, from the straight line: no pushed line, no leader, no OMPL.
NLP_ONLY = ("--no-pushed", "--no-ompl", "--no-leader")

#: The smallest structure that exercises every compiled library (the IK's Gauss-Newton
#: SQP and the trajectory NLP's blocks): two sections of the certified families' arm, one
#: ball on the straight sweep of the tip. Compiling it takes 9-16 s on one core (the
#: three-section detour problem: 40-55 s).
TWO_SECTIONS = """\
version: 1
name: two-section-detour
robot:
  base: {position: [0, 0, 0]}
  sections:
  - length: {min: 0.12, max: 0.32}
    diameter: 0.035
    actuation: {kind: cables, count: 3, offset: 0.013, angle: 0, tension: {min: 0, max: 80}}
    stiffness: {bending: 0.04, axial: 4000.0, rest_length: 0.24}
  - length: {min: 0.12, max: 0.32}
    diameter: 0.03
    actuation: {kind: cables, count: 3, offset: 0.011, angle: 40, tension: {min: 0, max: 60}}
    stiffness: {bending: 0.02, axial: 3000.0, rest_length: 0.24}
start:
- {length: 0.2, curvature: 0, direction: 0}
- {length: 0.2, curvature: 0, direction: 0}
obstacles:
- {name: ball, kind: sphere, radius: 0.03, position: [0.14, 0, 0.41]}
goal: {kind: reach, position: [0.29, 0, 0.33], tolerance: 0.005}
planner: {clearance: 0.005}
"""

#: Largest difference [m, 1/m] of a compiled path from the virtual machine's allowed where
#: the compiler may fuse multiply-adds (measured: 5.5e-14 with ``gcc -O2 -mfma``).
COMPILED_BOUND = 1e-9


def _plan(scene: Path, *flags: str, cache: Path | None = None, time_limit: float = 60
          ) -> dict:
    env = dict(os.environ, TENTACLE_BACKGROUND_COMPILE="0")
    if cache is not None:
        env["TENTACLE_CACHE"] = str(cache)
    proc = subprocess.run([sys.executable, "-m", "planner", "plan", str(scene), "--json",
                           "--seed", "5", "--time-limit", str(time_limit), *flags],
                          capture_output=True, text=True, timeout=600, cwd=ROOT, env=env)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    return json.loads(proc.stdout)


def _same_plan(a: dict, b: dict) -> None:
    assert a["status"] == b["status"] and a["seed"] == b["seed"]
    assert a["iterations"] == b["iterations"]
    assert a["path"] == b["path"] and len(a["path"]) >= 2


def test_two_fresh_processes_plan_the_same_path(tmp_path: Path) -> None:
    """A certified detour problem (the straight line blocked), planned by the NLP from the
    straight line (no pushed line, no OMPL) and by the whole pipeline, each in two new
    processes: the same status, winning guess, IPOPT iterations and path, every float
    equal (JSON keeps a float's shortest round-trip digits)."""
    row = generate_family("detour-reach", 1, 11, tmp_path)[0]
    scene = Path(row["file"])
    for flags in (NLP_ONLY, ()):
        a, b = _plan(scene, *flags), _plan(scene, *flags)
        _same_plan(a, b)
        assert a["success"], a["message"]
        assert a["seed"].startswith("nlp:") and a["iterations"] > 0  # IPOPT ran


def test_compiled_derivatives_plan_the_virtual_machines_path(tmp_path: Path) -> None:
    """With ``--compile``, a process that compiles into an empty cache and one that loads
    from it (compiling nothing) plan the same path to the bit; and that path is the one
    the virtual machine plans: the same status, guess and IPOPT iterations, every float
    equal where the compiler forms no fused multiply-adds (GCC forms them from ``-O2``
    only; the cache compiles with ``-O1``), else within :data:`COMPILED_BOUND`."""
    from planner.nlp import compiled

    scene = tmp_path / "two.yaml"
    scene.write_text(TWO_SECTIONS)
    cache = tmp_path / "cache"
    vm = _plan(scene, *NLP_ONLY, cache=tmp_path / "vm-cache")
    assert vm["success"], vm["message"]
    assert vm["seed"].startswith("nlp:") and vm["iterations"] > 0  # IPOPT ran

    # the build counts against the time limit: leave the compile all the time it needs
    first = _plan(scene, *NLP_ONLY, "--compile", cache=cache, time_limit=900)
    libraries = sorted(cache.glob("*.so"))
    assert len(libraries) >= 2, sorted(p.name for p in cache.iterdir())
    stamps = {p.name: p.stat().st_mtime_ns for p in cache.iterdir() if p.is_file()}
    second = _plan(scene, *NLP_ONLY, "--compile", cache=cache, time_limit=900)
    # nothing compiled again (a structure's name covers the planner's sources: an edit of
    # them between the two processes would also show here)
    assert {p.name: p.stat().st_mtime_ns for p in cache.iterdir() if p.is_file()} == stamps
    _same_plan(first, second)

    assert (first["status"], first["seed"], first["iterations"]) == (
        vm["status"], vm["seed"], vm["iterations"])
    a, b = np.array(first["path"]), np.array(vm["path"])
    assert a.shape == b.shape
    assert np.abs(a - b).max() <= COMPILED_BOUND
    if not any(flag in compiled.COMPILER for flag in ("-O2", "-O3", "-Ofast")):
        assert first["path"] == vm["path"]
