"""Benchmark suites: the suite file and the seeded generation of its problems.

A suite file (YAML, strict like scene files: unknown keys are errors, every error is
``file:line: field.path: message``) lists scene *families*. A family is a base scene (a
scene file, path relative to the suite file) plus seeded random variations and a count::

    version: 1
    name: continuum-v1
    seed: 2026                 # every problem and planner seed derives from it
    time_limit: 5              # default seconds per run (the command line may override)
    families:
      - name: cluttered-reach  # no spaces: it names an OMPL experiment
        base: ../../scenes/cluttered-reach.yaml
        count: 120
        length_scales: [1.0, 0.94]          # section-length variants (each a robot)
        obstacles: {position: 0.015, size: 0.15, yaw: 15}   # +- m, +- fraction, +- deg
        goal: {position: 0.03}                              # +- m per axis
        fixed: [table]                      # obstacles left exactly as in the base
        fixed_pose: []                      # obstacles whose pose is kept (size varies)
        clutter:                            # extra primitives, a few discrete counts
          counts: [0, 8, 16]
          kind: sphere                      # sphere | box | mesh (+ file: a cm-unit mesh)
          size: [0.015, 0.035]              # radius, half extent [m]; mesh: 100 x scale
          region: {min: [-0.4, -0.4, 0.05], max: [0.5, 0.5, 0.8]}
          keep_out: {axis: 0.08, goal: 0.06}   # [m] from the base's z axis and the goal
        mesh_layouts: 2                     # mesh poses drawn per layout, not per problem

Amounts in metres are converted to the base scene's length unit. Why the discrete
variants: a built NLP (slow to build, so reused across problems) is keyed by the robot,
the obstacle kinds in order (the IK's; a trajectory NLP slots its primitives), the mesh
poses and the goal structure (:func:`planner.nlp.problem_key`), so a family
keeps these fixed within a *variant* (length scale x clutter count x mesh layout) and only
moves what the NLP takes as parameters (primitive poses and sizes, the reach goal's
position).

Problem ``i`` of a family has the id ``<family>-<i:04d>`` and variant ``i mod V``; its
random draws come from ``SeedSequence(suite seed, (crc32(family), i, attempt))``, and the
planners' seed from :func:`planner_seed` -- never from the order of a run, so results do
not depend on ``--jobs``. A draw (:func:`planner.bench.draw.draw_problem`) that is not
well posed (:func:`planner.bench.wellposed.check_problem`: the start is in collision,
outside a limit, not held or closer than the clearance to an obstacle; the goal is out of
reach, inside an obstacle, or a wrap that the sections cannot make) is redrawn with the
next ``attempt``, at most :data:`MAX_ATTEMPTS` times.
"""

from __future__ import annotations

import copy
import logging
import math
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.bench.draw import DrawError, draw_problem, text_key
from planner.bench.spec import Clutter, Family, Jitter, Problem, Suite
from planner.bench.wellposed import check_problem
from planner.scene.model import SceneError, scene_from_dict
from planner.scene.reader import LocatedData, YamlError, parse_yaml

logger = logging.getLogger(__name__)

#: Redraws of one problem before the family is declared ill posed.
MAX_ATTEMPTS = 60
_SUITE_KEYS = ("version", "name", "seed", "time_limit", "families")
_FAMILY_KEYS = ("name", "base", "count", "length_scales", "obstacles", "goal", "fixed",
                "fixed_pose", "clutter", "mesh_layouts", "description")
_JITTER_KEYS = ("position", "size", "yaw")
_CLUTTER_KEYS = ("counts", "kind", "size", "region", "keep_out", "file")


class SuiteError(ValueError):
    """An invalid suite file: ``file:line: field.path: message`` (like SceneError)."""

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None,
                 path: tuple[str | int, ...] = ()):
        self.file, self.line, self.path, self.message = file, line, tuple(path), message
        where = ":".join(str(p) for p in (file, line) if p is not None)
        field_path = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)
        super().__init__(": ".join(p for p in (where, field_path.lstrip("."), message) if p))


# ---- the suite description (immutable) ----
def planner_seed(suite_seed: int, problem_id: str) -> int:
    """The planners' seed of a problem: a function of the suite seed and the id only."""
    state = np.random.SeedSequence(int(suite_seed), spawn_key=(text_key(problem_id), 0xB3)
                                   ).generate_state(1)[0]
    return int(state) % (2**31 - 1)


# ---- parsing ----
def load_suite(path: str | Path) -> Suite:
    """Read and validate a suite file.

    Raises:
        SuiteError: unreadable file, bad YAML, an unknown or invalid field, or a base scene
            that does not load (with the base scene's own error).
    """
    path = Path(path)
    name = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SuiteError(f"cannot read suite file: {exc}", file=name) from None
    try:
        located = parse_yaml(text)
    except YamlError as exc:
        raise SuiteError(exc.message, file=name, line=exc.line) from None
    return _read_suite(located, path.parent, name)


class _Reader:
    def __init__(self, located: LocatedData, source: str):
        self.located, self.source = located, source

    def fail(self, path: tuple, message: str) -> SuiteError:
        try:
            line = self.located.line_of(path)
        except Exception:  # a path into a value that is not a mapping: no line
            line = None
        return SuiteError(message, file=self.source, line=line, path=path)

    def mapping(self, value: Any, path: tuple, keys: tuple[str, ...]) -> dict:
        if not isinstance(value, dict):
            raise self.fail(path, "must be a mapping")
        for k in value:
            if k not in keys:
                raise self.fail((*path, k), f"unknown key; expected one of {', '.join(keys)}")
        return value

    def number(self, value: Any, path: tuple, *, lo: float = -math.inf,
               positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value):
            raise self.fail(path, f"must be a finite number, got {value!r}")
        if value < lo or (positive and value <= 0):
            raise self.fail(path, f"must be {'> 0' if positive else f'>= {lo}'}, got {value}")
        return float(value)

    def integer(self, value: Any, path: tuple, lo: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise self.fail(path, f"must be an integer >= {lo}, got {value!r}")
        return int(value)

    def names(self, value: Any, path: tuple) -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.fail(path, "must be a list of obstacle names")
        return tuple(value)

    def vec3(self, value: Any, path: tuple) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != 3:
            raise self.fail(path, "must be [x, y, z]")
        return tuple(self.number(v, (*path, i)) for i, v in enumerate(value))


def _read_suite(located: LocatedData, folder: Path, source: str) -> Suite:
    r = _Reader(located, source)
    doc = r.mapping(located.data, (), _SUITE_KEYS)
    for key in ("version", "name", "seed", "families"):
        if key not in doc:
            raise r.fail((), f"missing required key {key!r}")
    if doc["version"] != 1:
        raise r.fail(("version",), f"must be 1, got {doc['version']!r}")
    if not isinstance(doc["name"], str) or not doc["name"]:
        raise r.fail(("name",), "must be a non-empty string")
    seed = r.integer(doc["seed"], ("seed",))
    time_limit = r.number(doc.get("time_limit", 5.0), ("time_limit",), positive=True)
    if not isinstance(doc["families"], list) or not doc["families"]:
        raise r.fail(("families",), "must be a non-empty list")
    families = []
    for i, fam in enumerate(doc["families"]):
        families.append(_read_family(r, fam, ("families", i), folder))
    names = [f.name for f in families]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise r.fail(("families", i, "name"), f"family {n!r} is listed twice")
    return Suite(doc["name"], seed, time_limit, tuple(families), source)


def _read_jitter(r: _Reader, value: Any, path: tuple) -> Jitter:
    m = r.mapping(value, path, _JITTER_KEYS)
    return Jitter(**{k: r.number(v, (*path, k), lo=0.0) for k, v in m.items()})


def _read_family(r: _Reader, value: Any, path: tuple, folder: Path) -> Family:
    m = r.mapping(value, path, _FAMILY_KEYS)
    for key in ("name", "base", "count"):
        if key not in m:
            raise r.fail(path, f"missing required key {key!r}")
    name = m["name"]
    if not isinstance(name, str) or not name or any(c.isspace() for c in name):
        raise r.fail((*path, "name"), "must be a non-empty string without spaces")
    if not isinstance(m["base"], str):
        raise r.fail((*path, "base"), "must be a path to a scene file")
    base = (folder / m["base"]).resolve()
    count = r.integer(m["count"], (*path, "count"), lo=1)
    scales = m.get("length_scales", [1.0])
    if not isinstance(scales, list) or not scales:
        raise r.fail((*path, "length_scales"), "must be a non-empty list of numbers")
    scales_t = tuple(r.number(s, (*path, "length_scales", j), positive=True)
                     for j, s in enumerate(scales))
    clutter = None
    if "clutter" in m:
        clutter = _read_clutter(r, m["clutter"], (*path, "clutter"), folder)
    layouts = r.integer(m.get("mesh_layouts", 1), (*path, "mesh_layouts"), lo=1)
    fam = Family(name=name, base=base, count=count, length_scales=scales_t,
                 obstacles=_read_jitter(r, m.get("obstacles", {}), (*path, "obstacles")),
                 goal=_read_jitter(r, m.get("goal", {}), (*path, "goal")),
                 fixed=r.names(m.get("fixed", []), (*path, "fixed")),
                 fixed_pose=r.names(m.get("fixed_pose", []), (*path, "fixed_pose")),
                 clutter=clutter, mesh_layouts=layouts,
                 description=str(m.get("description", "")))
    try:
        base_doc = _load_base(base)
        scene_from_dict(base_doc, base.parent, source=str(base))
    except SceneError as exc:
        raise r.fail((*path, "base"), f"base scene does not load: {exc}") from None
    known = {o["name"] for o in base_doc.get("obstacles", [])}
    for key in ("fixed", "fixed_pose"):
        for j, n in enumerate(getattr(fam, key)):
            if n not in known:
                raise r.fail((*path, key, j), f"no obstacle {n!r} in the base scene")
    return fam


def _read_clutter(r: _Reader, value: Any, path: tuple, folder: Path) -> Clutter:
    m = r.mapping(value, path, _CLUTTER_KEYS)
    kind = m.get("kind", "sphere")
    if kind not in ("sphere", "box", "mesh"):
        raise r.fail((*path, "kind"), f"must be sphere, box or mesh, got {kind!r}")
    counts = m.get("counts", [0])
    if not isinstance(counts, list) or not counts:
        raise r.fail((*path, "counts"), "must be a non-empty list of integers")
    counts_t = tuple(r.integer(c, (*path, "counts", j)) for j, c in enumerate(counts))
    size = m.get("size", [0.01, 0.03])
    if not isinstance(size, list) or len(size) != 2:
        raise r.fail((*path, "size"), "must be [lo, hi]")
    lo, hi = (r.number(s, (*path, "size", j), positive=True) for j, s in enumerate(size))
    if hi < lo:
        raise r.fail((*path, "size"), "hi must be >= lo")
    region = r.mapping(m.get("region"), (*path, "region"), ("min", "max"))
    if "min" not in region or "max" not in region:
        raise r.fail((*path, "region"), "needs min and max")
    rmin, rmax = r.vec3(region["min"], (*path, "region", "min")), r.vec3(
        region["max"], (*path, "region", "max"))
    if any(a > b for a, b in zip(rmin, rmax, strict=True)):
        raise r.fail((*path, "region"), "min must be <= max on every axis")
    keep = r.mapping(m.get("keep_out", {}), (*path, "keep_out"), ("axis", "goal"))
    file = None
    if kind == "mesh":
        if not isinstance(m.get("file"), str):
            raise r.fail((*path, "file"), "a mesh clutter needs a file")
        file = str((folder / m["file"]).resolve())
        if not Path(file).is_file():
            raise r.fail((*path, "file"), f"no such file: {file}")
    return Clutter(counts_t, kind, (lo, hi), (rmin, rmax),
                   r.number(keep.get("axis", 0.0), (*path, "keep_out", "axis"), lo=0.0),
                   r.number(keep.get("goal", 0.0), (*path, "keep_out", "goal"), lo=0.0),
                   file)


def _load_base(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SceneError(f"cannot read scene file: {exc.strerror or exc}", file=str(path)
                         ) from None
    try:
        return parse_yaml(text).data
    except YamlError as exc:
        raise SceneError(exc.message, file=str(path), line=exc.line) from None


# ---- generation ----
def generate_family(suite: Suite, fam: Family, *, check: bool = True,
                    workspace: Any = None) -> Iterator[Problem]:
    """The problems of one family, in index order (see the module docstring).

    Raises:
        SuiteError: a problem stayed ill posed after :data:`MAX_ATTEMPTS` draws.
    """
    base = _load_base(fam.base)
    for index in range(fam.count):
        reasons: list[str] = []
        for attempt in range(MAX_ATTEMPTS):
            pid = f"{fam.name}-{index:04d}"
            try:
                doc, variant = draw_problem(fam, base, suite.seed, index, attempt)
                scene = scene_from_dict(doc, fam.base.parent, source=pid)
            except (SceneError, DrawError) as exc:
                reasons = [str(exc)]
                continue
            reasons = check_problem(scene, workspace) if check else []
            if not reasons:
                yield Problem(pid, fam.name, index, variant, planner_seed(suite.seed, pid),
                              attempt + 1, doc, scene)
                break
            logger.debug("%s attempt %d rejected: %s", pid, attempt, "; ".join(reasons))
        else:
            raise SuiteError(f"family {fam.name}: problem {index} is not well posed after "
                             f"{MAX_ATTEMPTS} draws (last: {'; '.join(reasons)})",
                             file=suite.source)


def generate(suite: Suite, *, families: tuple[str, ...] | None = None, check: bool = True,
             limit: int | None = None) -> Iterator[Problem]:
    """Every problem of ``suite`` (optionally only ``families``, the first ``limit`` of
    each), family by family in file order."""
    from planner.nlp import PlannerWorkspace

    workspace = PlannerWorkspace()  # only statics are built by the checks
    for fam in suite.families:
        if families is not None and fam.name not in families:
            continue
        for problem in generate_family(suite, fam, check=check, workspace=workspace):
            if limit is not None and problem.index >= limit:
                break
            yield problem


def problem_path(outdir: str | Path, problem: Problem) -> Path:
    """Where :func:`write_problem` puts a problem: ``OUTDIR/problems/<family>/<id>.yaml``."""
    return Path(outdir) / "problems" / problem.family / f"{problem.id}.yaml"


def problem_yaml(problem: Problem, path: Path) -> str:
    """The scene file text of ``problem`` written at ``path`` (mesh paths made relative
    to its folder)."""
    doc = copy.deepcopy(problem.doc)
    for ob in doc.get("obstacles", []):
        if ob["kind"] == "mesh":
            ob["file"] = os.path.relpath(ob["file"], path.parent.resolve())
    header = (f"# {problem.id}: generated benchmark problem (family {problem.family}, "
              f"variant {problem.variant}, draw {problem.attempts}, planner seed "
              f"{problem.seed})\n")
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100)


def write_problem(outdir: str | Path, problem: Problem) -> Path:
    """Write the scene file of ``problem`` (see :func:`problem_path`); returns the path."""
    path = problem_path(outdir, problem)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(problem_yaml(problem, path), encoding="utf-8")
    return path
