"""Summaries of benchmark records: statistics (pure), a Markdown summary, figures.

Per family and planner: runs, success rate (a path that verify accepted, however long it
took) and the rate *within the time limit* (accepted and ``time <= time_limit``: planners
that overrun their deadline -- a solve or a verify that does not stop at it -- get no
credit for it there), median and 98th-percentile time of the solved runs [s], the path
length relative to the best (per problem, a solved run's tip path length over the
shortest among the planners that solved it; the median of those ratios), and the
commonest failure. Figures (:func:`figures`) are returned, never shown; matplotlib is
imported only there.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.bench.baselines import RunRecord
from planner.bench.ompl_log import latest, planner_order

ALL = "all"


@dataclass(frozen=True)
class Cell:
    """Statistics of one (family, planner): ``time_*`` over solved runs [s] (NaN if none),
    ``relative_length`` the median ratio to the best path length (NaN if none)."""

    family: str
    planner: str
    runs: int
    solved: int
    in_time: int
    time_median: float
    time_p98: float
    relative_length: float
    failure: str

    @property
    def success(self) -> float:
        return self.solved / self.runs if self.runs else math.nan

    @property
    def success_in_time(self) -> float:
        return self.in_time / self.runs if self.runs else math.nan


def families_of(records: Iterable[RunRecord]) -> list[str]:
    """Family names in first-seen order."""
    out: list[str] = []
    for r in records:
        if r.family not in out:
            out.append(r.family)
    return out


def best_lengths(records: Iterable[RunRecord]) -> dict[str, float]:
    """Per problem: the shortest tip path length [m] among its solved runs."""
    best: dict[str, float] = {}
    for r in records:
        if r.solved and r.path_length is not None:
            best[r.problem] = min(best.get(r.problem, math.inf), r.path_length)
    return best


def cells(records: Iterable[RunRecord]) -> list[Cell]:
    """Statistics per (family, planner) and per (:data:`ALL`, planner)."""
    recs = latest(records)
    best = best_lengths(recs)
    groups: dict[tuple[str, str], list[RunRecord]] = defaultdict(list)
    for r in recs:
        groups[(r.family, r.planner)].append(r)
        groups[(ALL, r.planner)].append(r)
    out = []
    for fam in [*families_of(recs), ALL]:
        for p in planner_order(recs):
            rs = groups.get((fam, p), [])
            if not rs:
                continue
            times = np.array([r.time for r in rs if r.solved])
            ratios = [r.path_length / best[r.problem] for r in rs
                      if r.solved and r.path_length is not None and best.get(r.problem, 0) > 0]
            fails = Counter(r.status for r in rs if not r.solved)
            out.append(Cell(
                fam, p, len(rs), int(sum(r.solved for r in rs)),
                int(sum(r.solved and r.time <= r.time_limit for r in rs)),
                float(np.median(times)) if times.size else math.nan,
                float(np.percentile(times, 98)) if times.size else math.nan,
                float(np.median(ratios)) if ratios else math.nan,
                fails.most_common(1)[0][0] if fails else ""))
    return out


def _f(x: float, fmt: str) -> str:
    return "–" if x is None or not math.isfinite(x) else format(x, fmt)


def comparison_table(cs: Sequence[Cell]) -> str:
    """Families as rows, planners side by side: ``success % / within the limit % · median
    s · length x``."""
    planners = list(dict.fromkeys(c.planner for c in cs))
    fams = list(dict.fromkeys(c.family for c in cs))
    by = {(c.family, c.planner): c for c in cs}
    lines = ["| family | problems | " + " | ".join(planners) + " |",
             "|---|---|" + "---|" * len(planners)]
    for fam in fams:
        row = [f"**{fam}**" if fam == ALL else fam,
               str(max(c.runs for c in cs if c.family == fam))]
        for p in planners:
            c = by.get((fam, p))
            row.append("" if c is None else
                       f"{100 * c.success:.0f} / {100 * c.success_in_time:.0f} % · "
                       f"{_f(c.time_median, '.2f')} s · "
                       f"{_f(c.relative_length, '.2f')}×")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def detail_table(cs: Sequence[Cell]) -> str:
    """One row per (family, planner) with every statistic."""
    lines = ["| family | planner | runs | success | within limit | median time [s] | "
             "p98 time [s] | length / best | commonest failure |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in cs:
        lines.append(f"| {c.family} | {c.planner} | {c.runs} | {100 * c.success:.1f} % "
                     f"({c.solved}) | {100 * c.success_in_time:.1f} % ({c.in_time}) | "
                     f"{_f(c.time_median, '.2f')} | {_f(c.time_p98, '.2f')} | "
                     f"{_f(c.relative_length, '.3f')} | {c.failure or '–'} |")
    return "\n".join(lines)


def status_table(records: Iterable[RunRecord]) -> str:
    """Outcome counts per planner."""
    recs = latest(records)
    planners = planner_order(recs)
    statuses = sorted({r.status for r in recs}, key=lambda s: (s != "solved", s))
    count = Counter((r.planner, r.status) for r in recs)
    lines = ["| status | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
    for s in statuses:
        lines.append(f"| {s} | " + " | ".join(str(count[(p, s)]) for p in planners) + " |")
    return "\n".join(lines)


def summary_markdown(records: Iterable[RunRecord], *, title: str = "benchmark",
                     meta: dict[str, Any] | None = None) -> str:
    """The Markdown summary of ``records`` (``meta``: the run's ``run.json``)."""
    recs = latest(records)
    meta = meta or {}
    cs = cells(recs)
    n_problems = len({r.problem for r in recs})
    head = [f"# Benchmark: {title}", ""]
    if meta:
        head.append(f"{n_problems} problems x {len(planner_order(recs))} planners = "
                    f"{len(recs)} runs; time limit {meta.get('time_limit', '?')} s per run; "
                    f"{meta.get('jobs', '?')} jobs ({meta.get('backend', 'local')}); host "
                    f"{meta.get('host', '?')}; started {meta.get('started', '?')}, finished "
                    f"{meta.get('finished', '?')}, {float(meta.get('seconds', 0)) / 60:.0f} "
                    "min.")
        if meta.get("command"):
            head += ["", f"`{meta['command']}`"]
        head.append("")
    head += ["Cells: verified success / verified within the time limit (%) · median time "
             "of the solved runs · median path length relative to the best planner on the "
             "same problem (tip path, 1.00× = shortest). Every path is judged by the same "
             "`verify`; times include it and exclude solver builds (done once per worker "
             "and problem structure).", "",
             comparison_table(cs), "", "## Per family and planner", "", detail_table(cs), "",
             "## Outcomes", "", status_table(recs), ""]
    return "\n".join(head)


# ---- figures ----
def figures(records: Iterable[RunRecord]) -> dict[str, Any]:
    """``{name: matplotlib Figure}``: ``success`` (success rate per family and planner),
    ``time`` (solved-run times, log scale), ``outcomes`` (status counts per planner)."""
    recs = latest(records)
    cs = [c for c in cells(recs) if c.family != ALL]
    fams = families_of(recs)
    planners = planner_order(recs)
    by = {(c.family, c.planner): c for c in cs}
    width = 0.8 / max(len(planners), 1)
    x = np.arange(len(fams))
    out: dict[str, Any] = {}

    fig, ax = _axes()
    for i, p in enumerate(planners):
        vals = [100 * by[(f, p)].success if (f, p) in by else 0.0 for f in fams]
        ax.bar(x + (i - (len(planners) - 1) / 2) * width, vals, width, label=p)
    ax.set_xticks(x, fams, rotation=20)
    ax.set_ylabel("success rate [%]")
    ax.set_ylim(0, 100)
    out["success"] = _planner_legend(fig, ax, len(planners), "verified success per family")

    fig, ax = _axes()
    for i, p in enumerate(planners):
        data = [[r.time for r in recs if r.family == f and r.planner == p and r.solved]
                for f in fams]
        pos = x + (i - (len(planners) - 1) / 2) * width
        keep = [(d, q) for d, q in zip(data, pos, strict=True) if d]
        if keep:
            bp = ax.boxplot([d for d, _ in keep], positions=[q for _, q in keep],
                            widths=width * 0.8, patch_artist=True, showfliers=False)
            for box in bp["boxes"]:
                box.set_facecolor(f"C{i}")
        ax.plot([], [], color=f"C{i}", lw=6, label=p)
    ax.set_yscale("log")
    ax.set_xticks(x, fams, rotation=20)
    ax.set_ylabel("time of solved runs [s]")
    out["time"] = _planner_legend(fig, ax, len(planners), "time to a verified path")

    fig, ax = _axes()
    statuses = sorted({r.status for r in recs}, key=lambda s: (s != "solved", s))
    count = Counter((r.planner, r.status) for r in recs)
    bottom = np.zeros(len(planners))
    for j, s in enumerate(statuses):
        vals = np.array([count[(p, s)] for p in planners], float)
        ax.bar(planners, vals, bottom=bottom, label=s, color=f"C{j % 10}")
        bottom += vals
    ax.set_ylabel("runs")
    ax.legend(fontsize="small", ncols=3)
    ax.set_title("outcomes per planner (all families)")
    out["outcomes"] = fig
    return out


def _axes() -> tuple[Any, Any]:
    """A figure of the report's size with one axes."""
    from matplotlib.figure import Figure  # lazy: plotting only

    fig = Figure(figsize=(10, 4.5), layout="constrained")
    return fig, fig.add_subplot()


def _planner_legend(fig: Any, ax: Any, n_planners: int, title: str) -> Any:
    """Title ``ax``, put its legend (one entry per planner) below it; returns ``fig``."""
    fig.legend(*ax.get_legend_handles_labels(), ncols=n_planners, fontsize="small",
               loc="outside lower center")
    ax.set_title(title)
    return fig


def write_plots(records: Iterable[RunRecord], folder: str | Path) -> list[Path]:
    """Save :func:`figures` as ``folder/<name>.png``; returns the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures(records).items():
        path = folder / f"{name}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths
