"""The documentation: a short README whose links all resolve, a config reference that
names every key of the schema, and a site that builds with ``mkdocs build --strict`` (a
broken link or anchor, or a page missing from the nav, fails it)."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys

from helpers import REPO

from pipeline import config

README = REPO / "README.md"
README_MAX_LINES = 150
LINK = re.compile(r"\]\(([^)\s]+)\)")
"""The target of a Markdown link or image: ``[text](target)``, ``![alt](target)``."""


def reference_module():
    """``docs/gen_config_reference.py``, the MkDocs hook that makes the config page."""
    path = REPO / "docs" / "gen_config_reference.py"
    spec = importlib.util.spec_from_file_location("gen_config_reference", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


def key_paths(node: dict, key: str = "") -> list[str]:
    """Every key path below ``node`` as the reference writes it (``a.<name>.b``, ``a[].b``)."""
    out = [key] if key else []
    for branch in [node, *node.get("anyOf", [])]:
        for name, child in branch.get("properties", {}).items():
            out += key_paths(child, f"{key}.{name}" if key else name)
        if isinstance(branch.get("additionalProperties"), dict):
            out += key_paths(branch["additionalProperties"], f"{key}.<name>")
        if isinstance(branch.get("items"), dict) and "properties" in branch["items"]:
            out += key_paths(branch["items"], f"{key}[]")
    return out


def test_readme_is_at_most_150_lines():
    lines = len(README.read_text().splitlines())
    assert lines <= README_MAX_LINES, f"README.md has {lines} lines (at most {README_MAX_LINES})"


def test_readme_links_and_images_exist():
    targets = LINK.findall(README.read_text())
    assert targets
    missing = [
        target
        for target in targets
        if not re.match(r"[a-z]+:", target)
        and not target.startswith("#")
        and not (REPO / target.split("#")[0]).exists()
    ]
    assert not missing, f"README.md links to missing files: {missing}"


def test_config_reference_names_every_schema_key():
    schema = config.json_schema()
    page = reference_module().page(schema)
    absent = [path for path in key_paths(schema) if f"| `{path}` |" not in page]
    assert not absent, f"keys missing from the config reference: {absent}"


def test_site_builds_strictly(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=REPO,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    page = (tmp_path / "config" / "index.html").read_text()
    assert "<code>render.spp</code>" in page  # the hook added the generated reference
