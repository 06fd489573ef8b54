"""How a config problem reads: where the value was written (``file:line:col``), its key
path, what it was, and the closest allowed word."""

from __future__ import annotations

import difflib
from typing import Any

from pipeline.errors import EXCERPT_CHARS, excerpt

KeyPath = tuple[str | int, ...]
"""A value's place in the config: mapping keys and list indices from the root."""
Mark = tuple[str, int, int]
"""Where a value was written: (file, line, column), 1-based."""


MAX_PATH_CHARS = 200
"""Longest key path an error line shows; its start and end are kept."""


def dotted(path: KeyPath) -> str:
    """``expression.keyframes[2].time``; ``<root>`` for the empty path. A key is cut as
    values are (``excerpt``) and one that is not printable text is quoted, so a key path
    is one short line whatever the keys."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
            continue
        text = str(part)
        if len(text) > EXCERPT_CHARS or not text.isprintable():
            text = excerpt(part)
        out += f".{text}" if out else text
    if len(out) > MAX_PATH_CHARS:
        half = (MAX_PATH_CHARS - 3) // 2
        out = out[:half] + "..." + out[-half:]
    return out or "<root>"


def key_paths(value: Any, path: KeyPath = ()) -> list[KeyPath]:
    """``path`` and the path of every mapping key and list item below it: the places a
    value built in Python (not parsed, so without marks) gives."""
    out = [path]
    if isinstance(value, dict):
        for key, child in value.items():
            out += key_paths(child, path + (key,))
    elif isinstance(value, list):
        for i, child in enumerate(value):
            out += key_paths(child, path + (i,))
    return out


def where(source: str, marks: dict[KeyPath, Mark], path: KeyPath) -> str:
    """``file:line:col: key.path`` of the nearest written ancestor of ``path``."""
    probe = path
    while probe not in marks and probe:
        probe = probe[:-1]
    file, line, col = marks.get(probe, (source, 1, 1))
    return f"{file}:{line}:{col}: {dotted(path)}"


def kind(value: Any) -> str:
    """What a wrong value is, for ``expected ..., got <kind>``."""
    return {dict: "a mapping", list: "a list", str: "a string", type(None): "nothing"}.get(
        type(value), f"{type(value).__name__} {excerpt(value)}"
    )


def hint(value: Any, options: Any) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``options``, or ``""``."""
    text = str(value)[:EXCERPT_CHARS] if isinstance(value, str | int | float) else ""
    close = difflib.get_close_matches(text, [str(o) for o in options], n=1) if text else []
    return f" (did you mean '{close[0]}'?)" if close else ""
