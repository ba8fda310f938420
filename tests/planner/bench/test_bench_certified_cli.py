"""``tentacle bench --family``: the certified families from the command line."""

from __future__ import annotations

import json

from cli_helpers import run_cli

from planner.cli.args import EXIT_OK, EXIT_USAGE


def test_generate_only_writes_the_problems_and_their_manifest(tmp_path) -> None:
    code, _, err = run_cli("bench", "--family", "infeasible", "--count", "3", "-o",
                           str(tmp_path), "--generate-only", "--seed", "5")
    assert code == EXIT_OK, err
    rows = [json.loads(line) for line in (tmp_path / "problems.jsonl").read_text().splitlines()]
    assert [r["index"] for r in rows] == [0, 1, 2]
    assert all(r["family"] == "infeasible" and r["feasible"] is False for r in rows)
    for r in rows:
        assert (tmp_path / r["file"]).is_file() and (tmp_path / r["witness"]).is_file()
        witness = json.loads((tmp_path / r["witness"]).read_text())
        assert witness["feasible"] is False and witness["reason"]
    assert not (tmp_path / "results.jsonl").exists()


def test_the_same_seed_writes_the_same_files(tmp_path) -> None:
    for name in ("a", "b"):
        code, _, err = run_cli("bench", "--family", "infeasible", "--count", "2", "-o",
                               str(tmp_path / name), "--generate-only")
        assert code == EXIT_OK, err
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    assert files
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_usage_errors_name_the_problem(tmp_path) -> None:
    code, _, err = run_cli("bench", "--family", "no-such", "-o", str(tmp_path))
    assert code == EXIT_USAGE and "no certified family no-such" in err
    code, _, err = run_cli("bench", "benchmarks/suites/continuum.yaml", "--family",
                           "infeasible", "-o", str(tmp_path))
    assert code == EXIT_USAGE and "no SUITE" in err
    code, _, err = run_cli("bench", "-o", str(tmp_path))
    assert code == EXIT_USAGE and "--family" in err
    code, _, err = run_cli("bench", "benchmarks/suites/continuum.yaml", "--count", "3",
                           "-o", str(tmp_path))
    assert code == EXIT_USAGE and "--count goes with --family" in err
    code, _, err = run_cli("bench", "benchmarks/suites/continuum.yaml", "--backend", "ray",
                           "--fresh", "-o", str(tmp_path / "ray"))
    assert code == EXIT_USAGE and "--fresh and --pin go with --backend local" in err
