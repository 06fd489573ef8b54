"""Shared fixtures. Dr.Jit must see a good libLLVM before it is first imported."""

from __future__ import annotations

from pipeline import jit

jit.prepare_llvm()


def pytest_addoption(parser):
    parser.addoption(
        "--update-golden",
        action="store_true",
        help="re-render the golden references in tests/golden/ instead of comparing with them",
    )
