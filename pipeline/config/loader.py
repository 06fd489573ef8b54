"""Config files to plain data: the restricted YAML loader that keeps every value's
``file:line:col``, bounded reading, and ``extends`` chains merged key by key.

Hostile input is refused before it costs anything: files over 2 MiB, non-UTF-8 or
NUL bytes, tags other than the safe loader's plain ones, nesting over 64 levels,
more than 20000 values (also once aliases are expanded, so a YAML bomb stops early),
symlink loops or over-long names.
"""

from __future__ import annotations

import errno
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from pipeline.config.messages import KeyPath, Mark, dotted, kind
from pipeline.errors import ConfigError, excerpt
from pipeline.files import UnreadableText, line_col, read_text_bounded

MAX_CONFIG_BYTES = 2 << 20
"""A config file is at most 2 MiB; the shipped ones are a few kB."""
MAX_DEPTH = 64
"""Deepest nesting of mappings and lists, counted after aliases are followed."""
MAX_VALUES = 20_000
"""Most values one file may hold, also once its aliases are expanded: a YAML alias
bomb (a kB of nested ``&a``/``*a``) expands to billions and is refused at this count.
The shipped configs hold a few hundred; 20000 parse in about 0.2 s."""

_PLAIN_TAGS = {"tag:yaml.org,2002:" + name for name in ("str", "int", "float", "bool", "null")}
_TIMESTAMP_TAG = "tag:yaml.org,2002:timestamp"
_CONTAINER_TAGS = {
    yaml.MappingNode: "tag:yaml.org,2002:map",
    yaml.SequenceNode: "tag:yaml.org,2002:seq",
}


if yaml.__with_libyaml__:  # libyaml's parser makes the events about 7 times faster
    from yaml._yaml import CParser

    _PARSER: tuple[type, ...] = (CParser,)
else:
    _PARSER = (yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser)


class _Refused(yaml.composer.ComposerError):
    """Well-formed YAML that exceeds a limit."""


class _Loader(yaml.composer.Composer, *_PARSER, yaml.resolver.Resolver):  # type: ignore[misc]
    """Safe YAML to nodes, with PyYAML's composer (Python, so that it can be limited):
    it refuses nesting deeper than ``MAX_DEPTH`` (it recurses, so deep input would end
    in a RecursionError) and more than ``MAX_VALUES`` nodes (a long flat list would
    take seconds)."""

    def __init__(self, stream: str):
        if _PARSER[0] is yaml.reader.Reader:
            yaml.reader.Reader.__init__(self, stream)
            yaml.scanner.Scanner.__init__(self)
            yaml.parser.Parser.__init__(self)
        else:
            _PARSER[0].__init__(self, stream)
        yaml.composer.Composer.__init__(self)
        yaml.resolver.Resolver.__init__(self)
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        self._nodes += 1
        try:
            if self._depth > MAX_DEPTH or self._nodes > MAX_VALUES:
                problem = (
                    f"nested deeper than {MAX_DEPTH} levels"
                    if self._depth > MAX_DEPTH
                    else f"more than {MAX_VALUES} values"
                )
                raise _Refused(None, None, problem, self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _read_config(path: Path, where: str) -> str:
    """The text of one config file, refused with a position if it is not small UTF-8 text."""
    try:
        return read_text_bounded(path, MAX_CONFIG_BYTES)
    except UnreadableText as exc:
        source = str(path)
        if exc.problem == "missing":
            problem = f"{where}: config file not found: {excerpt(source)}"
        elif exc.problem == "unreadable":
            problem = f"{where}: cannot read config {excerpt(source)}: {exc.reason}"
        elif exc.problem == "too large":
            problem = f"{source}:1:1: <root>: file is larger than {MAX_CONFIG_BYTES >> 20} MiB"
        elif exc.problem == "not UTF-8":
            problem = (
                f"{source}:{exc.line}:{exc.col}: <root>: not UTF-8 text (byte 0x{exc.byte:02x})"
            )
        else:
            problem = f"{source}:{exc.line}:{exc.col}: <root>: NUL byte in the file"
        raise ConfigError([problem]) from None


def _yaml_problem(exc: yaml.YAMLError, text: str, source: str) -> str:
    """One ``file:line:col: ...`` line for a parser error (PyYAML's or libyaml's)."""
    if isinstance(exc, yaml.reader.ReaderError):  # a control character: an index, no mark
        line, col = line_col(text, exc.position)
        char = exc.character if isinstance(exc.character, str) else chr(exc.character)
        return f"{source}:{line}:{col}: malformed YAML: {exc.reason} ({char!r})"
    mark = getattr(exc, "problem_mark", None)
    line, col = (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    if isinstance(exc, _Refused):
        return f"{source}:{line}:{col}: {problem}"
    context = getattr(exc, "context", None)
    if context and "document" in context:
        problem = f"{context}, {problem}"
    lines = text.splitlines()
    if line <= len(lines) and lines[line - 1][col - 1 : col] == "\t":
        problem += " (indent with spaces, not tabs)"
    return f"{source}:{line}:{col}: malformed YAML: {problem}"


def load_with_marks(text: str, source: str) -> tuple[Any, dict[KeyPath, Mark]]:
    """Parse YAML, returning plain data and a map key path -> (line, col), 1-based.

    Only the safe loader's plain scalars (str, int, float, bool, null), mappings and
    lists are accepted; aliases are followed, but never in a cycle, never deeper than
    ``MAX_DEPTH`` and never to more than ``MAX_VALUES`` values.
    """
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
    except yaml.YAMLError as exc:
        raise ConfigError([_yaml_problem(exc, text, source)]) from None
    finally:
        loader.dispose()
    marks: dict[KeyPath, Mark] = {}
    problems: list[str] = []
    constructor = yaml.SafeLoader("")
    count = 0
    open_nodes: set[int] = set()

    def at(node: yaml.Node, path: KeyPath) -> str:
        return f"{source}:{node.start_mark.line + 1}:{node.start_mark.column + 1}: {dotted(path)}"

    def build(node: yaml.Node, path: KeyPath) -> Any:
        nonlocal count
        count += 1
        if count > MAX_VALUES:
            raise ConfigError(
                [f"{at(node, path)}: more than {MAX_VALUES} values once aliases are expanded"]
            )
        if len(path) > MAX_DEPTH:
            raise ConfigError([f"{at(node, path)}: nested deeper than {MAX_DEPTH} levels"])
        marks[path] = (source, node.start_mark.line + 1, node.start_mark.column + 1)
        if isinstance(node, yaml.ScalarNode):
            return _scalar(node, path)
        if node.tag != _CONTAINER_TAGS[type(node)]:
            problems.append(f"{at(node, path)}: unsupported tag {excerpt(node.tag)}")
            return None
        if id(node) in open_nodes:
            raise ConfigError([f"{at(node, path)}: an alias refers to a value that contains it"])
        open_nodes.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                return [build(child, path + (i,)) for i, child in enumerate(node.value)]
            out: dict[Any, Any] = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    problems.append(f"{at(key_node, path)}: a key must be plain text")
                    continue
                key = key_node.value
                if key in out:
                    problems.append(f"{at(key_node, path + (key,))}: duplicate key")
                out[key] = build(value_node, path + (key,))
            return out
        finally:
            open_nodes.discard(id(node))

    def _scalar(node: yaml.ScalarNode, path: KeyPath) -> Any:
        if node.tag == _TIMESTAMP_TAG:  # a date is text here, never a datetime
            return node.value
        if node.tag not in _PLAIN_TAGS:
            problems.append(f"{at(node, path)}: unsupported tag {excerpt(node.tag)}")
            return None
        try:
            return constructor.construct_object(node, deep=True)
        except (yaml.YAMLError, ValueError, OverflowError, KeyError):  # KeyError: !!bool 'maybe'
            tag = node.tag.rsplit(":", 1)[-1]
            problems.append(f"{at(node, path)}: {excerpt(node.value)} is not a valid {tag}")
            return None

    try:
        data = build(root, ()) if root is not None else None
    finally:
        constructor.dispose()
    if problems:
        raise ConfigError(problems)
    return data, marks


MAX_EXTENDS = 8
"""Longest ``extends`` chain, the file itself not counted."""


def resolve(path: Path) -> Path:
    """``path.resolve()``, refusing a symlink loop with the same ``ValueError`` on every
    Python: 3.11 and 3.12 raise a RuntimeError there, 3.13 returns the loop unresolved."""
    try:
        os.path.realpath(path, strict=True)
        return path.resolve()
    except OSError as exc:  # a missing file is fine here: only a loop is refused
        if exc.errno != errno.ELOOP:
            return path.resolve()
        at = exc.filename or path
    except RuntimeError:  # 3.11's resolve, should a loop appear between the two calls
        at = path
    raise ValueError(f"a symlink loop at {excerpt(str(at))} (too many levels of links)")


@dataclass(frozen=True)
class Shadowed:
    """A value an ``extends`` base wrote that a file building on it replaced."""

    path: KeyPath
    value: Any
    marks: dict[KeyPath, Mark]
    """Where the value and everything in it were written."""


@dataclass(frozen=True)
class Loaded:
    """A config file merged with the files it extends (see ``load_chain``)."""

    data: Any
    marks: dict[KeyPath, Mark]
    shadowed: tuple[Shadowed, ...] = ()
    """The bases' values the merge replaced: not in ``data``, still checked (a base
    must be right in itself, also where one job overrides it)."""


def load_file(
    path: Path, chain: tuple[Path, ...] = (), where: str | None = None
) -> tuple[Any, dict[KeyPath, Mark]]:
    """Parse one config file merged with what it extends: ``load_chain``'s data and marks."""
    loaded = load_chain(path, chain, where)
    return loaded.data, loaded.marks


def load_chain(path: Path, chain: tuple[Path, ...] = (), where: str | None = None) -> Loaded:
    """Parse one config file and, through ``extends: other.yaml``, the files it builds on.

    The child's mappings merge into the parent's key by key; a list or a scalar
    replaces the parent's whole. Every value keeps the file it came from, so errors
    and relative paths refer to the file that wrote them. ``where`` is the position
    of the ``extends`` that named this file.
    """
    source = str(path)
    data, marks = load_with_marks(_read_config(path, where or source), source)
    return extend(data, marks, path, source, chain)


def extend(
    data: Any,
    marks: dict[KeyPath, Mark],
    path: Path,
    source: str,
    chain: tuple[Path, ...] = (),
) -> Loaded:
    """``data`` (parsed from ``path``, with its ``marks``) merged onto the file its
    ``extends`` names, as ``load_chain`` merges a file; a mapping built in Python
    (``config.load_mapping``) passes a ``path`` in the folder its relative paths start
    from, and its name as ``source``."""
    if not isinstance(data, dict) or "extends" not in data:
        return Loaded(data, marks)
    parent_ref = data.pop("extends")
    line = marks.get(("extends",), (source, 1, 1))
    at = f"{source}:{line[1]}:{line[2]}: extends"
    if not isinstance(parent_ref, str) or not parent_ref:
        raise ConfigError([f"{at}: expected a file path, got {kind(parent_ref)}"])
    try:
        parent = resolve(path.parent / parent_ref)
        here = resolve(path)
    except (OSError, ValueError) as exc:  # NUL byte, symlink loop
        raise ConfigError([f"{at}: cannot resolve {excerpt(parent_ref)}: {exc}"]) from None
    if parent in chain or parent == here or len(chain) >= MAX_EXTENDS:
        raise ConfigError([f"{at}: cycle or chain too long"])
    base = load_chain(parent, chain + (here,), at)
    if not isinstance(base.data, dict):
        raise ConfigError([f"{parent}:1:1: <root>: an extended config must be a mapping"])
    replaced: list[tuple[KeyPath, Any]] = []
    merged = _merge(base.data, data, (), replaced)
    shadowed = tuple(Shadowed(p, v, _marks_under(base.marks, p)) for p, v in replaced)
    return Loaded(
        merged,
        {**base.marks, **{k: v for k, v in marks.items() if k != ("extends",)}},
        base.shadowed + shadowed,
    )


def _merge(
    base: dict[str, Any], child: dict[str, Any], path: KeyPath, replaced: list[tuple[KeyPath, Any]]
) -> dict[str, Any]:
    """``child`` merged into ``base``; each base value it replaces goes to ``replaced``."""
    out = dict(base)
    for key, value in child.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value, path + (key,), replaced)
            continue
        if key in out:
            replaced.append((path + (key,), out[key]))
        out[key] = value
    return out


def _marks_under(marks: dict[KeyPath, Mark], path: KeyPath) -> dict[KeyPath, Mark]:
    return {k: v for k, v in marks.items() if k[: len(path)] == path}
