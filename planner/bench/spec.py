"""What a benchmark suite file describes: :class:`Suite` of :class:`Family` problem
families (with their :class:`Jitter` and :class:`Clutter`), and the generated
:class:`Problem`. Plain frozen data: :mod:`planner.bench.suite` reads it from YAML and
:mod:`planner.bench.draw` draws scenes from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from planner.scene.model import Scene

__all__ = ["Clutter", "Family", "Jitter", "Problem", "Suite"]


@dataclass(frozen=True)
class Jitter:
    """Uniform perturbation half-widths: ``position`` [m] per axis, ``size`` (fraction of
    each size, radius or length), ``yaw`` [deg] about world z (added to ``rpy[2]``)."""

    position: float = 0.0
    size: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class Clutter:
    """Extra obstacles: ``counts`` (discrete variants), ``kind`` (sphere, box, mesh),
    ``size`` ``(lo, hi)``: radius or box half extent [m]; for a mesh the file's scale
    factor is ``size / 100`` (meshes modelled in centimetres, like
    ``scenes/meshes/rock.stl``, whose extent is taken as ~5 cm for the keep-out); sampling
    ``region`` ``(min (3,), max (3,))`` [m, world]; ``keep_out`` distances [m] from the
    base's z axis and from the goal; ``file``: the mesh (absolute; relative to the suite
    file in the suite file). Mesh clutter is drawn per mesh layout, primitives per
    problem."""

    counts: tuple[int, ...] = (0,)
    kind: str = "sphere"
    size: tuple[float, float] = (0.01, 0.03)
    region: tuple[tuple[float, ...], tuple[float, ...]] = ((0, 0, 0), (0, 0, 0))
    keep_out_axis: float = 0.0
    keep_out_goal: float = 0.0
    file: str | None = None


@dataclass(frozen=True)
class Family:
    """A base scene (``base``: absolute path), its variations and ``count`` problems."""

    name: str
    base: Path
    count: int
    length_scales: tuple[float, ...] = (1.0,)
    obstacles: Jitter = Jitter()
    goal: Jitter = Jitter()
    fixed: tuple[str, ...] = ()
    fixed_pose: tuple[str, ...] = ()
    clutter: Clutter | None = None
    mesh_layouts: int = 1
    description: str = ""

    @property
    def variants(self) -> int:
        """Number of structural variants (length scale x clutter count x mesh layout)."""
        counts = len(self.clutter.counts) if self.clutter else 1
        return len(self.length_scales) * counts * self.mesh_layouts

    def variant(self, v: int) -> tuple[float, int, int]:
        """``(length scale, clutter count, mesh layout)`` of variant ``v``."""
        counts = self.clutter.counts if self.clutter else (0,)
        layout = v % self.mesh_layouts
        v //= self.mesh_layouts
        count = counts[v % len(counts)]
        v //= len(counts)
        return self.length_scales[v % len(self.length_scales)], count, layout


@dataclass(frozen=True)
class Suite:
    """A parsed suite file: ``families`` in file order; ``source`` the file as given."""

    name: str
    seed: int
    time_limit: float
    families: tuple[Family, ...]
    source: str = ""

    @property
    def size(self) -> int:
        return sum(f.count for f in self.families)


@dataclass(frozen=True)
class Problem:
    """One generated problem: its scene as a plain mapping (``doc``, in the base scene's
    units, mesh paths absolute until written) and where it came from."""

    id: str
    family: str
    index: int
    variant: int
    seed: int
    attempts: int
    doc: dict = field(repr=False, compare=False)
    scene: Scene = field(repr=False, compare=False)


# ---- seeds ----
