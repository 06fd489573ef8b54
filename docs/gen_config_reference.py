"""The config reference page (``config.md``), made from the config's JSON Schema.

An MkDocs hook (``hooks:`` in ``mkdocs.yml``): every build adds the page, generated from
``pipeline.config.json_schema()``, so it cannot go stale and is never committed.
``python docs/gen_config_reference.py`` prints the same Markdown.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from pipeline.config import json_schema

PAGE = "config.md"
"""Where the page sits in the site (``mkdocs.yml``'s nav names it)."""

INTRO = """# Config reference

Every key a job config may hold, generated from the config's JSON Schema
(`run-pipeline --print-schema`, committed as `configs/mimika.schema.json`, which every
shipped config names on its first line for editors). [Usage](usage.md#configs) shows how
configs are put together.

A key path `a.b` is key `b` inside mapping `a`; `<name>` stands for a name you choose
(a zone, a pose, a muscle, an AU or an emotion); `[]` for each item of a list. A range
`[lo, hi]` includes both ends. A mapping may be left empty (`key:` with nothing after it).
"""

TYPE_NAMES = {"object": "mapping", "array": "list"}


@dataclass(frozen=True)
class Row:
    """One key of the reference table."""

    key: str
    type: str
    range: str
    default: str
    doc: str


def number(value: float) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def literal(value: Any) -> str:
    """A value as YAML writes it: strings bare, the rest as JSON (which YAML reads)."""
    return f"`{value if isinstance(value, str) else json.dumps(value)}`"


def type_of(node: dict[str, Any]) -> str:
    """The node's type in YAML words: ``mapping``, ``list of number``, ``true or mapping``..."""
    if "const" in node:
        return literal(node["const"])
    if "enum" in node:
        kinds = {type(v).__name__ for v in node["enum"]}
        return "string" if kinds == {"str"} else "any"
    if "anyOf" in node:
        return " or ".join(dict.fromkeys(type_of(branch) for branch in node["anyOf"]))
    kinds = node.get("type", [])
    names = [TYPE_NAMES.get(k, k) for k in ([kinds] if isinstance(kinds, str) else kinds)]
    names = [n for n in names if n != "null"]
    if names == ["list"] and node.get("items"):
        return f"list of {type_of(node['items'])}"
    return " or ".join(names) or "any"


def range_of(node: dict[str, Any]) -> str:
    """Allowed values: bounds, choices, item count, pattern (whichever apply)."""
    if "enum" in node:
        return "one of " + ", ".join(literal(v) for v in node["enum"])
    if "anyOf" in node:
        return "; ".join(r for r in (range_of(b) for b in node["anyOf"]) if r)
    parts = []
    if "minimum" in node or "maximum" in node:
        lo, hi = node.get("minimum", "-inf"), node.get("maximum", "inf")
        parts.append(f"in [{number(lo)}, {number(hi)}]")
    if "items" in node:
        lo, hi = node.get("minItems"), node.get("maxItems")
        if lo is not None and lo == hi:
            parts.append(f"{lo} items")
        elif lo is not None:
            parts.append(f"at least {lo} item{'s' if lo > 1 else ''}")
        inner = range_of(node["items"])
        if inner:
            parts.append(f"each {inner}")
    if "pattern" in node:
        parts.append(f"matches `{node['pattern']}`")
    return "; ".join(parts)


def branches(node: dict[str, Any]) -> list[dict[str, Any]]:
    """The node and its ``anyOf`` alternatives: the places keys below it are declared."""
    return [node, *node.get("anyOf", [])]


def rows(node: dict[str, Any], key: str, names: str = "") -> list[Row]:
    """The row of ``node`` at path ``key``, then the rows of every key below it; ``names``
    is the pattern a ``<name>`` key must match."""
    doc = node.get("description") or next(
        (b["description"] for b in node.get("anyOf", []) if "description" in b), ""
    )
    allowed = "; ".join(
        p for p in (f"name matches `{names}`" if names else "", range_of(node)) if p
    )
    default = literal(node["default"]) if "default" in node else ""
    out = [Row(f"`{key}`", type_of(node), allowed, default, doc)]
    for branch in branches(node):
        for name, child in branch.get("properties", {}).items():
            out += rows(child, f"{key}.{name}")
        extra = branch.get("additionalProperties")
        if isinstance(extra, dict):
            pattern = branch.get("propertyNames", {}).get("pattern", "")
            out += rows(extra, f"{key}.<name>", pattern)
        items = branch.get("items")
        if isinstance(items, dict) and "properties" in items:
            out += rows(items, f"{key}[]")
    return out


def cell(text: str) -> str:
    """A table cell: pipes outside code spans escaped (inside them they stay a pattern's
    alternatives, which the table never splits on)."""
    parts = text.split("`")
    return "`".join(p if i % 2 else p.replace("|", "\\|") for i, p in enumerate(parts))


def table(section: list[Row]) -> str:
    lines = ["| key | type | values | default | description |", "|---|---|---|---|---|"]
    lines += [
        "| " + " | ".join(cell(c) for c in (r.key, r.type, r.range, r.default, r.doc)) + " |"
        for r in section
    ]
    return "\n".join(lines)


def page(schema: dict[str, Any]) -> str:
    """The whole reference: top-level scalars first, then one section per mapping."""
    top = schema["properties"]
    sections = [name for name, node in top.items() if "object" in node.get("type", [])]
    scalars = [r for name in top if name not in sections for r in rows(top[name], name)]
    parts = [INTRO, "## Top level\n", table(scalars)]
    for name in sections:
        parts += [f"\n## `{name}`\n", table(rows(top[name], name))]
    return "\n".join(parts) + "\n"


def on_files(files: Any, config: Any) -> Any:
    """MkDocs hook: add the generated page to the site's files."""
    from mkdocs.structure.files import File

    files.append(File.generated(config, PAGE, content=page(json_schema())))
    return files


if __name__ == "__main__":
    print(page(json_schema()), end="")
