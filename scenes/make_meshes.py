"""Make the small example meshes under ``scenes/meshes/`` (committed; rerun to rebuild).

- ``rock.stl``: a lumpy closed rock, 320 triangles, about 8 units across, modelled in
  centimetres (scenes load it with ``scale: 0.01``);
- ``ring.ply``: a torus (ring), major radius 0.07 m, tube radius 0.018 m, ASCII PLY;
- ``pipe.obj``: a thick-walled pipe along z, inner radius 0.035 m, outer 0.05 m, 0.16 m long.

All three are closed (watertight) surfaces, as the scene loader requires. The output is
deterministic: the rock's lumps come from a fixed seed.

Run: ``python scenes/make_meshes.py [OUTPUT_DIR]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh


def rock(seed: int = 7) -> trimesh.Trimesh:
    """A unit icosphere with seeded radial lumps, scaled to radius ~4 (cm)."""
    rng = np.random.default_rng(seed)
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    radii = 1.0 + 0.18 * rng.uniform(-1.0, 1.0, len(sphere.vertices))
    vertices = sphere.vertices * radii[:, None] * np.array([4.5, 4.0, 3.2])
    return trimesh.Trimesh(vertices=vertices, faces=sphere.faces, process=True)


def ring() -> trimesh.Trimesh:
    """A torus about z [m]."""
    return trimesh.creation.torus(major_radius=0.07, minor_radius=0.018,
                                  major_sections=32, minor_sections=12)


def pipe() -> trimesh.Trimesh:
    """A pipe along z, centred on the origin [m]."""
    return trimesh.creation.annulus(r_min=0.035, r_max=0.05, height=0.16, sections=32)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path(__file__).resolve().parent / "meshes"
    out.mkdir(parents=True, exist_ok=True)
    for name, mesh, options in (
        ("rock.stl", rock(), {}),
        ("ring.ply", ring(), {"encoding": "ascii"}),
        ("pipe.obj", pipe(), {"include_normals": False, "include_texture": False}),
    ):
        if not mesh.is_watertight:
            raise RuntimeError(f"{name} is not watertight")
        mesh.export(out / name, **options)
        print(f"{out / name}: {len(mesh.faces)} faces, {(out / name).stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
