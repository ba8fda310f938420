"""The ``tentacle`` command (also ``python -m planner``).

Subcommands:
    ``tentacle check SCENE...``  validate scene files; one summary line per valid scene on
                                 stdout, one error line per invalid scene on stderr.
    ``tentacle schema``          print the JSON Schema of the scene format.
    ``tentacle kin SCENE``       one configuration of the scene's robot as JSON: arcs, tip
                                 pose, actuator lengths, holding efforts.

Exit codes:
    0    success (every scene valid, plan found, ...)
    1    no plan found
    2    usage error (bad command line; argparse's own code)
    3    invalid input (a scene file that is missing, unreadable or invalid)
    4    internal error (a bug: please report it; ``--debug`` shows the traceback)
    130  interrupted (Ctrl-C)

Bad input never prints a traceback. A subcommand is a function ``_cmd_NAME(args, out, err)
-> int`` registered by a small ``_add_NAME(subparsers)``; add new ones (plan, show, bench,
kin) to :data:`_SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import traceback
from collections import Counter
from collections.abc import Callable, Sequence
from importlib import metadata
from typing import TextIO

import yaml

from planner.scene import Scene, SceneError, load_scene

EXIT_OK = 0
EXIT_NO_PLAN = 1
EXIT_USAGE = 2
EXIT_INVALID_INPUT = 3
EXIT_INTERNAL = 4
EXIT_INTERRUPTED = 130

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
    from planner.scene_schema import scene_schema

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

    from planner.kin import config_from_arcs, describe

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


# ---- the command ----
_SUBCOMMANDS: tuple[Callable[[argparse._SubParsersAction], None], ...] = (
    _add_check, _add_schema, _add_kin)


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
