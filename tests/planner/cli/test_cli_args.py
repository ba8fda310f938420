"""The shared argument checks of the subcommands."""

from __future__ import annotations

import argparse

import pytest

from planner.cli.args import int_at_least, output_problem, seconds
from planner.output.trajectory import output_format


def test_int_at_least():
    parse = int_at_least(1)
    assert parse("3") == 3
    for bad in ("0", "-2", "1.5", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(bad)
    assert int_at_least(0)("0") == 0


@pytest.mark.parametrize("text", ["0", "-1", "nan", "inf", "soon"])
def test_positive_seconds_refuses(text):
    with pytest.raises(argparse.ArgumentTypeError):
        seconds()(text)


def test_non_negative_seconds():
    assert seconds(positive=False)("0") == 0.0
    assert seconds()("2.5") == 2.5
    with pytest.raises(argparse.ArgumentTypeError, match="non-negative"):
        seconds(positive=False)("-0.1")


def test_output_problem(tmp_path):
    assert output_problem(str(tmp_path / "a.json"), output_format) is None
    assert "unknown output format" in output_problem(str(tmp_path / "a.txt"), output_format)
    missing = tmp_path / "nope" / "a.json"
    assert output_problem(str(missing), output_format) == (
        f"{missing}: folder {missing.parent} does not exist")
