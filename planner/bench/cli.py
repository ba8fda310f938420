"""``tentacle bench``: run a benchmark suite (being built; see issue #5)."""

from __future__ import annotations

import argparse
from typing import TextIO


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``tentacle bench``."""
    p = subparsers.add_parser("bench", help="run a benchmark suite")
    p.set_defaults(func=_cmd_bench)


def _cmd_bench(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    print("tentacle bench: not implemented yet", file=err)
    return 4
