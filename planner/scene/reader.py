"""Safe, strict YAML 1.2 loading that remembers where every value came from.

Scene files are written by hand, so errors must point at a line. :func:`parse_yaml` composes
the document into PyYAML nodes (which carry marks) and builds plain Python data from them
itself, so that

- only the YAML 1.2 core schema is understood: ``true``/``false``, ``null``/``~``, decimal,
  ``0o`` octal and ``0x`` hex integers, floats such as ``1e-3`` or ``.inf`` (PyYAML's YAML 1.1
  reads ``1e-3`` as a string and ``yes``/``no``/``on``/``off`` as booleans; here those are
  strings, and dates are strings too);
- any tag other than the core ones (``!!python/object``, ``!!binary``, local ``!tags`` ...)
  is refused: nothing constructs an object;
- a key given twice in one mapping is an error (PyYAML silently keeps the last one);
- merge keys (``<<``) are ordinary keys, as in YAML 1.2, so they fail as unknown keys.

:class:`LocatedData` keeps the root node so a field path such as
``("robot", "sections", 1, "length", "max")`` can be mapped back to a 1-based line number by
:meth:`LocatedData.line_of` (the deepest part of the path that exists: a missing key gets
the line of its parent field).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import yaml
import yaml.reader
from yaml.composer import Composer
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import BaseResolver
from yaml.scanner import Scanner

_TAG = "tag:yaml.org,2002:"
_STR, _INT, _FLOAT, _BOOL, _NULL = (_TAG + t for t in ("str", "int", "float", "bool", "null"))
_SEQ, _MAP = _TAG + "seq", _TAG + "map"

# YAML 1.2 core schema (https://yaml.org/spec/1.2.2/#1032-tag-resolution).
_NULL_RE = re.compile(r"^(?:~|null|Null|NULL|)$")
_BOOL_RE = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_INT_RE = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT_RE = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)


class _CoreResolver(BaseResolver):
    """Implicit tags of the YAML 1.2 core schema only."""


_CoreResolver.add_implicit_resolver(_NULL, _NULL_RE, ["~", "n", "N", ""])
_CoreResolver.add_implicit_resolver(_BOOL, _BOOL_RE, list("tTfF"))
_CoreResolver.add_implicit_resolver(_INT, _INT_RE, list("-+0123456789"))
_CoreResolver.add_implicit_resolver(_FLOAT, _FLOAT_RE, list("-+0123456789."))


class _Composer(Reader, Scanner, Parser, Composer, _CoreResolver):
    """PyYAML's safe front end (reader, scanner, parser, composer) without a constructor."""

    def __init__(self, stream: str):
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        _CoreResolver.__init__(self)


class YamlError(ValueError):
    """Invalid YAML, or YAML this loader refuses; ``line`` is 1-based (None if unknown)."""

    def __init__(self, line: int | None, message: str):
        self.line = line
        self.message = message
        super().__init__(f"line {line}: {message}" if line else message)


def _line(node: Node) -> int:
    return node.start_mark.line + 1


@dataclass(frozen=True)
class LocatedData:
    """Plain data (dicts, lists, str, int, float, bool, None) parsed from YAML, and the
    node tree it came from, for line look-ups."""

    data: Any
    root: Node

    def line_of(self, path: tuple[str | int, ...]) -> int:
        """1-based line of the field at ``path``, or of the deepest existing part of it."""
        node, line = self.root, _line(self.root)
        for part in path:
            if isinstance(node, MappingNode) and isinstance(part, str):
                for key, value in node.value:
                    if isinstance(key, ScalarNode) and key.value == part:
                        node, line = value, _line(key)
                        break
                else:
                    return line
            elif (isinstance(node, SequenceNode) and isinstance(part, int)
                  and 0 <= part < len(node.value)):
                node = node.value[part]
                line = _line(node)
            else:
                return line
        return line


def parse_yaml(text: str) -> LocatedData:
    """Parse one YAML document safely (see the module docstring).

    Raises:
        YamlError: for a syntax error, several documents, an empty document, a refused tag,
            a duplicate key, or a malformed value with an explicit core tag.
    """
    try:
        composer = _Composer(text)
        try:
            root = composer.get_single_node()
        finally:
            composer.dispose()
    except yaml.reader.ReaderError as exc:  # a control character; carries no mark
        line = text.count("\n", 0, exc.position) + 1
        raise YamlError(line, f"invalid YAML: unacceptable character #x{exc.character:04x} "
                        "(control characters are not allowed)") from None
    except yaml.MarkedYAMLError as exc:
        raise YamlError(*_describe(exc)) from None
    except RecursionError:
        raise YamlError(None, "invalid YAML: nested too deeply") from None
    except yaml.YAMLError as exc:
        raise YamlError(None, f"invalid YAML: {exc}") from None
    if root is None:
        raise YamlError(1, "the file holds no YAML document")
    try:
        return LocatedData(_construct(root, {}), root)
    except RecursionError:
        raise YamlError(_line(root), "invalid YAML: nested too deeply") from None


def _describe(exc: yaml.MarkedYAMLError) -> tuple[int | None, str]:
    """``(line, message)`` of a PyYAML syntax error, e.g. ``found unexpected end of stream
    (while scanning a quoted scalar started on line 2)``."""
    mark = exc.problem_mark or exc.context_mark
    line = mark.line + 1 if mark else None
    problem, context = exc.problem or "", exc.context or ""
    if problem and context:
        if problem.startswith("but "):
            problem = f"{context}, {problem}"
        else:
            start = exc.context_mark.line + 1 if exc.context_mark else line
            problem += f" ({context}" + (f" started on line {start})" if start != line else ")")
    return line, f"invalid YAML: {problem or context or 'cannot parse'}"


def _construct(node: Node, done: dict[int, Any]) -> Any:
    # ``done`` shares the result of an aliased node (``*anchor``) instead of rebuilding it,
    # so "billion laughs" documents stay linear in size.
    if id(node) in done:
        return done[id(node)]
    if isinstance(node, ScalarNode):
        value = _scalar(node)
    elif isinstance(node, SequenceNode):
        _check_tag(node, _SEQ)
        value = []
        done[id(node)] = value
        value.extend(_construct(item, done) for item in node.value)
    elif isinstance(node, MappingNode):
        _check_tag(node, _MAP)
        value = {}
        done[id(node)] = value
        for key_node, value_node in node.value:
            key = _construct(key_node, done)
            if not isinstance(key, str | int | float | bool) and key is not None:
                raise YamlError(_line(key_node), "mapping keys must be plain scalars")
            if key in value:
                raise YamlError(_line(key_node), f"duplicate key {key!r}")
            value[key] = _construct(value_node, done)
    else:  # pragma: no cover - PyYAML has no other node kinds
        raise YamlError(_line(node), f"unexpected YAML node {type(node).__name__}")
    done[id(node)] = value
    return value


def _check_tag(node: Node, expected: str) -> None:
    if node.tag != expected:
        raise YamlError(_line(node), f"tag {_short_tag(node.tag)} is not allowed: scene files "
                        "are loaded safely and use only plain YAML values")


def _short_tag(tag: str) -> str:
    return "!!" + tag[len(_TAG):] if tag.startswith(_TAG) else tag


def _scalar(node: ScalarNode) -> Any:
    tag, text = node.tag, node.value
    if tag == _STR:
        return text
    if tag == _NULL and _NULL_RE.match(text):
        return None
    if tag == _BOOL and _BOOL_RE.match(text):
        return text.lower() == "true"
    if tag == _INT and _INT_RE.match(text):
        if text.startswith(("0o", "0x")):
            return int(text[2:], 8 if text[1] == "o" else 16)
        return int(text)
    if tag == _FLOAT and (_FLOAT_RE.match(text) or _INT_RE.match(text)):
        return _float(text)
    if tag in (_NULL, _BOOL, _INT, _FLOAT):
        raise YamlError(_line(node), f"{text!r} is not a valid {_short_tag(tag)}")
    _check_tag(node, _STR)
    return text  # pragma: no cover - _check_tag raised


def _float(text: str) -> float:
    lowered = text.lower()
    if lowered.endswith(".inf"):
        return -math.inf if lowered.startswith("-") else math.inf
    if lowered == ".nan":
        return math.nan
    if text.startswith(("0o", "0x")):
        return float(int(text[2:], 8 if text[1] == "o" else 16))
    return float(text)
