"""The ``mesh-clutter`` family of :mod:`planner.bench.certified.families`: a witness start
-> via -> goal (:func:`~planner.bench.certified.gen_detour.detour_witness`), the straight
line to its goal blocked, among clutter of which about half is closed triangle meshes made
with trimesh:

- ``blob``: an icosphere (320 faces) with smoothed radial noise and a random stretch per
  axis, star-shaped about its centre; written as binary STL;
- ``ring``: a torus (480 faces), tube radius 15-35 % of the ring's; written as OBJ;
- ``shell``: a hemispherical bowl with a hole at its pole (672 faces) or an open-ended
  hollow box (a square tube, 128 faces), walls 12-25 % of its size thick; written as
  binary PLY.

Face counts are kept to a few hundred: the planner samples a distance field of every mesh
when it builds its NLP, which costs about a second per small mesh of 1000 faces.

A mesh is drawn in its own unit (every vertex within distance 1 of the entry's origin)
and placed by ``scale`` (the radius of the ball about ``position`` it keeps within,
rounded down), ``position`` and ``rpy``. A blocker's origin is a point inside its solid
(a blob's centre, a point on a ring's core circle, the middle of a shell's wall), put on
the straight line's backbone, so the straight line collides; the first blocker is a mesh,
the others a mesh or a primitive at even odds. A mesh's file is written, read back with
trimesh (the readers see float32 STL and PLY coordinates, 8-decimal OBJ ones) and checked
closed; the read-back vertices are what the clearance is computed on.

Clearance of a mesh from the witness (:func:`mesh_clear`): FCL collision of the mesh with
the sweep's capsules inflated by ``need`` plus :data:`FCL_SLACK` (FCL's capsule-triangle
tests err by ~3e-5 m). A capsule wholly inside a closed mesh meets no triangle, so the
robot's base is required outside the mesh's bounding ball: every configuration's capsule
chain starts there, and a chain that meets no triangle never enters the mesh. Scenes are in
metres (the family's robot is :data:`~planner.bench.certified.gen_robots.CABLE3`).
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable
from typing import Any

import fcl
import numpy as np
import trimesh

from kinematics.spec import rpy_matrix
from planner.bench.certified.gen_detour import detour_witness
from planner.bench.certified.gen_scene import (
    TABLE,
    TOLERANCE,
    Context,
    Draw,
    Reject,
    place_blockers,
    place_clutter,
    primitive_blocker,
    round_numbers,
    scene_doc,
)
from planner.bench.certified.witness import (
    Sweep,
)

__all__ = ["FCL_SLACK", "MESH_KINDS", "MeshMaker", "make_mesh", "mesh_clear", "mesh_draw"]

#: Mesh kinds and the file format each is written in.
MESH_KINDS = {"blob": "stl", "ring": "obj", "shell": "ply"}
#: Extra distance [m] kept beyond ``need`` from a mesh, for FCL's capsule-triangle error.
FCL_SLACK = 2e-4
#: Ball radii [m] of mesh clutter.
MESH_RADII = (0.02, 0.07)


# ---- meshes in their own unit ----
def _blob(rng: np.random.Generator) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A noisy blob about the origin (inside it) and that origin."""
    sphere = trimesh.creation.icosphere(subdivisions=2)
    noise = rng.uniform(-1.0, 1.0, len(sphere.vertices))
    edges = sphere.edges_unique
    degree = np.bincount(edges.ravel(), minlength=noise.size) + 1.0
    for _ in range(3):  # average with the neighbours: smooth bumps, not spikes
        total = noise.copy()
        np.add.at(total, edges[:, 0], noise[edges[:, 1]])
        np.add.at(total, edges[:, 1], noise[edges[:, 0]])
        noise = total / degree
    noise /= np.abs(noise).max()
    radial = 1.0 + float(rng.uniform(0.2, 0.45)) * noise
    stretch = rng.uniform(0.6, 1.0, 3)
    return trimesh.Trimesh(sphere.vertices * radial[:, None] * stretch, sphere.faces,
                           process=False), np.zeros(3)


def _ring(rng: np.random.Generator) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A torus about z (ring radius 1) and a point of its core circle."""
    tube = float(rng.uniform(0.15, 0.35))
    mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=tube, major_sections=24,
                                  minor_sections=10)
    return mesh, np.array([1.0, 0.0, 0.0])


def _bowl(wall: float, rng: np.random.Generator) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A hemispherical shell (outer radius 1, ``wall`` thick, open at the equator and at a
    polar hole) and a point in the middle of its wall."""
    hole = math.radians(float(rng.uniform(10.0, 25.0)))
    polar = np.linspace(hole, 0.5 * math.pi, 7)
    outer = np.stack([np.sin(polar), np.cos(polar)], axis=1)
    profile = np.concatenate([outer, outer[::-1] * (1.0 - wall), outer[:1]])[::-1]
    mesh = trimesh.creation.revolve(profile, sections=24)
    mid = 1.0 - 0.5 * wall
    return mesh, np.array([mid * math.sin(math.pi / 3), 0.0, mid * math.cos(math.pi / 3)])


def _tube(wall: float, rng: np.random.Generator) -> tuple[trimesh.Trimesh, np.ndarray]:
    """An open-ended hollow box along z (outer half-widths 1 and 0.6-1, ``wall`` thick,
    half-length 0.6-1.2) and a point in the middle of its +x wall."""
    half = np.array([1.0, float(rng.uniform(0.6, 1.0))])
    h = float(rng.uniform(0.6, 1.2))
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float)
    rings = [np.column_stack([corners * (half - w), np.full(4, z)])
             for w in (0.0, wall) for z in (-h, h)]  # outer low, outer high, inner ...
    verts = np.concatenate(rings)
    faces = []
    for i in range(4):
        j = (i + 1) % 4
        faces += [[i, j, 4 + j], [i, 4 + j, 4 + i]]  # outer wall, outward
        faces += [[8 + i, 12 + j, 8 + j], [8 + i, 12 + i, 12 + j]]  # inner wall, inward
        faces += [[4 + i, 4 + j, 12 + j], [4 + i, 12 + j, 12 + i]]  # top rim
        faces += [[i, 8 + j, j], [i, 8 + i, 8 + j]]  # bottom rim
    mesh = trimesh.Trimesh(verts, np.array(faces), process=False).subdivide()
    return mesh, np.array([1.0 - 0.5 * wall, 0.0, 0.0])


def _shell(rng: np.random.Generator) -> tuple[trimesh.Trimesh, np.ndarray]:
    wall = float(rng.uniform(0.12, 0.25))
    return (_bowl if rng.uniform() < 0.5 else _tube)(wall, rng)


#: The unit meshes by kind: each returns a closed mesh and a point inside its solid.
_MAKERS: dict[str, Callable[[np.random.Generator], tuple[trimesh.Trimesh, np.ndarray]]] = {
    "blob": _blob, "ring": _ring, "shell": _shell}


def make_mesh(rng: np.random.Generator, kind: str, anchored: bool
              ) -> tuple[bytes, np.ndarray, np.ndarray]:
    """A mesh of ``kind`` (:data:`MESH_KINDS`) as ``(file bytes, vertices (V, 3), faces (F,
    3))``, the arrays as read back from the bytes, every vertex within 1 of the origin: the
    origin is the point inside its solid if ``anchored``, else its bounding box's centre.

    Raises:
        Reject: the mesh read back is not closed.
    """
    mesh, anchor = _MAKERS[kind](rng)
    v = np.asarray(mesh.vertices, float)
    v = v - (anchor if anchored else 0.5 * (v.min(axis=0) + v.max(axis=0)))
    v /= np.linalg.norm(v, axis=1).max() * (1.0 + 1e-6)  # headroom for float32 files
    fmt = MESH_KINDS[kind]
    data = trimesh.Trimesh(v, mesh.faces, process=False).export(file_type=fmt)
    data = data.encode() if isinstance(data, str) else bytes(data)
    back = trimesh.load(io.BytesIO(data), file_type=fmt, force="mesh", process=True)
    if not back.is_watertight or np.linalg.norm(back.vertices, axis=1).max() > 1.0:
        raise Reject(f"a {kind} mesh is not closed (or leaves its ball) once written")
    return data, np.asarray(back.vertices, float), np.asarray(back.faces, np.int64)


class MeshMaker:
    """Makes mesh obstacle entries (metres, rounded) and keeps each one's file bytes and
    read-back arrays by file name (:attr:`files`), for the draw and :func:`mesh_clear`."""

    def __init__(self) -> None:
        self.files: dict[str, tuple[bytes, np.ndarray, np.ndarray]] = {}
        self.kinds: dict[str, str] = {}

    def entry(self, rng: np.random.Generator, kind: str, name: str, centre: np.ndarray,
              radius: float, anchored: bool = False) -> dict[str, Any]:
        """A mesh of ``kind`` within ``radius`` [m] of ``centre`` ``(3,)``, randomly turned
        (see :func:`make_mesh` for ``anchored``)."""
        data, verts, faces = make_mesh(rng, kind, anchored)
        file = f"{name}.{MESH_KINDS[kind]}"
        self.files[file] = (data, verts, faces)
        self.kinds[file] = kind
        return round_numbers({"name": name, "kind": "mesh", "file": file,
                              "scale": math.floor(radius * 1e7) / 1e7,
                              "position": np.asarray(centre, float).tolist(),
                              "rpy": rng.uniform(-180.0, 180.0, 3).tolist()})

    def blocker(self, rng: np.random.Generator, name: str, centre: np.ndarray,
                radius: float) -> dict[str, Any]:
        """The first blocker a mesh, the others a mesh or a primitive at even odds; a
        mesh's kind uniform, its inside point at ``centre``."""
        if name != "block0" and rng.uniform() < 0.5:
            return primitive_blocker(rng, name, centre, radius)
        kind = tuple(MESH_KINDS)[int(rng.integers(len(MESH_KINDS)))]
        return self.entry(rng, kind, name, centre, radius, anchored=True)

    def clutter(self, rng: np.random.Generator, kind: str, name: str, centre: np.ndarray,
                radius: float) -> dict[str, Any]:
        """A mesh of ``kind`` centred (its bounding box's centre) at ``centre``."""
        return self.entry(rng, kind, name, centre, radius)

    def clear(self, sweep: Sweep, entry: dict[str, Any], need: float) -> bool:
        """:func:`mesh_clear` of an entry this maker made."""
        return mesh_clear(sweep, entry, self.files[entry["file"]][1:], need)


def _fcl_pose(entry: dict[str, Any]) -> fcl.Transform:
    """The FCL pose of a scene entry: ``position`` [m] and ``rpy`` [deg], as the scene
    loader poses it."""
    R = np.asarray(rpy_matrix(*np.radians(entry.get("rpy", [0.0, 0.0, 0.0]))), float)
    return fcl.Transform(R, np.asarray(entry["position"], float))


def _capsule(a: np.ndarray, b: np.ndarray, radius: float) -> fcl.CollisionObject:
    """The FCL capsule of axis ``a`` -> ``b`` ``(3,)`` [m] and ``radius`` [m]."""
    d = b - a
    length = float(np.linalg.norm(d))
    z = d / length if length > 0 else np.array([0.0, 0.0, 1.0])
    c = float(z[2])
    if c < -1.0 + 1e-12:
        q = np.array([0.0, 1.0, 0.0, 0.0])  # half a turn about x
    else:
        q = np.array([1.0 + c, -z[1], z[0], 0.0])  # z-axis onto z: [w, (e_z x z)]
        q /= np.linalg.norm(q)
    return fcl.CollisionObject(fcl.Capsule(radius, length), fcl.Transform(q, 0.5 * (a + b)))


def mesh_clear(sweep: Sweep, entry: dict[str, Any], mesh: tuple[np.ndarray, np.ndarray],
               need: float) -> bool:
    """Whether the mesh ``entry`` (its file's ``(vertices, faces)`` in ``mesh``) keeps
    ``need`` [m] from ``sweep``'s capsules (see the module docstring: FCL collision with
    the capsules inflated by ``need + FCL_SLACK``, the base outside the mesh's ball)."""
    verts, faces = mesh
    scale = float(entry["scale"])
    centre = np.asarray(entry["position"], float)
    radius = scale * float(np.linalg.norm(verts, axis=1).max())
    mids = 0.5 * (sweep.starts + sweep.ends)
    half = 0.5 * np.linalg.norm(sweep.ends - sweep.starts, axis=1)
    near = np.flatnonzero(np.linalg.norm(mids - centre, axis=1) - half - sweep.radii
                          < radius + need + FCL_SLACK)
    if near.size == 0:
        return True
    if np.linalg.norm(sweep.starts[0] - centre) <= radius + need:
        return False  # the base in the ball: containment is not ruled out
    model = fcl.BVHModel()
    model.beginModel(len(verts), len(faces))
    model.addSubModel(verts * scale, faces.astype(np.int32))
    model.endModel()
    target = fcl.CollisionObject(model, _fcl_pose(entry))
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects([_capsule(sweep.starts[i], sweep.ends[i],
                                      float(sweep.radii[i]) + need + FCL_SLACK) for i in near])
    manager.setup()
    data = fcl.CollisionData()
    manager.collide(target, data, fcl.defaultCollisionCallback)
    return not data.result.is_collision


def mesh_draw(ctx: Context, rng: np.random.Generator, index: int) -> Draw:
    """A ``mesh-clutter`` problem (see the module docstring): a witness detour
    (:func:`~planner.bench.certified.gen_detour.detour_witness`) among 10-20 obstacles
    (the table included), about half of them meshes, 1-3 blockers on the straight sweep
    (the first a mesh)."""
    rows, q_g, path, sweep, straight = detour_witness(ctx, rng)
    maker = MeshMaker()
    blocks = place_blockers(ctx, rng, sweep, straight, int(rng.integers(1, 4)),
                            make=maker.blocker)
    total = int(rng.integers(10, 21))
    n_mesh = max(0, total // 2 - sum(b["kind"] == "mesh" for b in blocks))
    prims = place_clutter(ctx, rng, sweep, total - 1 - len(blocks) - n_mesh, blocks)
    meshes = place_clutter(ctx, rng, sweep, n_mesh, blocks + prims, kinds=tuple(MESH_KINDS),
                           radii=MESH_RADII, make=maker.clutter, clear=maker.clear)
    goal = {"kind": "reach", "position": np.asarray(ctx.robot.tip_transform(q_g))[:3, 3]
            .tolist(), "tolerance": TOLERANCE}
    doc = scene_doc(ctx, rows, [round_numbers(TABLE), *blocks, *prims, *meshes], goal)
    files = sorted(o["file"] for o in doc["obstacles"] if o["kind"] == "mesh")
    names = ", ".join(f"{b['name']} ({maker.kinds.get(b.get('file', ''), b['kind'])})"
                      for b in blocks)
    return Draw(doc, {"feasible": True,
                      "reason": f"witness start -> via -> goal ({path.shape[0]} waypoints) "
                                f"among {len(files)} meshes; the straight line to its goal "
                                f"is blocked by {names}", "path": path}, straight,
                {f: maker.files[f][0] for f in files})
