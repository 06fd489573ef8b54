"""``Checker``: checks values against their ``Spec`` and collects every problem of one
config, each as ``file:line:col: key.path: message``."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from pipeline.config.loader import resolve
from pipeline.config.messages import KeyPath, Mark, hint, kind, where
from pipeline.config.spec import MAX_NAME_CHARS, Spec, keys_of
from pipeline.errors import excerpt

MAX_MAGNITUDE = 10**15
"""Largest magnitude any number field takes, checked before its range: a float keeps
such an integer exactly, and a 400-digit integer never reaches ``float()``."""
MAX_PROBLEM_CHARS = 400
"""A longer message is cut (the value it quotes is already cut to 60 characters)."""
ORDERS = {
    "strict": (lambda lo, hi: lo < hi, "min {lo} must be below max {hi}"),
    "loose": (lambda lo, hi: lo <= hi, "lo {lo} must not exceed hi {hi}"),
}
"""A pair's ``order``: the test its two values pass, and the problem when they do not."""


CHECKED = ("number", "integer", "choice", "bool", "name", "list")
"""The kinds ``Checker.check`` checks; a section's code checks the others."""


class Checker:
    """Collects every problem of one config, each with its position."""

    def __init__(self, source: str, marks: dict[KeyPath, Mark]):
        self.source = source
        self.marks = marks
        self.problems: list[str] = []

    def fail(self, path: KeyPath, message: str) -> None:
        """Record a problem of the value at ``path``."""
        if len(message) > MAX_PROBLEM_CHARS:
            message = message[: MAX_PROBLEM_CHARS - 3] + "..."
        self.problems.append(f"{where(self.source, self.marks, path)}: {message}")

    def where(self, path: KeyPath) -> str:
        """``file:line:col: key.path`` of ``path``, for records that report later."""
        return where(self.source, self.marks, path)

    def folder(self, path: KeyPath, default: Path) -> Path:
        """Folder of the file that wrote ``path``: relative paths there are relative to it."""
        mark = self.marks.get(path)
        return Path(mark[0]).resolve().parent if mark else default

    def mapping(
        self, value: Any, path: KeyPath, allowed: tuple[str, ...] | None = None
    ) -> dict[str, Any]:
        """``value`` if it is a mapping (None: empty) whose keys are all ``allowed``
        (None: any key, for named entries such as zones), else ``{}`` and a problem."""
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.fail(path, f"expected a mapping, got {kind(value)}")
            return {}
        if allowed is None:
            return value
        for key in value:
            if key not in allowed:
                listed = ", ".join(allowed[:12]) + (", ..." if len(allowed) > 12 else "") or "none"
                extra = hint(key, allowed) or f" (allowed: {listed})"
                self.fail(path + (key,), f"unknown key {excerpt(key)}{extra}")
        return value

    def section(self, spec: Spec, value: Any, path: KeyPath) -> dict[str, Any]:
        """``value`` as a mapping of ``spec``'s keys (see ``mapping``)."""
        return self.mapping(value, path, keys_of(spec))

    def get(self, section: Spec, values: dict[str, Any], key: str, path: KeyPath) -> Any:
        """``values[key]``, or the declared default, checked against ``section``'s field."""
        spec = (section.fields or {})[key]
        return self.check(spec, values.get(key, spec.default), path + (key,))

    def attrs(self, section: Spec, values: dict[str, Any], path: KeyPath) -> dict[str, Any]:
        """Record field -> checked value of every key of ``section`` that fills one and
        is written or has a default; a key that fails is left out (its problem kept)."""
        out = {}
        for key, spec in (section.fields or {}).items():
            written = key in values or spec.default is not None
            if spec.attr and spec.kind in CHECKED and written:
                value = self.check(spec, values.get(key, spec.default), path + (key,))
                if value is not None:
                    out[spec.attr] = value
        return out

    def check(self, spec: Spec, value: Any, path: KeyPath) -> Any:
        """``value`` if it satisfies ``spec`` (number, integer, choice, bool, name or a
        list of them), else None and a problem. Numbers come back as float, integers
        as int and lists as tuples. Other kinds are checked by their section's code."""
        if spec.kind in ("number", "integer"):
            number = self.number(value, path, spec.lo, spec.hi, integer=spec.kind == "integer")
            return None if number is None else (int if spec.kind == "integer" else float)(number)
        if spec.kind == "choice":
            return self.choice(value, path, spec.options)
        if spec.kind == "name":
            return self.name(value, path)
        if spec.kind == "bool":
            if isinstance(value, bool):
                return value
            self.fail(path, spec.message)
            return None
        if spec.kind == "list":
            return self.items(spec, value, path)
        raise ValueError(f"a '{spec.kind}' spec is checked by its section's code")

    def shape(self, spec: Spec, value: Any, path: KeyPath) -> bool:
        """Whether ``value`` is a list of the length a list ``spec`` allows (else a problem)."""
        ok = isinstance(value, list | tuple) and (
            len(value) == spec.length if spec.length is not None else len(value) >= (spec.lo or 0)
        )
        if not ok:
            self.fail(path, spec.message.format(got=kind(value)))
        return ok

    def items(self, spec: Spec, value: Any, path: KeyPath) -> tuple[Any, ...] | None:
        """A list ``spec``'s value checked: its shape, every item and a pair's order."""
        if not self.shape(spec, value, path):
            return None
        raw = [self.check(spec.item, v, path + (i,)) for i, v in enumerate(value)]  # type: ignore[arg-type]
        if any(v is None for v in raw):
            return None
        if spec.order:
            in_order, message = ORDERS[spec.order]
            lo, hi = value
            if not in_order(*raw):
                self.fail(path, message.format(lo=lo, hi=hi))
                return None
        return tuple(raw)

    def declared(self, spec: Spec, value: Any, path: KeyPath) -> bool:
        """Whether ``value`` satisfies its declaration alone, as the JSON Schema reads it
        (kinds, ranges, keys, list shapes, name patterns), with a problem where it does
        not. The rules across keys are the sections' code."""
        if spec.kind in CHECKED and (spec.kind != "list" or spec.item.kind in CHECKED):  # type: ignore[union-attr]
            return self.check(spec, value, path) is not None
        if spec.kind == "list":
            return self.shape(spec, value, path) and all(
                [self.declared(spec.item, v, path + (i,)) for i, v in enumerate(value)]  # type: ignore[arg-type]
            )
        if spec.kind in ("section", "entries"):
            return self._declared_mapping(spec, value, path)
        if spec.kind == "any_of":
            return self._declared_any(spec, value, path)
        same = type(value) is type(spec.default) and value == spec.default
        if spec.kind == "const" and not same:
            self.fail(path, f"expected {excerpt(spec.default)}, got {kind(value)}")
            return False
        if spec.kind == "text" and not (
            isinstance(value, str) and (not spec.pattern or re.search(spec.pattern, value))
        ):
            self.fail(path, f"expected {spec.doc or 'text'}, got {excerpt(value)}")
            return False
        return True

    def _declared_mapping(self, spec: Spec, value: Any, path: KeyPath) -> bool:
        """A section's or named entries' value against its declaration (null: empty)."""
        n_problems = len(self.problems)
        allowed = keys_of(spec) if spec.kind == "section" else None
        items = self.mapping(value, path, allowed)
        for key, item in items.items():
            if spec.kind == "section":
                if key in allowed:  # type: ignore[operator]
                    self.declared((spec.fields or {})[key], item, path + (key,))
                continue
            if spec.pattern and not re.search(spec.pattern, str(key)):
                self.fail(path + (key,), f"{excerpt(key)} is not a valid name here")
            else:
                self.declared(spec.item, item, path + (key,))  # type: ignore[arg-type]
        return len(self.problems) == n_problems and (value is None or isinstance(value, dict))

    def _declared_any(self, spec: Spec, value: Any, path: KeyPath) -> bool:
        """A value that one of ``spec``'s options must take: a mapping is checked as the
        section option (its problems named); anything else must fit one option."""
        sections = [o for o in spec.options if o.kind == "section"]
        if isinstance(value, dict) and sections:
            return self.declared(sections[0], value, path)
        for option in spec.options:
            trial = Checker(self.source, self.marks)
            if trial.declared(option, value, path):
                return True
        self.fail(path, f"expected {spec.doc or 'another value'}, got {excerpt(value)}")
        return False

    def number(
        self,
        value: Any,
        path: KeyPath,
        lo: float | None = None,
        hi: float | None = None,
        integer: bool = False,
    ) -> float | int | None:
        """``value`` as written if it is a finite number in ``[lo, hi]``, else None."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(
                path, f"expected {'an integer' if integer else 'a number'}, got {kind(value)}"
            )
            return None
        if integer and not isinstance(value, int):
            self.fail(path, f"expected an integer, got {excerpt(value)}")
            return None
        # abs() first: math.isfinite() would overflow on a 400-digit integer.
        if not abs(value) <= MAX_MAGNITUDE:  # also false for NaN
            self.fail(path, f"expected a finite number within +-1e15, got {excerpt(value)}")
            return None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            self.fail(path, f"{excerpt(value)} is out of range [{lo}, {hi}]")
            return None
        return value

    def choice(self, value: Any, path: KeyPath, options: tuple[str, ...]) -> str | None:
        """``value`` if it is one of ``options``, else None and a close-match hint."""
        if not isinstance(value, str) or value not in options:
            close = hint(value, options)
            self.fail(path, f"{excerpt(value)} is not one of {', '.join(options)}{close}")
            return None
        return value

    def name(self, value: Any, path: KeyPath) -> str | None:
        """``value`` if it can be a file name (see ``MAX_NAME_CHARS``), else None."""
        # Names become file and folder names: no separators, and no leading dot (".." or
        # a hidden file).
        ok = (
            isinstance(value, str)
            and 0 < len(value) <= MAX_NAME_CHARS
            and not value.startswith(".")
            and all(c.isascii() and (c.isalnum() or c in "_-.") for c in value)
        )
        if not ok:
            self.fail(
                path,
                f"expected a name of at most {MAX_NAME_CHARS} letters, digits, '_', '-', '.' "
                f"(not first), got {excerpt(value)}",
            )
            return None
        return value

    def path(self, value: Any, path: KeyPath, base: Path, folder: bool = False) -> Path | None:
        """``value`` as an absolute path (a relative one starts at ``base``), or
        None and a problem: not text, a NUL byte, a symlink loop, a name longer than the
        file system takes, or (``folder=True``) an existing file where a folder belongs."""
        if not isinstance(value, str) or not value:
            self.fail(path, f"expected a path, got {kind(value)}")
            return None
        try:
            if "\0" in value:
                raise ValueError("a NUL byte in the path")
            resolved = resolve(base / value)
            too_long = [p for p in resolved.parts if len(os.fsencode(p)) > 255]
            if too_long or len(os.fsencode(str(resolved))) > 4095:
                raise ValueError("a file or folder name is longer than 255 bytes")
            if folder and resolved.exists() and not resolved.is_dir():
                raise ValueError(f"{excerpt(str(resolved))} is a file, not a folder")
        except (OSError, ValueError) as exc:
            self.fail(path, f"cannot use {excerpt(value)} as a path: {exc}")
            return None
        return resolved


def is_file(path: Path) -> bool:
    """``path.is_file()``, false instead of an error for a name the system refuses."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def exists(path: Path) -> bool:
    """``path.exists()``, false instead of an error for a name the system refuses."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False
