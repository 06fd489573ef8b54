"""Reading a track file: bounded UTF-8 text, JSON and CSV tables, and the checks and
message pieces every importer shares. Each failure is a ``TrackFileError`` naming the
file and line."""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import excerpt
from pipeline.files import UnreadableText, read_text_bounded
from pipeline.motion.tracks import AU_NUMBERS, TrackFileError

MAX_CSV_BYTES = 1 << 30
"""A CSV is at most 1 GiB (an OpenFace CSV of about four hours of 30 fps video)."""
SHOWN_NAMES = 10
"""Names a warning lists before it says how many more there are."""


def read_text(path: Path, limit: int) -> str:
    """The file as text: at most ``limit`` bytes of UTF-8 without NUL bytes."""
    try:
        return read_text_bounded(path, limit)
    except UnreadableText as exc:
        if exc.problem == "too large":
            raise TrackFileError(f"{path}:1: larger than {limit >> 20} MiB") from None
        if exc.problem == "not UTF-8":
            raise TrackFileError(f"{path}:{exc.line}: not UTF-8 text ({exc.reason})") from None
        if exc.problem == "NUL":
            raise TrackFileError(f"{path}:{exc.line}: NUL byte in the file") from None
        raise TrackFileError(f"{path}:1: cannot read: {exc.reason}") from None


# --------------------------------------------------------------------------- JSON


def line_of(text: str, *names: str) -> int:
    """1-based line of the JSON key path ``names`` in ``text`` (best effort, for messages)."""
    position = 0
    for name in names:
        found = text.find(json.dumps(name), position)
        if found < 0:
            break
        position = found
    return text.count("\n", 0, position) + 1


def read_json(path: Path, warnings: list[str], limit: int) -> tuple[str, Any]:
    """The file's text and its JSON value; a key listed twice in an object is warned."""
    text = read_text(path, limit)

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        seen: dict[str, Any] = {}
        for name, value in items:
            if name in seen:
                warnings.append(f"{short(name)}: listed twice, the last value is used")
            seen[name] = value
        return seen

    try:
        data = json.loads(text, object_pairs_hook=pairs)
    except json.JSONDecodeError as exc:
        raise TrackFileError(f"{path}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
    except RecursionError:  # the C decoder recurses once per nested [ or {
        raise TrackFileError(f"{path}:1: invalid JSON: nested too deeply") from None
    except ValueError:  # Python's limit on integer digits
        raise TrackFileError(f"{path}:1: invalid JSON: an integer of over 4300 digits") from None
    return text, data


def number(value: Any) -> float | None:
    """``value`` as a finite float, or None if it is not a number (bools are not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    if isinstance(value, int) and abs(value) > 2**53:  # float() would overflow or round
        return None
    value = float(value)
    return value if math.isfinite(value) else None


# --------------------------------------------------------------------------- CSV


@dataclass(frozen=True)
class CsvTable:
    """A CSV file's header and data rows, every cell stripped of spaces."""

    header_line: int
    """1-based line of the header (the first non-blank row)."""
    header_text: str
    """The header's line as written (OpenFace's dialect shows in its separators)."""
    names: list[str]
    """Column names, no repeats."""
    rows: list[tuple[int, list[str]]]
    """Each non-blank data row: (1-based line where it starts, its cells)."""

    @property
    def lines(self) -> list[int]:
        """The line of each data row."""
        return [line for line, _ in self.rows]


def _records(path: Path, text: str) -> Iterator[tuple[int, list[str]]]:
    """``(line, stripped cells)`` of each non-blank CSV record; quoted cells may hold
    commas and line breaks."""
    # A cell may be as long as the file (a hostile 1 MB cell must be read and refused as
    # not a number, not as over csv's default 128 kB limit).
    if csv.field_size_limit() < len(text) + 1:
        csv.field_size_limit(len(text) + 1)
    # skipinitialspace: OpenFace 2.0/2.1 separate cells with ", ", so a quote follows a space.
    reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
    start = 1
    try:
        for cells in reader:
            line, start = start, reader.line_num + 1
            if len(cells) > 1 or "".join(cells).strip():
                yield line, [cell.strip() for cell in cells]
    except csv.Error as exc:
        raise TrackFileError(f"{path}:{start}: not a CSV row ({exc})") from None


def header_names(path: Path, text: str) -> list[str]:
    """The column names of the first non-blank row of ``text`` (e.g. a file's first
    bytes), lower-cased; ``[]`` if there is none or it cannot be read."""
    try:
        _, names = next(_records(path, text))
    except (StopIteration, TrackFileError):
        return []
    return [name.lower() for name in names]


def csv_table(path: Path, text: str) -> CsvTable:
    """The header and data rows of a CSV text; a repeated column name, a row with the
    wrong number of cells, and a file without data rows are errors."""
    records = _records(path, text)
    header_line, names = next(records, (0, []))
    if not header_line:
        raise TrackFileError(f"{path}:1: empty file")
    if len(set(names)) != len(names):
        duplicate = next(n for n in names if names.count(n) > 1)
        raise TrackFileError(f"{path}:{header_line}: column {excerpt(duplicate)} appears twice")
    rows = []
    for line, row in records:
        if len(row) != len(names):
            raise TrackFileError(f"{path}:{line}: expected {len(names)} cells, found {len(row)}")
        rows.append((line, row))
    if not rows:
        raise TrackFileError(f"{path}:{header_line}: header but no data rows")
    header_text = next(itertools.islice(io.StringIO(text, newline=""), header_line - 1, None))
    return CsvTable(header_line, header_text, names, rows)


def float_cells(path: Path, names: Sequence[str], line: int, row: Sequence[str]) -> list[float]:
    """The cells of one row as numbers; a cell that is not one is an error naming its column."""
    try:
        return [float(cell) for cell in row]
    except ValueError:
        bad = next(c for c, cell in enumerate(row) if not _is_float(cell))
        raise TrackFileError(
            f"{path}:{line}: column {excerpt(names[bad])}: not a number: {excerpt(row[bad])}"
        ) from None


def _is_float(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def increasing(path: Path, times: np.ndarray, lines: Sequence[int]) -> np.ndarray:
    """Times from the first row; a row not after the one before it is an error."""
    backwards = np.flatnonzero(np.diff(times) <= 0)
    if len(backwards):
        k = int(backwards[0]) + 1
        raise TrackFileError(
            f"{path}:{lines[k]}: time {times[k]:g} s is not after the previous row's"
            f" {times[k - 1]:g} s"
        )
    return times - times[0]


# --------------------------------------------------------------------------- messages, options


def short(name: str) -> str:
    """A name from the file as an error or warning shows it: at most 60 characters."""
    return name if len(name) <= 60 else excerpt(name)


def listed(names: Sequence[str]) -> str:
    """Names for a warning: the first ``SHOWN_NAMES``, then how many more."""
    shown = ", ".join(short(n) for n in names[:SHOWN_NAMES])
    more = len(names) - SHOWN_NAMES
    return shown + (f" (and {more} more)" if more > 0 else "")


def accepted(modelled: Collection[int] | None) -> Collection[int]:
    """The AU numbers to keep: ``modelled``, or every AU number when it is None."""
    return AU_NUMBERS if modelled is None else {int(n) for n in modelled}


def clip_unit(value: float, where: str, warnings: list[str]) -> float:
    """``value`` clipped to [0, 1], with a warning naming ``where`` if it was outside."""
    if 0.0 <= value <= 1.0:
        return value
    warnings.append(f"{where}: {value:g} outside [0, 1], clipped")
    return min(max(value, 0.0), 1.0)


def no_options(kind: str, options: dict[str, Any]) -> None:
    """Options given for another format are a mistake the user should hear about."""
    given = [name for name, value in options.items() if value is not None]
    if given:
        raise ValueError(f"options {', '.join(given)} do not apply to {kind}")
