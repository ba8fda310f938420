"""A run of ``tentacle bench --family``: the certified families as a suite the batch runner
takes (:class:`CertifiedSuite`), their problems written to the run's folder with the
manifest ``problems.jsonl``, and the report.

The folder holds ``problems/<family>/<id>.yaml`` and ``<id>.witness.json`` (see
:mod:`planner.bench.certified.families`), ``problems.jsonl`` (one row per problem: ``id``,
``family``, ``index``, ``seed``, ``feasible``, ``file`` and ``witness`` relative to the
folder), then what every batch writes (``results.jsonl``, ``run.json``, ``ompl/``) and
``summary.md`` from :mod:`planner.bench.certified.report`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DEFAULT_COUNT", "DEFAULT_SEED", "DEFAULT_TIME_LIMIT", "CertifiedProblem",
           "CertifiedSuite", "family_names", "write_families"]

#: Problems per family unless ``--count`` says otherwise.
DEFAULT_COUNT = 50
#: The generator's seed unless ``--seed`` says otherwise.
DEFAULT_SEED = 2026
#: Seconds per run unless ``--time-limit`` says otherwise.
DEFAULT_TIME_LIMIT = 10.0


@dataclass(frozen=True)
class FamilyName:
    """A family of the run, as the batch runner orders them."""

    name: str


@dataclass(frozen=True)
class CertifiedSuite:
    """The families of one run, with the seed and the time limit [s] of its runs."""

    name: str
    seed: int
    time_limit: float
    families: tuple[FamilyName, ...]


@dataclass(frozen=True)
class CertifiedProblem:
    """One written problem: ``id``, ``family``, its ``index`` in the family, the planner's
    ``seed`` for it, and whether it is ``feasible`` (a witness path proves it)."""

    id: str
    family: str
    index: int
    seed: int
    feasible: bool


def family_names() -> tuple[str, ...]:
    """The certified families the generator knows."""
    from planner.bench.certified.families import FAMILIES

    return tuple(FAMILIES)


def write_families(names: tuple[str, ...], count: int, seed: int, outdir: Path,
                   time_limit: float) -> tuple[CertifiedSuite, list[tuple[CertifiedProblem,
                                                                         Path]]]:
    """Generate ``count`` problems of each family of ``names`` from ``seed`` into
    ``outdir/problems`` and write the manifest: the suite and ``(problem, scene file)``
    pairs in generation order."""
    from planner.bench.certified.families import generate_family

    problems_dir = outdir / "problems"
    problems_dir.mkdir(parents=True, exist_ok=True)
    pairs: list[tuple[CertifiedProblem, Path]] = []
    rows = []
    for k, name in enumerate(names):
        for index, row in enumerate(generate_family(name, count, seed + 1000 * k,
                                                    problems_dir)):
            scene = _inside(Path(row["file"]), problems_dir)
            witness = _inside(Path(row["witness"]), problems_dir)
            problem = CertifiedProblem(row["id"], row["family"], index, int(row["seed"]),
                                       bool(row["feasible"]))
            pairs.append((problem, scene))
            rows.append({"id": problem.id, "family": problem.family, "index": index,
                         "seed": problem.seed, "feasible": problem.feasible,
                         "file": str(scene.relative_to(outdir)),
                         "witness": str(witness.relative_to(outdir))})
    with (outdir / "problems.jsonl").open("w", encoding="utf-8") as fh:
        for row in rows:
            fh.write(json.dumps(row) + "\n")
    suite = CertifiedSuite("certified-v1", seed, time_limit,
                           tuple(FamilyName(n) for n in names))
    return suite, pairs


def _inside(path: Path, folder: Path) -> Path:
    """``path`` as written by the generator (absolute, or relative to ``folder``)."""
    return path if path.is_absolute() else folder / path
