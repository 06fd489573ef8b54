"""Shared fixtures. Dr.Jit must see a good libLLVM before it is first imported."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline import jit

jit.prepare_llvm()

DEMO_CONFIG = Path(__file__).resolve().parents[1] / "configs" / "happiness.yaml"


@pytest.fixture(scope="session")
def head():
    """The real head's rig as every emotion config builds it (``configs/happiness.yaml``),
    built once for the session: its arrays are read-only."""
    from pipeline import config
    from pipeline.face import rig

    return rig.build(config.load(DEMO_CONFIG))


def pytest_addoption(parser):
    parser.addoption(
        "--update-golden",
        action="store_true",
        help="re-render the golden references in tests/golden/ instead of comparing with them",
    )
