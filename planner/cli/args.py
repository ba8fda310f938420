"""What the ``tentacle`` subcommands share: their exit codes, argparse value types (a bad
value is a usage error, exit 2) and the check of an output path before work starts."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

EXIT_OK = 0  # done: solved, valid, written
EXIT_NO_PLAN = 1  # tentacle plan found no verified path
EXIT_USAGE = 2  # a bad command line
EXIT_INVALID_INPUT = 3  # a missing or invalid scene, suite or result file
EXIT_INTERNAL = 4  # a bug: reported without a traceback
EXIT_INTERRUPTED = 130  # Ctrl-C


def int_at_least(minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer ``>= minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


def seconds(*, positive: bool = True) -> Callable[[str], float]:
    """An argparse type: a finite number of seconds, ``> 0`` (or ``>= 0`` when not
    ``positive``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not math.isfinite(value) or value < 0 or (positive and value == 0):
            kind = "positive" if positive else "non-negative"
            raise argparse.ArgumentTypeError(f"must be a {kind} number of seconds, got {text}")
        return value

    return parse


def output_problem(path: str, check_format: Callable[[str], object]) -> str | None:
    """Why ``path`` cannot be written (its format, by ``check_format``, which raises
    ValueError, or a folder that does not exist), or None: checked before any long work."""
    try:
        check_format(path)
    except ValueError as exc:
        return str(exc)
    folder = Path(path).parent
    if not folder.is_dir():
        return f"{path}: folder {folder} does not exist"
    return None
