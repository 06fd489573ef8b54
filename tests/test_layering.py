"""The import graph of ``pipeline``: no cycles, and each room imports only the rooms below it.

Every import counts, at module level or inside a function, so a lazy import cannot hide
an arrow that runs back up. ``python tests/test_layering.py`` prints the offending arrows.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

PIPELINE = Path(__file__).resolve().parents[1] / "pipeline"

ROOMS = (
    ("errors", "conventions", "jit", "files"),
    ("assets",),
    ("motion",),
    ("config",),
    ("face",),
    ("deform",),
    ("render",),
    ("outputs",),
    ("jobs",),
    ("api", "export", "torch"),
    ("app",),
)
"""Rooms from the bottom up. A room (a subpackage, or a shared module of the first row)
may import its own modules and the rooms of earlier rows, never a later row's; the
shared modules of the first row may import one another."""

LEVEL = {room: level for level, row in enumerate(ROOMS) for room in row}

FORBIDDEN = {
    "errors": {"numpy", "drjit", "mitsuba"},
    "conventions": {"drjit", "mitsuba"},
    "config": {"numpy", "drjit", "mitsuba"},
    "motion": {"drjit", "mitsuba"},
    "face": {"drjit", "mitsuba"},
    "outputs": {"drjit", "mitsuba"},
    "export": {"drjit", "mitsuba"},
    "torch": {"drjit", "mitsuba"},
}
"""Third-party packages a room never imports: the config loads with the standard library
only (validation stays fast), only the deformation and the renderer touch the JIT, and
the readers of rendered data sets (exports, the PyTorch dataset) run without either."""


def module_name(path: Path) -> str:
    parts = path.relative_to(PIPELINE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PIPELINE.rglob("*.py"))}


def imports_of(name: str, path: Path, known: set[str]) -> tuple[set[str], set[str]]:
    """``(pipeline modules, third-party roots)`` that ``path`` imports anywhere."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found, roots = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            targets = [f"{base}.{alias.name}" for alias in node.names] + [base]
        for target in targets:
            if target.split(".")[0] != "pipeline":
                roots.add(target.split(".")[0])
                continue
            while target and target not in known:
                target = target.rpartition(".")[0]
            # "pipeline" itself holds only the version; a package's own modules are its
            # contents, not something it depends on.
            if target and target not in (name, "pipeline") and not target.startswith(name + "."):
                found.add(target)
    return found, roots


def graph() -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    mods = modules()
    edges, third = {}, {}
    for name, path in mods.items():
        edges[name], third[name] = imports_of(name, path, set(mods))
    # A package's __init__ runs before any of its modules: importing a module imports it.
    for name in mods:
        parent = name.rpartition(".")[0]
        if parent in mods and parent != "pipeline":
            edges[name].add(parent)
    return edges, third


def room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "pipeline"


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(10_000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def upward_arrows(edges: dict[str, set[str]]) -> list[str]:
    bad = []
    for source, targets in sorted(edges.items()):
        for target in sorted(targets):
            a, b = room(source), room(target)
            if a != b and LEVEL[b] >= LEVEL[a] and not (LEVEL[a] == LEVEL[b] == 0):
                bad.append(f"{source} -> {target}: room {a} may not import room {b}")
    return bad


def test_every_module_lives_in_a_known_room():
    unknown = {room(m) for m in modules() if m != "pipeline"} - set(LEVEL)
    assert not unknown, f"rooms missing from ROOMS: {sorted(unknown)}"


def test_the_import_graph_has_no_cycle():
    found = cycles(graph()[0])
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_rooms_import_only_the_rooms_below():
    bad = upward_arrows(graph()[0])
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("room_name", sorted(FORBIDDEN))
def test_rooms_leave_out_heavy_packages(room_name):
    edges, third = graph()
    members = [m for m in edges if room(m) == room_name]
    bad = {m: sorted(third[m] & FORBIDDEN[room_name]) for m in members}
    bad = {m: b for m, b in bad.items() if b}
    assert not bad, f"{room_name} imports {bad}"


def test_only_the_renderer_imports_mitsuba():
    edges, third = graph()
    users = {m for m in edges if "mitsuba" in third[m]}
    # assets.preview renders the asset builder's self-check images, outside any job.
    allowed = {"pipeline.render.scene", "pipeline.render.render", "pipeline.assets.preview"}
    assert users <= allowed, sorted(users)


def test_a_planted_cycle_is_found():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert upward_arrows({"pipeline.config.x": {"pipeline.face.rig"}})


if __name__ == "__main__":
    e, _ = graph()
    for c in cycles(e):
        print("cycle:", " <-> ".join(c))
    for line in upward_arrows(e):
        print(line)
