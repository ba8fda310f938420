"""``tentacle warmup``: compiled libraries built ahead into the cache, found there later."""

from __future__ import annotations

import yaml
from cli_helpers import run_cli
from plan_scenes import one_section

from planner.cli.args import EXIT_INVALID_INPUT, EXIT_OK


def test_warmup_compiles_into_the_cache_and_a_second_run_only_loads(tmp_path, monkeypatch):
    """The first warmup writes the scene's compiled libraries into $TENTACLE_CACHE; a
    second, with a fresh workspace, finds every one of them there (none rewritten)."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("TENTACLE_CACHE", str(cache))
    scene = tmp_path / "s.yaml"
    scene.write_text(yaml.safe_dump(one_section([0.012, 0.006, 0.138], obstacles=[
        {"name": "ball", "kind": "sphere", "radius": 0.02, "position": [0.1, 0.05, 0.12]}])))
    code, out, err = run_cli("warmup", str(scene))
    assert code == EXIT_OK, err
    assert "solvers built" in out and str(cache) in out
    libraries = sorted(cache.glob("*.so"))
    assert libraries, "no compiled library in the cache"
    stamps = [lib.stat().st_mtime_ns for lib in libraries]
    code, out, _ = run_cli("warmup", str(scene))
    assert code == EXIT_OK
    assert sorted(cache.glob("*.so")) == libraries
    assert [lib.stat().st_mtime_ns for lib in libraries] == stamps


def test_warmup_names_an_invalid_scene(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nname: x\n")
    code, _, err = run_cli("warmup", str(bad))
    assert code == EXIT_INVALID_INPUT and "bad.yaml" in err


def test_warmup_slots_set_the_slots_of_the_solvers_it_builds(tmp_path, monkeypatch, capsys):
    """``--slots N`` warms the structures that ``tentacle plan --slots N`` loads; without
    it, those of the default slots."""
    import planner.bench.baselines as baselines
    from planner.nlp import SolverOptions

    seen: list[tuple[int, bool]] = []
    monkeypatch.setattr(baselines, "warm", lambda scene, ws, kinds: seen.append(
        (ws.options.obstacle_slots, ws.options.compile_derivatives)))
    scene = tmp_path / "s.yaml"
    scene.write_text(yaml.safe_dump(one_section([0.012, 0.006, 0.138])))
    assert run_cli("warmup", str(scene))[0] == EXIT_OK
    assert run_cli("warmup", "--slots", "7", str(scene))[0] == EXIT_OK
    assert seen == [(SolverOptions().obstacle_slots, True), (7, True)]
    code, _, _ = run_cli("warmup", "--slots", "-2", str(scene))
    assert code == 2 and "argument --slots: must be >= 0" in capsys.readouterr().err
