"""OMPL's benchmark log format (``ompl::tools::Benchmark::saveResultsToStream``), one
experiment (one ``.log`` file) per scene family, one run per problem.

``ompl_benchmark_statistics`` (shipped with the ``ompl`` wheel) turns the logs into the
SQLite database that Planner Arena loads::

    ompl_benchmark_statistics -d bench.db OUTDIR/ompl/*.log

Run properties: OMPL's own ``time``, ``solved``, ``status`` (an enum of
:class:`~planner.bench.baselines.BenchStatus`), ``solution length`` (tip path [m]),
``solution smoothness``, ``solution clearance`` [m], and ours: ``tip error`` [m],
``minimum tension`` [N], ``limit utilisation``, ``ipopt iterations``, ``winning seed``,
``problem id``, ``seed`` and ``build time`` [s]. Unmeasured values are written empty
(the parser stores NULL).
"""

from __future__ import annotations

import math
import platform
from collections.abc import Iterable, Sequence
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any, TextIO

from planner.bench.baselines import PLANNERS, BenchStatus, RunRecord

#: ``(OMPL property name and SQL type, RunRecord attribute)`` in log order.
PROPERTIES: tuple[tuple[str, str], ...] = (
    ("time REAL", "time"),
    ("solved BOOLEAN", "solved"),
    ("status ENUM", "status"),
    ("solution length REAL", "path_length"),
    ("solution smoothness REAL", "smoothness"),
    ("solution clearance REAL", "clearance"),
    ("tip error REAL", "tip_error"),
    ("minimum tension REAL", "min_tension"),
    ("limit utilisation REAL", "limit_utilisation"),
    ("ipopt iterations INTEGER", "iterations"),
    ("winning seed VARCHAR(64)", "winning_seed"),
    ("problem id VARCHAR(64)", "problem"),
    ("seed INTEGER", "seed"),
    ("build time REAL", "build_time"),
)
_STATUS_INDEX = {s.name.lower(): i for i, s in enumerate(BenchStatus)}


def _version() -> str:
    try:
        return metadata.version("tentacle-planner")
    except metadata.PackageNotFoundError:
        return "0.0.0"


def _value(record: RunRecord, attr: str) -> str:
    v: Any = getattr(record, attr)
    if attr == "status":
        return str(_STATUS_INDEX.get(v, _STATUS_INDEX["error"]))
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    if isinstance(v, int):
        return str(v)
    # the format separates values by "; " and runs by newlines
    return str(v).replace(";", ",").replace("\n", " ") or ""


def latest(records: Iterable[RunRecord]) -> list[RunRecord]:
    """One record per ``(problem, planner)``: the last one given (a resumed file may
    hold a repeat only if it was written twice by hand)."""
    out: dict[tuple[str, str], RunRecord] = {}
    for r in records:
        out[(r.problem, r.planner)] = r
    return list(out.values())


def planner_order(records: Iterable[RunRecord]) -> list[str]:
    """Planner names present: the built-ins in :data:`PLANNERS` order, then the rest."""
    names = {r.planner for r in records}
    return [p for p in PLANNERS if p in names] + sorted(names - set(PLANNERS))


def write_experiment(stream: TextIO, family: str, records: Sequence[RunRecord], *,
                     suite_name: str = "", seed: int = 0, time_limit: float | None = None,
                     total_seconds: float | None = None, host: str | None = None,
                     date: str | None = None, setup: str = "") -> None:
    """Write one experiment (``family``) in OMPL's log format to ``stream``."""
    planners = planner_order(records)
    by_planner = {p: sorted((r for r in records if r.planner == p), key=lambda r: r.problem)
                  for p in planners}
    n_problems = len({r.problem for r in records})
    limit = time_limit if time_limit is not None else max((r.time_limit for r in records),
                                                          default=0.0)
    total = total_seconds if total_seconds is not None else sum(r.time for r in records)
    w = stream.write
    w(f"tentacle-planner version {_version()}\n")
    w(f"Experiment {family}\n")
    w("2 experiment properties\n")
    w(f"suite VARCHAR(128) = {suite_name or '-'}\n")
    w(f"problems INTEGER = {n_problems}\n")
    w(f"Running on {(host or platform.node() or 'localhost').split()[0]}\n")
    w(f"Starting at {date or datetime.now(UTC).strftime('%Y-%m-%d %H:%M:%S')}\n")
    w("<<<|\n" + (setup.rstrip("\n") + "\n" if setup else "") + "|>>>\n")
    cpu = f"{platform.machine()} {platform.processor()} {platform.python_version()}".strip()
    w("<<<|\n" + cpu + "\n|>>>\n")
    w(f"{seed} is the random seed\n")
    w(f"{limit!r} seconds per run\n")
    w("0 MB per run\n")
    w(f"{n_problems} runs per planner\n")
    w(f"{total!r} seconds spent to collect the data\n")
    w("1 enum type\n")
    w("status|" + "|".join(s.name.lower() for s in BenchStatus) + "\n")
    w(f"{len(planners)} planners\n")
    for p in planners:
        w(f"{p}\n")
        w("0 common properties\n")
        w(f"{len(PROPERTIES)} properties for each run\n")
        for decl, _ in PROPERTIES:
            w(decl + "\n")
        runs = by_planner[p]
        w(f"{len(runs)} runs\n")
        for r in runs:
            w("".join(_value(r, attr) + "; " for _, attr in PROPERTIES) + "\n")
        w(".\n")


def write_logs(records: Iterable[RunRecord], folder: str | Path, *, suite_name: str = "",
               seed: int = 0, meta: dict[str, Any] | None = None) -> list[Path]:
    """One ``<family>.log`` per family in ``folder``; returns their paths."""
    meta = meta or {}
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    recs = latest(records)
    families = sorted({r.family for r in recs}, key=lambda f: min(
        r.problem for r in recs if r.family == f))
    paths = []
    for fam in families:
        rs = [r for r in recs if r.family == fam]
        setup = "\n".join(f"{k}: {meta[k]}" for k in ("suite_file", "command", "jobs",
                                                      "backend") if k in meta)
        path = folder / f"{fam}.log"
        date = meta.get("started", "").replace("T", " ").split("+")[0] or None
        with path.open("w", encoding="utf-8") as fh:
            write_experiment(fh, fam, rs, suite_name=suite_name, seed=seed,
                             time_limit=meta.get("time_limit"), host=meta.get("host"),
                             date=date, setup=setup)
        paths.append(path)
    return paths
