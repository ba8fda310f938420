"""Loading mesh obstacles: STL, OBJ or PLY files through trimesh, bounded and checked.

A scene's mesh must be a closed surface (watertight: distances and inside/outside tests
need one), hold at least one and at most :data:`MAX_MESH_FACES` triangles, and its file
may be at most :data:`MAX_MESH_BYTES` long; the size is checked before anything is read,
and the faces are counted (:func:`count_faces`: the header of a binary STL or a PLY, a
streamed count of an ASCII STL's facets or an OBJ's face lines) before trimesh parses the
file, so that a file of too many faces is refused in bounded memory.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from planner.geometry.shapes import IDENTITY, Mesh, Pose

MESH_FORMATS = ("stl", "obj", "ply")
#: Largest mesh file read [bytes], checked before loading (an ASCII STL of 200k faces).
MAX_MESH_BYTES = 64 * 2**20
#: Most triangles a mesh obstacle may have: collision queries slow down with more.
MAX_MESH_FACES = 200_000
#: Bytes read at a time when counting faces.
_CHUNK = 2**20
#: A PLY header's face count.
_PLY_FACES = re.compile(rb"^element\s+face\s+(\d+)\s*$", re.MULTILINE)


class MeshFileError(ValueError):
    """A mesh file is missing, unreadable, too large, empty or not closed."""


def _count_tokens(path: Path, *tokens: bytes) -> int:
    """Occurrences of every ``token`` in ``path`` (case-insensitive), read :data:`_CHUNK`
    bytes at a time: the memory of one chunk, whatever the file's length."""
    keep = max(map(len, tokens)) - 1  # a token cut by a chunk's end is counted once
    count, tail = 0, b""
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            block = tail + chunk.lower()
            count += sum(block.count(t) for t in tokens)
            tail = block[-keep:] if keep else b""
    return count


def count_faces(path: Path, fmt: str) -> int | None:
    """The faces ``path`` declares, read without parsing its geometry: a binary STL's
    header count (when the file's length matches it), an ASCII STL's ``endfacet`` and an
    OBJ's ``f`` lines (a lower bound of its triangles), a PLY header's ``element face``;
    None when the format gives no count (trimesh then decides)."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(_CHUNK if fmt == "ply" else 84)
    if fmt == "stl":
        if len(head) == 84 and 84 + 50 * int.from_bytes(head[80:84], "little") == size:
            return int.from_bytes(head[80:84], "little")
        return _count_tokens(path, b"endfacet")
    if fmt == "obj":
        return _count_tokens(path, b"\nf ", b"\nf\t") + int(head[:2] in (b"f ", b"f\t"))
    end = head.find(b"end_header")
    match = _PLY_FACES.search(head[:end] if end >= 0 else head)
    return int(match.group(1)) if match else None


def load_mesh(name: str, file: str, base_dir: str | Path = ".", scale: float = 1.0,
              pose: Pose = IDENTITY) -> Mesh:
    """Load ``file`` as the mesh obstacle ``name``.

    Args:
        name: the obstacle's name. file: STL, OBJ or PLY path, relative to ``base_dir``.
        scale: metres per unit of the file's coordinates (the scene's ``scale`` times its
            length unit). pose: ``T_world_shape`` as a flat 16-tuple.

    Returns:
        A :class:`planner.geometry.shapes.Mesh` with vertices ``(V, 3)`` [m] and faces ``(F, 3)``.

    Raises:
        MeshFileError: with a message naming ``file`` as given.
    """
    target = Path(file).expanduser()
    if not target.is_absolute():
        target = Path(base_dir) / target
    fmt = target.suffix.lower().lstrip(".")
    if fmt not in MESH_FORMATS:
        raise MeshFileError(f"unsupported mesh format {target.suffix or '(none)'!r} of "
                            f"{file}: use STL, OBJ or PLY")
    try:
        size = target.stat().st_size
    except OSError as exc:
        raise MeshFileError(f"cannot read {file}: {exc.strerror or exc}") from None
    if not target.is_file():
        raise MeshFileError(f"cannot read {file}: not a file")
    if size == 0:
        raise MeshFileError(f"mesh {file} is empty (0 bytes)")
    if size > MAX_MESH_BYTES:
        raise MeshFileError(f"mesh {file} is {size / 2**20:.1f} MiB, more than the "
                            f"{MAX_MESH_BYTES // 2**20} MiB allowed: simplify it")

    try:
        declared = count_faces(target, fmt)
    except OSError as exc:
        raise MeshFileError(f"cannot read {file}: {exc.strerror or exc}") from None
    if declared is not None and declared > MAX_MESH_FACES:
        raise MeshFileError(f"mesh {file} has {declared} faces, more than the "
                            f"{MAX_MESH_FACES} allowed: simplify it")

    import trimesh  # deferred: a slow import, and most scenes have no mesh

    try:
        mesh = trimesh.load(str(target), file_type=fmt, force="mesh", process=True)
    except Exception as exc:  # any failure of the loader means bad input here
        raise MeshFileError(f"cannot read mesh {file}: {exc}") from None
    faces = getattr(mesh, "faces", None)
    if not isinstance(mesh, trimesh.Trimesh) or faces is None or len(faces) == 0:
        raise MeshFileError(f"mesh {file} holds no triangles")
    if len(faces) > MAX_MESH_FACES:
        raise MeshFileError(f"mesh {file} has {len(faces)} faces, more than the "
                            f"{MAX_MESH_FACES} allowed: simplify it")
    if not mesh.is_watertight:
        raise MeshFileError(f"mesh {file} is not a closed surface (not watertight): "
                            "distances to it are undefined; close its holes")
    return Mesh.from_arrays(name, np.asarray(mesh.vertices) * scale, np.asarray(mesh.faces),
                            pose, source=str(target))
