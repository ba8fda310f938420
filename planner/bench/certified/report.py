"""The report of a run over certified families: what each planner did on the problems known
to be feasible (a witness path proves it) and on those known to be infeasible.

Per family and planner (:func:`family_rows`, :func:`summary_markdown`):

- success among the certified-feasible problems, and correct "no plan" among the
  infeasible ones (a run that ends without a path and without a crash, error or kill);
- false successes: a success on an infeasible problem, or a success whose path the
  generator's own check (:func:`planner.bench.certified.check.certify_path`) rejects at the
  clearance the judge requires. It must be 0;
- the median, p90 and p98 of the run time [s] over every run of the family's feasible
  problems (time-limited runs count at their time), and the median on the infeasible ones;
- the median tip path length [m] of the successes;
- the median over problems of the time ratio planner/peer, and of the tip path ratio
  planner/peer, on problems both solved (``peer``: the first OMPL-only configuration in
  the run, see :func:`peer_of`);
- the median solver build time [s] of the feasible runs (untimed, outside the run's time:
  what a fresh process pays first, measured with ``tentacle bench --fresh``);
- the trajectory NLP's converged solves and how many of them verify rejected (the NLP's
  rows missed something between or at its samples);
- which stage produced each success (``RunRecord.winning_seed``: straight line, pushed
  line, growth along the arc, curl onto the object, NLP from the straight line, from the
  arc, from the curl, from follow-the-leader, from OMPL), so that the optimiser's own share
  is visible.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.bench.baselines import BenchStatus, RunRecord

__all__ = ["NO_PLAN", "FamilyRow", "Problem", "family_rows", "load_manifest", "peer_of",
           "stage_of", "summary_markdown"]

#: Statuses that say "no plan" (an answer); a crash, an error or a kill is not one.
NO_PLAN = frozenset(s.name.lower() for s in BenchStatus) - {
    "solved", "timeout", "crash", "error"}
#: The independent check's margin [m] when it judges a success (see
#: :func:`independent_rejects`): finer sampling for less, coarser for more.
JUDGED_MARGIN = 1.0e-3
#: Stages of a success, in report order (see :func:`stage_of`).
STAGES = ("straight", "pushed", "arc", "curl", "nlp:straight", "nlp:arc", "nlp:curl",
          "nlp:leader", "nlp:ompl", "other")


@dataclass(frozen=True)
class Problem:
    """One certified problem of the manifest: its ``id``, ``family``, scene ``file`` and
    ``witness`` file (paths as written, relative to the run's folder), ``feasible``."""

    id: str
    family: str
    file: str
    witness: str
    feasible: bool


def load_manifest(outdir: str | Path) -> dict[str, Problem]:
    """The problems of ``outdir/problems.jsonl`` by id."""
    out: dict[str, Problem] = {}
    with (Path(outdir) / "problems.jsonl").open(encoding="utf-8") as fh:
        for line in fh:
            if line.strip():
                d = json.loads(line)
                out[d["id"]] = Problem(d["id"], d["family"], d["file"], d["witness"],
                                       bool(d["feasible"]))
    return out


def stage_of(winning_seed: str | None) -> str:
    """The stage of :data:`STAGES` that a success's ``winning_seed`` label names
    (``"nlp:ompl:RRTConnect:0:clearance+1"`` -> ``"nlp:ompl"``); ``"other"`` for labels of
    other configurations (the OMPL-only ones)."""
    label = winning_seed or ""
    for stage in ("nlp:straight", "nlp:arc", "nlp:curl", "nlp:leader", "nlp:ompl"):
        if label.startswith(stage):
            return stage
    return label if label in ("straight", "pushed", "arc", "curl") else "other"


def peer_of(planners: Sequence[str]) -> str | None:
    """The configuration the others are compared with: the first OMPL-only peer
    (``ompl-peer-*``), else the first other OMPL-only configuration, else None."""
    for prefix in ("ompl-peer-", "ompl-"):
        for name in planners:
            if name.startswith(prefix):
                return name
    return None


def _quantile(values: Sequence[float], q: float) -> float:
    return float(np.quantile(np.asarray(values, float), q)) if values else math.nan


@dataclass(frozen=True)
class FamilyRow:
    """One family x planner of the report (see the module docstring; times [s], lengths
    [m]; NaN where there is nothing to measure)."""

    family: str
    planner: str
    feasible: int
    solved: int
    infeasible: int
    no_plan: int
    false_successes: int
    median_time: float
    p90_time: float
    p98_time: float
    median_infeasible_time: float
    median_length: float
    peer_ratio: float
    stages: dict[str, int] = field(default_factory=dict)
    length_ratio: float = math.nan
    median_build: float = math.nan
    nlp_converged: int = 0
    nlp_rejected: int = 0


def family_rows(records: Iterable[RunRecord], problems: Mapping[str, Problem],
                rejects: Callable[[Problem, RunRecord], bool],
                planners: Sequence[str] | None = None) -> list[FamilyRow]:
    """The report's rows: families in the order they first appear in ``records``, planners
    in the order of ``planners`` (default: as they first appear).

    ``rejects(problem, record)``: does the generator's own check reject the success
    ``record``'s path on ``problem`` (see :func:`independent_rejects`)?"""
    records = [r for r in records if r.problem in problems]
    seen = list(dict.fromkeys(r.planner for r in records))
    planners = [p for p in (planners or seen) if p in seen] + [
        p for p in seen if p not in (planners or seen)]
    families = list(dict.fromkeys(problems[r.problem].family for r in records))
    present = {(problems[r.problem].family, r.planner) for r in records}
    order = [(f, p) for f in families for p in planners if (f, p) in present]
    peer = peer_of(planners)
    by_key = {(r.problem, r.planner): r for r in records}
    rows = []
    for family, planner in order:
        mine = [r for r in records if r.planner == planner
                and problems[r.problem].family == family]
        feas = [r for r in mine if problems[r.problem].feasible]
        infeas = [r for r in mine if not problems[r.problem].feasible]
        wins = [r for r in feas if r.solved]
        false = sum(1 for r in infeas if r.solved) + sum(
            1 for r in wins if rejects(problems[r.problem], r))
        ratios, length_ratios = [], []
        if peer is not None and planner != peer:
            for r in wins:
                other = by_key.get((r.problem, peer))
                if other is not None and other.solved and other.time > 0:
                    ratios.append(r.time / other.time)
                    if r.path_length is not None and other.path_length:
                        length_ratios.append(r.path_length / other.path_length)
        times = [r.time for r in feas]
        lengths = [r.path_length for r in wins if r.path_length is not None]
        stages = Counter(stage_of(r.winning_seed) for r in wins)
        rows.append(FamilyRow(
            family, planner, len(feas), len(wins), len(infeas),
            sum(1 for r in infeas if r.status in NO_PLAN), false,
            _quantile(times, 0.5), _quantile(times, 0.9), _quantile(times, 0.98),
            _quantile([r.time for r in infeas], 0.5), _quantile(lengths, 0.5),
            _quantile(ratios, 0.5), {s: stages[s] for s in STAGES if stages[s]},
            _quantile(length_ratios, 0.5), _quantile([r.build_time for r in feas], 0.5),
            sum(r.nlp_converged or 0 for r in mine), sum(r.nlp_rejected or 0 for r in mine)))
    return rows


def independent_rejects(outdir: str | Path, records: Iterable[RunRecord],
                        problems: Mapping[str, Problem], jobs: int = 1
                        ) -> Callable[[Problem, RunRecord], bool]:
    """``rejects`` for :func:`family_rows`: the generator's own check
    (:func:`planner.bench.certified.check.certify_path`) on every success's path, asking the
    clearance the judge requires (``VerifyOptions().required``, less than the scene's by the
    judge's slack) and the judge's limit tolerance: the scene's clearance is set to that
    less :data:`JUDGED_MARGIN`, and the check's margin is :data:`JUDGED_MARGIN`; a path it
    rejects is checked again with a quarter of the margin (finer samples: a path that the
    judge lets touch, a wrapping section on its object, needs them), and counts as rejected
    only if rejected then too. A success without a path counts as rejected.

    The verdicts are kept in ``outdir/independent.jsonl`` (one line per problem x planner,
    appended as they come), so a report made again checks only new successes; ``jobs``
    processes check them."""
    outdir = Path(outdir)
    cache = outdir / "independent.jsonl"
    verdicts: dict[tuple[str, str], bool] = {}
    if cache.exists():
        for line in cache.read_text(encoding="utf-8").splitlines():
            try:
                d = json.loads(line)
            except json.JSONDecodeError:
                continue  # a torn last line: checked again
            verdicts[(d["problem"], d["planner"])] = bool(d["ok"])
    todo = [(str(outdir / problems[r.problem].file), r.problem, r.planner, r.path)
            for r in records if r.solved and r.path is not None and r.problem in problems
            and (r.problem, r.planner) not in verdicts]
    if todo:
        with cache.open("a", encoding="utf-8") as fh:
            for key, ok, reasons in _map(_certify_one, todo, jobs):
                verdicts[key] = ok
                fh.write(json.dumps({"problem": key[0], "planner": key[1], "ok": ok,
                                     "reasons": list(reasons)}) + "\n")
                fh.flush()

    def rejects(problem: Problem, record: RunRecord) -> bool:
        return record.path is None or not verdicts.get((problem.id, record.planner), False)

    return rejects


def _map(fn: Callable[[Any], Any], items: list[Any], jobs: int) -> Iterable[Any]:
    """``fn`` over ``items``, in ``jobs`` processes when more than one."""
    if jobs <= 1 or len(items) <= 1:
        return map(fn, items)
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn"))
    try:
        return list(pool.map(fn, items, chunksize=4))
    finally:
        pool.shutdown()


#: Metres per scene length unit (``units.length`` of a scene file).
_UNIT_METRES = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def _certify_one(item: tuple[str, str, str, list]) -> tuple[tuple[str, str], bool, tuple]:
    """The independent verdict on one success: ``((problem, planner), ok, reasons)``; the
    scene's mesh files resolve against its folder."""
    from planner.bench.certified.check import certify_path
    from planner.verification import VerifyOptions

    scene_file, problem, planner, path = item
    doc = yaml.safe_load(Path(scene_file).read_text(encoding="utf-8"))
    unit = _UNIT_METRES[str((doc.get("units") or {}).get("length", "m"))]
    block = dict(doc.get("planner") or {})
    clearance = float(block.get("clearance", 0.005 / unit))  # scene units
    judge = VerifyOptions()
    for margin in (JUDGED_MARGIN, JUDGED_MARGIN / 4):
        block["clearance"] = judge.required(clearance) - margin / unit
        cert = certify_path({**doc, "planner": block}, np.asarray(path, float),
                            margin=margin, limit_tolerance=judge.limit_tolerance,
                            base_dir=Path(scene_file).parent)
        if cert.ok:
            break
    return (problem, planner), bool(cert.ok), tuple(cert.reasons)


def _cell(x: float, fmt: str) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def summary_markdown(rows: Sequence[FamilyRow], *, title: str = "certified families",
                     header: str = "") -> str:
    """The report as Markdown: one table of every family x planner."""
    lines = [f"# {title}", ""]
    if header:
        lines += [header, ""]
    lines += ["| family | planner | success (feasible) | no plan (infeasible) | false "
              "successes | median / p90 / p98 time [s] | median time, infeasible [s] | "
              "median tip path [m] | time / peer | tip path / peer | median build [s] | "
              "NLP rejected / converged | stages of the successes |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        success = f"{r.solved} / {r.feasible}" if r.feasible else "–"
        if r.feasible:
            success += f" ({100 * r.solved / r.feasible:.0f} %)"
        no_plan = f"{r.no_plan} / {r.infeasible}" if r.infeasible else "–"
        stages = ", ".join(f"{k} {v}" for k, v in r.stages.items()) or "–"
        times = (f"{_cell(r.median_time, '.3g')} / {_cell(r.p90_time, '.3g')} / "
                 f"{_cell(r.p98_time, '.3g')}") if r.feasible else "–"
        lines.append(f"| {r.family} | {r.planner} | {success} | {no_plan} | "
                     f"{r.false_successes} | {times} | "
                     f"{_cell(r.median_infeasible_time, '.3g')} | "
                     f"{_cell(r.median_length, '.3g')} | {_cell(r.peer_ratio, '.3g')}× | "
                     f"{_cell(r.length_ratio, '.3g')}× | {_cell(r.median_build, '.3g')} | "
                     f"{r.nlp_rejected} / {r.nlp_converged} | {stages} |")
    return "\n".join(lines) + "\n"
