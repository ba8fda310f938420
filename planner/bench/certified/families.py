"""Certified problem families: scenes generated from a seed with a witness of their answer.

This module is the registry (:data:`FAMILIES`) and the draw/certify loop every family shares;
the families' draws are in ``gen_detour``, ``gen_narrow``, ``gen_wrap``, ``gen_mesh`` and
``gen_infeasible``, their robots in ``gen_robots``, the drawing context and scene helpers
in ``gen_scene`` (all :mod:`planner.bench.certified`).

Every problem is a scene file (format v1; metres, or the unit of its robot's
:class:`~planner.bench.certified.gen_robots.RobotSpec`) and a witness file (SI). A feasible
problem is feasible by construction: its witness path ``(K, n_sections, 3)`` (start -> via
-> goal configuration, each leg a straight line in configuration space) keeps the material
and actuator limits and cable-only statics at every sample (its configurations are forward
statics of tensions inside their bounds, see :mod:`planner.bench.certified.witness`),
keeps the clearance plus :data:`~planner.bench.certified.gen_scene.MARGIN` from every
obstacle, and is accepted by :func:`planner.verify` and by the independent check
(:func:`planner.bench.certified.check.certify_path`). The straight line in configuration
space from the start to the witness's goal configuration is blocked: obstacles sit where
its backbone passes (``verify`` rejects it for collision, and
:func:`~planner.bench.certified.check.certify_blocked` agrees). An infeasible problem
carries no path, only the reason it has no plan (a goal beyond the reach bound, inside an
obstacle, or enclosed by a closed shell of boxes).

Families (:data:`FAMILIES`):

- ``detour-reach``: a reach goal at the witness goal's tip (tolerance 5 mm) among 10-20
  primitives (a table, 1-3 obstacles on the straight sweep, the rest at random);
- ``detour-direction``: the same with the tip direction of the witness goal (10 deg);
- ``trunk-detour``: ``detour-reach`` with :data:`~planner.bench.certified.gen_robots.TRUNK`, a
  four-section trunk of four cables per section (its ``A`` is 12 x 16: statics is an LP
  on both sides);
- ``air-octor-detour``: ``detour-reach`` with the Air-Octor-like trunk
  (:data:`~planner.bench.certified.gen_robots.AIR_OCTOR`, written in centimetres, with its
  gravity, masses, payload and central chambers; a chamber's pressure is drawn through the
  section length it sets, see :func:`~planner.bench.certified.witness.draw_held`; statics
  is checked at every sample since gravity makes it nonlinear);
- ``wrap``: sections 2 and 3 of :data:`~planner.bench.certified.gen_robots.WRAP_ROBOT` wind
  180-330 deg (the goal's ``angle``; the witness 15 deg more) around a cylinder, capsule or
  square box (problem ``i``: kind ``i mod 3``) 3-9 cm across. The witness goal puts sections
  2 and 3 on one circle about the object's axis (lengths chosen where their own cables hold
  the drawn curvature), the object :data:`~planner.bench.certified.gen_wrap.WRAP_STANDOFF`
  inside it; the path goes start -> via -> pre-wrap (the same with the distal curvature
  scaled down, section 1 unchanged: every circle between contains the wrap's, so the last
  leg keeps off the object) -> wrap. ``gap`` is the farthest the wrapping sections get from
  the object plus half the margin plus 0.5 mm (about 1 cm for round objects, more for a
  box's faces);
- ``narrow-passage``: a reach goal (5 mm) through a square hole in a plate of four boxes
  (0.5-0.8 m square, 10-25 mm thick) across the arm's way
  (:mod:`planner.bench.certified.gen_narrow`). The hole is as wide as the thickest passing
  section plus twice the clearance plus 5-15 mm. The witness goes start -> via -> goal;
  the via and goal bend every section alike (0.5-5 /m, one plane), so the arm is one
  circular arc, and the last leg only grows the section lengths, sliding the arm along
  that circle through the hole (follow the leader). The hole sits on the arc, shifted by
  half the arc's sagitta across the plate; the straight line to the goal hits the wall;
- ``mesh-clutter``: a reach goal behind a witness detour among 10-20 obstacles, about half
  of them closed triangle meshes (:mod:`planner.bench.certified.gen_mesh`: noisy blobs as
  STL, rings as OBJ, bowls and open-ended hollow boxes as PLY, 128-672 faces each), the
  first of the 1-3 blockers on the straight sweep a mesh. The mesh files are written
  beside the scene file as ``<id>.<obstacle>.<stl|obj|ply>`` and referenced by that
  relative name; the independent check measures them with FCL (exact point-triangle
  distances, the inside by the winding number, see :mod:`planner.bench.certified.indep_mesh`);
- ``infeasible``: problem ``i`` is of kind ``i mod 4``: beyond reach (the goal farther
  from the base than the sum of the sections' max lengths plus the tolerance), goal inside
  an obstacle (a sphere about it larger than the tolerance plus the largest section
  radius), goal enclosed (a closed shell of six boxes, walls 2-3 cm thick, the base
  outside), a wrap longer than the arm can wind (sections 2 and 3 about a horizontal bar
  longer than twice the arm, centred on the base's projection, of radius 1.1-1.5 times
  their greatest total length over the goal's 180-330 deg: a curve kept ``rho`` from an
  axis turns at most its length over ``rho``).

Determinism: problem ``i`` of family ``name`` with seed ``seed`` draws only from
``numpy.random.default_rng(problem_seed(seed, name, i))``, redrawing (at most
:data:`MAX_DRAWS` times, each rejection logged) until a draw is certified; the same seed
gives byte-identical files (mesh files too). Numbers in the scene are rounded to 7
decimals before the scene is built, and a draw's mesh files are written (to a temporary
folder) before it is loaded and certified, so the written files are what was certified.
"""

from __future__ import annotations

import copy
import importlib.util
import json
import logging
import tempfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import yaml

from planner.bench.certified.gen_detour import detour_direction, detour_reach
from planner.bench.certified.gen_infeasible import infeasible_draw
from planner.bench.certified.gen_mesh import mesh_draw
from planner.bench.certified.gen_narrow import narrow_draw
from planner.bench.certified.gen_robots import (
    AIR_OCTOR_SPEC,
    CABLE3,
    TRUNK4,
    WRAP_SPEC,
    RobotSpec,
)
from planner.bench.certified.gen_scene import MARGIN, Context, Draw, Reject
from planner.bench.certified.gen_wrap import wrap_draw
from planner.scene.model import Scene, scene_from_dict
from planner.verification import VerifyOptions, ViolationKind, verify

__all__ = [
    "FAMILIES",
    "MAX_DRAWS",
    "FamilySpec",
    "generate_family",
    "problem_seed",
]

logger = logging.getLogger(__name__)

#: Draws of one problem before generation gives up.
MAX_DRAWS = 60


@dataclass(frozen=True)
class FamilySpec:
    """A family: its ``name``, whether its problems are ``feasible``, a one-line
    ``description``, the draw of one candidate problem (from the generation's context,
    the problem's generator and its index) and the ``robot`` its scenes carry."""

    name: str
    feasible: bool
    description: str
    draw: Callable[[Context, np.random.Generator, int], Draw]
    robot: RobotSpec = CABLE3


# ---- small helpers ----
def problem_seed(seed: int, family: str, index: int) -> int:
    """The seed of problem ``index`` of ``family``: a function of ``seed``, the family's
    name and the index only (``SeedSequence(seed, (crc32(family), index))``)."""
    state = np.random.SeedSequence(int(seed), spawn_key=(zlib.crc32(family.encode()), index))
    return int(state.generate_state(1)[0])


#: The families by name.
FAMILIES: dict[str, FamilySpec] = {
    "detour-reach": FamilySpec("detour-reach", True, "reach goal behind obstacles on the "
                               "straight sweep; witness via one configuration", detour_reach),
    "detour-direction": FamilySpec("detour-direction", True, "detour-reach with the witness "
                                   "goal's tip direction (10 deg)", detour_direction),
    "infeasible": FamilySpec("infeasible", False, "goal beyond reach, inside an obstacle, "
                             "enclosed by a shell of boxes, or a wrap longer than the arm "
                             "can wind (index mod 4)", infeasible_draw),
    "trunk-detour": FamilySpec("trunk-detour", True, "detour-reach with a four-section "
                               "four-cable trunk", detour_reach, TRUNK4),
    "wrap": FamilySpec("wrap", True, "sections 2-3 wind 180-330 deg around a cylinder, "
                       "capsule or box (index mod 3) 3-9 cm across; straight line blocked",
                       wrap_draw, WRAP_SPEC),
    "air-octor-detour": FamilySpec("air-octor-detour", True, "detour-reach with the "
                                   "Air-Octor (centimetres, gravity, central chambers)",
                                   detour_reach, AIR_OCTOR_SPEC),
    "narrow-passage": FamilySpec("narrow-passage", True, "reach goal through a square hole "
                                 "5-15 mm wider than the passing section plus twice the "
                                 "clearance, in a wall across the way", narrow_draw),
    "mesh-clutter": FamilySpec("mesh-clutter", True, "reach goal behind obstacles on the "
                               "straight sweep, about half of them meshes (blobs, rings, "
                               "shells)", mesh_draw),
}


# ---- certification and writing ----
def _independent_check() -> ModuleType | None:
    """The independent check module, or None while it does not exist."""
    if importlib.util.find_spec("planner.bench.certified.check") is None:
        return None
    import planner.bench.certified.check as check

    return check


def _certify(draw: Draw, doc: dict[str, Any], scene: Scene, base_dir: Path
             ) -> np.ndarray | None:
    """The witness path ``(K, n, 3)`` if every certification of a feasible draw holds;
    raises :class:`Reject` naming the first that fails. Mesh files resolve against
    ``base_dir``."""
    path = np.asarray(draw.witness["path"], float)
    if not np.allclose(path[0], scene.start, rtol=0.0, atol=1e-12):
        raise Reject("the witness does not start at the scene's start")
    path[0] = scene.start
    verdict = verify(scene, path)
    if not verdict.accepted:
        raise Reject(f"verify rejects the witness: {verdict.message}")
    assert draw.straight is not None
    straight = draw.straight.copy()
    straight[0] = scene.start
    # First asking no clearance and stopping at the first violation: then the first motion
    # violation is a collision, and the penetration depth of a mesh, costly, is measured at
    # one sample rather than at all of them; the full verdict only if that finds none.
    blocked = verify(scene, straight, VerifyOptions(clearance_slack=1.0, first_violation=True))
    if not any(v.kind is ViolationKind.COLLISION for v in blocked.violations):
        blocked = verify(scene, straight)
    if not any(v.kind is ViolationKind.COLLISION for v in blocked.violations):
        raise Reject(f"verify finds no collision on the straight line: {blocked.message}")
    check = _independent_check()
    if check is None:
        logger.warning("planner.bench.certified.check is missing: the independent check "
                       "is skipped")
        return path
    cert = check.certify_path(doc, path, margin=MARGIN, base_dir=base_dir)
    if not cert.ok:
        raise Reject(f"the independent check rejects the witness: {cert.reasons}")
    is_blocked, why = check.certify_blocked(doc, straight, base_dir)
    if not is_blocked:
        raise Reject(f"the independent check finds the straight line free: {why}")
    return path


def _texts(pid: str, family: str, pseed: int, draws: int, draw: Draw
           ) -> tuple[str, dict[str, Any], dict[str, bytes]]:
    """The scene text, its mapping and its mesh files (name -> bytes) of ``draw`` as
    problem ``pid``: each mesh file named ``<pid>.<file>`` (unique in a family's folder)."""
    doc = copy.deepcopy(draw.doc)
    doc["name"] = pid
    meshes = {}
    for o in doc.get("obstacles") or ():
        if o.get("kind") == "mesh" and o["file"] in draw.meshes:
            meshes[f"{pid}.{o['file']}"] = draw.meshes[o["file"]]
            o["file"] = f"{pid}.{o['file']}"
    header = (f"# {pid}: generated certified benchmark problem (family {family}, "
              f"problem seed {pseed}, draw {draws})\n")
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None,
                                   width=100), doc, meshes


def _write_meshes(folder: Path, meshes: dict[str, bytes]) -> None:
    """Write each of ``meshes`` (file name -> bytes) into ``folder``."""
    for name, data in meshes.items():
        (folder / name).write_bytes(data)


def _attempt(ctx: Context, spec: FamilySpec, index: int, pseed: int, n: int,
             rng: np.random.Generator, folder: Path
             ) -> tuple[str, dict[str, bytes], Draw, np.ndarray | None]:
    """Draw ``n`` of problem ``index``: its scene text, mesh files (written to ``folder``
    first, where the scene is loaded and certified from), the draw and the certified
    witness path (None when infeasible); raises :class:`Reject`."""
    pid = f"{spec.name}-{index:04d}"
    draw = spec.draw(ctx, rng, index)
    text, _, meshes = _texts(pid, spec.name, pseed, n, draw)
    _write_meshes(folder, meshes)
    doc = yaml.safe_load(text)
    scene = scene_from_dict(doc, base_dir=folder, source=pid)
    path = _certify(draw, doc, scene, folder) if spec.feasible else None
    return text, meshes, draw, path


def _one(ctx: Context, spec: FamilySpec, index: int, seed: int
         ) -> tuple[str, dict[str, Any], int, dict[str, bytes]]:
    """The scene text, witness mapping, draws and mesh files of problem ``index``."""
    pid = f"{spec.name}-{index:04d}"
    pseed = problem_seed(seed, spec.name, index)
    rng = np.random.default_rng(pseed)
    for n in range(1, MAX_DRAWS + 1):
        with tempfile.TemporaryDirectory(prefix=f"{pid}-") as tmp:
            try:
                text, meshes, draw, path = _attempt(ctx, spec, index, pseed, n, rng,
                                                      Path(tmp))
            except Reject as exc:
                logger.info("%s draw %d rejected: %s", pid, n, exc)
                continue
        witness = {"feasible": spec.feasible, "reason": draw.witness["reason"],
                   "path": None if path is None else path.tolist(), "margin": MARGIN,
                   "straight_blocked": spec.feasible, "seed": pseed}
        logger.info("%s accepted at draw %d", pid, n)
        return text, witness, n, meshes
    raise RuntimeError(f"{pid}: no certified problem in {MAX_DRAWS} draws (seed {seed})")


def generate_family(name: str, count: int, seed: int, out_dir: Path) -> list[dict]:
    """Generate ``count`` problems of family ``name`` (see :data:`FAMILIES`) from ``seed``.

    Writes ``<out_dir>/<name>/<name>-NNNN.yaml`` (the scene, format v1, in the unit of
    the family's robot), its mesh files beside it (``<name>-NNNN.<obstacle>.<format>``,
    referenced by that relative name) and
    ``<name>-NNNN.witness.json`` (``feasible``, ``reason``, ``path`` ``(K, n, 3)`` or null,
    ``margin`` [m], ``straight_blocked``, ``seed``: the problem's own seed).

    Returns:
        Manifest rows ``{"id", "family", "file", "witness", "feasible", "seed"}``.

    Raises:
        KeyError: an unknown family.
        RuntimeError: a problem found no certified draw in :data:`MAX_DRAWS`.
    """
    spec = FAMILIES[name]
    robot, statics = spec.robot.build()
    ctx = Context(robot, statics, spec.robot)
    folder = Path(out_dir) / name
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for index in range(count):
        text, witness, _, meshes = _one(ctx, spec, index, seed)
        pid = f"{name}-{index:04d}"
        _write_meshes(folder, meshes)
        scene_file, witness_file = folder / f"{pid}.yaml", folder / f"{pid}.witness.json"
        scene_file.write_text(text, encoding="utf-8")
        witness_file.write_text(json.dumps(witness) + "\n", encoding="utf-8")
        rows.append({"id": pid, "family": name, "file": str(scene_file),
                     "witness": str(witness_file), "feasible": witness["feasible"],
                     "seed": witness["seed"]})
    return rows
