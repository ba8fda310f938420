"""Planner benchmark: IK latency, full-plan latency (median, p98), iterations and success
per example scene, with and without OMPL seeds. Run: ``python benchmarks/plan_bench.py
[--runs N] [--compile] [scene ...]``; prints a table (one shared workspace: solvers built
once; ``--compile``: the IK's SQP and the trajectory NLP's derivative blocks compiled, see
:mod:`planner.nlp.compiled`)."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

from planner.nlp import PlannerWorkspace, SolverOptions
from planner.nlp.ik import solve_ik
from planner.pipeline import plan
from planner.scene.model import load_scene

SCENES = ("reach-through-gap", "cluttered-reach", "air-octor", "octarm", "wrap-pole")


def _stats(values: list[float]) -> tuple[float, float]:
    if not values:
        return float("nan"), float("nan")
    return float(np.median(values)), float(np.percentile(values, 98))


def bench_scene(path: Path, runs: int, use_ompl: bool, ws: PlannerWorkspace) -> dict:
    """Latencies [s] and success of ``runs`` IK solves and plans (seeds 0..runs-1); the
    IK's solver is built first (``ik_build``, when not yet in ``ws``), and of each IK the
    time its candidates' checks took (``ik_check``) is reported apart too."""
    scene = load_scene(path)
    t0 = time.perf_counter()
    ws.ik(scene)
    ik_build = time.perf_counter() - t0
    ik_times, ik_checks, ik_ok = [], [], 0
    for seed in range(runs):
        t0 = time.perf_counter()
        res = solve_ik(scene, ws, np.random.default_rng(seed))
        ik_times.append(time.perf_counter() - t0)
        ik_checks.append(res.check_seconds)
        ik_ok += res.found
    plan_times, iters, ok, won = [], [], 0, {}
    for seed in range(runs):
        t0 = time.perf_counter()
        result = plan(scene, seed=seed, workspace=ws, use_ompl=use_ompl)
        plan_times.append(time.perf_counter() - t0)
        ok += result.success
        iters.append(result.iterations or 0)
        won[str(result.seed) if result.success else result.status.name] = \
            won.get(str(result.seed) if result.success else result.status.name, 0) + 1
    return {"scene": scene.name, "ik_build": ik_build, "ik": _stats(ik_times),
            "ik_check": _stats(ik_checks), "ik_success": ik_ok / runs,
            "plan": _stats(plan_times), "success": ok / runs,
            "iterations": float(np.median(iters)), "outcomes": won}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("scenes", nargs="*", default=list(SCENES))
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--compile", action="store_true",
                        help="compile the IK's and the trajectory NLP's derivatives (cached)")
    parser.add_argument("--folder", default=str(Path(__file__).resolve().parent.parent
                                                / "scenes"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    out = sys.stdout
    out.write(f"{'scene':20s} {'ompl':5s} {'IK build':>8s} {'IK med':>8s} {'IK p98':>8s} "
              f"{'check med':>9s} {'IK ok':>6s} {'plan med':>9s} {'plan p98':>9s} {'ok':>5s} "
              f"{'iters':>6s}  outcomes\n")
    ws = PlannerWorkspace(SolverOptions(compile_derivatives=args.compile))
    for name in args.scenes:
        for use_ompl in (False, True):
            try:
                r = bench_scene(Path(args.folder) / f"{name}.yaml", args.runs, use_ompl, ws)
            except ImportError as exc:  # an optional stage missing: say so, do not hide it
                out.write(f"{name:20s} {use_ompl!s:5s} unavailable: {exc}\n")
                continue
            out.write(f"{r['scene']:20s} {use_ompl!s:5s} {r['ik_build']:7.2f}s "
                      f"{r['ik'][0]*1e3:7.1f}m {r['ik'][1]*1e3:7.1f}m "
                      f"{r['ik_check'][0]*1e3:8.1f}m {r['ik_success']:6.0%} {r['plan'][0]:8.3f}s "
                      f"{r['plan'][1]:8.3f}s {r['success']:5.0%} {r['iterations']:6.0f}  "
                      f"{r['outcomes']}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
