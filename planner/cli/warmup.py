"""``tentacle warmup SCENE...``: build ahead what later plans of these scenes load.

For each scene, the solvers its plans build (the IK, the trajectory NLP, the pushed line's
waypoint IK) are compiled now (``--compile``, :mod:`planner.nlp.structure`), so their
libraries land in the cache directory (``$TENTACLE_CACHE``, else the user's cache
directory): a later plan of a scene with the same robot, waypoints and goal kind, in any
process, loads them instead of building anything. One line per scene on stdout: what
was built and how long it took. Exit 0 when every scene was warmed, 2 for bad
arguments, 3 for an invalid scene, 4 when the C compiler is missing or fails.
``--slots N`` warms the structures of plans made with ``tentacle plan --slots N``.
"""

from __future__ import annotations

import argparse
import time
from typing import TextIO

from planner.cli.args import EXIT_INTERNAL, EXIT_INVALID_INPUT, EXIT_OK, int_at_least


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``tentacle warmup``."""
    p = subparsers.add_parser(
        "warmup", help="compile the solvers of scenes ahead of their plans",
        description="Build the solvers that plans of these scenes use, with compiled "
        "derivatives, so that their C libraries are in the cache directory "
        "($TENTACLE_CACHE, else the user's cache directory) before later plans load "
        "them. Exit 0 when done, 2 for bad arguments, 3 for an invalid scene, 4 when the C "
        "compiler is missing or fails.")
    p.add_argument("scenes", nargs="+", metavar="SCENE", help="scene YAML file")
    p.add_argument("--slots", type=int_at_least(0), metavar="N",
                   help="obstacle slots per backbone sample of the trajectory NLP, as "
                   "tentacle plan --slots (default 3; 0: every obstacle its own rows)")
    p.set_defaults(func=_cmd_warmup)


def _cmd_warmup(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from planner.bench.baselines import warm
    from planner.nlp import PlannerWorkspace
    from planner.nlp.compiled import CompileError, cache_dir
    from planner.options import PlanOptions
    from planner.pipeline import solver_options
    from planner.scene.model import SceneError, load_scene

    workspace = PlannerWorkspace(solver_options(PlanOptions(compile=True,
                                                            obstacle_slots=args.slots)))
    status = EXIT_OK
    for path in args.scenes:
        try:
            scene = load_scene(path)
        except SceneError as exc:
            print(exc, file=err)
            status = EXIT_INVALID_INPUT
            continue
        t0 = time.perf_counter()
        before = len(workspace)
        try:
            warm(scene, workspace, ("ik", "trajectory", "pushed"))
        except CompileError as exc:
            print(f"tentacle warmup: {path}: {exc}", file=err)
            return EXIT_INTERNAL
        built = len(workspace) - before
        print(f"{path}: {built} solver{'s' * (built != 1)} built "
              f"({time.perf_counter() - t0:.1f} s; libraries in {cache_dir()})", file=out)
    return status
