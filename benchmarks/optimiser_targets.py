"""The optimiser's targets, read from a certified benchmark's results.

Run: ``python -m benchmarks.optimiser_targets OUTDIR [--peer ompl-peer-rrtconnect]`` on the
folder of a ``tentacle bench --family ...`` run. For every reach family (the certified
feasible reach problems: detour-reach, detour-direction, trunk-detour, air-octor-detour,
narrow-passage) it prints, for the pipeline: success within the time limit, the share won
by the trajectory NLP (``nlp:*`` stages) against the straight and pushed lines, the median
and p98 plan time, the NLP's median IPOPT iterations (runs it won), the median time of
plans whose straight line was clear, NLP solutions rejected by verify / converged, and
against the peer: the median per-problem time ratio and tip-path ratio over the problems
both solved. Numbers are printed, never asserted.
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections import defaultdict
from pathlib import Path

import numpy as np

#: The certified feasible reach families.
REACH = ("detour-reach", "detour-direction", "trunk-detour", "air-octor-detour",
         "narrow-passage")


def _records(outdir: Path) -> list[dict]:
    with (outdir / "results.jsonl").open(encoding="utf-8") as fh:
        return [json.loads(line) for line in fh if line.strip()]


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _fmt(value: float | None, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}g}"


def _tip_path(record: dict) -> float | None:
    return record.get("path_length")


def family_targets(records: list[dict], family: str, peer: str) -> dict[str, str]:
    """The targets of one family's pipeline runs (formatted)."""
    mine = {r["problem"]: r for r in records
            if r["family"] == family and r["planner"] == "pipeline"}
    theirs = {r["problem"]: r for r in records
              if r["family"] == family and r["planner"] == peer}
    solved = [r for r in mine.values() if r["solved"]]
    times = [r["time"] for r in solved]
    nlp = [r for r in solved if str(r.get("winning_seed") or "").startswith("nlp:")]
    straight = [r["time"] for r in solved if r.get("winning_seed") == "straight"]
    both = [p for p in mine if mine[p]["solved"] and p in theirs and theirs[p]["solved"]]
    ratios = [mine[p]["time"] / theirs[p]["time"] for p in both if theirs[p]["time"] > 0]
    tips = [_tip_path(mine[p]) / _tip_path(theirs[p]) for p in both
            if _tip_path(mine[p]) and _tip_path(theirs[p])]
    converged = sum(int(r.get("nlp_converged") or 0) for r in mine.values())
    rejected = sum(int(r.get("nlp_rejected") or 0) for r in mine.values())
    early = sum(int(r.get("nlp_early") or 0) for r in mine.values())
    early_rejected = sum(int(r.get("nlp_early_rejected") or 0) for r in mine.values())
    peer_solved = sum(1 for r in theirs.values() if r["solved"])
    return {
        "family": family,
        "success": f"{len(solved)}/{len(mine)} vs {peer_solved}/{len(theirs)}",
        "NLP share": f"{len(nlp)}/{len(solved)}",
        "median [s]": _fmt(_median(times)),
        "p98 [s]": _fmt(float(np.percentile(times, 98)) if times else None),
        "NLP median iterations": _fmt(_median([float(r["iterations"]) for r in nlp
                                               if r.get("iterations")])),
        "straight clear median [s]": _fmt(_median(straight)),
        "NLP rejected / converged": f"{rejected}/{converged}",
        "of them early stops": f"{early_rejected}/{early}",
        "time / peer": _fmt(_median(ratios)),
        "tip path / peer": _fmt(_median(tips)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("outdir", type=Path)
    parser.add_argument("--peer", default="ompl-peer-rrtconnect")
    args = parser.parse_args(argv)
    records = _records(args.outdir)
    families = [f for f in REACH if any(r["family"] == f for r in records)]
    rows = [family_targets(records, f, args.peer) for f in families]
    if not rows:
        print(f"no reach family in {args.outdir}")
        return 1
    header = list(rows[0])
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in rows:
        print("| " + " | ".join(row[h] for h in header) + " |")
    counts: dict[str, int] = defaultdict(int)
    for r in records:
        if r["planner"] == "pipeline" and r["family"] in families:
            counts["runs"] += 1
            counts["over the limit + 10 %"] += r["time"] > 1.1 * r["time_limit"]
    print(f"\npipeline runs: {counts['runs']}, over the time limit + 10 %: "
          f"{counts['over the limit + 10 %']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
