"""Live Link Face recordings (Epic's iPhone app, ARKit's blendshapes) -> ``AUTrack``."""

from __future__ import annotations

import re
from collections.abc import Collection
from pathlib import Path

import numpy as np

from pipeline.errors import excerpt
from pipeline.motion import arkit
from pipeline.motion.trackfile import (
    MAX_CSV_BYTES,
    CsvTable,
    accepted,
    csv_table,
    float_cells,
    increasing,
    listed,
    read_text,
)
from pipeline.motion.tracks import AUTrack, TrackFileError

LIVE_LINK_FPS = 60.0
"""Frame rate of Live Link Face's timecode frames unless ``source_fps`` says otherwise
(the app records at 60 fps; 30 is a setting)."""

_TIMECODE = re.compile(r"^(\d{1,2}):(\d{1,2}):(\d{1,2})[:;](\d{1,3}(?:\.\d*)?)$")


def timecode_seconds(path: Path, line: int, cell: str, fps: float) -> float:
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


def _times(path: Path, table: CsvTable, time_col: int, fps: float) -> np.ndarray:
    """Seconds from the first row's timecode; a take over midnight is continued."""
    stamps = np.array(
        [timecode_seconds(path, line, row[time_col], fps) for line, row in table.rows]
    )
    # The timecode is the time of day: a take over midnight starts again at 00:00.
    stamps += 86400.0 * np.cumsum(np.concatenate([[0.0], np.diff(stamps) < -43200.0]))
    return increasing(path, stamps, table.lines)


def _curves(
    path: Path, table: CsvTable, time_col: int, fps: float, head_pose: bool, warnings: list[str]
) -> arkit.Curves:
    """The blendshape columns (and with ``head_pose`` the head rotation ones), matched
    without regard to case, at the rows' timecodes."""
    times = _times(path, table, time_col, fps)
    lower = [n.lower() for n in table.names]
    used: list[tuple[int, str]] = []  # (column, ARKit or head name) of the curves read
    unknown = []
    for c, name in enumerate(table.names):
        if c == time_col or lower[c] == "blendshapecount":
            continue
        target = arkit.ARKIT_BY_LOWER.get(lower[c]) or arkit.HEAD_BY_LOWER.get(lower[c])
        if target is None:
            unknown.append(name)
        else:
            used.append((c, target))
    picked = [table.names[c] for c, _ in used]
    cells = np.array(
        [float_cells(path, picked, line, [row[c] for c, _ in used]) for line, row in table.rows],
        np.float64,
    ).reshape(len(table.rows), len(used))
    weights, head = {}, {}
    for k, (_, target) in enumerate(used):
        (weights if target in arkit.ARKIT_BY_LOWER.values() else head)[target] = cells[:, k]
    if unknown:
        warnings.append(f"unknown columns ignored: {listed(unknown)}")
    spelled = {target: table.names[c] for c, target in used}
    return arkit.Curves(times, table.lines, weights, spelled, head if head_pose else None)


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
    table = csv_table(path, read_text(path, MAX_CSV_BYTES))
    lower = [n.lower() for n in table.names]
    if "timecode" not in lower:
        raise TrackFileError(f"{path}:1: no 'Timecode' column; is this a Live Link Face CSV?")
    time_col = lower.index("timecode")
    curves = _curves(path, table, time_col, fps, head_pose, warnings)
    return arkit.curves_track(
        path,
        curves,
        accepted(modelled),
        warnings,
        f"Live Link Face CSV {path}",
        full_angle_deg=full_angle_deg,
    )
