"""``tentacle show``: pictures of a scene and a plan (being built; see issue #4)."""

from __future__ import annotations

import argparse
from typing import TextIO


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``tentacle show``."""
    p = subparsers.add_parser("show", help="draw a scene and a plan (PNG, GIF, HTML)")
    p.set_defaults(func=_cmd_show)


def _cmd_show(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    print("tentacle show: not implemented yet", file=err)
    return 4
