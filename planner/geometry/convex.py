"""Mesh obstacles as a few boxes for the optimiser: :func:`convex_pieces`.

A mesh is split by CoACD (approximate convex decomposition, :func:`coacd.run_coacd`, with
the fixed :data:`COACD_PARAMETERS` and seed) into nearly convex pieces, and each piece is
replaced by the oriented bounding box of its vertices
(:func:`trimesh.bounds.oriented_bounds`, the smallest-volume box over the hull's face
directions). Each box contains its piece, and the pieces cover the mesh; where CoACD moved
the surface (its manifold preprocessing, or rounding), every box grows by the largest
distance by which a vertex or a face centroid of the original mesh lies outside all the
boxes, so every one of those points lies in some box (:attr:`Pieces.inflation`). The union
of the boxes then contains the mesh (up to that sampling of its surface): the distance to
the nearest box never exceeds the distance to the mesh, so clearance kept from the boxes is
kept from the mesh. The boxes are primitives the NLPs already handle
(:mod:`planner.nlp.keys`); the planner's verification judges paths against the real mesh.

**Fallback.** A mesh that is not a closed, consistently wound surface of positive volume
(open, non-manifold, flat), or on which CoACD raises or returns nothing, is represented by
one piece: the oriented bounding box of all its vertices, logged as a warning when it is
made. The box contains the mesh but fills its holes and concavities, so the optimiser
sees a coarser obstacle than verification.

**Bounded work.** The scene loader caps a mesh at
``planner.scene.mesh.MAX_MESH_FACES`` faces. A mesh with more than
:data:`PREPROCESS_FACES` faces is first remeshed by CoACD's own manifold preprocessing at
``preprocess_resolution`` (a voxel surface whose size that resolution bounds), so that the
decomposition's search works on a bounded surface whatever the input; only that
preprocessing grows with the faces (on one core: 2.8 s for a torus of 200 000 faces,
5 s for a spiky blob of 5 120).

**Cache.** A decomposition depends on the mesh's data only (its pose is applied
afterwards), so it is kept per :attr:`planner.geometry.shapes.Mesh.digest` as a small JSON
file of the pieces' half extents and poses in the mesh's own frame, named by a digest of
the mesh digest, :data:`COACD_PARAMETERS`, the seed, CoACD's version and
:data:`FORMAT_VERSION`. It is written under a temporary name and renamed into place; an
entry that does not parse or does not match its key is rebuilt and rewritten. The caller
names the directory (:class:`PieceStore`, :func:`convex_pieces`). A :class:`PieceStore`
also keeps in memory the pieces it has read or made, per mesh digest, so that it reads
(or decomposes) each mesh once; :func:`convex_pieces` makes a store per call.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import logging
import math
import os
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from planner.geometry.shapes import Box, Mesh, pose_matrix, pose_tuple

__all__ = ["COACD_PARAMETERS", "COACD_SEED", "FORMAT_VERSION", "PREPROCESS_FACES", "PieceStore",
           "Pieces", "coacd_version", "convex_pieces", "decompose"]

logger = logging.getLogger(__name__)

#: Version of the cache entries' layout (part of their key).
FORMAT_VERSION = 1
#: CoACD's settings: a concavity threshold of 0.15 of the mesh's size and at most 16
#: pieces (merged down to that) keep a ring's hole and a pipe's bore open, and a shallow
#: search (300 samples per cost, 10 iterations of 5 nodes, one cut ahead) keeps the
#: decomposition of the benchmarks' meshes (128-672 faces) within about a second (median
#: 0.13 s, at most 1.4 s on one core).
COACD_PARAMETERS: Mapping[str, Any] = MappingProxyType({
    "threshold": 0.15,
    "max_convex_hull": 16,
    "preprocess_resolution": 30,
    "resolution": 300,
    "mcts_nodes": 5,
    "mcts_iterations": 10,
    "mcts_max_depth": 1,
})
#: CoACD's random seed: the same mesh always gives the same pieces.
COACD_SEED = 1
#: Meshes with more faces are remeshed by CoACD's preprocessing first (bounded search).
PREPROCESS_FACES = 5000
#: Smallest half extent of a piece [m] (a flat piece stays a solid box).
MIN_HALF_EXTENT = 1e-6
#: Slack added to the measured inflation [m, times the mesh's largest extent]: the points
#: that set it then lie inside, not on, a box, whatever the rounding.
INFLATION_SLACK = 1e-9


@dataclass(frozen=True)
class Pieces:
    """A mesh's boxes in the mesh's own frame.

    ``half_extents``: ``(k, 3)`` [m]; ``poses``: ``(k, 4, 4)`` transforms mesh frame <- box
    frame (rotation and centre [m]); ``inflation``: [m] added to every half extent so that
    the mesh's vertices and face centroids lie inside the boxes (already included);
    ``fallback``: why the mesh is one bounding box (empty when CoACD decomposed it). The
    arrays are read-only copies (a :class:`PieceStore` shares them between calls)."""

    half_extents: np.ndarray
    poses: np.ndarray
    inflation: float = 0.0
    fallback: str = ""

    def __post_init__(self) -> None:
        for name in ("half_extents", "poses"):
            a = np.array(getattr(self, name), dtype=float)
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return len(self.half_extents)

    def boxes(self, mesh: Mesh) -> tuple[Box, ...]:
        """The pieces as :class:`~planner.geometry.shapes.Box` es in ``mesh``'s world pose,
        named ``"<mesh name>#<i>"``."""
        T = pose_matrix(mesh.pose)
        return tuple(Box(f"{mesh.name}#{i}", tuple(float(2.0 * h) for h in half),
                         pose_tuple(T @ P))
                     for i, (half, P) in enumerate(zip(self.half_extents, self.poses,
                                                       strict=True)))


def coacd_version() -> str:
    """The installed CoACD's version (part of a cache entry's key); ``"absent"`` without
    it (every mesh then falls back to its bounding box)."""
    try:
        return importlib.metadata.version("coacd")
    except importlib.metadata.PackageNotFoundError:
        return "absent"


class PieceStore:
    """The convex pieces of meshes, read from the cache entries in ``directory`` or
    decomposed and stored there (None: nothing is read or written, every mesh is
    decomposed), and kept in memory per mesh digest: each mesh is read or decomposed once
    per store. ``coacd``: CoACD's version (None: looked up at the first mesh, once per
    store: a metadata lookup costs more than reading an entry). The boxes of each posed
    mesh are kept too. Not thread-safe."""

    def __init__(self, directory: str | os.PathLike[str] | None,
                 coacd: str | None = None) -> None:
        self.directory = None if directory is None else Path(directory)
        self._coacd = coacd
        self._pieces: dict[str, Pieces] = {}
        self._boxes: dict[tuple[str, str, tuple[float, ...]], tuple[Box, ...]] = {}

    @property
    def coacd(self) -> str:
        """CoACD's version in the cache entries' keys (:func:`coacd_version`)."""
        if self._coacd is None:
            self._coacd = coacd_version()
        return self._coacd

    def __repr__(self) -> str:
        return f"PieceStore({self.directory!r}, {len(self._pieces)} meshes in memory)"

    def pieces(self, mesh: Mesh) -> Pieces:
        """``mesh``'s :class:`Pieces`: kept from an earlier call for a mesh of the same
        data (:attr:`~planner.geometry.shapes.Mesh.digest`), else from its cache entry, or
        :func:`decompose` d (and the entry written) when there is none or it is unusable
        (logged)."""
        pieces = self._pieces.get(mesh.digest)
        if pieces is None:
            pieces = self._pieces[mesh.digest] = self._load(mesh)
        return pieces

    def _load(self, mesh: Mesh) -> Pieces:
        """``mesh``'s pieces from its cache entry, else decomposed (and the entry written)."""
        if self.directory is None:
            return decompose(mesh)
        key = _key_fields(mesh.digest, self.coacd)
        path = self.directory / f"{_entry_name(key)}.json"
        if path.exists():
            pieces = _read(path, key)
            if pieces is not None:
                return pieces
            logger.warning("convex pieces of mesh %r in %s are unusable: decomposed again",
                           mesh.name, path)
        pieces = decompose(mesh)
        _write(path, key, pieces)
        return pieces

    def boxes(self, mesh: Mesh) -> tuple[Box, ...]:
        """``mesh``'s pieces as boxes in the world (:meth:`Pieces.boxes`), kept per mesh
        name, pose and data: the NLPs ask for a scene's obstacles many times a plan."""
        key = (mesh.name, mesh.digest, mesh.pose)
        boxes = self._boxes.get(key)
        if boxes is None:
            boxes = self._boxes[key] = self.pieces(mesh).boxes(mesh)
        return boxes


def convex_pieces(mesh: Mesh, cache_dir: str | os.PathLike[str] | None = None
                  ) -> tuple[Box, ...]:
    """``mesh`` as conservative boxes in the world (see the module docstring), named
    ``"<mesh name>#<i>"``; read from ``cache_dir`` when it holds them, else decomposed
    and, with a ``cache_dir``, stored there (None: nothing is read or written). For many
    meshes, one :class:`PieceStore` costs less."""
    return PieceStore(cache_dir).boxes(mesh)


def decompose(mesh: Mesh) -> Pieces:
    """``mesh``'s boxes (module docstring), always computed: CoACD's pieces' oriented
    bounding boxes, inflated to contain the mesh's vertices and face centroids, or the
    fallback box of a mesh CoACD cannot take (logged as a warning)."""
    t0 = time.perf_counter()
    vertices = np.asarray(mesh.vertices, float)
    faces = np.asarray(mesh.faces, np.int64)
    reason = _unsuitable(vertices, faces)
    parts: list[np.ndarray] = []
    if not reason:
        try:
            parts = _coacd_parts(vertices, faces)
        except Exception as exc:  # CoACD's failures carry no type of their own
            reason = f"CoACD failed ({exc})"
        else:
            if not parts:
                reason = "CoACD returned no pieces"
    if reason:
        logger.warning("mesh %r is one bounding box in the optimiser: %s", mesh.name, reason)
        parts = [vertices]
    boxes = [_bounding_box(p) for p in parts]
    half = np.array([h for h, _ in boxes]).reshape(-1, 3)
    poses = np.array([P for _, P in boxes]).reshape(-1, 4, 4)
    points = np.concatenate([vertices, vertices[faces].mean(axis=1)]) if len(faces) else vertices
    scale = float(np.ptp(vertices, axis=0).max()) if len(vertices) else 0.0
    excess = max(0.0, float(_outside(half, poses, points).max()))
    inflation = excess + INFLATION_SLACK * scale if excess > 0.0 else 0.0
    half = np.maximum(half + inflation, MIN_HALF_EXTENT)
    logger.debug("mesh %r: %d pieces in %.3f s (inflated by %.3g m)", mesh.name, len(half),
                 time.perf_counter() - t0, inflation)
    return Pieces(half, poses, inflation, reason)


def _unsuitable(vertices: np.ndarray, faces: np.ndarray) -> str:
    """Why CoACD is not given the mesh (empty when it is): not closed and consistently
    wound, or without volume."""
    import trimesh  # a slow import that scenes without meshes never need

    if len(faces) < 4 or len(vertices) < 4:
        return "fewer than four faces"
    tm = trimesh.Trimesh(vertices, faces, process=False)
    if not (tm.is_watertight and tm.is_winding_consistent):
        return "not a closed, consistently wound surface"
    extent = float(np.ptp(vertices, axis=0).max())
    if not math.isfinite(extent) or abs(float(tm.volume)) <= 1e-9 * extent**3:
        return "no volume"
    return ""


def _coacd_parts(vertices: np.ndarray, faces: np.ndarray) -> list[np.ndarray]:
    """The vertices ``(n_i, 3)`` of each of CoACD's pieces of the mesh."""
    import coacd

    coacd.set_log_level("off")  # it logs to stdout
    mode = "on" if len(faces) > PREPROCESS_FACES else "auto"
    result = coacd.run_coacd(coacd.Mesh(vertices, faces), seed=COACD_SEED,
                             preprocess_mode=mode, **COACD_PARAMETERS)
    return [np.asarray(v, float).reshape(-1, 3) for v, _ in result
            if np.asarray(v).size and np.isfinite(v).all()]


def _bounding_box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(half extents (3,), pose (4, 4))`` [m] of the oriented bounding box of ``points``
    ``(n, 3)``: trimesh's, or the axis-aligned box where the points have no hull (flat or
    too few)."""
    import trimesh

    try:
        to_origin, extents = trimesh.bounds.oriented_bounds(points)
        pose = np.linalg.inv(to_origin)
    except Exception:  # qhull refuses flat or tiny sets
        lo, hi = points.min(axis=0), points.max(axis=0)
        pose, extents = np.eye(4), hi - lo
        pose[:3, 3] = (lo + hi) / 2.0
    R = pose[:3, :3]
    if np.linalg.det(R) < 0.0:  # a box is symmetric: flip an axis for a proper rotation
        pose[:3, 0] *= -1.0
    # re-orthonormalise (the inverse of a rotation is its transpose up to rounding)
    u, _, vt = np.linalg.svd(pose[:3, :3])
    pose[:3, :3] = u @ vt
    pose[3] = (0.0, 0.0, 0.0, 1.0)
    return np.asarray(extents, float) / 2.0, pose


def _outside(half: np.ndarray, poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(n,)`` [m]: the signed distance of every point ``(n, 3)`` (mesh frame) to the
    nearest box (half extents ``(k, 3)``, poses ``(k, 4, 4)``): positive outside all."""
    nearest = np.full(len(points), np.inf)
    for h, P in zip(half, poses, strict=True):
        q = np.abs((points - P[:3, 3]) @ P[:3, :3]) - h  # in the box's frame
        d = np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
        np.minimum(nearest, d, out=nearest)
    return nearest


def _key_fields(digest: str, coacd: str) -> dict[str, Any]:
    """What the pieces of a mesh of data ``digest`` depend on (CoACD ``coacd``)."""
    return {"format": FORMAT_VERSION, "digest": digest, "coacd": coacd,
            "parameters": dict(COACD_PARAMETERS), "seed": COACD_SEED,
            "preprocess_faces": PREPROCESS_FACES}


def _entry_name(key: dict[str, Any]) -> str:
    """The file stem of the cache entry of ``key`` (:func:`_key_fields`)."""
    text = json.dumps(key, sort_keys=True)
    return "convex-" + hashlib.sha256(text.encode()).hexdigest()[:32]


def _read(path: Path, key: dict[str, Any]) -> Pieces | None:
    """The pieces in the cache entry ``path`` when it parses and matches ``key`` (its
    fields, and well-formed boxes: finite, positive half extents, proper rotations),
    else None."""
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or data.get("key") != key:
            return None
        half = np.array(data["half_extents"], float)
        poses = np.array(data["poses"], float)
        inflation = float(data["inflation"])
        fallback = data["fallback"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    k = len(half)
    if (k == 0 or half.shape != (k, 3) or poses.shape != (k, 4, 4)
            or not isinstance(fallback, str)
            or not (np.isfinite(half).all() and np.isfinite(poses).all())
            or not (half > 0.0).all() or not math.isfinite(inflation)):
        return None
    R = poses[:, :3, :3]
    if (np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max() > 1e-9
            or np.abs(poses[:, 3] - (0.0, 0.0, 0.0, 1.0)).max() > 0.0
            or (np.linalg.det(R) < 0.0).any()):
        return None
    return Pieces(half, poses, inflation, fallback)


def _write(path: Path, key: dict[str, Any], pieces: Pieces) -> None:
    """Store ``pieces`` as the cache entry ``path`` of ``key`` (a temporary file renamed
    into place); a directory that cannot be written is logged and left alone."""
    data = {"key": key, "half_extents": pieces.half_extents.tolist(),
            "poses": pieces.poses.tolist(), "inflation": pieces.inflation,
            "fallback": pieces.fallback}
    tmp_name = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".json.tmp",
                                         delete=False) as tmp:
            tmp_name = tmp.name
            json.dump(data, tmp)
        os.replace(tmp_name, path)
    except OSError as exc:
        logger.warning("convex pieces not cached in %s: %s", path.parent, exc)
        if tmp_name is not None:
            Path(tmp_name).unlink(missing_ok=True)
