"""The ``tentacle`` command (also ``python -m planner``).

Subcommands:
    ``tentacle check SCENE...``  validate scene files; one summary line per valid scene on
                                 stdout, one error line per invalid scene on stderr.
    ``tentacle schema``          print the JSON Schema of the scene format.
    ``tentacle kin SCENE``       one configuration of the scene's robot as JSON: arcs, tip
                                 pose, actuator lengths, holding efforts.
    ``tentacle plan SCENE``      plan a path; a summary on stderr (or ``--json``: one JSON
                                 document on stdout), ``-o FILE`` writes the timed
                                 trajectory (.json, .csv, .npz; see planner.output.trajectory).

Exit codes:
    0    success (every scene valid, plan found, ...)
    1    no plan found
    2    usage error (bad command line; argparse's own code)
    3    invalid input (a scene file that is missing, unreadable or invalid; an output
         file with an unknown extension or in a folder that does not exist)
    4    internal error (a bug: please report it; ``--debug`` shows the traceback)
    130  interrupted (Ctrl-C)

Bad input never prints a traceback. A subcommand is a function ``_cmd_NAME(args, out, err)
-> int`` registered by a small ``_add_NAME(subparsers)``; add new ones (plan, show, bench,
kin) to :data:`_SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import logging
import math
import os
import sys
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from importlib import metadata
from typing import TYPE_CHECKING, TextIO

import yaml

from planner.cli.args import (
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_INVALID_INPUT,
    EXIT_NO_PLAN,
    EXIT_OK,
    EXIT_USAGE,
    int_at_least,
    output_problem,
    seconds,
)
from planner.scene.model import Scene, SceneError, load_scene

if TYPE_CHECKING:
    from planner.result import PlanResult


# ---- check ----
def _add_check(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("check", help="validate scene files",
                              description="Validate scene files. Prints one line per valid "
                              "scene to stdout and each error to stderr; exit 0 if all are "
                              "valid, 3 if any is not.")
    p.add_argument("scenes", nargs="+", metavar="SCENE", help="scene YAML file")
    p.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    p.set_defaults(func=_cmd_check)


def scene_summary(scene: Scene) -> str:
    """One line: name, sections, obstacles by kind, goal kind."""
    kinds = Counter(type(o).__name__.lower() for o in scene.obstacles)
    detail = f" ({', '.join(f'{n} {k}' for k, n in kinds.items())})" if kinds else ""
    n = scene.robot.n_sections
    return (f"{scene.name}: {n} section{'s' * (n != 1)}, {len(scene.obstacles)} "
            f"obstacle{'s' * (len(scene.obstacles) != 1)}{detail}, goal {scene.goal.kind}")


def _cmd_check(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    status = EXIT_OK
    for path in args.scenes:
        try:
            scene = load_scene(path)
        except SceneError as exc:
            print(exc, file=err)
            status = EXIT_INVALID_INPUT
        except (OSError, yaml.YAMLError) as exc:  # load_scene wraps these; belt and braces
            print(f"{path}: {exc}", file=err)
            status = EXIT_INVALID_INPUT
        else:
            if not args.quiet:
                print(f"{path}: ok: {scene_summary(scene)}", file=out)
    return status


# ---- schema ----
def _add_schema(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("schema", help="print the scene format's JSON Schema",
                              description="Print the JSON Schema (draft 2020-12) of scene "
                              "format version 1.")
    p.set_defaults(func=_cmd_schema)


def _cmd_schema(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from planner.scene.schema import scene_schema

    print(json.dumps(scene_schema(), indent=2), file=out)
    return EXIT_OK


# ---- kin ----
def _add_kin(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "kin", help="cable lengths <-> configuration <-> tip pose, and holding tensions",
        description="For a scene's robot, describe one configuration as JSON on stdout: arcs, "
        "tip pose, every actuator length, limit violations and the smallest efforts that "
        "hold it (cables only pull). The configuration is the scene's start unless one of "
        "the options gives it; an option's value is JSON, or '-' to read "
        '{"arcs"|"config"|"lengths": ...} from stdin.')
    p.add_argument("scene", metavar="SCENE", help="scene YAML file")
    given = p.add_mutually_exclusive_group()
    given.add_argument("--arcs", metavar="JSON",
                       help="rows [length m, curvature 1/m, direction deg] per section")
    given.add_argument("--config", metavar="JSON", help="rows [s m, kx 1/m, ky 1/m]")
    given.add_argument("--lengths", metavar="JSON",
                       help="every actuator length [m], section by section")
    p.set_defaults(func=_cmd_kin)


def _cmd_kin(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    import numpy as np

    from planner.cli.kin import config_from_arcs, describe

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(exc, file=err)
        return EXIT_INVALID_INPUT
    robot = scene.robot
    kind, raw = next(((k, getattr(args, k)) for k in ("arcs", "config", "lengths")
                      if getattr(args, k) is not None), (None, None))
    try:
        if raw == "-":
            doc = json.load(sys.stdin)
            if not isinstance(doc, dict) or len(doc) != 1 or \
                    next(iter(doc)) not in ("arcs", "config", "lengths"):
                raise ValueError('stdin must hold one of {"arcs": ...}, {"config": ...}, '
                                 '{"lengths": ...}')
            kind, value = next(iter(doc.items()))
        else:
            value = None if raw is None else json.loads(raw)
        if kind is None:
            q = np.array(scene.start)
        elif kind == "arcs":
            q = config_from_arcs(robot, value)
        elif kind == "config":
            q = np.asarray(value, dtype=float)
            robot.check_config(q)
            if q.shape != (robot.n_sections, 3):
                raise ValueError(f"config must be {robot.n_sections} rows of [s, kx, ky]")
        else:
            q = robot.config_from_lengths(np.asarray(value, dtype=float))
        if not np.all(np.isfinite(q)):
            raise ValueError("the configuration is not finite")
    except (ValueError, TypeError) as exc:
        print(f"tentacle kin: --{kind}: {exc}", file=err)
        return EXIT_INVALID_INPUT
    print(json.dumps(describe(robot, q, scene.gravity, scene.payload_mass), indent=2),
          file=out)
    return EXIT_OK


# ---- plan ----
def _ompl_planner(text: str) -> str:
    from planner.options import ompl_planner_problem

    why = ompl_planner_problem(text)
    if why is not None:
        raise argparse.ArgumentTypeError(why)
    return text


def _add_plan(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "plan", help="plan a path for a scene",
        description="Plan a collision-free path from the scene's start to its goal. Prints a "
        "summary (status, time, path length, minimum clearance, minimum tension, winning "
        "seed) to stderr, or with --json the whole result as one JSON document on stdout. "
        "Nothing else is ever written to stdout: the solvers' own output goes to stderr. "
        "Exit 0 when a verified path was found, 1 when none was, 3 for invalid input.")
    p.add_argument("scene", metavar="SCENE", help="scene YAML file")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the timed trajectory; the format follows the extension: "
                   ".json, .csv or .npz (written also when no plan was found)")
    p.add_argument("--seed", type=int_at_least(0), metavar="N",
                   help="random seed of the initial guesses (default: the scene's "
                   "planner.seed)")
    p.add_argument("--time-limit", type=seconds(), metavar="S",
                   help="wall-clock limit of the whole plan [s] (default: the scene's "
                   "planner.time_limit)")
    p.add_argument("--ompl-planner", metavar="NAME", default="RRTConnect", type=_ompl_planner,
                   help="OMPL geometric planner of the initial guesses (default RRTConnect; "
                   "e.g. RRTstar, BITstar, KPIECE1)")
    p.add_argument("--keep-best", action="store_true",
                   help="try every initial guess within the time limit and keep the verified "
                   "path whose tip travels least (default: the first verified path)")
    p.add_argument("--no-ompl", action="store_true",
                   help="no OMPL initial guesses (the other guesses only)")
    p.add_argument("--no-leader", action="store_true",
                   help="no follow-the-leader initial guess for a reach goal")
    p.add_argument("--no-arc", action="store_true",
                   help="no growth along the one circular arc to the goal as an initial guess")
    p.add_argument("--no-curl", action="store_true",
                   help="no curl onto the object through the goal's uncurled shape as an "
                   "initial guess for a wrap goal")
    p.add_argument("--no-pushed", action="store_true",
                   help="do not try the straight line pushed clear of the obstacles as a "
                   "path for a reach goal")
    p.add_argument("--compile", action="store_true",
                   help="compile the IK and the trajectory NLP now, with the C compiler "
                   "(gcc), into $TENTACLE_CACHE or ~/.cache/tentacle-planner, before the "
                   "time limit starts: a minute or two once per problem structure (by "
                   "default a structure compiles in the background while plans use "
                   "CasADi's virtual machine; TENTACLE_BACKGROUND_COMPILE=0 turns that "
                   "off); later plans load it")
    p.add_argument("--slots", type=int_at_least(0), metavar="N",
                   help="obstacle slots per backbone sample of the trajectory NLP: the N "
                   "primitives (or convex pieces of meshes) nearest each sample (default 3; "
                   "more for a path through a mesh ring, whose hole many pieces surround; 0: "
                   "every obstacle its own rows; each count is a structure of its own, "
                   "compiled once)")
    p.add_argument("--json", action="store_true",
                   help="print the result as one JSON document on stdout")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no summary: errors only (the exit code tells the outcome)")
    p.set_defaults(func=_cmd_plan)


@contextlib.contextmanager
def _stdout_to_stderr() -> Iterator[None]:
    """Send everything written to stdout -- by Python or by C libraries such as IPOPT and
    OMPL -- to stderr until exit, so stdout carries only what the command prints.

    File descriptor 1 is pointed at descriptor 2 (``os.dup2``) and ``sys.stdout`` at
    ``sys.stderr``; on exit both are flushed (C stdio too) and restored.
    """
    _flush_all()
    try:
        saved = os.dup(1)
    except OSError:  # no stdout at all: nothing to protect
        yield
        return
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        _flush_all()
        os.dup2(saved, 1)
        os.close(saved)


def _flush_all() -> None:
    """Flush Python's standard streams and every C stdio buffer."""
    for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        with contextlib.suppress(Exception):
            if stream is not None:
                stream.flush()
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


def _tip_path_length(result: PlanResult) -> float:
    import numpy as np

    tips = np.asarray(result.tip_positions, dtype=float).reshape(-1, 3)
    return float(np.linalg.norm(np.diff(tips, axis=0), axis=1).sum()) if len(tips) else 0.0


def plan_summary(scene: Scene, result: PlanResult, seconds: float,
                 duration: float | None = None) -> list[str]:
    """The human summary of ``tentacle plan``: one line per item."""

    def num(value: float | None, unit: str) -> str:
        return "n/a" if value is None or not math.isfinite(value) else f"{value:.4g} {unit}"

    k = len(result.path)
    status, message = result.status.name.lower(), result.message or result.status.message
    if not message.startswith(status):
        message = f"{status}: {message}"
    lines = [f"{scene.name}: {message}",
             f"  time            {seconds:.2f} s"]
    if "compile" in result.timings:
        lines.append(f"  compile         {result.timings['compile']:.2f} s, "
                     "before the time limit began")
    if k:
        lines.append(f"  path            {k} waypoints, tip travels "
                     f"{num(_tip_path_length(result), 'm')}"
                     + ("" if duration is None else f", {duration:.3g} s at actuator speed"))
    lines += [f"  min clearance   {num(result.min_clearance, 'm')}",
              f"  min tension     {num(result.min_tension, 'N')}",
              f"  seed            {result.seed or 'n/a'}"]
    if result.tip_error is not None:
        lines.append(f"  tip error       {num(result.tip_error, 'm')}")
    if result.wrap_angle is not None:
        lines.append(f"  wrap angle      {math.degrees(result.wrap_angle):.4g} deg")
    return lines


def _cmd_plan(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from planner.output import trajectory as output

    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(exc, file=err)
        return EXIT_INVALID_INPUT
    if args.output is not None:  # fail before a long plan, not after it
        problem = output_problem(args.output, output.output_format)
        if problem is not None:
            print(f"tentacle plan: -o {problem}", file=err)
            return EXIT_INVALID_INPUT

    from planner.nlp import PlannerWorkspace
    from planner.nlp.compiled import CompileError
    from planner.options import PlanOptions
    from planner.pipeline import plan, solver_options

    began = time.perf_counter()
    options = PlanOptions(seed=args.seed, time_limit=args.time_limit, keep_best=args.keep_best,
                          use_pushed=not args.no_pushed, use_leader=not args.no_leader,
                          use_arc=not args.no_arc, use_curl=not args.no_curl,
                          use_ompl=not args.no_ompl, ompl_planner=args.ompl_planner,
                          compile=args.compile, obstacle_slots=args.slots)
    workspace = PlannerWorkspace(solver_options(options))
    try:
        with _stdout_to_stderr():
            result = plan(scene, options, workspace=workspace)
    except CompileError as exc:
        print(f"tentacle plan: --compile: {exc}", file=err)
        return EXIT_INTERNAL
    seconds = result.timings.get("total", time.perf_counter() - began)

    if args.output is not None:
        try:
            output.write_result(args.output, result, scene)
        except OSError as exc:
            print(f"tentacle plan: -o {args.output}: cannot write: {exc.strerror or exc}",
                  file=err)
            return EXIT_INVALID_INPUT
    doc = output.result_document(result, scene)
    if args.json:
        if args.output is not None:
            doc["output"] = str(args.output)
        print(json.dumps(doc, allow_nan=False), file=out)
        out.flush()
    elif not args.quiet:
        for line in plan_summary(scene, result, seconds, doc["duration"]):
            print(line, file=err)
        if args.output is not None:
            print(f"  wrote           {args.output}", file=err)
    return EXIT_OK if result.success else EXIT_NO_PLAN


# ---- show, bench, warmup: their own modules (imported when the parser is built) ----
def _add_show(subparsers: argparse._SubParsersAction) -> None:
    from planner.cli.show import add_parser

    add_parser(subparsers)


def _add_bench(subparsers: argparse._SubParsersAction) -> None:
    from planner.cli.bench import add_parser

    add_parser(subparsers)


def _add_warmup(subparsers: argparse._SubParsersAction) -> None:
    from planner.cli.warmup import add_parser

    add_parser(subparsers)


# ---- the command ----
_SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_check, _add_schema, _add_kin, _add_plan, _add_show, _add_bench, _add_warmup)


def _version() -> str:
    try:
        return metadata.version("tentacle-planner")
    except metadata.PackageNotFoundError:  # running from a source tree
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="tentacle", description="Motion planning for multi-section continuum robots.",
        epilog="exit codes: 0 ok, 1 no plan, 2 usage, 3 invalid input, 4 internal error, "
               "130 interrupted")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("-v", "--verbose", action="count", default=0,
                        help="more log output on stderr (-v info, -vv debug)")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an internal error")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in _SUBCOMMANDS:
        add(subparsers)
    return parser


def main(argv: Sequence[str] | None = None, *, out: TextIO | None = None,
         err: TextIO | None = None) -> int:
    """Run ``tentacle`` with ``argv`` (default ``sys.argv[1:]``); return the exit code.

    ``out`` and ``err`` default to ``sys.stdout`` and ``sys.stderr`` at call time.
    """
    out = sys.stdout if out is None else out
    err = sys.stderr if err is None else err
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits 2 on usage errors, 0 for --help/--version
        return exc.code if isinstance(exc.code, int) else EXIT_USAGE
    _configure_logging(args.verbose, err)
    try:
        return args.func(args, out, err)
    except KeyboardInterrupt:
        print("tentacle: interrupted", file=err)
        return EXIT_INTERRUPTED
    except Exception as exc:  # last resort: report a bug, don't crash with a traceback
        if args.debug:
            traceback.print_exc(file=err)
        print(f"tentacle: internal error: {type(exc).__name__}: {exc} (please report it; "
              "--debug shows the traceback)", file=err)
        return EXIT_INTERNAL


def _configure_logging(verbosity: int, stream: TextIO) -> None:
    """Send the library's log records (``planner.*``, ``kinematics.*``) to ``stream``."""
    level = (logging.WARNING, logging.INFO, logging.DEBUG)[min(verbosity, 2)]
    handler = logging.StreamHandler(stream)
    handler.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
    handler.set_name("tentacle-cli")
    for name in ("planner", "kinematics"):
        logger = logging.getLogger(name)
        logger.handlers[:] = [h for h in logger.handlers if h.get_name() != "tentacle-cli"]
        logger.addHandler(handler)
        logger.setLevel(level)
