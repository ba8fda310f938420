"""Hostile mesh files: ``tentacle check`` refuses them quickly, in bounded memory.

Each case writes a scene whose one obstacle is a mesh file made on the fly (sparse where
the format allows, so that the suite needs little disk), runs ``tentacle check`` on it in
a fresh process and measures that process alone (``os.wait4`` in a small launcher): exit
code 3, the message ``file:line: obstacles[0].file: ...`` and no traceback on stderr, at most
:data:`MAX_SECONDS` of wall clock and :data:`MAX_RSS_MB` of peak resident memory
(``ru_maxrss``). ``tentacle check`` of a scene of primitives peaks near 40 MB.
"""

from __future__ import annotations

import re
import struct
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from planner.scene import mesh as scene_mesh

ROOT = Path(__file__).resolve().parents[3]

#: Peak resident memory [MB] the checking process may reach.
MAX_RSS_MB = 400
#: Wall clock [s] within which the file is refused (generous: the suite shares its cores).
MAX_SECONDS = 10.0

SCENE = """\
version: 1
name: hostile
robot:
  sections:
    - {{length: {{min: 0.1, max: 0.3}}, diameter: 0.03,
       actuation: {{kind: cables, count: 3, offset: 0.011, tension: {{min: 0, max: 60}}}}}}
start:
  - {{length: 0.2}}
obstacles:
  - {{name: thing, kind: mesh, file: {file}, position: [0.5, 0, 0]}}
goal: {{kind: reach, position: [0.1, 0, 0.2], tolerance: 0.005}}
"""

#: One facet of an ASCII STL, as short as the format allows (86 bytes).
FACET = (b"facet normal 0 0 0\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
         b"endloop\nendfacet\n")


def _sparse_gigabytes(path: Path) -> None:
    """8 GiB of holes: no disk used."""
    with open(path, "wb") as f:
        f.truncate(8 * 2**30)


def _ascii_stl(faces: int) -> Callable[[Path], None]:
    def write(path: Path) -> None:
        with open(path, "wb") as f:
            f.write(b"solid hostile\n")
            for _ in range(faces // 10_000):
                f.write(FACET * 10_000)
            f.write(FACET * (faces % 10_000) + b"endsolid hostile\n")
    return write


def _binary_stl(path: Path, faces: int = 1_000_000) -> None:
    """A binary STL whose header and length agree on a million faces, its records sparse
    (zero bytes): 50 MB long, under the byte limit, almost no disk used."""
    with open(path, "wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", faces))
        f.truncate(84 + 50 * faces)


def _lying_ply(path: Path) -> None:
    """A PLY header declaring two billion faces, followed by one triangle's bytes."""
    header = (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
              b"property float y\nproperty float z\nelement face 2000000000\n"
              b"property list uchar int vertex_indices\nend_header\n")
    path.write_bytes(header + b"\0" * 36 + b"\3" + b"\0" * 12)


def _million_obj(path: Path) -> None:
    path.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * 1_000_000)


CASES = [
    pytest.param("sparse.stl", _sparse_gigabytes,
                 r"mesh sparse\.stl is 8192\.0 MiB, more than the 64 MiB allowed", id="8GiB"),
    pytest.param("million.stl", _ascii_stl(1_000_000),
                 r"mesh million\.stl is 82\.0 MiB, more than the 64 MiB allowed",
                 id="ascii-stl-1M-faces"),
    pytest.param("dense.stl", _ascii_stl(780_000),
                 r"mesh dense\.stl has 780000 faces, more than the 200000 allowed",
                 id="ascii-stl-780k-faces-64MiB"),
    pytest.param("binary.stl", _binary_stl,
                 r"mesh binary\.stl has 1000000 faces, more than the 200000 allowed",
                 id="binary-stl-1M-faces"),
    pytest.param("liar.ply", _lying_ply,
                 r"mesh liar\.ply has 2000000000 faces|cannot read mesh liar\.ply: ",
                 id="ply-declaring-2G-faces"),
    pytest.param("million.obj", _million_obj,
                 r"mesh million\.obj has 1000000 faces, more than the 200000 allowed",
                 id="obj-1M-faces"),
]


#: Runs ``tentacle check`` as its own child and prints that child's exit code, wall clock
#: and ``ru_maxrss``. A process forked from a large one (a test worker of hundreds of MB)
#: keeps the parent's peak in its ``ru_maxrss`` even after ``exec``; a child of this small
#: launcher starts from the launcher's few MB.
_LAUNCHER = """\
import os, subprocess, sys, time
began = time.perf_counter()
proc = subprocess.Popen([sys.executable, "-m", "planner", "check", sys.argv[1]],
                        stdout=subprocess.DEVNULL)
_, status, usage = os.wait4(proc.pid, 0)
print(os.waitstatus_to_exitcode(status), time.perf_counter() - began, usage.ru_maxrss,
      file=sys.stdout)
"""


def check_measured(scene: Path) -> tuple[int, str, float, float]:
    """``tentacle check scene`` in a fresh process: its exit code, standard error, wall
    clock [s] and peak resident memory [MB] (that process's own ``ru_maxrss``)."""
    proc = subprocess.run([sys.executable, "-c", _LAUNCHER, str(scene)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    code, seconds, rss_kib = proc.stdout.split()
    return int(code), proc.stderr, float(seconds), int(rss_kib) / 1024  # KiB on Linux


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="ru_maxrss in KiB, sparse files")
@pytest.mark.parametrize("name, make, message", CASES)
def test_a_hostile_mesh_is_refused_quickly_in_bounded_memory(
        tmp_path: Path, name: str, make: Callable[[Path], None], message: str) -> None:
    make(tmp_path / name)
    assert (tmp_path / name).stat().st_size <= 8 * 2**30
    scene = tmp_path / "hostile.yaml"
    scene.write_text(SCENE.format(file=name))
    code, stderr, seconds, rss_mb = check_measured(scene)
    assert code == 3, stderr
    assert re.match(rf"{re.escape(str(scene))}:10: obstacles\[0\]\.file: (?:{message})",
                    stderr), stderr
    assert "Traceback" not in stderr
    assert seconds <= MAX_SECONDS, f"{seconds:.1f} s"
    assert rss_mb <= MAX_RSS_MB, f"peak {rss_mb:.0f} MB"


def test_the_limits_the_cases_exceed() -> None:
    """The cases above are built against these limits."""
    assert scene_mesh.MAX_MESH_BYTES == 64 * 2**20
    assert scene_mesh.MAX_MESH_FACES == 200_000
    assert 780_000 * len(FACET) < scene_mesh.MAX_MESH_BYTES < 1_000_000 * len(FACET)
