"""``tentacle show SCENE [--result FILE] -o OUT``: a picture of a scene and a plan.

``OUT`` ends in ``.png`` (a still picture: obstacles, the goal, the arm at a few
waypoints, the tip path), ``.gif`` (an animation along the path) or ``.html`` (an
interactive 3-D page that works offline). ``--result`` reads a ``.json`` or ``.npz`` that
``tentacle plan -o`` wrote for this scene; without it the scene's start is drawn. Exit 0
when the picture was written, 3 for invalid input (scene or result file missing or
invalid, a result for another robot, an unknown picture extension, a folder that does not
exist), 2 for a bad command line.
"""

from __future__ import annotations

import argparse
import math
from typing import TextIO

from planner.cli.args import int_at_least, output_problem


def _view(text: str) -> tuple[float, float]:
    """``"ELEV,AZIM"`` [deg] -> two finite floats."""
    parts = text.split(",")
    try:
        elev, azim = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be ELEV,AZIM in degrees, e.g. 22,-60; got "
                                         f"{text!r}") from None
    if not (math.isfinite(elev) and math.isfinite(azim)):
        raise argparse.ArgumentTypeError(f"angles must be finite, got {text!r}")
    return elev, azim


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``tentacle show``."""
    from planner.show.view import SHOW_FORMATS, View

    default = View()
    p = subparsers.add_parser(
        "show", help="draw a scene and a plan (PNG, GIF, HTML)",
        description="Draw a scene: its obstacles, its goal and the arm -- at the start, or "
        "along a plan written by 'tentacle plan -o' (--result). The picture's format "
        f"follows the extension of -o: {', '.join(SHOW_FORMATS)} (a still picture, an "
        "animation, an interactive 3-D page that works offline). Exit 0 when written, 3 "
        "for invalid input.")
    p.add_argument("scene", metavar="SCENE", help="scene YAML file")
    p.add_argument("--result", metavar="FILE",
                   help="a plan of this scene: the .json or .npz of 'tentacle plan -o'")
    p.add_argument("-o", "--output", metavar="FILE", required=True,
                   help="the picture to write: .png, .gif or .html")
    p.add_argument("--waypoints", type=int_at_least(1), metavar="N", default=default.waypoints,
                   help="configurations drawn in a still picture or page, first and last "
                   f"included (default {default.waypoints})")
    p.add_argument("--view", type=_view, metavar="ELEV,AZIM",
                   default=(default.elev_deg, default.azim_deg),
                   help="camera elevation and azimuth [deg] (default "
                   f"{default.elev_deg:g},{default.azim_deg:g})")
    p.set_defaults(func=_cmd_show)


def _cmd_show(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    from planner.cli.args import EXIT_INVALID_INPUT, EXIT_OK
    from planner.scene.model import SceneError, load_scene
    from planner.show.render import View, render, show_format
    from planner.show.result import ResultFileError, load_result

    problem = output_problem(args.output, show_format)
    if problem is not None:
        print(f"tentacle show: -o {problem}", file=err)
        return EXIT_INVALID_INPUT
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(exc, file=err)
        return EXIT_INVALID_INPUT
    plan = None
    if args.result is not None:
        try:
            plan = load_result(args.result, scene)
        except ResultFileError as exc:
            print(f"tentacle show: --result {exc}", file=err)
            return EXIT_INVALID_INPUT
    elev, azim = args.view
    try:
        written = render(scene, plan, args.output,
                         View(elev_deg=elev, azim_deg=azim, waypoints=args.waypoints))
    except OSError as exc:
        print(f"tentacle show: -o {args.output}: cannot write: {exc.strerror or exc}",
              file=err)
        return EXIT_INVALID_INPUT
    print(f"tentacle show: wrote {written}", file=err)
    return EXIT_OK
