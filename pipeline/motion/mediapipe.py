"""MediaPipe FaceLandmarker blendshape scores, as CSV or JSON -> ``AUTrack``."""

from __future__ import annotations

import json
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import excerpt
from pipeline.motion import arkit
from pipeline.motion.trackfile import (
    MAX_CSV_BYTES,
    accepted,
    csv_table,
    float_cells,
    increasing,
    line_of,
    listed,
    number,
    read_json,
    read_text,
)
from pipeline.motion.tracks import AUTrack, TrackFileError

MAX_MEDIAPIPE_JSON_BYTES = 256 << 20
"""A MediaPipe JSON is at most 256 MiB (its landmarks make it about 60 kB a frame)."""
TIME_KEYS = {"timestamp_ms": 1e-3, "time": 1.0, "timestamp": 1.0, "frame": None}
"""MediaPipe time columns and keys: seconds per unit (``frame``: 1 / ``source_fps``)."""


def _seconds_per_unit(path: Path, key: str, fps: float | None) -> float:
    scale = TIME_KEYS[key]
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
    table = csv_table(path, read_text(path, MAX_CSV_BYTES))
    time_name = next((n for n in TIME_KEYS if n in table.names), None)
    if time_name is None:
        raise TrackFileError(f"{path}:{table.header_line}: no time column ({', '.join(TIME_KEYS)})")
    unit = _seconds_per_unit(path, time_name, source_fps)
    lines = table.lines
    cells = np.array(
        [float_cells(path, table.names, line, row) for line, row in table.rows], np.float64
    )
    col = {name: c for c, name in enumerate(table.names)}
    stamps = cells[:, col[time_name]] * unit
    if not np.all(np.isfinite(stamps)):
        bad = int(np.flatnonzero(~np.isfinite(stamps))[0])
        raise TrackFileError(f"{path}:{lines[bad]}: {time_name} is not finite")
    times = increasing(path, stamps, lines)
    weights, spelled = {}, {}
    unknown = []
    for name, c in col.items():
        if name == time_name or name == "_neutral" or name in TIME_KEYS:
            continue
        target = arkit.ARKIT_BY_LOWER.get(name.lower())
        if target is None:
            unknown.append(name)
        else:
            weights[target], spelled[target] = cells[:, c], name
    if unknown:
        warnings.append(f"unknown columns ignored: {listed(unknown)}")
    curves = arkit.Curves(times, lines, weights, spelled)
    return arkit.curves_track(path, curves, accepted(modelled), warnings, f"MediaPipe CSV {path}")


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


def _frame_list(
    path: Path, text: str, data: Any, source_fps: float | None
) -> tuple[list[Any], float | None]:
    """The file's frames and the fps of ``frame`` times (``source_fps``, else the file's)."""
    fps = source_fps
    if isinstance(data, dict):
        if fps is None and "fps" in data:
            fps = number(data["fps"])
            if fps is None or fps <= 0:
                raise TrackFileError(f"{path}:{line_of(text, 'fps')}: fps must be a number > 0")
        data = data.get("frames")
    if not isinstance(data, list) or not data:
        raise TrackFileError(f"{path}:1: expected a list of frames (or {{'frames': [...]}})")
    return data, fps


def _frame_scores(
    path: Path, line: int, i: int, frame: dict[str, Any]
) -> tuple[dict[str, float], int]:
    """Frame ``i``'s ``{name: score}`` (empty when no face was found) and its face count."""
    if "face_blendshapes" in frame:
        found = frame["face_blendshapes"]
        if not isinstance(found, list):
            raise TrackFileError(f"{path}:{line}: frames[{i}]: face_blendshapes must be a list")
        scores, faces = (_categories(found[0]) if found else {}), len(found)
    else:
        scores, faces = _categories(frame.get("blendshapes")), 1
    if scores is None:
        raise TrackFileError(
            f"{path}:{line}: frames[{i}]: expected 'face_blendshapes' or 'blendshapes'"
            " (a list of {category_name, score} or {name: score})"
        )
    row = {}
    for name, score in scores.items():
        value = number(score)
        if not isinstance(name, str) or value is None:
            raise TrackFileError(
                f"{path}:{line}: frames[{i}]: {excerpt(name)}: score must be a number,"
                f" got {excerpt(score)}"
            )
        row[name] = value
    return row, faces


def _json_curves(
    path: Path,
    stamps: list[float],
    rows: list[dict[str, float]],
    lines: list[int],
    warnings: list[str],
) -> arkit.Curves:
    """The frames' scores as curves; a frame without a face is interpolated over, a name
    that some frames leave out is 0 there."""
    names = list(dict.fromkeys(n for row in rows for n in row))
    unknown = [n for n in names if n != "_neutral" and n.lower() not in arkit.ARKIT_BY_LOWER]
    if unknown:
        warnings.append(f"unknown blendshape names ignored: {listed(unknown)}")
    times = increasing(path, np.array(stamps, np.float64), lines)
    seen = np.array([bool(row) for row in rows])
    if not seen.any():
        raise TrackFileError(f"{path}:1: no frame has blendshape scores")
    if not seen.all():
        warnings.append(
            f"{int((~seen).sum())} of {len(rows)} frames without a face: values interpolated"
        )
    weights, spelled = {}, {}
    for name in names:
        target = arkit.ARKIT_BY_LOWER.get(name.lower())
        if target is not None:
            column = np.array([row.get(name, np.nan) for row in rows], np.float64)
            column[~seen] = np.interp(times[~seen], times[seen], column[seen])
            weights[target] = np.nan_to_num(column, nan=0.0)  # a name some frames omit: 0
            spelled[target] = name
    return arkit.Curves(times, lines, weights, spelled)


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
    text, data = read_json(path, warnings, MAX_MEDIAPIPE_JSON_BYTES)
    frames, fps = _frame_list(path, text, data, source_fps)
    stamps, rows, lines, faces_seen = [], [], [], 0
    for i, frame in enumerate(frames):
        if not isinstance(frame, dict):
            raise TrackFileError(f"{path}:1: frames[{i}]: expected an object")
        key = next((k for k in TIME_KEYS if k in frame), None)
        line = _nth_line(text, json.dumps(key), i) if key else 1
        if key is None:
            raise TrackFileError(f"{path}:{line}: frames[{i}]: no time ({', '.join(TIME_KEYS)})")
        stamp = number(frame[key])
        if stamp is None:
            raise TrackFileError(f"{path}:{line}: frames[{i}]: {key} must be a number")
        row, faces = _frame_scores(path, line, i, frame)
        faces_seen = max(faces_seen, faces)
        stamps.append(stamp * _seconds_per_unit(path, key, fps))
        rows.append(row)
        lines.append(line)
    if faces_seen > 1:
        warnings.append(f"up to {faces_seen} faces in a frame: using the first")
    curves = _json_curves(path, stamps, rows, lines, warnings)
    return arkit.curves_track(path, curves, accepted(modelled), warnings, f"MediaPipe JSON {path}")
