"""Expression sources from other tools -> ``AUTrack``: AU intensities over time.

Each importer reads one file and returns an ``AUTrack``: ``times (N,)`` seconds,
AU ``keys (A,)`` and ``values (N, A)`` intensities in [0, 1], plus the warnings it
collected. ``resample`` turns a track into per-frame AU values ``(T, A)`` at the
frame times from ``timeline.frame_times``. Nothing here knows the rig: the caller
passes ``modelled`` (the AU numbers the rig can show) and gets a warning for every
key it had to drop, never an exception. Only a file that cannot be read as its
format at all raises ``TrackFileError`` (a ``ValueError``) as ``path:line: reason``.

AU keys
    ``"12"`` bilateral, ``"L12"`` / ``"R12"`` one side (the subject's left/right,
    +X / -X in head space, see ``conventions.py``), head and gaze AUs ``"51"`` ...
    ``"64"``. A bilateral key and a sided key of one AU are kept apart; the consumer
    decides how they combine. Keys are ordered by AU number, then ``""``, ``L``, ``R``.

Formats (selected by file suffix in ``IMPORTERS``)::

    expression: {from: poses/smile.facs}          # FACSHuman pose, load_facs
    expression: {from: clips/blink.fani, clip_seconds: 2.0}   # load_fani
    expression: {from: video_openface.csv, head_pose: true}   # load_openface_csv
    expression: {from: take.csv, options: {head_pose: true}}  # Live Link Face, load_live_link_csv
    expression: {from: scores.csv}                            # MediaPipe, load_mediapipe_csv
    expression: {from: result.json}                           # MediaPipe, load_mediapipe_json

A ``.csv`` is read by its header (``load_csv``). ARKit / MediaPipe blendshape names map
to AU keys by ``pipeline.motion.arkit``'s table.

FACSHuman target names (``.facs`` and ``.fani`` keys) map to AU keys like this:

    ========================  ===================================================
    ``12``, ``L12``, ``R43``  that AU, bilateral or sided
    ``4_a``, ``12_b``         an alternative shape (one-letter suffix): its base AU
    ``26_tongue_out``         a descriptive variant: its base AU, and a warning that
                              the extra (``tongue_out``) is not modelled
    AU not in ``modelled``    ``"<name>: not modelled, ignored"``
    anything else             ``"<name>: unknown target name, ignored"``
    ========================  ===================================================

When several targets land on one key (``12`` with ``12_a``, or ``4_a`` with
``4_b``) the key takes their maximum, with a warning naming them: the alternatives
are different shapes of one muscle action, and the rig has only one.
"""

from __future__ import annotations

import json
import math
import re
import stat
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import MimikaError, excerpt
from pipeline.motion import arkit

AU_NUMBERS = range(1, 65)
"""AU numbers an importer accepts when the caller gives no ``modelled`` set."""

_SIDE_ORDER = {"": 0, "L": 1, "R": 2}
_KEY = re.compile(r"^(?P<side>[LR]?)(?P<number>[1-9][0-9]?)$")
_TARGET = re.compile(r"^(?P<side>[LR]?)(?P<number>[0-9]+)(?:_(?P<suffix>\w+))?$")
_OPENFACE_AU = re.compile(r"^AU(?P<number>[0-9]+)_(?P<kind>[rc])$")
_STEP_ATOL = 1e-12
MAX_JSON_BYTES = 16 << 20
"""A .facs or .fani file is at most 16 MiB (FACSHuman writes a few kB)."""
MAX_CSV_BYTES = 1 << 30
"""An OpenFace CSV is at most 1 GiB (about four hours of 30 fps video)."""
MAX_FANI_EVENTS = 500
"""Most events a .fani may hold: the exact merge costs events x breakpoints."""


class TrackFileError(MimikaError, ValueError):
    """A source file cannot be parsed; the message starts with ``path:line:``."""

    exit_code = 2


@dataclass(frozen=True)
class AUTrack:
    """AU intensities over time, as read from one source file.

    Parameters
    ----------
    times : (N,) float64
        Seconds from the start of the source, non-decreasing, N >= 1. A time may
        appear twice in a row: that is a step, the first row is the value just
        before that time and the second the value from that time on.
    keys : (A,) str
        Normalised AU keys (``"12"``, ``"L12"``, ``"R12"``, ``"51"``), no repeats.
    values : (N, A) float32
        Intensities in [0, 1]; linear in time between consecutive rows.
    warnings : tuple of str
        Everything the importer dropped, merged, guessed or clipped, one line each.
    source : str
        Format and path, for logs and the manifest.
    """

    times: np.ndarray
    keys: tuple[str, ...]
    values: np.ndarray
    warnings: tuple[str, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        times = np.array(self.times, dtype=np.float64)
        values = np.array(self.values, dtype=np.float32)
        keys = tuple(self.keys)
        if times.ndim != 1 or len(times) < 1:
            raise ValueError(f"AUTrack.times must be (N,) with N >= 1, got {times.shape}")
        if values.shape != (len(times), len(keys)):
            raise ValueError(
                f"AUTrack.values must be (N, A) = {(len(times), len(keys))}, got {values.shape}"
            )
        if not np.all(np.isfinite(times)):
            raise ValueError("AUTrack.times must be finite")
        steps = np.diff(times)
        if np.any(steps < 0):
            raise ValueError("AUTrack.times must be non-decreasing")
        # A step is two rows at one time; a third row there, or a step on the first
        # row (no "before" exists), would make resampling ambiguous.
        repeated = steps == 0
        if np.any(repeated[1:] & repeated[:-1]) or (len(repeated) > 0 and repeated[0]):
            raise ValueError("AUTrack.times may repeat a time once, and not at the start")
        if not np.all((values >= 0.0) & (values <= 1.0)):
            raise ValueError("AUTrack.values must lie in [0, 1]")
        for key in keys:
            parse_key(key)
        if len(set(keys)) != len(keys):
            raise ValueError(f"AUTrack.keys repeat: {keys}")
        values += np.float32(0.0)  # -0.0 (clipped tracker noise) prints as 0
        times.flags.writeable = False
        values.flags.writeable = False
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "keys", keys)
        object.__setattr__(self, "warnings", tuple(self.warnings))

    def column(self, key: str) -> np.ndarray:
        """The ``(N,) float32`` intensities of one key."""
        return self.values[:, self.keys.index(key)]


def au_key(number: int, side: str = "") -> str:
    """The normalised key of AU ``number`` on ``side`` (``""``, ``"L"`` or ``"R"``)."""
    key = f"{side}{int(number)}"
    parse_key(key)
    return key


def parse_key(key: str) -> tuple[int, str]:
    """``"L12"`` -> ``(12, "L")``; raises ``ValueError`` on anything not a normalised key."""
    match = _KEY.match(key)
    if match is None or int(match["number"]) not in AU_NUMBERS:
        raise ValueError(f"not an AU key: {key!r} (expected e.g. '12', 'L12', 'R12', '51')")
    return int(match["number"]), match["side"]


def _key_order(key: str) -> tuple[int, int]:
    number, side = parse_key(key)
    return number, _SIDE_ORDER[side]


def resample(track: AUTrack, frame_times: np.ndarray) -> np.ndarray:
    """Intensities at ``frame_times``, linear between track rows, ends held.

    At a step (a time listed twice) the value from that time on is taken.

    Parameters
    ----------
    track : AUTrack
        The source track.
    frame_times : (T,) float64
        Seconds, e.g. ``timeline.frame_times(n_frames, fps)``.

    Returns
    -------
    (T, A) float32
        ``A = len(track.keys)``, values in [0, 1].
    """
    query = np.asarray(frame_times, dtype=np.float64)
    if query.ndim != 1:
        raise ValueError(f"frame_times must be (T,), got {query.shape}")
    values = track.values.astype(np.float64)
    if len(track.times) == 1:
        return np.repeat(values, len(query), axis=0).astype(np.float32)
    times = track.times
    # side="right" picks the segment that starts at a step's second row, so a frame
    # exactly on a step sees the new value (np.interp leaves ties unspecified).
    upper = np.clip(np.searchsorted(times, query, side="right"), 1, len(times) - 1)
    lower = upper - 1
    span = times[upper] - times[lower]
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = np.where(span > 0, (query - times[lower]) / span, 1.0)
    fraction = np.clip(fraction, 0.0, 1.0)[:, None]
    out = values[lower] + fraction * (values[upper] - values[lower])
    return np.clip(out, 0.0, 1.0).astype(np.float32)


# --------------------------------------------------------------------------- shared


def _read_text(path: Path, limit: int) -> str:
    """The file as text: at most ``limit`` bytes of UTF-8 without NUL bytes."""
    try:
        if not stat.S_ISREG(path.stat().st_mode):  # a FIFO or a device would block or never end
            raise OSError(0, "not a regular file")
        with path.open("rb") as stream:
            raw = stream.read(limit + 1)
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        reason = getattr(exc, "strerror", None) or exc
        raise TrackFileError(f"{path}:1: cannot read: {reason}") from None
    if len(raw) > limit:
        raise TrackFileError(f"{path}:1: larger than {limit >> 20} MiB")
    try:
        # utf-8-sig: files saved by Windows tools often start with a byte-order mark.
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise TrackFileError(f"{path}:{line}: not UTF-8 text ({exc.reason})") from None
    if "\0" in text:
        line = text.count("\n", 0, text.index("\0")) + 1
        raise TrackFileError(f"{path}:{line}: NUL byte in the file")
    return text


def _line_of(text: str, *names: str) -> int:
    """1-based line of the JSON key path ``names`` in ``text`` (best effort, for messages)."""
    position = 0
    for name in names:
        found = text.find(json.dumps(name), position)
        if found < 0:
            break
        position = found
    return text.count("\n", 0, position) + 1


def _read_json_object(path: Path, warnings: list[str]) -> tuple[str, dict[str, Any]]:
    text, data = _read_json(path, warnings, MAX_JSON_BYTES)
    if not isinstance(data, dict):
        raise TrackFileError(f"{path}:1: expected a JSON object, found {type(data).__name__}")
    return text, data


def _read_json(path: Path, warnings: list[str], limit: int) -> tuple[str, Any]:
    """The file's text and its JSON value; a key listed twice in an object is warned."""
    text = _read_text(path, limit)

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        seen: dict[str, Any] = {}
        for name, value in items:
            if name in seen:
                warnings.append(f"{_short(name)}: listed twice, the last value is used")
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


def _number(value: Any) -> float | None:
    """``value`` as a finite float, or None if it is not a number (bools are not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    if isinstance(value, int) and abs(value) > 2**53:  # float() would overflow or round
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _short(name: str) -> str:
    """A name from the file as an error or warning shows it: at most 60 characters."""
    return name if len(name) <= 60 else excerpt(name)


def _accepted(modelled: Collection[int] | None) -> Collection[int]:
    return AU_NUMBERS if modelled is None else {int(n) for n in modelled}


def _target_key(name: str, accepted: Collection[int], warnings: list[str]) -> str | None:
    """The AU key a FACSHuman target name stands for, or None (with a warning)."""
    match = _TARGET.match(name) if len(name) <= 60 else None
    if match is None:
        warnings.append(f"{_short(name)}: unknown target name, ignored")
        return None
    number, suffix = int(match["number"]), match["suffix"]
    if number not in AU_NUMBERS:
        warnings.append(f"{name}: AU{number} is not a FACS AU number (1-64), ignored")
        return None
    if number not in accepted:
        warnings.append(f"{name}: not modelled, ignored")
        return None
    # A one-letter suffix is an alternative shape of the same AU; merging is reported
    # by the caller once it knows whether several targets meet on one key.
    if suffix is not None and not (len(suffix) == 1 and suffix.isalpha()):
        warnings.append(f"{name}: taken as AU{number}; {suffix!r} is not modelled")
    return au_key(number, match["side"])


def _group_targets(
    names: Sequence[str], accepted: Collection[int], warnings: list[str]
) -> dict[str, list[int]]:
    """``key -> indices into names``, ordered by key; merges are reported in ``warnings``."""
    groups: dict[str, list[int]] = {}
    for index, name in enumerate(names):
        key = _target_key(name, accepted, warnings)
        if key is not None:
            groups.setdefault(key, []).append(index)
    for key, members in groups.items():
        if len(members) > 1:
            merged = ", ".join(names[i] for i in members)
            warnings.append(f"{merged}: alternatives merged into key {key!r} (maximum)")
    return {key: groups[key] for key in sorted(groups, key=_key_order)}


def _clip_unit(value: float, where: str, warnings: list[str]) -> float:
    if 0.0 <= value <= 1.0:
        return value
    warnings.append(f"{where}: {value:g} outside [0, 1], clipped")
    return min(max(value, 0.0), 1.0)


# --------------------------------------------------------------------------- FACSHuman


def load_facs(path: str | Path, modelled: Collection[int] | None = None) -> AUTrack:
    """A FACSHuman ``.facs`` pose: ``{target_name: weight}`` as a one-row track at t = 0.

    Parameters
    ----------
    path : str or Path
        The ``.facs`` file (a flat JSON object, weights in [0, 1]).
    modelled : collection of int, optional
        AU numbers the rig models; None accepts every AU number 1-64.

    Returns
    -------
    AUTrack
        ``times (1,) = [0.0]``, ``values (1, A)``; target names mapped as in the
        module docstring, out-of-range weights clipped (with a warning).
    """
    path = Path(path)
    warnings: list[str] = []
    text, data = _read_json_object(path, warnings)
    names = list(data)
    weights = np.zeros(len(names))
    for i, name in enumerate(names):
        weight = _number(data[name])
        if weight is None:
            line = _line_of(text, name)
            raise TrackFileError(
                f"{path}:{line}: {_short(name)}: weight must be a number, got {excerpt(data[name])}"
            )
        weights[i] = weight
    groups = _group_targets(names, _accepted(modelled), warnings)
    row = [max(_clip_unit(weights[i], names[i], warnings) for i in g) for g in groups.values()]
    if not groups:
        warnings.append("no modelled targets: the pose is neutral")
    return AUTrack(
        times=np.zeros(1),
        keys=tuple(groups),
        values=np.array([row], dtype=np.float32).reshape(1, len(groups)),
        warnings=tuple(warnings),
        source=f"FACSHuman .facs {path}",
    )


_FANI_FIELDS = (
    "image_start",
    "apex_start",
    "apex_stop",
    "image_stop",
    "intensity_start",
    "apex_intensity_start",
    "apex_intensity_stop",
    "intensity_stop",
)


@dataclass(frozen=True)
class _Event:
    """One ``.fani`` event as its four (time s, intensity) corners, times non-decreasing."""

    times: np.ndarray  # (4,) float64 seconds: start, apex start, apex stop, stop
    levels: np.ndarray  # (4,) float64 intensities at those times


_GRID_BLOCK = 256
"""Grid times evaluated at once by ``_active_mean`` (bounds its memory to block x events)."""


def _active_mean(events: list[_Event], grid: np.ndarray, clip_end: float, side: str) -> np.ndarray:
    """``(G,)`` mean, over the events active at each grid time, of their value there; 0
    where none is. ``side="right"``: the value from that time on, events active on
    ``[start, stop)`` (the stop closed only at the clip end, so the last value is held);
    ``"left"``: the value just before it, events active on ``(start, stop]``."""
    out = np.zeros(len(grid))
    if not events:
        return out
    times = np.array([e.times for e in events])  # (E, 4)
    levels = np.array([e.levels for e in events])
    index = np.arange(len(events))[None, :]
    start, stop = times[None, :, 0], times[None, :, 3]
    for lo in range(0, len(grid), _GRID_BLOCK):
        t = grid[lo : lo + _GRID_BLOCK, None]  # (g, 1)
        if side == "right":
            active = ((start <= t) & (t < stop)) | ((t == stop) & (stop == clip_end))
            segment = (times[None] <= t[..., None]).sum(-1) - 1
        else:
            active = (start < t) & (t <= stop)
            segment = (times[None] < t[..., None]).sum(-1) - 1
        segment = np.clip(segment, 0, 2)  # inactive events may give -1 or 3: masked below
        t0, t1 = times[index, segment], times[index, segment + 1]
        v0, v1 = levels[index, segment], levels[index, segment + 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            value = np.where(t1 <= t0, v1, v0 + (t - t0) / (t1 - t0) * (v1 - v0))
        count = active.sum(axis=1)
        total = np.where(active, value, 0.0).sum(axis=1)
        out[lo : lo + _GRID_BLOCK] = np.where(count > 0, total / np.maximum(count, 1), 0.0)
    return out


def _parse_event(
    path: Path,
    text: str,
    name: str,
    event_id: str,
    event: Any,
    clip_seconds: float,
    warnings: list[str],
) -> _Event:

    def where() -> str:  # found only for an error: a search of the whole text
        return f"{path}:{_line_of(text, name, event_id)}: {name}.{_short(event_id)}"

    if not isinstance(event, dict):
        raise TrackFileError(f"{where()}: expected an object, found {type(event).__name__}")
    missing = [f for f in _FANI_FIELDS if f not in event]
    if missing:
        raise TrackFileError(f"{where()}: missing {', '.join(missing)}")
    numbers: dict[str, float] = {}
    for field_name in _FANI_FIELDS:
        value = _number(event[field_name])
        if value is None:
            raise TrackFileError(
                f"{where()}.{field_name}: must be a number, got {excerpt(event[field_name])}"
            )
        numbers[field_name] = value
    fractions = [numbers[f] for f in _FANI_FIELDS[:4]]
    if not 0.0 <= fractions[0] <= fractions[1] <= fractions[2] <= fractions[3] <= 1.0:
        raise TrackFileError(
            f"{where()}: need 0 <= image_start <= apex_start <= apex_stop <= image_stop <= 1,"
            f" got {fractions}"
        )
    if fractions[0] == fractions[3]:
        raise TrackFileError(f"{where()}: image_start equals image_stop (empty event)")
    levels = [
        _clip_unit(numbers[f], f"{name}.{_short(event_id)}.{f}", warnings) for f in _FANI_FIELDS[4:]
    ]
    return _Event(np.array(fractions) * clip_seconds, np.array(levels))


def _upper_envelope(
    times: np.ndarray, raw: np.ndarray, groups: Sequence[Sequence[int]]
) -> tuple[np.ndarray, np.ndarray]:
    """Merge raw columns by maximum per group, exactly: kinks where curves cross are added.

    Parameters
    ----------
    times : (N,) float64
        Row times (steps allowed); every column is linear between rows.
    raw : (N, R) float64
        The raw columns.
    groups : (A,) sequence of column-index lists
        The raw columns of each output key.

    Returns
    -------
    times : (N',) float64
    values : (N', A) float64
    """
    out_times, out_rows = [times[0]], [raw[0]]
    for i in range(len(times) - 1):
        t0, t1 = times[i], times[i + 1]
        if t1 > t0:
            crossings = set()
            for members in groups:
                for a in members:
                    for b in members:
                        d0, d1 = raw[i, a] - raw[i, b], raw[i + 1, a] - raw[i + 1, b]
                        if a < b and d0 * d1 < 0:
                            crossings.add(t0 + (t1 - t0) * d0 / (d0 - d1))
            for t in sorted(crossings):
                out_times.append(t)
                out_rows.append(raw[i] + (t - t0) / (t1 - t0) * (raw[i + 1] - raw[i]))
        out_times.append(t1)
        out_rows.append(raw[i + 1])
    rows = np.array(out_rows)
    if not groups:  # nothing the rig models: a neutral track
        return np.array(out_times), np.zeros((len(out_times), 0))
    values = np.stack([rows[:, list(m)].max(axis=1) for m in groups], axis=1)
    return np.array(out_times), values.reshape(len(out_times), len(groups))


def load_fani(
    path: str | Path, clip_seconds: float, modelled: Collection[int] | None = None
) -> AUTrack:
    """A FACSHuman ``.fani`` animation as an exact piecewise-linear track.

    The file is ``{target_name: {event_id: {image_start, apex_start, apex_stop,
    image_stop, intensity_start, apex_intensity_start, apex_intensity_stop,
    intensity_stop}}}`` with times as fractions of the clip. An event's value runs
    linearly through (image_start, intensity_start), (apex_start,
    apex_intensity_start), (apex_stop, apex_intensity_stop) and (image_stop,
    intensity_stop); it is 0 outside ``[image_start, image_stop)`` (the stop is
    closed only at the clip end). Where events of one target overlap, the target's
    value is the **average over the events active at that time** (so an event that
    starts at 0 halves an ongoing one: a visible step, kept exact as a repeated
    time). Targets are then mapped to AU keys as in the module docstring.

    Parameters
    ----------
    path : str or Path
        The ``.fani`` file.
    clip_seconds : float
        Length of the clip in seconds; fraction 1.0 is this time.
    modelled : collection of int, optional
        AU numbers the rig models; None accepts every AU number 1-64.

    Returns
    -------
    AUTrack
        Rows at 0, ``clip_seconds`` and every event corner and crossing of merged
        alternatives, so linear interpolation between rows reproduces the curves.
    """
    path = Path(path)
    if not clip_seconds > 0:
        raise ValueError(f"clip_seconds must be > 0, got {clip_seconds}")
    warnings: list[str] = []
    text, data = _read_json_object(path, warnings)
    names = list(data)
    groups = _group_targets(names, _accepted(modelled), warnings)
    # Only mapped targets are parsed: an ignored key never stops the import.
    kept = sorted({i for members in groups.values() for i in members})
    n_events = sum(len(data[names[i]]) for i in kept if isinstance(data[names[i]], dict))
    if n_events > MAX_FANI_EVENTS:
        raise TrackFileError(f"{path}:1: {n_events} events; at most {MAX_FANI_EVENTS}")
    events: dict[int, list[_Event]] = {}
    for i in kept:
        name = names[i]
        if not isinstance(data[name], dict):
            line = _line_of(text, name)
            raise TrackFileError(
                f"{path}:{line}: {name}: expected an object of events,"
                f" found {type(data[name]).__name__}"
            )
        events[i] = [
            _parse_event(path, text, name, str(event_id), event, clip_seconds, warnings)
            for event_id, event in data[name].items()
        ]
    breakpoints = {0.0, float(clip_seconds)}
    for evs in events.values():
        for event in evs:
            breakpoints.update(float(t) for t in event.times)
    grid = sorted(breakpoints)

    times_grid = np.array(grid, dtype=np.float64)
    right = np.zeros((len(grid), len(kept)))
    left = np.zeros((len(grid), len(kept)))
    for c, i in enumerate(kept):
        right[:, c] = _active_mean(events[i], times_grid, clip_seconds, "right")
        left[:, c] = _active_mean(events[i], times_grid, clip_seconds, "left")
    row_times: list[float] = []
    rows: list[np.ndarray] = []
    for n, t in enumerate(grid):
        if n > 0 and not np.allclose(left[n], right[n], rtol=0.0, atol=_STEP_ATOL):
            row_times.append(t)
            rows.append(left[n])
        row_times.append(t)
        rows.append(right[n])
    raw = np.array(rows, dtype=np.float64).reshape(len(rows), len(kept))
    column = {name_index: c for c, name_index in enumerate(kept)}
    times, values = _upper_envelope(
        np.array(row_times), raw, [[column[i] for i in members] for members in groups.values()]
    )
    if not groups:
        warnings.append("no modelled targets: the animation is neutral")
    return AUTrack(
        times=times,
        keys=tuple(groups),
        values=np.clip(values, 0.0, 1.0).astype(np.float32),
        warnings=tuple(warnings),
        source=f"FACSHuman .fani {path} ({clip_seconds:g} s)",
    )


# --------------------------------------------------------------------------- OpenFace

_HEAD_POSE = (
    # (column, AU for a positive angle, AU for a negative angle, head or gaze)
    # OpenFace's camera frame: x to the image right, y down, z away from the camera;
    # pose_R* rotate the face (which looks along -z at the camera). A non-mirrored
    # video shows the subject's left on the image right.
    ("pose_Ry", "52", "51", "head"),  # +Ry turns the face toward the image left = subject's right
    ("pose_Rx", "54", "53", "head"),  # +Rx tips the face toward +y = down
    ("pose_Rz", "55", "56", "head"),  # +Rz moves the crown toward the image right = subject's left
    ("gaze_angle_x", "61", "62", "gaze"),  # atan2(gx, -gz) > 0: eyes toward the subject's left
    ("gaze_angle_y", "64", "63", "gaze"),  # atan2(gy, -gz) > 0: eyes down (y is down)
)


def _csv_table(path: Path, text: str) -> tuple[int, str, list[str], list[tuple[int, list[str]]]]:
    """Header line number, header line, stripped column names, and each non-blank row as
    (line number, stripped cells); a row with the wrong number of cells is an error."""
    lines = text.splitlines()
    header_index = next((i for i, line in enumerate(lines) if line.strip()), None)
    if header_index is None:
        raise TrackFileError(f"{path}:1: empty file")
    header_line = lines[header_index]
    names = [cell.strip() for cell in header_line.split(",")]
    if len(set(names)) != len(names):
        duplicate = next(n for n in names if names.count(n) > 1)
        raise TrackFileError(
            f"{path}:{header_index + 1}: column {excerpt(duplicate)} appears twice"
        )
    rows = []
    for i in range(header_index + 1, len(lines)):
        if not lines[i].strip():
            continue
        row = [cell.strip() for cell in lines[i].split(",")]
        if len(row) != len(names):
            raise TrackFileError(f"{path}:{i + 1}: expected {len(names)} cells, found {len(row)}")
        rows.append((i + 1, row))
    if not rows:
        raise TrackFileError(f"{path}:{header_index + 1}: header but no data rows")
    return header_index + 1, header_line, names, rows


def _float_cells(path: Path, names: list[str], line: int, row: list[str]) -> list[float]:
    try:
        return [float(cell) for cell in row]
    except ValueError:
        bad = next(c for c, cell in enumerate(row) if not _is_float(cell))
        raise TrackFileError(
            f"{path}:{line}: column {excerpt(names[bad])}: not a number: {excerpt(row[bad])}"
        ) from None


def _openface_rows(path: Path, text: str) -> tuple[list[str], np.ndarray, list[int], bool]:
    """Header names, the ``(N, C) float64`` cells, each row's line number, padded dialect."""
    header_line_number, header_line, names, rows = _csv_table(path, text)
    # 2.0/2.1 pad with ", " (and pad cells with spaces); 2.2 does not. Stripping every
    # cell reads both, and FACSvatar's re-saved CSVs too.
    padded = ", " in header_line
    if "timestamp" not in names:
        raise TrackFileError(
            f"{path}:{header_line_number}: no 'timestamp' column; is this an OpenFace"
            " FeatureExtraction CSV?"
        )
    cells = [_float_cells(path, names, line, row) for line, row in rows]
    line_numbers = [line for line, _ in rows]
    return names, np.array(cells, dtype=np.float64), line_numbers, padded


def _is_float(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def load_openface_csv(
    path: str | Path,
    *,
    modelled: Collection[int] | None = None,
    scale: str = "auto",
    min_confidence: float = 0.8,
    head_pose: bool = False,
    full_angle_deg: float = 30.0,
    full_gaze_deg: float = 25.0,
) -> AUTrack:
    """An OpenFace ``FeatureExtraction`` CSV (or a FACSvatar re-save) as an AU track.

    Reads OpenFace 2.0/2.1 (``", "`` separators, padded cells), 2.2 (plain commas)
    and older files without ``face_id``. Intensities come from ``AUxx_r``; an AU
    with only ``AUxx_c`` uses its presence as 0/1 (warned). Rows with ``success ==
    0`` or ``confidence < min_confidence`` are kept at their timestamps but their
    values are interpolated from the good rows around them (ends held). With
    several faces, face 0 is used (warned).

    With ``head_pose``, pose and gaze become AUs 51-64, each direction scaled so
    that ``full_angle_deg`` (head) or ``full_gaze_deg`` (gaze) is 1.0, clipped.
    Signs, for a subject facing a non-mirrored camera (OpenFace camera frame: x
    right in the image, y down, z away from the camera):

    ===============  =================================  =================
    column           positive means                     AU (+ / -)
    ===============  =================================  =================
    ``pose_Ry``      head turns to the subject's right  52 / 51
    ``pose_Rx``      head tips down                     54 / 53
    ``pose_Rz``      head tilts to the subject's left   55 / 56
    ``gaze_angle_x`` eyes turn to the subject's left    61 / 62
    ``gaze_angle_y`` eyes turn down                     64 / 63
    ===============  =================================  =================

    (Head yaw and horizontal gaze have opposite signs for the same direction in
    OpenFace's output; the table follows the file, not symmetry.)

    Parameters
    ----------
    path : str or Path
        The CSV file.
    modelled : collection of int, optional
        AU numbers the rig models; None accepts every AU number 1-64.
    scale : {"auto", "0-5", "0-1"}
        Intensity range of the ``_r`` columns: OpenFace writes 0-5, FACSvatar 0-1.
        ``auto`` picks 0-5 if any ``_r`` value exceeds 1, and says so in a warning.
    min_confidence : float
        Rows below this tracker confidence are skipped and interpolated over.
    head_pose : bool
        Also map pose and gaze columns to AUs 51-56 and 61-64.
    full_angle_deg : float
        Head rotation, degrees, that gives intensity 1.0.
    full_gaze_deg : float
        Gaze angle, degrees, that gives intensity 1.0.

    Returns
    -------
    AUTrack
        ``times (N,)`` the timestamps of face 0's rows, ``values (N, A)``.
    """
    path = Path(path)
    if scale not in ("auto", "0-5", "0-1"):
        raise ValueError(f"scale must be 'auto', '0-5' or '0-1', got {scale!r}")
    if not (full_angle_deg > 0 and full_gaze_deg > 0):
        raise ValueError("full_angle_deg and full_gaze_deg must be > 0")
    warnings: list[str] = []
    names, cells, line_numbers, padded = _openface_rows(path, _read_text(path, MAX_CSV_BYTES))
    col = {name: c for c, name in enumerate(names)}

    if "face_id" in col:
        faces = np.unique(cells[:, col["face_id"]])
        if len(faces) > 1:
            chosen = 0.0 if 0.0 in faces else float(faces.min())
            listed = ", ".join(f"{f:g}" for f in faces)
            warnings.append(f"{len(faces)} faces (face_id {listed}): using face_id {chosen:g}")
            keep = cells[:, col["face_id"]] == chosen
            cells = cells[keep]
            line_numbers = [n for n, k in zip(line_numbers, keep, strict=True) if k]
    times = cells[:, col["timestamp"]]
    if not np.all(np.isfinite(times)):
        bad = int(np.flatnonzero(~np.isfinite(times))[0])
        raise TrackFileError(f"{path}:{line_numbers[bad]}: timestamp is not finite")
    backwards = np.flatnonzero(np.diff(times) <= 0)
    if len(backwards):
        k = int(backwards[0]) + 1
        raise TrackFileError(
            f"{path}:{line_numbers[k]}: timestamp {times[k]:g} s is not after the previous"
            f" row's {times[k - 1]:g} s"
        )

    good = np.ones(len(cells), dtype=bool)
    if "success" in col:
        good &= cells[:, col["success"]] != 0
    if "confidence" in col:
        good &= cells[:, col["confidence"]] >= min_confidence
    if "success" not in col and "confidence" not in col:
        warnings.append("no success/confidence columns: every row is used")
    if not good.any():
        raise TrackFileError(
            f"{path}:{line_numbers[0]}: no row has success != 0 and confidence >="
            f" {min_confidence:g}"
        )
    if not good.all():
        warnings.append(
            f"{int((~good).sum())} of {len(good)} rows skipped (success == 0 or confidence <"
            f" {min_confidence:g}): values interpolated over them"
        )

    aus: dict[int, dict[str, int]] = {}
    for name, c in col.items():
        match = _OPENFACE_AU.match(name)
        if match:
            aus.setdefault(int(match["number"]), {})[match["kind"]] = c
    accepted = _accepted(modelled)
    intensity_columns = [kinds["r"] for kinds in aus.values() if "r" in kinds]
    divisor = 1.0
    if scale == "0-5":
        divisor = 5.0
    elif scale == "auto" and intensity_columns:
        largest = float(np.nanmax(cells[good][:, intensity_columns]))
        if largest > 1.0:
            divisor = 5.0
            warnings.append(f"intensity scale: auto-detected 0-5 (largest AU_r value {largest:g})")
        else:
            warnings.append(f"intensity scale: auto-detected 0-1 (largest AU_r value {largest:g})")

    keys: list[str] = []
    columns: list[np.ndarray] = []
    clipped: list[str] = []
    for number in sorted(aus):
        label = f"AU{number:02d}"
        if number not in AU_NUMBERS or number not in accepted:
            warnings.append(f"{label}: not modelled, ignored")
            continue
        kinds = aus[number]
        if "r" in kinds:
            values = cells[:, kinds["r"]] / divisor
            if np.nanmax(values[good]) > 1.0:
                clipped.append(label)
        else:
            warnings.append(f"{label}: only presence ({label}_c) in the file, used as 0/1")
            values = (cells[:, kinds["c"]] > 0.5).astype(np.float64)
        keys.append(str(number))
        columns.append(values)
    if clipped:
        warnings.append(f"{', '.join(clipped)}: intensities above 1 for scale {scale}, clipped")

    if head_pose:
        for name, positive, negative, kind in _HEAD_POSE:
            if name not in col:
                warnings.append(f"{name}: no such column, AUs {positive}/{negative} left out")
                continue
            full = full_angle_deg if kind == "head" else full_gaze_deg
            ratio = np.degrees(cells[:, col[name]]) / full
            for key, signed in ((positive, ratio), (negative, -ratio)):
                if int(key) not in accepted:
                    warnings.append(f"{name}: AU{key} not modelled, ignored")
                    continue
                keys.append(key)
                columns.append(signed)
    if not keys:
        raise TrackFileError(f"{path}:{line_numbers[0]}: no AU columns (AUxx_r or AUxx_c)")

    values = np.stack(columns, axis=1)
    good_rows = good & np.all(np.isfinite(values), axis=1)
    if not good_rows.any():
        raise TrackFileError(f"{path}:{line_numbers[0]}: no row with finite AU values")
    for a in range(values.shape[1]):
        values[~good_rows, a] = np.interp(times[~good_rows], times[good_rows], values[good_rows, a])
    order = sorted(range(len(keys)), key=lambda a: _key_order(keys[a]))
    dialect = ("padded" if padded else "unpadded") + ("" if "face_id" in col else ", no face_id")
    return AUTrack(
        times=times,
        keys=tuple(keys[a] for a in order),
        values=np.clip(values[:, order], 0.0, 1.0).astype(np.float32),
        warnings=tuple(warnings),
        source=f"OpenFace CSV ({dialect}) {path}",
    )


# --------------------------------------------------------------------------- ARKit blendshapes

MAX_MEDIAPIPE_JSON_BYTES = 256 << 20
"""A MediaPipe JSON is at most 256 MiB (its landmarks make it about 60 kB a frame)."""
LIVE_LINK_FPS = 60.0
"""Frame rate of Live Link Face's timecode frames unless ``source_fps`` says otherwise
(the app records at 60 fps; 30 is a setting)."""
_TIMECODE = re.compile(r"^(\d{1,2}):(\d{1,2}):(\d{1,2})[:;](\d{1,3}(?:\.\d*)?)$")
_ARKIT_BY_LOWER = {name.lower(): name for name in arkit.ARKIT_NAMES}
_HEAD_BY_LOWER = {name.lower(): name for name in arkit.HEAD_COLUMNS}
_MEDIAPIPE_TIME = {"timestamp_ms": 1e-3, "time": 1.0, "timestamp": 1.0, "frame": None}
"""MediaPipe time columns and keys: seconds per unit (``frame``: 1 / ``source_fps``)."""
_SHOWN_NAMES = 10


def _listed(names: Sequence[str]) -> str:
    shown = ", ".join(_short(n) for n in names[:_SHOWN_NAMES])
    more = len(names) - _SHOWN_NAMES
    return shown + (f" (and {more} more)" if more > 0 else "")


def _arkit_track(
    path: Path,
    times: np.ndarray,
    weights: dict[str, np.ndarray],
    lines: Sequence[int],
    accepted: Collection[int],
    warnings: list[str],
    source: str,
    head: dict[str, np.ndarray] | None = None,
    full_angle_deg: float | None = None,
    spelled: dict[str, str] | None = None,
) -> AUTrack:
    """Blendshape weights (and head angles, radians) at ``times`` -> an AU track
    (``pipeline.motion.arkit``'s table); ``lines`` give each row's line for errors, ``spelled``
    the file's spelling of an ARKit name for messages."""
    spelled = spelled or {}
    for key, column in weights.items():
        name = spelled.get(key, key)
        bad = np.flatnonzero(~np.isfinite(column))
        if len(bad):
            raise TrackFileError(f"{path}:{lines[bad[0]]}: {name}: weight is not finite")
        outside = (column < 0.0) | (column > 1.0)
        if outside.any():
            first = int(np.flatnonzero(outside)[0])
            warnings.append(
                f"{name}: {int(outside.sum())} weight(s) outside [0, 1] clipped"
                f" (first at line {lines[first]}: {column[first]:g})"
            )
    idle = [n for n in weights if n in arkit.UNMAPPED and np.any(weights[n] > 0)]
    for name in idle:
        warnings.append(f"{spelled.get(name, name)}: {arkit.UNMAPPED[name]}, ignored")
    columns = arkit.to_aus(weights)
    if head is not None:
        from pipeline.motion import channels

        limits = dict(zip(("HeadYaw", "HeadPitch", "HeadRoll"), (channels.HEAD_TURN,
                      channels.HEAD_NOD, channels.HEAD_TILT), strict=True))  # fmt: skip
        for name, plus, minus in arkit.HEAD_AUS:
            if name not in head:
                warnings.append(f"{name}: no such column, AUs {plus}/{minus} left out")
                continue
            bad = np.flatnonzero(~np.isfinite(head[name]))
            if len(bad):
                raise TrackFileError(f"{path}:{lines[bad[0]]}: {name}: angle is not finite")
            full = limits[name] if full_angle_deg is None else math.radians(full_angle_deg)
            columns[str(plus)] = head[name] / full
            columns[str(minus)] = -head[name] / full
    keys = []
    for key in sorted(columns, key=_key_order):
        number = parse_key(key)[0]
        if number not in accepted:
            warnings.append(f"AU {number} (from the blendshapes): not modelled, ignored")
            continue
        keys.append(key)
    if not keys:
        raise TrackFileError(f"{path}:1: no blendshape column that maps to an AU")
    values = np.stack([np.clip(columns[k], 0.0, 1.0) for k in keys], axis=1)
    return AUTrack(
        times=times,
        keys=tuple(keys),
        values=values.astype(np.float32),
        warnings=tuple(dict.fromkeys(warnings)),
        source=source,
    )


def _timecode_seconds(path: Path, line: int, cell: str, fps: float) -> float:
    """``HH:MM:SS:FF[.fff]`` (``;`` for drop-frame also read) -> seconds of the day."""
    match = _TIMECODE.match(cell)
    if match is None:
        raise TrackFileError(f"{path}:{line}: Timecode {excerpt(cell)} is not HH:MM:SS:FF.fff")
    hours, minutes, seconds = int(match[1]), int(match[2]), int(match[3])
    frame = float(match[4])
    if minutes > 59 or seconds > 59 or frame >= fps:
        limit = "frame" if frame >= fps else "minutes or seconds"
        hint = f" (source_fps is {fps:g})" if limit == "frame" else ""
        raise TrackFileError(f"{path}:{line}: Timecode {excerpt(cell)}: {limit} out of range{hint}")
    return hours * 3600.0 + minutes * 60.0 + seconds + frame / fps


def _increasing(path: Path, times: np.ndarray, lines: Sequence[int]) -> np.ndarray:
    """Times from the first row; a row not after the one before it is an error."""
    backwards = np.flatnonzero(np.diff(times) <= 0)
    if len(backwards):
        k = int(backwards[0]) + 1
        raise TrackFileError(
            f"{path}:{lines[k]}: time {times[k]:g} s is not after the previous row's"
            f" {times[k - 1]:g} s"
        )
    return times - times[0]


def _no_options(kind: str, options: dict[str, Any]) -> None:
    """Options given for another format are a mistake the user should hear about."""
    given = [name for name, value in options.items() if value is not None]
    if given:
        raise ValueError(f"options {', '.join(given)} do not apply to {kind}")


def load_live_link_csv(
    path: str | Path,
    *,
    modelled: Collection[int] | None = None,
    head_pose: bool = False,
    full_angle_deg: float | None = None,
    source_fps: float | None = None,
) -> AUTrack:
    """A Live Link Face recording (Epic's iPhone app, ARKit's blendshapes) as an AU track.

    Layout (``arkit.LIVE_LINK_COLUMNS``): ``Timecode`` (``HH:MM:SS:FF.fff``, FF frames at
    ``source_fps``), ``BlendShapeCount``, the 52 blendshapes (capitalised ARKit names,
    matched without regard to case, in any order), then HeadYaw/HeadPitch/HeadRoll and
    the eyes' yaw/pitch/roll (radians). Blendshapes map to AUs by ``pipeline.motion.arkit``'s
    table; the eye rotation columns repeat the eyeLook* shapes and are not used.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    modelled : collection of int, optional
        AU numbers the rig models; None accepts every AU number 1-64.
    head_pose : bool
        Map HeadYaw/HeadPitch/HeadRoll to AUs 51-56.
    full_angle_deg : float, optional
        Head angle, degrees, that gives intensity 1.0; None: the angles
        ``pipeline.motion.channels`` gives at 1.0 (turn 30, nod 25, tilt 20), so the
        rendered head turns as far as the recorded one.
    source_fps : float, optional
        Frame rate of the timecode's frame field (default ``LIVE_LINK_FPS``).

    Returns
    -------
    AUTrack
        ``times (N,)`` seconds from the first row (a timecode passing midnight is
        continued), ``values (N, A)``.
    """
    path = Path(path)
    fps = LIVE_LINK_FPS if source_fps is None else float(source_fps)
    if not fps > 0:
        raise ValueError("source_fps must be > 0")
    if full_angle_deg is not None and not full_angle_deg > 0:
        raise ValueError("full_angle_deg must be > 0")
    warnings: list[str] = []
    _, _, names, rows = _csv_table(path, _read_text(path, MAX_CSV_BYTES))
    lower = [n.lower() for n in names]
    if "timecode" not in lower:
        raise TrackFileError(f"{path}:1: no 'Timecode' column; is this a Live Link Face CSV?")
    time_col = lower.index("timecode")
    lines = [line for line, _ in rows]
    stamps = np.array([_timecode_seconds(path, line, row[time_col], fps) for line, row in rows])
    # The timecode is the time of day: a take over midnight starts again at 00:00.
    stamps += 86400.0 * np.cumsum(np.concatenate([[0.0], np.diff(stamps) < -43200.0]))
    times = _increasing(path, stamps, lines)
    weights: dict[str, np.ndarray] = {}
    head: dict[str, np.ndarray] = {}
    spelled: dict[str, str] = {}
    unknown = []
    used: list[tuple[int, str]] = []  # (column, ARKit or head name) of the curves read
    for c, name in enumerate(names):
        if c == time_col or lower[c] == "blendshapecount":
            continue
        target = _ARKIT_BY_LOWER.get(lower[c]) or _HEAD_BY_LOWER.get(lower[c])
        if target is None:
            unknown.append(name)
        else:
            used.append((c, target))
            spelled[target] = name
    picked = [names[c] for c, _ in used]
    cells = np.array(
        [_float_cells(path, picked, line, [row[c] for c, _ in used]) for line, row in rows],
        np.float64,
    ).reshape(len(rows), len(used))
    for k, (_, target) in enumerate(used):
        (weights if target in _ARKIT_BY_LOWER.values() else head)[target] = cells[:, k]
    if unknown:
        warnings.append(f"unknown columns ignored: {_listed(unknown)}")
    return _arkit_track(
        path,
        times,
        weights,
        lines,
        _accepted(modelled),
        warnings,
        f"Live Link Face CSV {path}",
        head=head if head_pose else None,
        full_angle_deg=full_angle_deg,
        spelled=spelled,
    )


def _mediapipe_seconds(path: Path, key: str, fps: float | None) -> float:
    scale = _MEDIAPIPE_TIME[key]
    if scale is not None:
        return scale
    if fps is None or not fps > 0:
        raise TrackFileError(f"{path}:1: a 'frame' time needs options.source_fps (frames a second)")
    return 1.0 / fps


def load_mediapipe_csv(
    path: str | Path,
    *,
    modelled: Collection[int] | None = None,
    source_fps: float | None = None,
) -> AUTrack:
    """A CSV of MediaPipe FaceLandmarker blendshape scores, one row a frame.

    Columns: one time column (``timestamp_ms`` as MediaPipe's video mode takes it,
    ``time`` or ``timestamp`` in seconds, or ``frame`` with ``source_fps``) and the
    blendshape category names (``arkit.MEDIAPIPE_NAMES``, ``_neutral`` ignored), any
    order. Unknown columns are warned about once, by name.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    modelled : collection of int, optional
        AU numbers the rig models; None accepts every AU number 1-64.
    source_fps : float, optional
        Frames a second of a ``frame`` column.
    """
    path = Path(path)
    warnings: list[str] = []
    header_line, _, names, rows = _csv_table(path, _read_text(path, MAX_CSV_BYTES))
    time_name = next((n for n in _MEDIAPIPE_TIME if n in names), None)
    if time_name is None:
        raise TrackFileError(f"{path}:{header_line}: no time column ({', '.join(_MEDIAPIPE_TIME)})")
    unit = _mediapipe_seconds(path, time_name, source_fps)
    lines = [line for line, _ in rows]
    cells = np.array([_float_cells(path, names, line, row) for line, row in rows], np.float64)
    col = {name: c for c, name in enumerate(names)}
    stamps = cells[:, col[time_name]] * unit
    if not np.all(np.isfinite(stamps)):
        bad = int(np.flatnonzero(~np.isfinite(stamps))[0])
        raise TrackFileError(f"{path}:{lines[bad]}: {time_name} is not finite")
    times = _increasing(path, stamps, lines)
    weights, spelled = {}, {}
    unknown = []
    for name, c in col.items():
        if name == time_name or name == "_neutral" or name in _MEDIAPIPE_TIME:
            continue
        target = _ARKIT_BY_LOWER.get(name.lower())
        if target is None:
            unknown.append(name)
        else:
            weights[target], spelled[target] = cells[:, c], name
    if unknown:
        warnings.append(f"unknown columns ignored: {_listed(unknown)}")
    return _arkit_track(
        path,
        times,
        weights,
        lines,
        _accepted(modelled),
        warnings,
        f"MediaPipe CSV {path}",
        spelled=spelled,
    )


def _nth_line(text: str, needle: str, n: int) -> int:
    """1-based line of the ``n``-th (0-based) occurrence of ``needle``, or 1."""
    position = -1
    for _ in range(n + 1):
        position = text.find(needle, position + 1)
        if position < 0:
            return 1
    return text.count("\n", 0, position) + 1


def _categories(value: Any) -> dict[str, Any] | None:
    """``{name: score}`` from a list of MediaPipe ``Category`` objects or a plain mapping."""
    if isinstance(value, dict):
        return value
    if isinstance(value, list) and all(isinstance(c, dict) for c in value):
        return {c.get("category_name"): c.get("score") for c in value}
    return None


def load_mediapipe_json(
    path: str | Path,
    *,
    modelled: Collection[int] | None = None,
    source_fps: float | None = None,
) -> AUTrack:
    """A JSON of MediaPipe FaceLandmarker results, one entry a frame.

    Either a list of frames or ``{"fps": 30, "frames": [...]}``. A frame has a time
    (``timestamp_ms``, ``time`` / ``timestamp`` in seconds, or ``frame`` with an fps)
    and its scores as ``face_blendshapes`` (the ``FaceLandmarkerResult`` field: a list
    per face of ``{"category_name", "score"}`` objects; face 0 is used) or as
    ``blendshapes`` (one such list, or ``{name: score}``). A frame whose face list is
    empty (no face found) is interpolated from the frames around it.

    Parameters
    ----------
    path : str or Path
        The JSON file.
    modelled : collection of int, optional
        AU numbers the rig models; None accepts every AU number 1-64.
    source_fps : float, optional
        Frames a second of ``frame`` times (overrides the file's ``fps``).
    """
    path = Path(path)
    warnings: list[str] = []
    text, data = _read_json(path, warnings, MAX_MEDIAPIPE_JSON_BYTES)
    fps = source_fps
    if isinstance(data, dict):
        if fps is None and "fps" in data:
            fps = _number(data["fps"])
            if fps is None or fps <= 0:
                raise TrackFileError(f"{path}:{_line_of(text, 'fps')}: fps must be a number > 0")
        data = data.get("frames")
    if not isinstance(data, list) or not data:
        raise TrackFileError(f"{path}:1: expected a list of frames (or {{'frames': [...]}})")
    stamps, rows, lines, faces_seen = [], [], [], 0
    for i, frame in enumerate(data):
        if not isinstance(frame, dict):
            raise TrackFileError(f"{path}:1: frames[{i}]: expected an object")
        key = next((k for k in _MEDIAPIPE_TIME if k in frame), None)
        line = _nth_line(text, json.dumps(key), i) if key else 1
        if key is None:
            raise TrackFileError(
                f"{path}:{line}: frames[{i}]: no time ({', '.join(_MEDIAPIPE_TIME)})"
            )
        stamp = _number(frame[key])
        if stamp is None:
            raise TrackFileError(f"{path}:{line}: frames[{i}]: {key} must be a number")
        if "face_blendshapes" in frame:
            faces = frame["face_blendshapes"]
            if not isinstance(faces, list):
                raise TrackFileError(f"{path}:{line}: frames[{i}]: face_blendshapes must be a list")
            faces_seen = max(faces_seen, len(faces))
            scores = _categories(faces[0]) if faces else {}
        else:
            scores = _categories(frame.get("blendshapes"))
        if scores is None:
            raise TrackFileError(
                f"{path}:{line}: frames[{i}]: expected 'face_blendshapes' or 'blendshapes'"
                " (a list of {category_name, score} or {name: score})"
            )
        row = {}
        for name, score in scores.items():
            value = _number(score)
            if not isinstance(name, str) or value is None:
                raise TrackFileError(
                    f"{path}:{line}: frames[{i}]: {excerpt(name)}: score must be a number,"
                    f" got {excerpt(score)}"
                )
            row[name] = value
        stamps.append(stamp * _mediapipe_seconds(path, key, fps))
        rows.append(row)
        lines.append(line)
    if faces_seen > 1:
        warnings.append(f"up to {faces_seen} faces in a frame: using the first")
    names = list(dict.fromkeys(n for row in rows for n in row))
    unknown = [n for n in names if n != "_neutral" and n.lower() not in _ARKIT_BY_LOWER]
    if unknown:
        warnings.append(f"unknown blendshape names ignored: {_listed(unknown)}")
    times = _increasing(path, np.array(stamps, np.float64), lines)
    seen = np.array([bool(row) for row in rows])
    if not seen.any():
        raise TrackFileError(f"{path}:1: no frame has blendshape scores")
    if not seen.all():
        warnings.append(
            f"{int((~seen).sum())} of {len(rows)} frames without a face: values interpolated"
        )
    weights, spelled = {}, {}
    for name in names:
        target = _ARKIT_BY_LOWER.get(name.lower())
        if target is not None:
            column = np.array([row.get(name, np.nan) for row in rows], np.float64)
            column[~seen] = np.interp(times[~seen], times[seen], column[seen])
            weights[target] = np.nan_to_num(column, nan=0.0)  # a name some frames omit: 0
            spelled[target] = name
    return _arkit_track(
        path,
        times,
        weights,
        lines,
        _accepted(modelled),
        warnings,
        f"MediaPipe JSON {path}",
        spelled=spelled,
    )


def load_csv(path: str | Path, **options: Any) -> AUTrack:
    """A ``.csv`` by its header: Live Link Face (``Timecode`` and ``BlendShapeCount``),
    MediaPipe (ARKit blendshape names) or OpenFace (``load_openface_csv``).

    Options of another format's importer raise ``ValueError`` (e.g. ``scale`` given
    for a Live Link Face file)."""
    path = Path(path)
    try:
        if not stat.S_ISREG(path.stat().st_mode):  # a FIFO would block the peek below
            raise OSError(0, "not a regular file")
        with path.open("rb") as stream:
            head = stream.read(1 << 16).decode("utf-8-sig", errors="replace")
    except (OSError, ValueError):
        return load_openface_csv(path, **options)  # it reports why the file cannot be read
    header = next((line for line in head.splitlines() if line.strip()), "")
    columns = {cell.strip().lower() for cell in header.split(",")}
    modelled = options.pop("modelled", None)
    if "timecode" in columns and "blendshapecount" in columns:
        keep = ("head_pose", "full_angle_deg", "source_fps")
        _no_options("a Live Link Face CSV", {k: v for k, v in options.items() if k not in keep})
        return load_live_link_csv(
            path, modelled=modelled, **{k: v for k, v in options.items() if k in keep}
        )
    if columns & set(_ARKIT_BY_LOWER):
        _no_options("a MediaPipe CSV", {k: v for k, v in options.items() if k != "source_fps"})
        return load_mediapipe_csv(path, modelled=modelled, source_fps=options.get("source_fps"))
    _no_options("an OpenFace CSV", {k: v for k, v in options.items() if k == "source_fps"})
    return load_openface_csv(path, modelled=modelled, **options)


IMPORTERS: dict[str, Callable[..., AUTrack]] = {
    ".facs": load_facs,
    ".fani": load_fani,
    ".csv": load_csv,
    ".json": load_mediapipe_json,
}
"""Importer by file suffix; adding a format means adding one entry."""


def load_track(path: str | Path, **options: Any) -> AUTrack:
    """Read ``path`` with the importer its suffix selects in ``IMPORTERS``.

    Parameters
    ----------
    path : str or Path
        A ``.facs``, ``.fani`` or OpenFace ``.csv`` file.
    **options
        Passed to the importer (``clip_seconds`` is required for ``.fani``).

    Returns
    -------
    AUTrack
        The same (immutable) object again while the file's size and modification time
        stay the same: the config check and the run each read the source, and an
        OpenFace CSV of an hour's video takes a minute to parse.
    """
    path = Path(path)
    importer = IMPORTERS.get(path.suffix.lower())
    if importer is None:
        known = ", ".join(sorted(IMPORTERS))
        raise TrackFileError(f"{path}:1: unknown expression source format (known: {known})")
    try:
        stat_ = path.stat()
        key = (str(path.resolve()), stat_.st_size, stat_.st_mtime_ns, repr(sorted(options.items())))
    except (OSError, ValueError, RuntimeError):
        return importer(path, **options)  # the importer reports why it cannot read it
    if key not in _TRACKS:
        _TRACKS.clear()  # one source a job: keep only the latest
        _TRACKS[key] = importer(path, **options)
    return _TRACKS[key]


_TRACKS: dict[tuple, AUTrack] = {}
