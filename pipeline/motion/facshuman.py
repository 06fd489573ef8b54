"""FACSHuman's ``.facs`` poses and ``.fani`` animations -> ``AUTrack``.

Both files are JSON keyed by FACSHuman target name; a name maps to an AU key like this:

========================  ===================================================
``12``, ``L12``, ``R43``  that AU, bilateral or sided
``4_a``, ``12_b``         an alternative shape (one-letter suffix): its base AU
``26_tongue_out``         a descriptive variant: its base AU, and a warning that
                          the extra (``tongue_out``) is not modelled
AU not in ``modelled``    ``"<name>: not modelled, ignored"``
anything else             ``"<name>: unknown target name, ignored"``
========================  ===================================================

When several targets land on one key (``12`` with ``12_a``, or ``4_a`` with ``4_b``)
the key takes their maximum, with a warning naming them: the alternatives are different
shapes of one muscle action, and the rig has only one.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import excerpt
from pipeline.motion.trackfile import accepted, clip_unit, line_of, number, read_json, short
from pipeline.motion.tracks import AU_NUMBERS, AUTrack, TrackFileError, au_key, key_order

MAX_JSON_BYTES = 16 << 20
"""A .facs or .fani file is at most 16 MiB (FACSHuman writes a few kB)."""
MAX_FANI_EVENTS = 500
"""Most events a .fani may hold: the exact merge costs events x breakpoints."""

FANI_FIELDS = (
    "image_start",
    "apex_start",
    "apex_stop",
    "image_stop",
    "intensity_start",
    "apex_intensity_start",
    "apex_intensity_stop",
    "intensity_stop",
)
"""A ``.fani`` event's fields: four times (fractions of the clip), then their intensities."""

_TARGET = re.compile(r"^(?P<side>[LR]?)(?P<number>[0-9]+)(?:_(?P<suffix>\w+))?$")
_STEP_ATOL = 1e-12
_GRID_BLOCK = 256
"""Grid times evaluated at once by ``_active_mean`` (bounds its memory to block x events)."""


def _read_json_object(path: Path, warnings: list[str]) -> tuple[str, dict[str, Any]]:
    text, data = read_json(path, warnings, MAX_JSON_BYTES)
    if not isinstance(data, dict):
        raise TrackFileError(f"{path}:1: expected a JSON object, found {type(data).__name__}")
    return text, data


def _target_key(name: str, accepted_aus: Collection[int], warnings: list[str]) -> str | None:
    """The AU key a FACSHuman target name stands for, or None (with a warning)."""
    match = _TARGET.match(name) if len(name) <= 60 else None
    if match is None:
        warnings.append(f"{short(name)}: unknown target name, ignored")
        return None
    au, suffix = int(match["number"]), match["suffix"]
    if au not in AU_NUMBERS:
        warnings.append(f"{name}: AU{au} is not a FACS AU number (1-64), ignored")
        return None
    if au not in accepted_aus:
        warnings.append(f"{name}: not modelled, ignored")
        return None
    # A one-letter suffix is an alternative shape of the same AU; merging is reported
    # by the caller once it knows whether several targets meet on one key.
    if suffix is not None and not (len(suffix) == 1 and suffix.isalpha()):
        warnings.append(f"{name}: taken as AU{au}; {suffix!r} is not modelled")
    return au_key(au, match["side"])


def _group_targets(
    names: Sequence[str], accepted_aus: Collection[int], warnings: list[str]
) -> dict[str, list[int]]:
    """``key -> indices into names``, ordered by key; merges are reported in ``warnings``."""
    groups: dict[str, list[int]] = {}
    for index, name in enumerate(names):
        key = _target_key(name, accepted_aus, warnings)
        if key is not None:
            groups.setdefault(key, []).append(index)
    for key, members in groups.items():
        if len(members) > 1:
            merged = ", ".join(names[i] for i in members)
            warnings.append(f"{merged}: alternatives merged into key {key!r} (maximum)")
    return {key: groups[key] for key in sorted(groups, key=key_order)}


# --------------------------------------------------------------------------- .facs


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
        weight = number(data[name])
        if weight is None:
            line = line_of(text, name)
            raise TrackFileError(
                f"{path}:{line}: {short(name)}: weight must be a number, got {excerpt(data[name])}"
            )
        weights[i] = weight
    groups = _group_targets(names, accepted(modelled), warnings)
    row = [max(clip_unit(weights[i], names[i], warnings) for i in g) for g in groups.values()]
    if not groups:
        warnings.append("no modelled targets: the pose is neutral")
    return AUTrack(
        times=np.zeros(1),
        keys=tuple(groups),
        values=np.array([row], dtype=np.float32).reshape(1, len(groups)),
        warnings=tuple(warnings),
        source=f"FACSHuman .facs {path}",
    )


# --------------------------------------------------------------------------- .fani


@dataclass(frozen=True)
class _Event:
    """One ``.fani`` event as its four (time s, intensity) corners, times non-decreasing."""

    times: np.ndarray  # (4,) float64 seconds: start, apex start, apex stop, stop
    levels: np.ndarray  # (4,) float64 intensities at those times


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
        return f"{path}:{line_of(text, name, event_id)}: {name}.{short(event_id)}"

    if not isinstance(event, dict):
        raise TrackFileError(f"{where()}: expected an object, found {type(event).__name__}")
    missing = [f for f in FANI_FIELDS if f not in event]
    if missing:
        raise TrackFileError(f"{where()}: missing {', '.join(missing)}")
    numbers: dict[str, float] = {}
    for field_name in FANI_FIELDS:
        value = number(event[field_name])
        if value is None:
            raise TrackFileError(
                f"{where()}.{field_name}: must be a number, got {excerpt(event[field_name])}"
            )
        numbers[field_name] = value
    fractions = [numbers[f] for f in FANI_FIELDS[:4]]
    if not 0.0 <= fractions[0] <= fractions[1] <= fractions[2] <= fractions[3] <= 1.0:
        raise TrackFileError(
            f"{where()}: need 0 <= image_start <= apex_start <= apex_stop <= image_stop <= 1,"
            f" got {fractions}"
        )
    if fractions[0] == fractions[3]:
        raise TrackFileError(f"{where()}: image_start equals image_stop (empty event)")
    levels = [
        clip_unit(numbers[f], f"{name}.{short(event_id)}.{f}", warnings) for f in FANI_FIELDS[4:]
    ]
    return _Event(np.array(fractions) * clip_seconds, np.array(levels))


def _fani_events(
    path: Path,
    text: str,
    data: dict[str, Any],
    kept: Sequence[int],
    clip_seconds: float,
    warnings: list[str],
) -> list[list[_Event]]:
    """The events of each kept target (indices into ``data``'s keys), checked."""
    names = list(data)
    n_events = sum(len(data[names[i]]) for i in kept if isinstance(data[names[i]], dict))
    if n_events > MAX_FANI_EVENTS:
        raise TrackFileError(f"{path}:1: {n_events} events; at most {MAX_FANI_EVENTS}")
    events = []
    for i in kept:
        name = names[i]
        if not isinstance(data[name], dict):
            line = line_of(text, name)
            raise TrackFileError(
                f"{path}:{line}: {name}: expected an object of events,"
                f" found {type(data[name]).__name__}"
            )
        events.append(
            [
                _parse_event(path, text, name, str(event_id), event, clip_seconds, warnings)
                for event_id, event in data[name].items()
            ]
        )
    return events


def _fani_rows(events: list[list[_Event]], clip_seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Row times ``(N,)`` and the averaged value of each target ``(N, R)``: a row at every
    event corner, and a second row at a time where the value steps."""
    breakpoints = {0.0, float(clip_seconds)}
    for target_events in events:
        for event in target_events:
            breakpoints.update(float(t) for t in event.times)
    grid = np.array(sorted(breakpoints), dtype=np.float64)
    right = np.zeros((len(grid), len(events)))
    left = np.zeros((len(grid), len(events)))
    for c, target_events in enumerate(events):
        right[:, c] = _active_mean(target_events, grid, clip_seconds, "right")
        left[:, c] = _active_mean(target_events, grid, clip_seconds, "left")
    row_times: list[float] = []
    rows: list[np.ndarray] = []
    for n, t in enumerate(grid):
        if n > 0 and not np.allclose(left[n], right[n], rtol=0.0, atol=_STEP_ATOL):
            row_times.append(t)
            rows.append(left[n])
        row_times.append(t)
        rows.append(right[n])
    return np.array(row_times), np.array(rows, dtype=np.float64).reshape(len(rows), len(events))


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
    groups = _group_targets(list(data), accepted(modelled), warnings)
    # Only mapped targets are parsed: an ignored key never stops the import.
    kept = sorted({i for members in groups.values() for i in members})
    events = _fani_events(path, text, data, kept, clip_seconds, warnings)
    row_times, raw = _fani_rows(events, clip_seconds)
    column = {name_index: c for c, name_index in enumerate(kept)}
    times, values = _upper_envelope(
        row_times, raw, [[column[i] for i in members] for members in groups.values()]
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
