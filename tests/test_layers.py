"""The layering of ``kinematics`` and ``planner``: the ``[tool.importlinter]`` contracts of
``pyproject.toml``, checked on the import graph that grimp builds from the source.

The graph counts every import: at module level, inside functions and under
``TYPE_CHECKING``, so an import that is deferred or only for typing still makes a cycle or
an upward dependency. The contracts are read from ``pyproject.toml`` (the same text
``lint-imports`` checks), and each failure names the offending imports with their lines.
"""

from __future__ import annotations

import copy
import textwrap
from pathlib import Path
from typing import Any

import grimp
import pytest
from importlinter import api
from importlinter.contracts.acyclic_siblings import AcyclicSiblingsContract
from importlinter.contracts.forbidden import ForbiddenContract
from importlinter.contracts.layers import LayersContract
from importlinter.domain.contract import ContractCheck

PYPROJECT = Path(__file__).resolve().parent.parent / "pyproject.toml"
CONFIG = api.read_configuration(str(PYPROJECT))
ROOT_PACKAGES: list[str] = CONFIG["session_options"]["root_packages"]
CONTRACTS: dict[str, dict[str, Any]] = {c["id"]: c for c in CONFIG["contracts_options"]}
CONTRACT_TYPES = {
    "acyclic_siblings": AcyclicSiblingsContract,
    "forbidden": ForbiddenContract,
    "layers": LayersContract,
}


def build_graph(*packages: str) -> grimp.ImportGraph:
    """The import graph of ``packages``, every import counted (no cache: the tree is
    read as it is now)."""
    return grimp.build_graph(*packages, exclude_type_checking_imports=False, cache_dir=None)


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return build_graph(*ROOT_PACKAGES)


def with_import(graph: grimp.ImportGraph, importer: str, imported: str) -> grimp.ImportGraph:
    """A copy of ``graph`` with one more import, ``importer`` -> ``imported`` at line 1."""
    assert importer in graph.modules and imported in graph.modules
    out = copy.deepcopy(graph)
    out.add_import(importer=importer, imported=imported, line_number=1,
                   line_contents=f"import {imported}")
    return out


def check(contract_id: str, graph: grimp.ImportGraph) -> ContractCheck:
    """Contract ``contract_id`` of ``pyproject.toml`` checked on (a copy of) ``graph``."""
    options = CONTRACTS[contract_id]
    contract = CONTRACT_TYPES[options["type"]](
        name=options["name"], session_options=CONFIG["session_options"],
        contract_options=options)
    return contract.check(copy.deepcopy(graph), verbose=False)


def _chain(links: list[dict[str, Any]]) -> str:
    return " -> ".join(
        [f"{link['importer']} (line {', '.join(map(str, link['line_numbers']))})"
         for link in links] + [links[-1]["imported"]])


def violations(result: ContractCheck) -> list[str]:
    """One line per violation of a checked contract: each chain of imports with the line
    of every link, each import that closes a cycle, each module in no layer."""
    md = result.metadata
    out = [_chain(route["chain"]) for dep in md.get("invalid_dependencies", ())
           for route in dep["routes"]]
    out += [_chain(chain) for dep in md.get("invalid_chains", ()) for chain in dep["chains"]]
    out += [f"cycle in {package}: {a} -> {b}"
            for package, breakers in sorted(md.get("cycle_breakers_by_package", {}).items())
            for a, b in sorted(breakers)]
    out += [f"{m}: in no layer" for m in sorted(md.get("undeclared_modules", ()))]
    return out


def import_cycles(graph: grimp.ImportGraph) -> list[str]:
    """Every direct import ``a -> b`` such that ``b`` reaches ``a`` again (so ``a`` and
    ``b`` lie on one cycle), with the import's lines and the shortest way back."""
    out = []
    for importer in sorted(graph.modules):
        for imported in sorted(graph.find_modules_directly_imported_by(importer)):
            back = graph.find_shortest_chain(importer=imported, imported=importer)
            if back is None:
                continue
            lines = sorted(d["line_number"] for d in
                           graph.get_import_details(importer=importer, imported=imported))
            out.append(f"{importer} (line {', '.join(map(str, lines))}) -> {imported}; "
                       f"back: {' -> '.join(back)}")
    return out


def test_no_module_is_in_an_import_cycle(graph):
    cycles = import_cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


@pytest.mark.parametrize("contract_id", sorted(CONTRACTS))
def test_contract_is_kept(graph, contract_id):
    result = check(contract_id, graph)
    assert result.kept, (f"{CONTRACTS[contract_id]['name']}: broken by\n"
                         + "\n".join(violations(result)))


def test_graph_counts_imports_inside_functions_and_under_type_checking(tmp_path,
                                                                       monkeypatch):
    package = tmp_path / "layers_probe"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "low.py").write_text("")
    (package / "deferred.py").write_text(textwrap.dedent("""\
        def f():
            from layers_probe import low
            return low
        """))
    (package / "typing_only.py").write_text(textwrap.dedent("""\
        from typing import TYPE_CHECKING

        if TYPE_CHECKING:
            from layers_probe import low
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    probe = build_graph("layers_probe")
    assert probe.direct_import_exists(importer="layers_probe.deferred",
                                      imported="layers_probe.low")
    assert probe.direct_import_exists(importer="layers_probe.typing_only",
                                      imported="layers_probe.low")


@pytest.mark.parametrize(("importer", "imported", "contract_id"), [
    # a lower planner layer reaching up
    ("planner.scene.model", "planner.pipeline", "planner-layers"),
    ("planner.scene.schema", "planner.output.trajectory", "planner-layers"),
    ("planner.geometry.world", "planner.verification.judge", "planner-layers"),
    ("planner.options", "planner.scene.model", "planner-layers"),
    # independent siblings of one layer
    ("planner.pipeline", "planner.output.trajectory", "planner-layers"),
    ("planner.show", "planner.bench", "planner-layers"),
    # kinematics reaching into planner, or a workspace back up to the robot
    ("kinematics.chain", "planner.geometry.world", "kinematics-standalone"),
    ("kinematics.statics", "kinematics.robot", "kinematics-layers"),
    ("kinematics.functions", "kinematics.statics", "kinematics-layers"),
])
def test_an_added_upward_import_breaks_its_contract(graph, importer, imported, contract_id):
    before = violations(check(contract_id, graph))
    after = violations(check(contract_id, with_import(graph, importer, imported)))
    new = [v for v in after if v not in before]
    assert any(v.startswith(f"{importer} (line 1") for v in new), (
        f"{importer} -> {imported} does not break {contract_id!r}; new violations: {new}")


def test_an_added_cycle_is_found(graph):
    # What kinematics.statics imported before the description moved below it.
    cyclic = with_import(graph, "kinematics.statics", "kinematics.robot")
    new = [c for c in import_cycles(cyclic) if c not in import_cycles(graph)]
    assert any(c.startswith("kinematics.statics (line 1) -> kinematics.robot;") for c in new)
    assert any(c.startswith("kinematics.robot (line") for c in new)
    assert not check("acyclic", cyclic).kept
