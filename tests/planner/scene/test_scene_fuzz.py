"""Property tests of the scene reader: every input loads, or raises the scene error naming
file, line and field; nothing else escapes.

Inputs are mutations of every shipped scene (a leaf replaced by a hostile value, a key
deleted, an unknown key added, a list emptied or doubled) and generated documents. The
mutated files are written beside the shipped scenes' meshes (a copy of ``scenes/``), so a
mutation that keeps a mesh path still finds the mesh.
"""

from __future__ import annotations

import copy
import math
import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.scene.model import SceneError, load_scene

ROOT = Path(__file__).resolve().parents[3]
SCENES = sorted((ROOT / "scenes").glob("*.yaml"))
DOCS = {p.name: yaml.safe_load(p.read_text()) for p in SCENES}

HOSTILE = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e36, -1e36, 1e308, 0, -1, 0.0, -0.0,
                     1e-300, True, False, None, "", "x", "1e3", [], {}, [1, 2], {"a": 1},
                     2**63, -(2**63)]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.text(max_size=8),
)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path to a node of ``node`` (mappings and lists), the root excluded."""
    out = []
    items = node.items() if isinstance(node, dict) else (
        enumerate(node) if isinstance(node, list) else ())
    for k, v in items:
        out.append((*prefix, k))
        out.extend(_paths(v, (*prefix, k)))
    return out


def _parent(doc: Any, path: tuple) -> Any:
    for k in path[:-1]:
        doc = doc[k]
    return doc


@st.composite
def mutated(draw: st.DrawFn) -> tuple[str, Any]:
    name = draw(st.sampled_from(sorted(DOCS)))
    doc = copy.deepcopy(DOCS[name])
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(doc, path), path[-1]
        how = draw(st.sampled_from(["replace", "replace", "delete", "extra", "double"]))
        if how == "replace":
            parent[key] = draw(HOSTILE)
        elif how == "delete":
            del parent[key]
        elif how == "extra" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = draw(HOSTILE)
        elif how == "double" and isinstance(parent[key], list):
            parent[key] = parent[key] * 2
    return name, doc


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of ``scenes/`` (meshes included) to write mutated scenes into."""
    out = tmp_path_factory.mktemp("fuzz") / "scenes"
    shutil.copytree(ROOT / "scenes", out)
    return out


def _loads_or_names_where(path: Path) -> None:
    try:
        load_scene(path)
    except SceneError as exc:
        text = str(exc)
        assert exc.file == str(path) and text.startswith(str(path))
        assert exc.message and exc.message in text
        if exc.path:  # a field's error names the field and its line
            assert exc.line is not None and exc.line >= 1
            assert f":{exc.line}:" in text


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=mutated())
def test_mutated_shipped_scenes_load_or_name_file_line_and_field(folder: Path,
                                                                 case: tuple[str, Any]) -> None:
    name, doc = case
    path = folder / f"mutated-{name}"
    path.write_text(yaml.safe_dump(doc, sort_keys=False, allow_unicode=True))
    _loads_or_names_where(path)


DOCUMENTS = st.recursive(
    HOSTILE, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                     st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=DOCUMENTS)
def test_generated_documents_load_or_name_file_and_field(folder: Path, doc: Any) -> None:
    path = folder / "generated.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value).startswith(str(path))


@pytest.mark.parametrize("where", [("goal", "position", 0), ("start", 0, "length"),
                                   ("robot", "sections", 0, "diameter")])
def test_numbers_far_outside_any_robots_scale_are_refused(folder: Path, where: tuple) -> None:
    """A goal 1e36 m away, a length of 1e36 m, a diameter of 1e36 m: refused with the
    field named, not warned about."""
    doc = copy.deepcopy(DOCS["cluttered-reach.yaml"])
    _parent(doc, where)[where[-1]] = 1e36
    path = folder / "huge.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(SceneError, match="magnitude") as info:
        load_scene(path)
    assert tuple(info.value.path[:len(where) - 1]) == where[:-1]
