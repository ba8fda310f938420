"""Running the ``tentacle`` command in-process for the tests."""

from __future__ import annotations

import io

from planner.cli import main as cli


def run_cli(*argv: str) -> tuple[int, str, str]:
    """``tentacle argv...``: its exit code, standard output and standard error."""
    out, err = io.StringIO(), io.StringIO()
    code = cli.main(list(argv), out=out, err=err)
    return code, out.getvalue(), err.getvalue()
