"""Loading mesh obstacles: STL, OBJ or PLY files through trimesh, bounded and checked.

A scene's mesh must be a closed surface (watertight: distances and inside/outside tests
need one), hold at least one and at most :data:`MAX_MESH_FACES` triangles, and its file
may be at most :data:`MAX_MESH_BYTES` long; the size is checked before anything is read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.geometry.shapes import IDENTITY, Mesh, Pose

MESH_FORMATS = ("stl", "obj", "ply")
#: Largest mesh file read [bytes], checked before loading (an ASCII STL of 200k faces).
MAX_MESH_BYTES = 64 * 2**20
#: Most triangles a mesh obstacle may have: collision queries slow down with more.
MAX_MESH_FACES = 200_000


class MeshFileError(ValueError):
    """A mesh file is missing, unreadable, too large, empty or not closed."""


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
