"""Shared fixtures. Dr.Jit must see a good libLLVM before it is first imported."""

from __future__ import annotations

from pipeline import jit

jit.prepare_llvm()
