"""``Spec``: one node of the config's declaration, which the checker enforces and
``schema_of`` turns into JSON Schema for editors. Every key is declared once."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

MAX_NAME_CHARS = 64
"""Names become file names (at most 255 bytes) together with frame numbers."""
NAME_PATTERN = f"^[A-Za-z0-9_-][A-Za-z0-9_.-]{{0,{MAX_NAME_CHARS - 1}}}$"
"""``Checker.name`` as a regular expression, for the schema."""


@dataclass(frozen=True)
class Spec:
    """One node of the config's declaration: what the checker checks and what
    ``schema_of`` writes for editors. ``kind`` is one of number, integer, choice,
    bool, name, text, list, section (fixed keys), entries (named entries, any key),
    any_of, const, anything.

    A list has an ``item`` spec and either ``length`` items or at least ``lo``;
    ``message`` is its problem when it has the wrong shape (``{got}``: what it was)
    and, for a bool, the problem for anything else. ``order`` is ``strict``
    (``[min, max]``, min < max) or ``loose`` (``[lo, hi]``, lo <= hi) for a pair.
    ``attr`` is the record field a section's key fills, ``default`` that field's
    default in YAML form (lists for tuples)."""

    kind: str
    doc: str = ""
    lo: float | None = None
    hi: float | None = None
    default: Any = None
    options: tuple[Any, ...] = ()
    item: Spec | None = None
    length: int | None = None
    fields: dict[str, Spec] | None = None
    pattern: str | None = None
    message: str = ""
    order: str = ""
    attr: str = ""


def number(lo: float | None, hi: float | None, default: Any = None, doc: str = "") -> Spec:
    """A number in ``[lo, hi]`` (None: unbounded)."""
    return Spec("number", doc, lo, hi, default)


def integer(lo: int, hi: int, default: Any = None, doc: str = "") -> Spec:
    """An integer in ``[lo, hi]``."""
    return Spec("integer", doc, lo, hi, default)


def choice(options: tuple[str, ...], default: Any = None, doc: str = "") -> Spec:
    """One of ``options``."""
    return Spec("choice", doc, default=default, options=tuple(options))


def flag(default: Any = None, doc: str = "", message: str = "expected true or false") -> Spec:
    """``true`` or ``false``."""
    return Spec("bool", doc, default=default, message=message)


def listed(
    item: Spec,
    length: int | None = None,
    doc: str = "",
    lo: int | None = None,
    message: str = "",
    order: str = "",
) -> Spec:
    """A list of ``item``: exactly ``length`` of them, or at least ``lo``."""
    return Spec("list", doc, item=item, length=length, lo=lo, message=message, order=order)


def section(doc: str = "", **fields: Spec) -> Spec:
    """A mapping with the fixed keys ``fields``."""
    return Spec("section", doc, fields=fields)


def entries(item: Spec, doc: str = "", pattern: str | None = None) -> Spec:
    """A mapping of named entries, each an ``item``; ``pattern`` is the names' schema."""
    return Spec("entries", doc, item=item, pattern=pattern)


def any_of(*options: Spec, doc: str = "") -> Spec:
    """A value that satisfies one of ``options`` (checked by its section's code)."""
    return Spec("any_of", doc, options=options)


def yaml_form(value: Any) -> Any:
    """A record's value as a config writes it: tuples become lists."""
    if isinstance(value, tuple):
        return [yaml_form(v) for v in value]
    return value


def record(cls: type, doc: str = "", names: dict[str, str] | None = None, **fields: Spec) -> Spec:
    """A section whose keys fill fields of the dataclass ``cls``: key ``k`` fills the
    field ``names.get(k, k)`` where ``cls`` has one, and takes its default (if any);
    a nested section or named entries are filled by their section's code."""
    defaults = {f.name: f.default for f in dataclasses.fields(cls)}
    filled = {}
    for key, spec in fields.items():
        attr = (names or {}).get(key, key)
        if attr in defaults and spec.kind not in ("section", "entries"):
            default = defaults[attr]
            if default not in (dataclasses.MISSING, None):
                spec = dataclasses.replace(spec, default=yaml_form(default))
            spec = dataclasses.replace(spec, attr=attr)
        filled[key] = spec
    return section(doc, **filled)


def keys_of(spec: Spec) -> tuple[str, ...]:
    """The keys a ``section`` spec allows."""
    return tuple(spec.fields or ())


def spec_at(spec: Spec, path: tuple[str | int, ...]) -> Spec | None:
    """The spec of the value at ``path`` under ``spec`` (through sections, named entries,
    lists and an any_of's section or list), or None where nothing is declared."""
    for part in path:
        if spec.kind == "any_of":  # a list index goes into its list form, a key its section
            wanted = "list" if isinstance(part, int) else "section"
            nested = [o for o in spec.options if o.kind == wanted]
            if not nested:
                return None
            spec = nested[0]
        if spec.kind == "section" and (spec.fields or {}).get(str(part)) is not None:
            spec = (spec.fields or {})[str(part)]
        elif spec.kind in ("entries", "list") and spec.item is not None:
            spec = spec.item
        else:
            return None
    return spec


def schema_of(spec: Spec) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of values that satisfy ``spec``."""
    out: dict[str, Any] = {"description": spec.doc} if spec.doc else {}
    out.update(_SCHEMA_OF[spec.kind](spec))
    if spec.default is not None and spec.kind != "const":
        out["default"] = spec.default
    return out


def _number_schema(spec: Spec) -> dict[str, Any]:
    out: dict[str, Any] = {"type": spec.kind}
    if spec.lo is not None:
        out["minimum"] = spec.lo
    if spec.hi is not None:
        out["maximum"] = spec.hi
    return out


def _list_schema(spec: Spec) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "array", "items": schema_of(spec.item)}  # type: ignore[arg-type]
    if spec.length is not None:
        out.update(minItems=spec.length, maxItems=spec.length)
    elif spec.lo is not None:
        out["minItems"] = int(spec.lo)
    return out


def _entries_schema(spec: Spec) -> dict[str, Any]:
    out: dict[str, Any] = {"type": ["object", "null"], "additionalProperties": schema_of(spec.item)}  # type: ignore[arg-type]
    if spec.pattern:
        out["propertyNames"] = {"pattern": spec.pattern}
    return out


_SCHEMA_OF = {
    "number": _number_schema,
    "integer": _number_schema,
    "choice": lambda spec: {"enum": list(spec.options)},
    "bool": lambda spec: {"type": "boolean"},
    "name": lambda spec: {"type": "string", "pattern": NAME_PATTERN},
    "text": lambda spec: {"type": "string", **({"pattern": spec.pattern} if spec.pattern else {})},
    "list": _list_schema,
    "section": lambda spec: {
        "type": ["object", "null"],
        "properties": {k: schema_of(v) for k, v in (spec.fields or {}).items()},
        "additionalProperties": False,
    },
    "entries": _entries_schema,
    "any_of": lambda spec: {"anyOf": [schema_of(o) for o in spec.options]},
    "const": lambda spec: {"const": spec.default},
    "anything": lambda spec: {},
}
"""Each kind's part of the schema (its description and default aside)."""
