"""Stage boundaries (STYLE.md): each module imports only what its row allows."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PIPELINE = Path(__file__).resolve().parents[1] / "pipeline"
FORBIDDEN = {
    "config": {"numpy", "drjit", "mitsuba"},
    "conventions": {"drjit", "mitsuba"},
    "errors": {"numpy", "drjit", "mitsuba"},
    "timeline": {"drjit", "mitsuba"},
    "rig": {"drjit", "mitsuba"},
    "deform": {"mitsuba"},
    "outputs": {"drjit", "mitsuba"},
}


def imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            roots |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("module", sorted(FORBIDDEN))
def test_module_imports_respect_layers(module):
    bad = imported_roots(PIPELINE / f"{module}.py") & FORBIDDEN[module]
    assert not bad, f"pipeline/{module}.py imports {sorted(bad)}"


def test_only_scene_and_render_import_mitsuba():
    users = {p.stem for p in PIPELINE.glob("*.py") if "mitsuba" in imported_roots(p)}
    assert users <= {"scene", "render"}
