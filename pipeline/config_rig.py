"""The ``mechanisms:`` section of a job config: muscles, jaw and eyelids.

Parsed with the same checker as the rest of ``config.py`` (positions in every
message); no numpy here either. Each mechanism contributes contraction channels
(``channel_names``) that poses and keyframes may set, next to the zones.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class MechanismsConfig:
    """Validated ``mechanisms:`` section (empty: zones only)."""


def parse(ck: Any, value: Any, path: tuple) -> MechanismsConfig:
    """Validate the section at ``path`` with checker ``ck`` (``config._Checker``)."""
    ck.mapping(value, path, ())
    return MechanismsConfig()


def channel_names(mechanisms: MechanismsConfig) -> tuple[str, ...]:
    """Contraction channels the mechanisms add, in a fixed order."""
    return ()
