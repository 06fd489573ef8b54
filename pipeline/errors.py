"""Exception types, one per failure domain; the CLI maps each to an exit code."""

from __future__ import annotations

import re
from collections.abc import Collection
from typing import Any

EXCERPT_CHARS = 60
"""Longest excerpt of a user's value that an error line repeats."""


def excerpt(value: Any) -> str:
    """``repr(value)`` cut to ``EXCERPT_CHARS``: an error line never repeats a megabyte."""
    text = repr(value)
    return text if len(text) <= EXCERPT_CHARS else text[: EXCERPT_CHARS - 3] + "..."


class MimikaError(Exception):
    """Base of every error Mimika reports to a user as one line."""

    exit_code = 1


class ConfigError(MimikaError):
    """A config problem; the message starts with ``file:line:col: key.path:``.

    Several problems found in one validation pass are joined, one per line, in
    ``problems``; ``str(error)`` is the first one plus a count of the others.
    """

    exit_code = 2
    shown = 50
    """Problems kept; the rest become one line at the first one left out."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems[: self.shown])
        if len(problems) > self.shown:
            position = re.match(r"^(.*?:\d+:\d+): ", problems[self.shown])
            where = position[1] if position else "config"
            more = len(problems) - self.shown
            self.problems.append(f"{where}: {more} more problem(s) not shown")
        first = self.problems[0] if self.problems else "invalid config"
        more = len(problems) - 1
        super().__init__(first + (f" (and {more} more problem(s))" if more > 0 else ""))


class AssetError(MimikaError):
    """The head asset, a zone or a muscle cannot be built from what is on disk."""

    exit_code = 3


class RenderError(MimikaError):
    """Variant selection, the JIT backend or Mitsuba failed."""

    exit_code = 4


class OutputError(MimikaError):
    """Writing results failed: disk full, path outside the output root, job locked."""

    exit_code = 5


class BusyError(OutputError):
    """Another process holds the lock of the job or shard this one would write."""


def exit_code(error: MimikaError, config_files: Collection[str] = ()) -> int:
    """The exit code for ``error``. An ``AssetError`` whose message starts at a position
    in one of ``config_files`` is a config error (2): the rig found that the config
    names what the asset lacks (a vertex group, a landmark) or asks for what it cannot
    build (a zone that selects no vertex, a muscle of zero length), and the config is
    what the user fixes."""
    if isinstance(error, AssetError):
        for name in config_files:
            if re.match(re.escape(name) + r":\d+:\d+: ", str(error)):
                return ConfigError.exit_code
    return error.exit_code
